"""The fleet flight by dense RK4 tracks (the default of designer.flight.fleet.fly_fleet, issue
23) against the same laws integrated by scipy's DOP853 at rtol 1e-11 (``method="precise"``,
the fleet judge before), on the fleet examples: planar and 3D, with an intruder and with
phase-2 legs back to the targets, every pair measured.

Tolerances: the dense tracks agree with a flight of twice their steps to 1e-10 of the aim
distance (~5e-6 m on a 50 km encounter) and DOP853 is held to rtol 1e-11; the least
separations must agree to 1e-5 m, their times to 1e-3 s (a tangential pass is flat in time:
a 1e-3 s shift moves the separation by ~1e-7 m), the peaks to 1e-4 g.
"""

import sys
from pathlib import Path

import pytest
from conftest import load_example

from designer import Scenario
from designer.flight.fleet import fly_fleet
from designer.gains.whole_flight import phase2_leg, space_uav
from designer.sweeps.rules import design

EXAMPLES = ("fleet_circle_swap_eight", "fleet_space_four", "fleet_intruder",
            "fleet_four_to_targets")


@pytest.mark.parametrize("name", EXAMPLES)
def test_dense_fleet_flight_matches_dop853(name):
    r = design(Scenario.from_dict(load_example(name)))
    flown = [space_uav(u) for u in r.uavs]
    legs2 = [phase2_leg(u.phase2, u.max_overload_g) for u in r.uavs]
    radii = [u.radius_m for u in r.uavs]
    fast = fly_fleet(flown, radii, legs2=legs2)
    ref = fly_fleet(flown, radii, legs2=legs2, method="precise")
    assert fast.success and ref.success
    assert len(fast.pairs) == len(ref.pairs) == len(r.uavs) * (len(r.uavs) - 1) // 2
    for a, b in zip(fast.pairs, ref.pairs, strict=True):
        assert a.uavs == b.uavs
        assert a.min_separation_m == pytest.approx(b.min_separation_m, abs=1e-5)
        assert a.time_of_closest_approach_s == pytest.approx(b.time_of_closest_approach_s,
                                                             abs=1e-3)
    assert fast.peak_overload_g == pytest.approx(ref.peak_overload_g, abs=1e-4)
    assert max(fast.peak_overload_g) > 0.1  # the fleet manoeuvres: the peaks are compared


def test_unknown_method_is_refused():
    with pytest.raises(ValueError, match="`method` must be one of"):
        fly_fleet([], [], method="euler")


def _scenario(name):
    if name == "random_64":  # a swarm: most UAVs fly straight, a few manoeuvre
        sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
        from bench_swarm import random_airspace

        return random_airspace(64)
    return Scenario.from_dict(load_example(name))


@pytest.mark.parametrize("name", ("fleet_circle_swap_eight", "fleet_four_to_targets",
                                  "fleet_intruder", "random_64"))
def test_all_pairs_at_once_equal_each_pair_alone(name):
    """least_separations (the fleet's: straight pairs in closed form at once, a manoeuvring
    UAV with all its straight partners on its interpolant at once) against least_separation
    pair by pair over the whole flight: the same cubics, so the same least to rounding
    (1e-9 m) and the same time (1e-9 s)."""
    from designer.flight.dense import DenseTrack, least_separation, least_separations

    r = design(_scenario(name))
    tracks = [DenseTrack(space_uav(u), phase2_leg(u.phase2, u.max_overload_g))
              for u in r.uavs]
    pairs = [(i, j) for i in range(len(tracks)) for j in range(i + 1, len(tracks))]
    fast = least_separations(tracks, pairs)
    for (i, j), (s, t) in zip(pairs, fast, strict=True):
        s_ref, t_ref = least_separation(tracks[i], tracks[j], 0.0)
        assert s == pytest.approx(s_ref, abs=1e-9)
        assert t == pytest.approx(t_ref, abs=1e-9)
