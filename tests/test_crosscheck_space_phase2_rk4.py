"""3D phase 2 and the 3D state at the switch by the planar RK4 (issue 11), against DOP853.

A 3D phase-2 leg is the heading law in the plane of the UAV's velocity and the line to its
target, with the target a fixed aim point and frame velocity 0: planar in that plane. A 3D
phase-1 UAV is planar in q = E^T (x - x0 - W_n tau) (W_n the part of its frame velocity
along its plane's normal), with the world speed sqrt(|dq/dtau|^2 + |W_n|^2) the rate of the
path length. :func:`designer.flight.space.fly_leg` (``method="rk4"``, the default) flies
both so by the planar RK4, steps multiplied until two flights' ends agree to 1e-11 of the
distance to the aim point; here against the precise DOP853 flight of the same leg in 3D
tightened to rtol 1e-13 (40 000 samples a segment for the peak), on every 3D example with
targets (examples/space_*.toml), the paper's Table 1 pair lifted to 3D with its targets
(re-aimed, at 5 km and at 12 km rotated by 1.1 rad about the vertical; the free-gain
design lifted to 5 km; the construction as printed fails its validation, so it has no
phase 2), and an oblique 3D encounter whose frame velocities leave the UAVs' planes
(|W_n| 0.74 and 0.59 of |W|: the path rate's normal term is flown).

Tolerances (those of the planar phase 2, tests/test_crosscheck_speed_phase2.py): the miss at
the target to 1e-6 m, the closest time (arrival + the held time to the closest point) to
1e-8 s, the path to 1e-6 m, the peak overload to 1e-6 of itself; the state at the switch to
1e-5 m, 1e-6 m/s and 1e-5 m of path. Measured (this commit, the largest over the cases and
UAVs): the miss to 6.8e-11 m, the closest time to 1.6e-9 s and the path to 4.1e-7 m (both
the held time to the closest point: 1.6e-9 s at 250 m/s, from 4.1e-7 m of the leg's end
along a 70 km leg, 6e-12 of it), peaks to 1.8e-11 of themselves (2e-16 where the peak is at
the switch, a node of both); at the switch 1.5e-7 m, 5e-8 m/s, 1.1e-7 m of path (the
DOP853 at the design's rtol 1e-12 was 6.6e-7 m off the tight flight). The arrival time is
the switch plus the designed t_reach in both flights (the leg is flown to the designed
t_reach, as before). The designs validated and flown by RK4 against the same designs by
DOP853 (``validate="precise"``) are not the same designs to these tolerances: the RK4 design
takes its first re-aiming step from a screening flight (within 1.1e-7 of r_A + r_B of the
validated pass) and stops the secant up to 1.2e-8 rad of correction from the precise one
(tests/test_crosscheck_space_rk4.py). Measured: switch times to 2.9e-8 s, arrival to
4.3e-7 s, miss to 5.2e-8 m, path to 1.9e-5 m, peaks to 1.4e-7 of themselves, positions at
the switch to 1.9e-4 m (all on the free design, whose gains move most with the correction;
elsewhere arrival to 4e-8 s, path to 1.5e-6 m, positions to 3e-5 m); checked to 1e-7 s,
1e-6 s, 1e-6 m, 1e-4 m, 1e-6 and 1e-3 m.
"""

import math
import tomllib
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from test_crosscheck_space import table1

from designer import Scenario
from designer.flight.space import SpaceUav, fly_leg
from designer.gains.space import design_space
from designer.gains.space_phase2 import phase2_uav

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = sorted(p.stem for p in (ROOT / "examples").glob("space_*.toml")
                  if "target_m" in p.read_text())
#: Stated tolerances against the tight DOP853 flight.
MISS_M = 1e-6
TIME_S = 1e-8
PATH_M = 1e-6
PEAK = 1e-6  # of the peak
SWITCH_POSITION_M = 1e-5
SWITCH_VELOCITY_MPS = 1e-6
SWITCH_PATH_M = 1e-5
#: The tight DOP853 flight.
TIGHT = dict(method="precise", rtol=1e-13, samples=40000)


def paper(height, rot=0.0, refine=False):
    """tests/test_crosscheck_space.py's Table 1 pair lifted to ``height`` and rotated by
    ``rot`` about the vertical, with the paper's targets (each UAV to the other's start
    level with it: A to (30 km, 0), B to the origin) lifted and rotated alike."""
    sc = table1(height, rot, refine=refine)
    c, s = math.cos(rot), math.sin(rot)
    raw = {"name": "table1", "uav": [],
           "design": {"N": 4.0, "b1": 0.4, "refine_aim": refine, "resolution": "minimal"}}
    for u, (x, y) in zip(sc.uavs, ((30000.0, 0.0), (0.0, 0.0)), strict=True):
        v = u.velocity_mps
        raw["uav"].append({"name": u.name, "position_m": list(u.position_m),
                           "speed_mps": 700.0, "heading_rad": math.atan2(v[1], v[0]),
                           "radius_m": 1500.0, "max_overload_g": 6.0,
                           "target_m": [c * x - s * y, s * x + c * y, height]})
    return Scenario.from_dict(raw)


