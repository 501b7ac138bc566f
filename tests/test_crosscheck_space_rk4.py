"""The 3D pair's RK4 validation (designer/flight/space.py, method="rk4") against DOP853.

Each UAV of a 3D pair moves in its own plane: in q = E^T (x - x0 - W tau) its motion is the
planar law with frame velocity 0 and aim point E^T (P0 - x0), flown by the planar
validation's RK4 and mapped back to x0 + W tau + E q. Checked here on every 3D example
(examples/space_*.toml) and on the paper's Table 1 pair lifted to 3D as built in
tests/test_crosscheck_space.py (re-aimed at 5 km; the construction as printed, one round, at
12 km rotated by 1.1 rad; and examples/paper_free_gains.toml lifted to 5 km, N and b1 free):

- the RK4 flight of the designed gains against the precise DOP853 flight tightened to
  rtol 1e-13 (40 000 samples a segment): min separation within 1e-5 of r_A + r_B and within
  twice the flight's own stated uncertainty; time of closest approach within 1e-7 of the
  time unit (range / relative speed); peaks within 1e-5 of themselves; speed ranges within
  1e-6 of themselves. Measured (this commit): separation at most 1.1e-8 of r_A + r_B on the
  paper pair (stated uncertainty 1.3e-8), 7.1e-9 free (stated 8.4e-9), 7e-10 to 9e-10 on the
  examples (stated 8e-10 to 1.1e-9); t_ca at most 3.0e-8 s (1e-9 of the time unit); peaks
  2.3e-6 of themselves on the free design (its peaks at t_reach, the RK4 node's truncation;
  256 steps), 3e-16 elsewhere (peaks at t = 0, a node of both); speeds at most 1.2e-5 m/s
  (2e-8 of 700 m/s); 64 steps a segment except the free design;
- the designs validated by RK4 against the same designs validated by the precise flight:
  the same status, rounds and tangency error to 3e-7, +0.150 % to 2e-5 where re-aimed; N
  and b1 equal to 1e-9, b0 and c to 1e-7, t_reach to 1e-9. The RK4 design screens the
  first round of the construction (one RK4 flight of 128 steps, as the planar pair's) and
  takes its first secant step from the screened error, within 1.1e-7 of the validated one
  (below): the secant then stops at a correction that far from the precise design's, and the
  answers differ by it, not by the flights (measured: tangency errors to 1.1e-8 as printed
  (the flights' own difference), to 1.1e-7 re-aimed on the free design (the screen's error),
  1.1e-8 on the paper pair, 9e-10 on the examples; +0.1490 % paper, +0.1493 % free,
  +0.1499 % .. +0.1500 % examples; b0 to 2.7e-8 and c to 1.2e-8 (free design; 1e-10
  elsewhere), t_reach to 5e-11; corrections up to 1.2e-8 rad apart);
- the screening flight of the construction's round (refine_aim off) within 5e-7 of r_A + r_B
  of its validated pass (measured 1.1e-7 on the free design, 1.1e-8 on the paper pair, 9e-10
  on the examples; the re-aiming's SCREEN_MARGIN is 2e-4), and a re-aimed design validates
  one round only: the screened one is never flown by the validation, never an answer;
- a component of the aim point off the UAV's plane is constant in the frame moving with
  W and never enters the law: RK4 and DOP853 agree on it as on the designs;
- a plane basis that is not orthonormal is flown by the precise flight (exact for any
  basis); an unresolvable scale fails and says why; unknown methods are refused.
"""

import math
import tomllib
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from test_crosscheck_space import table1

from designer import Scenario
from designer.flight.space import SpaceUav, fly, screen
from designer.flight.validate import MAX_UNCERTAINTY
from designer.gains.space import design_space

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = sorted(p.stem for p in (ROOT / "examples").glob("space_*.toml"))
#: Stated tolerances against the tight DOP853 flight.
SEPARATION = 1e-5  # of r_A + r_B
TIME = 1e-7  # of range / relative speed
PEAK = 1e-5  # of the peak
SPEED = 1e-6  # of the speed
#: The tight DOP853 flight.
TIGHT = dict(method="precise", rtol=1e-13, samples=40000)


def case(name):
    if name == "paper_free_lifted":  # N and b1 free: the peaks at t_reach, not at t = 0
        raw = tomllib.loads((ROOT / "examples" / "paper_free_gains.toml").read_text())
        for u in raw["uav"]:
            u["position_m"] = [*u["position_m"], 5000.0]
            del u["target_m"]
        return Scenario.from_dict(raw)
    if name == "paper_lifted":
        return table1(5000.0, refine=True)
    if name == "paper_lifted_as_printed":  # one round, the -0.121 % of the construction
        return table1(12000.0, rot=1.1)
    return Scenario.from_toml(ROOT / "examples" / f"{name}.toml")


