"""Dense tracks (designer.flight.dense) against the fleet flight's DOP853 tracks.

The whole-flight check of a pair flies each law by RK4 on nodes and interpolates by cubic
Hermite; here the same UAVs are integrated by SciPy's DOP853 at rtol 1e-11
(designer.flight.fleet._Track, an independent integrator of the same law), and the pair's
least separation is compared with a brute-force search on a fine grid of the DOP853 tracks.
"""

import numpy as np
import pytest

from designer.flight import fleet
from designer.flight.dense import DenseTrack, least_separation
from designer.gains import whole_flight
from designer.inputs.scenario import Scenario
from designer.sweeps.rules import design


@pytest.fixture(scope="module")
def paper():
    r = design(Scenario.from_toml("examples/paper_table1.toml"))
    flown = [whole_flight.space_uav(u) for u in r.uavs]
    legs = [whole_flight.phase2_leg(u.phase2, u.max_overload_g) for u in r.uavs]
    return r, flown, legs


def test_positions_match_an_independent_integration(paper):
    r, flown, legs = paper
    length = 25000.0
    for u, leg in zip(flown, legs, strict=True):
        dense = DenseTrack(u, leg)
        ref = fleet._Track(u, length, leg)
        ts = np.random.default_rng(1).uniform(0.0, dense.end_s + 20.0, 400)
        pos, _ = dense.at(ts)
        # 1e-10 of the aim distance asked, DOP853 at rtol 1e-11: agree to 1e-5 m of 25 km
        assert np.max(np.abs(pos - ref.at(ts))) <= 1e-5


def test_only_the_straight_flight_is_flown_after_t_reach(paper):
    r, flown, legs = paper
    t_sw = min(leg[0] for leg in legs)
    for u, leg in zip(flown, legs, strict=True):
        full, part = DenseTrack(u, leg), DenseTrack(u, leg, t_from=t_sw)
        assert part.law is None and full.law is not None
        ts = np.linspace(t_sw, full.end_s + 10.0, 300)
        assert np.max(np.abs(full.at(ts)[0] - part.at(ts)[0])) <= 1e-5


def test_least_separation_is_the_brute_force_minimum(paper):
    r, flown, legs = paper
    a, b = (DenseTrack(u, leg) for u, leg in zip(flown, legs, strict=True))
    s, t = least_separation(a, b, 0.0)
    refs = [fleet._Track(u, 25000.0, leg) for u, leg in zip(flown, legs, strict=True)]
    ts = np.linspace(t - 0.5, t + 0.5, 200001)  # 5 us apart around the found minimum
    d = np.linalg.norm(refs[0].at(ts) - refs[1].at(ts), axis=0)
    assert s == pytest.approx(float(np.min(d)), abs=1e-6)
    assert t == pytest.approx(float(ts[np.argmin(d)]), abs=1e-3)
    # and the design's validated pass (the least separation of the whole flight here), to the
    # validation's stated uncertainty (1.3e-8 of 3000 m: 4e-5 m)
    v = r.validation
    assert s == pytest.approx(v.min_separation_m, abs=v.tangency_uncertainty * 3000.0)