def oblique():
    """A climbing at 20 deg, B diving at 14 deg from the side, 150 m above the meeting point
    in 90 s; each flies on to a target 2.2 times that far ahead. The planes of the minimal
    resolution hold neither partner's velocity: |W_n| is 0.74 (A) and 0.59 (B) of |W|."""
    meet = np.array([20000.0, 0.0, 6000.0])
    uavs = []
    for name, s, h, g in (("A", 250.0, 0.0, 0.35), ("B", 200.0, 1.6, -0.25)):
        v = s * np.array([math.cos(g) * math.cos(h), math.cos(g) * math.sin(h), math.sin(g)])
        p = meet - 90.0 * v + (np.array([0.0, 0.0, 150.0]) if name == "B" else 0.0)
        uavs.append({"name": name, "position_m": list(p), "speed_mps": s, "heading_rad": h,
                     "flight_path_rad": g, "radius_m": 500.0, "max_overload_g": 4.0,
                     "target_m": list(p + 2.2 * 90.0 * v)})
    return Scenario.from_dict({"name": "oblique", "uav": uavs,
                               "design": {"N": 4.0, "b1": 0.4}})


def case(name):
    if name == "paper_lifted":
        return paper(5000.0, refine=True)
    if name == "paper_lifted_rotated":
        return paper(12000.0, rot=1.1, refine=True)
    if name == "paper_free_lifted":
        raw = tomllib.loads((ROOT / "examples" / "paper_free_gains.toml").read_text())
        for u in raw["uav"]:
            u["position_m"] = [*u["position_m"], 5000.0]
            u["target_m"] = [*u["target_m"], 5000.0]
        return Scenario.from_dict(raw)
    if name == "oblique":
        return oblique()
    return Scenario.from_toml(ROOT / "examples" / f"{name}.toml")


CASES = [*EXAMPLES, "paper_lifted", "paper_lifted_rotated", "paper_free_lifted", "oblique"]


@pytest.fixture(scope="module")
def designs():
    out = {}
    for name in CASES:
        r = design_space(case(name))
        assert r.success and str(r.status) == "designed", (name, r.message)
        assert all(u.phase2 is not None and u.phase2.designed for u in r.uavs), name
        out[name] = r
    return out


def phase1_of(u):
    """The phase-1 SpaceUav of a designed UAV of a 3D result."""
    g = u.gains
    return SpaceUav(position_m=np.asarray(u.initial_position_m, float),
                    initial_velocity_mps=np.asarray(u.initial_velocity_mps, float),
                    max_overload_g=u.max_overload_g, gains=(g.N, g.b0, g.b1, g.c),
                    aim_point_m=np.asarray(u.aim_point_m, float),
                    frame_velocity_mps=np.asarray(u.frame_velocity_mps, float),
                    relative_speed_mps=u.relative_speed_mps, theta0_rad=u.theta0_rad,
                    t_reach_s=u.t_reach_s, plane_basis=tuple(u.plane_basis))


def phase2_of(u):
    p2 = u.phase2
    at = {k: getattr(p2, k) for k in ("position_at_switch_m", "target_m", "speed_mps",
                                      "psi0_rad", "theta0_rad", "plane_basis")}
    return phase2_uav(at, p2.gains, p2.t_reach_s, u.max_overload_g)


def _end(p2, leg):
    """(miss at the target, closest time, path) of a phase-2 leg's end (as the design's)."""
    p, v, path, _ = leg
    w = p2.target_m - p
    t_star = max(0.0, float(w @ v) / float(v @ v))
    return (float(np.linalg.norm(w - v * t_star)), p2.switch_time_s + p2.t_reach_s + t_star,
            p2.path_at_switch_m + path + p2.speed_mps * t_star)


@pytest.mark.parametrize("name", CASES)
def test_phase2_rk4_equals_tight_dop853(name, designs):
    for u in designs[name].uavs:
        p2 = u.phase2
        leg = phase2_of(u)
        fast, tight = fly_leg(leg, p2.t_reach_s), fly_leg(leg, p2.t_reach_s, **TIGHT)
        (m_f, t_f, s_f), (m_t, t_t, s_t) = _end(p2, fast), _end(p2, tight)
        assert m_f == pytest.approx(m_t, rel=0, abs=MISS_M)
        assert t_f == pytest.approx(t_t, rel=0, abs=TIME_S)
        assert s_f == pytest.approx(s_t, rel=0, abs=PATH_M)
        assert fast[3] == pytest.approx(tight[3], rel=PEAK)
        # what the design recorded is this flight
        assert p2.miss_at_target_m == m_f
        assert p2.closest_time_s == t_f and p2.path_length_m == s_f
        assert p2.peak_overload_g == fast[3]
        assert p2.arrival_time_s == p2.switch_time_s + p2.t_reach_s
        assert m_f < 0.01 * np.linalg.norm(p2.target_m - u.initial_position_m)