CASES = [*EXAMPLES, "paper_lifted", "paper_lifted_as_printed", "paper_free_lifted"]


def flown_of(result):
    """The SpaceUav of each designed UAV of a 3D result."""
    out = []
    for u in result.uavs:
        g = u.gains
        out.append(SpaceUav(position_m=np.asarray(u.initial_position_m, float),
                            initial_velocity_mps=np.asarray(u.initial_velocity_mps, float),
                            max_overload_g=u.max_overload_g, gains=(g.N, g.b0, g.b1, g.c),
                            aim_point_m=np.asarray(u.aim_point_m, float),
                            frame_velocity_mps=np.asarray(u.frame_velocity_mps, float),
                            relative_speed_mps=u.relative_speed_mps, theta0_rad=u.theta0_rad,
                            t_reach_s=u.t_reach_s, plane_basis=tuple(u.plane_basis)))
    return out


@pytest.fixture(scope="module")
def designs():
    return {name: design_space(case(name), phase2=False) for name in CASES}


def _agree(fast, tight, flown, *, unc_factor=2.0):
    req = tight.required_separation_m
    assert fast.success and tight.success
    gap = abs(fast.min_separation_m - tight.min_separation_m) / req
    assert gap <= SEPARATION
    # the flight knows its error (Richardson), and the tight flight's is ~1e-13 of the range
    assert gap <= unc_factor * fast.tangency_uncertainty + 1e-12
    length = float(np.linalg.norm(flown[1].position_m - flown[0].position_m))
    speed = max([float(np.linalg.norm(flown[1].initial_velocity_mps
                                      - flown[0].initial_velocity_mps))]
                + [u.relative_speed_mps for u in flown if u.gains is not None])
    assert fast.time_of_closest_approach_s == pytest.approx(
        tight.time_of_closest_approach_s, abs=TIME * length / speed)
    for p, q in zip(fast.peak_overload_g, tight.peak_overload_g, strict=True):
        assert p == pytest.approx(q, rel=PEAK, abs=1e-12)
    for a, b in zip(fast.speed_range_mps, tight.speed_range_mps, strict=True):
        assert a == pytest.approx(b, rel=SPEED)
    assert (fast.passed, fast.tangency_ok, fast.overload_ok) == (tight.passed, tight.tangency_ok,
                                                                  tight.overload_ok)


@pytest.mark.parametrize("name", CASES)
def test_rk4_flight_agrees_with_tight_dop853(name, designs):
    r = designs[name]
    assert r.validation.steps >= 64 and r.validation.resolved
    flown = flown_of(r)
    req = r.validation.required_separation_m
    fast, tight = fly(flown, req), fly(flown, req, **TIGHT)
    assert fast.steps >= 64 and tight.steps == 0
    _agree(fast, tight, flown)
    # the design's own validation is this flight
    assert fast.min_separation_m == r.validation.min_separation_m


@pytest.mark.parametrize("name", CASES)
def test_designs_validated_by_rk4_as_by_dop853(name, designs):
    fast = designs[name]
    slow = design_space(case(name), phase2=False, validate="precise")
    assert fast.status == slow.status
    assert fast.timings["rounds"] == slow.timings["rounds"]
    assert fast.validation.tangency_error == pytest.approx(slow.validation.tangency_error,
                                                           abs=3e-7)
    if name != "paper_lifted_as_printed":
        assert fast.success and str(fast.status) == "designed"
        assert fast.validation.tangency_error == pytest.approx(0.0015, abs=2e-5)
    for a, b in zip(fast.uavs, slow.uavs, strict=True):
        assert a.gains.N == pytest.approx(b.gains.N, abs=1e-9)
        assert a.gains.b1 == pytest.approx(b.gains.b1, abs=1e-9)
        assert a.gains.b0 == pytest.approx(b.gains.b0, abs=1e-7)
        assert math.remainder(a.gains.c - b.gains.c,
                              2 * math.pi * (a.gains.N - 1.0)) == pytest.approx(0.0, abs=1e-7)
        assert a.t_reach_s == pytest.approx(b.t_reach_s, rel=1e-9)


@pytest.mark.parametrize("name", CASES)
def test_screening_flight_of_the_first_round(name, monkeypatch):
    """The construction's round screened as validated (within 5e-7 of r_A + r_B), and a
    re-aimed design flies the validation once: on the round it answers with."""
    from dataclasses import replace

    import designer.gains.space as gains_space

    sc = case(name)
    one = design_space(replace(sc, design=replace(sc.design, refine_aim=False)), phase2=False)
    quick = screen(flown_of(one), one.validation.required_separation_m)
    assert quick == pytest.approx(one.validation.tangency_error, abs=5e-7)
    flights = []
    real = gains_space.fly_space

    def counted(*args, **kw):
        flights.append(kw.get("method"))
        return real(*args, **kw)

    monkeypatch.setattr(gains_space, "fly_space", counted)
    r = design_space(sc, phase2=False)
    # re-aimed: the first round's pass is -0.12 % .. -0.005 %, screened; as printed: one
    # round, validated
    assert r.timings["rounds"] == (2 if sc.design.refine_aim else 1) and flights == ["rk4"]
    assert len(r.timings["validations"]) == r.timings["rounds"]  # the screen's time too
    flights.clear()
    slow = design_space(sc, phase2=False, validate="precise")  # never screened
    assert flights == ["precise"] * slow.timings["rounds"]


def test_aim_point_off_the_plane_is_flown_exactly(designs):
    """The law sees only the in-plane part of d = P - x: an aim point moved along the
    plane's normal (by a third of the range) flies the same pass, in both flights."""
    r = designs["space_climb_through"]
    flown = flown_of(r)
    req = r.validation.required_separation_m
    moved = []
    for u in flown:
        n = np.cross(*u.plane_basis)
        moved.append(replace(u, aim_point_m=u.aim_point_m + 1e4 * n))
    fast, tight = fly(moved, req), fly(moved, req, **TIGHT)
    _agree(fast, tight, moved)
    assert fast.min_separation_m == pytest.approx(r.validation.min_separation_m, abs=1e-9 * req)


def test_a_basis_that_is_not_orthonormal_is_flown_precisely(designs):
    r = designs["space_vertical_head_on"]
    flown = flown_of(r)
    e1, e2 = flown[0].plane_basis
    bent = [replace(flown[0], plane_basis=(e1, e2 + 1e-6 * e1)), flown[1]]
    v = fly(bent, r.validation.required_separation_m)
    assert v.success and v.steps == 0  # the DOP853 flight


def test_unresolvable_scale_fails_and_says_why():
    """A 1 mm required separation at 1e9 m (the planar test_property_scale case in 3D)."""
    uavs = []
    for name, p, h in (("A", (0.0, 1e9), -math.pi / 4), ("B", (1e9, 1e9), 5 * math.pi / 4)):
        uavs.append({"name": name, "position_m": [*p, 5000.0], "speed_mps": 700.0,
                     "heading_rad": h, "radius_m": 5e-4, "max_overload_g": 1e3})
    r = design_space(Scenario.from_dict({"name": "far", "uav": uavs,
                                         "design": {"N": 4.0, "b1": 0.4}}), phase2=False)
    assert not r.success and str(r.status) == "validation_failed"
    assert r.validation.tangency_uncertainty > MAX_UNCERTAINTY and not r.validation.tangency_ok
    assert "cannot resolve the pass" in r.message and "double precision" in r.message


def test_unknown_method_is_refused(designs):
    r = designs["space_climb_through"]
    with pytest.raises(ValueError, match="method"):
        fly(flown_of(r), 1000.0, method="euler")
    with pytest.raises(ValueError, match="validate"):
        design_space(case("space_climb_through"), validate="euler")


def test_cli_validate_reaches_3d_pairs(tmp_path, monkeypatch):
    """``designer design --validate precise`` flies a 3D pair's validation by DOP853 (before,
    the option reached only planar pairs): the validation flights the command makes are
    recorded, and the two results agree to 1e-7 of r_A + r_B."""
    import json

    import designer.gains.space as gains_space
    from designer.cli import main

    flights = []
    real = gains_space.fly_space

    def recorded(*args, **kw):
        flights.append(kw.get("method"))
        return real(*args, **kw)

    monkeypatch.setattr(gains_space, "fly_space", recorded)
    out = {}
    for method in ("rk4", "precise"):
        flights.clear()
        path = tmp_path / f"{method}.json"
        code = main(["design", str(ROOT / "examples" / "space_climb_through.toml"),
                     "--out", str(path), "--validate", method])
        assert code == 0
        assert flights and set(flights) == {method}, (method, flights)
        out[method] = json.loads(path.read_text())["validation"]
    assert out["precise"]["tangency_error"] == pytest.approx(out["rk4"]["tangency_error"],
                                                              abs=1e-7)
    assert out["rk4"]["tangency_error"] == pytest.approx(0.0015, abs=2e-5)