@pytest.mark.parametrize("name", CASES)
def test_state_at_switch_rk4_equals_tight_dop853(name, designs):
    for u in designs[name].uavs:
        p2 = u.phase2
        fl = phase1_of(u)
        p, v, path, _ = fly_leg(fl, p2.switch_time_s, peak=False)
        p_t, v_t, path_t, _ = fly_leg(fl, p2.switch_time_s, **TIGHT)
        assert np.max(np.abs(p - p_t)) < SWITCH_POSITION_M
        assert np.max(np.abs(v - v_t)) < SWITCH_VELOCITY_MPS
        assert path == pytest.approx(path_t, rel=0, abs=SWITCH_PATH_M)
        # what the design recorded is this flight
        np.testing.assert_array_equal(p, p2.position_at_switch_m)
        assert p2.path_at_switch_m == path and p2.speed_mps == float(np.linalg.norm(v))


def test_oblique_case_leaves_the_planes(designs):
    """The oblique encounter's frame velocities have a part along each plane's normal (so
    the path rate's normal term is flown), the climb-through's lie in its plane."""
    for name, least in (("oblique", 0.5), ("space_climb_through", None)):
        for u in designs[name].uavs:
            W = np.asarray(u.frame_velocity_mps, float)
            n = np.cross(*u.plane_basis)
            ratio = abs(float(n @ W)) / float(np.linalg.norm(W))
            assert ratio > least if least is not None else ratio < 1e-12


@pytest.mark.parametrize("name", CASES)
def test_designs_flown_by_rk4_as_by_dop853(name, designs):
    """The whole design with ``validate="precise"`` (its validation and phase 2 by DOP853):
    the same phase 2 to what the two designs' re-aiming moves (module docstring)."""
    fast, slow = designs[name], design_space(case(name), validate="precise")
    assert slow.success and fast.timings["rounds"] == slow.timings["rounds"]
    for a, b in zip(fast.uavs, slow.uavs, strict=True):
        pa, pb = a.phase2, b.phase2
        assert pa.switch_time_s == pytest.approx(pb.switch_time_s, rel=0, abs=1e-7)
        assert pa.arrival_time_s == pytest.approx(pb.arrival_time_s, rel=0, abs=1e-6)
        assert pa.miss_at_target_m == pytest.approx(pb.miss_at_target_m, rel=0, abs=1e-6)
        assert pa.path_length_m == pytest.approx(pb.path_length_m, rel=0, abs=1e-4)
        assert pa.peak_overload_g == pytest.approx(pb.peak_overload_g, rel=1e-6)
        assert np.allclose(pa.position_at_switch_m, pb.position_at_switch_m, rtol=0, atol=1e-3)


def test_straight_and_unflyable_legs():
    """A UAV without gains flies straight (closed form); unknown methods are refused."""
    u = SpaceUav(position_m=np.array([1.0, 2.0, 3.0]),
                 initial_velocity_mps=np.array([100.0, 0.0, 10.0]), max_overload_g=3.0)
    p, v, path, peak = fly_leg(u, 10.0)
    assert np.allclose(p, [1001.0, 2.0, 103.0]) and peak == 0.0
    assert path == pytest.approx(10.0 * math.hypot(100.0, 10.0))
    with pytest.raises(ValueError, match="method"):
        fly_leg(u, 1.0, method="euler")


def test_a_leg_the_rk4_cannot_fly_is_flown_by_dop853(designs, monkeypatch):
    """A plane basis that is not orthonormal, and an RK4 leg whose ends do not agree within
    its most steps, are flown by DOP853 (the precise leg is called, and its answer kept)."""
    import designer.flight.space as space

    calls = []
    real = space.leg_precise

    def recorded(*args, **kw):
        calls.append(args[0])
        return real(*args, **kw)

    monkeypatch.setattr(space, "leg_precise", recorded)
    r = designs["space_climb_through"]
    u = phase1_of(r.uavs[0])
    t = float(u.t_reach_s)
    fly_leg(u, t)
    assert calls == []  # an orthonormal basis: the RK4 leg
    e1, e2 = u.plane_basis
    bent = replace(u, plane_basis=(e1, e2 + 1e-6 * e1))
    out = fly_leg(bent, t)
    assert calls == [bent] and np.all(np.isfinite(out[0]))
    monkeypatch.setattr(space, "LEG_ACCURACY", 0.0)  # no flight of at most 1024 steps
    monkeypatch.setattr(space, "LEG_MOST", 1024)  # agrees with the last to 0
    calls.clear()
    fly_leg(u, t)
    assert calls == [u]
