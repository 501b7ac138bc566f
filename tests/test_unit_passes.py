"""A planar pair's pass in one call (designer/flight/passes.py) against the two tracks measured
in numpy (designer.flight.validate.track, the path it replaces for two UAVs under the law):
the same separation, time of closest approach, peaks and speeds, and node overloads.

Tolerances: the separation and its time agree to 1e-15 of the range (scaled units: the
same operations, measured bit for bit on the examples), the peaks and speeds to 1e-13 of
themselves, the node overloads to 1e-14 (numpy's exp may differ from the C library's in the
last bit: measured differences up to 2.2e-16 on the examples, 1.8e-15 and 3.7e-14 relative
on perturbed designs)."""

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from designer import Scenario, design
from designer.flight import passes
from designer.flight import validate as V
from designer.flight.kinematics import FlownUav
from models.law import OffsetGains

ROOT = Path(__file__).resolve().parents[1]


def _two_tracks(sc, n, inner):
    """The numpy path: pass_rk4 with the plane's track passed explicitly."""
    return V.pass_rk4(sc, n, inner=inner, one_call=False)


def _same(new, old, scale=1.0):
    assert new.separation == pytest.approx(old.separation, abs=1e-15 * scale, rel=0)
    assert new.time == pytest.approx(old.time, abs=1e-15 * scale, rel=0)
    for a, b in zip(new.node_overloads, old.node_overloads, strict=True):
        assert a.shape == b.shape  # the nodes flown under the law: compared flight to flight
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-14)
    if old.peaks is None:
        assert new.peaks is None and new.speeds is None
        return
    np.testing.assert_allclose(new.peaks, old.peaks, rtol=1e-13, atol=0)
    np.testing.assert_allclose(new.speeds, old.speeds, rtol=1e-13, atol=0)


@pytest.fixture(scope="module")
def scaled_pairs():
    out = {}
    for name in ("paper_table1", "paper_two_thirds", "paper_free_gains", "crossing_unequal"):
        r = design(Scenario.from_toml(ROOT / "examples" / f"{name}.toml"), phase2=False)
        assert r.success, name
        out[name] = V.Scale([u.flown() for u in r.uavs])
    return out


@pytest.mark.parametrize("n", passes.PASS_STEPS)
@pytest.mark.parametrize("inner", [False, True])
def test_the_pass_in_one_call_is_the_two_tracks_on_the_examples(scaled_pairs, n, inner):
    for name, sc in scaled_pairs.items():
        out, _ = passes.fly_pass(sc.uavs, sc.length / sc.time, sc.frame, n, inner=inner)
        assert out["turns"] == 0.0, name  # the examples' passes come after both t_reach
        _same(V.pass_rk4(sc, n, inner=inner), _two_tracks(sc, n, inner))


def test_both_segments_are_flown_when_the_t_reach_differ(scaled_pairs):
    sc = scaled_pairs["paper_two_thirds"]
    t = [u.t_reach_s for u in sc.uavs]
    assert t[0] != t[1]
    _, nodes = passes.fly_pass(sc.uavs, sc.length / sc.time, sc.frame, 64, inner=False)
    assert nodes.shape == (2, 129)
    first = int(np.argmin(t))  # held from the middle node on: no overload after it
    assert nodes[first, 64] > 0.0 and not nodes[first, 65:].any()
    assert (nodes[1 - first] > 0.0).all()
    flown = V.pass_rk4(sc, 64, inner=False)  # each UAV's nodes under the law, as _track's
    assert [f.size for f in flown.node_overloads] == [65 if i == first else 129
                                                      for i in range(2)]


def _crossing_under_the_law():
    """Two UAVs that pass each other while both still fly the law (the aim points far
    beyond the crossing): the least range is inside a step, not after the last t_reach."""
    def uav(p, aim, speed, t_reach, b0):
        p, aim = np.array(p, float), np.array(aim, float)
        d = aim - p
        return FlownUav(position_m=p, initial_velocity_mps=speed * d / np.hypot(*d),
                        max_overload_g=9.0, gains=(1.0, b0, 0.2, 0.0), aim_point_m=aim,
                        frame_velocity_mps=np.zeros(2), relative_speed_mps=speed,
                        theta0_rad=math.atan2(d[1], d[0]), t_reach_s=t_reach)

    return [uav((0.0, 0.0), (20000.0, 400.0), 300.0, 60.0, 0.05),
            uav((10000.0, 300.0), (-10000.0, 100.0), 250.0, 70.0, -0.04)]


@pytest.mark.parametrize("inner", [False, True])
def test_a_least_range_inside_a_step_is_found_on_its_cubic(inner):
    sc = V.Scale(_crossing_under_the_law())
    out, _ = passes.fly_pass(sc.uavs, sc.length / sc.time, sc.frame, 64, inner=inner)
    assert out["turns"] == 1.0
    assert out["t0"] < out["t1"] < min(u.t_reach_s for u in sc.uavs)
    new, old = V.pass_rk4(sc, 64, inner=inner), _two_tracks(sc, 64, inner)
    assert old.separation < math.sqrt(out["sq"])  # the cubic's minimum is below the nodes'
    assert out["t0"] <= new.time <= out["t1"]  # ... inside that step
    _same(new, old)


def _perturbed(seed):
    """paper_two_thirds' design with its gains and t_reach perturbed at random (scaled), the
    first whose pass has the range rate turn from - to + in at least two steps."""
    r = design(Scenario.from_toml(ROOT / "examples" / "paper_two_thirds.toml"), phase2=False)
    flown = [u.flown() for u in r.uavs]
    rng = np.random.default_rng(seed)
    for _ in range(400):
        uavs = []
        for u in flown:
            uavs.append(replace(u, gains=_perturbed_gains(OffsetGains.of(u.gains), rng),
                                t_reach_s=u.t_reach_s * (1 + 0.3 * rng.uniform(-1, 1))))
        sc = V.Scale(uavs)
        out, _ = passes.fly_pass(sc.uavs, sc.length / sc.time, sc.frame, 64, inner=False)
        if out["turns"] >= 2 and all(map(math.isfinite, out.values())):
            return sc, out
    raise AssertionError("no pass with two turns of the range rate in 400 draws")


def test_a_pass_whose_range_rate_turns_twice_is_measured_on_the_two_tracks():
    """The first step's cubic alone would miss the least range (measured: off by up to
    1.2e-3 of it on such passes): the fused path declines and the numpy path answers."""
    sc, out = _perturbed(1)
    assert V.PLANAR.in_one_call(sc, 64, False) is None
    _same(V.pass_rk4(sc, 64, inner=False), _two_tracks(sc, 64, False))
    assert out["turns"] >= 2


def test_more_than_one_turn_of_the_range_rate_takes_the_numpy_path(monkeypatch):
    sc = V.Scale(_crossing_under_the_law())
    real = passes.fly_pass

    def twice(*args, **kw):
        out, nodes = real(*args, **kw)
        return dict(out, turns=2.0), nodes

    monkeypatch.setattr(passes, "fly_pass", twice)
    _same(V.pass_rk4(sc, 64, inner=True), _two_tracks(sc, 64, True))
    assert V.PLANAR.in_one_call(sc, 64, True) is None


def _validations(monkeypatch, uavs, required):
    """fly() as it is, and with every pass on the two tracks."""
    new = V.fly(uavs, required)
    with monkeypatch.context() as m:
        m.setattr(passes, "PASS_STEPS", ())
        old = V.fly(uavs, required)
    return new, old


def _same_validation(new, old, rel=1e-13):
    assert new.success and old.success and new.steps == old.steps
    assert new.min_separation_m == pytest.approx(old.min_separation_m, rel=rel)
    assert new.time_of_closest_approach_s == pytest.approx(old.time_of_closest_approach_s,
                                                           rel=rel)
    np.testing.assert_allclose(new.peak_overload_g, old.peak_overload_g, rtol=rel)
    np.testing.assert_allclose(new.speed_range_mps, old.speed_range_mps, rtol=rel)


@pytest.mark.parametrize("steps", [(32, 64), (32, 64, 128, 256)])
def test_a_validation_refined_past_the_fused_steps_mixes_both_paths(monkeypatch, steps):
    """Two segments (the t_reach differ), the steps multiplied until a flight leaves
    PASS_STEPS: the fused and the numpy flights are compared with each other (the node
    overloads of each UAV on its own nodes, of one length both ways)."""
    uavs = _crossing_under_the_law()
    monkeypatch.setattr(V, "PEAK_ACCURACY", 1e-14)  # forces a flight of 512 steps
    monkeypatch.setattr(passes, "PASS_STEPS", steps)
    new, old = _validations(monkeypatch, uavs, 500.0)
    assert new.steps > max(steps)
    _same_validation(new, old)


def test_a_validation_with_one_flight_declined_mixes_both_paths(monkeypatch):
    """The 64-step flight declined (as when its range rate turns twice), the 32-step one
    fused: the Richardson test compares the two."""
    uavs = _crossing_under_the_law()
    real = passes.fly_pass

    def declined_at_64(uavs, q, frame, n, *, inner):
        out, nodes = real(uavs, q, frame, n, inner=inner)
        return (dict(out, turns=2.0) if n == 64 else out), nodes

    monkeypatch.setattr(passes, "fly_pass", declined_at_64)
    new, old = _validations(monkeypatch, uavs, 500.0)
    _same_validation(new, old)


@pytest.mark.parametrize("where", ["nodes", "sum_b", "speed_sum_a"])
def test_a_nan_the_pass_meets_fails_the_flight(monkeypatch, where):
    """A NaN sample (a 0/0 in the bearing rate) is skipped by the scans' > but shows in
    their sums, and in the node overloads: the flight fails, as the numpy path under
    np.errstate does, instead of reporting the peak of the other samples."""
    uavs = _crossing_under_the_law()
    real = passes.fly_pass

    def nan(*args, **kw):
        out, nodes = real(*args, **kw)
        if where == "nodes":
            nodes = nodes.copy()
            nodes[1, 5] = math.nan
        elif where in out:
            out = dict(out, **{where: math.nan})
        return out, nodes

    monkeypatch.setattr(passes, "fly_pass", nan)
    v = V.fly(uavs, 500.0)
    assert not v.success and "not finite" in v.message


def test_the_validation_is_the_same_with_the_pass_in_one_call(monkeypatch):
    uavs = _crossing_under_the_law()
    new = V.fly(uavs, 500.0)
    monkeypatch.setattr(passes, "PASS_STEPS", ())  # every pass by the two tracks
    old = V.fly(uavs, 500.0)
    assert new.steps == old.steps and new.success and old.success
    assert new.min_separation_m == pytest.approx(old.min_separation_m, rel=1e-14)
    assert new.time_of_closest_approach_s == pytest.approx(old.time_of_closest_approach_s,
                                                           rel=1e-14)
    np.testing.assert_allclose(new.peak_overload_g, old.peak_overload_g, rtol=1e-14)
    np.testing.assert_allclose(new.speed_range_mps, old.speed_range_mps, rtol=1e-14)
    assert new.tangency_uncertainty == pytest.approx(old.tangency_uncertainty, rel=1e-6)


def test_a_flight_that_is_not_finite_fails_cleanly():
    a, b = _crossing_under_the_law()
    a = replace(a, gains=(1.0, 0.05, -50.0, 0.0))  # exp(-b1 t) overflows within the flight
    v = V.fly([a, b], 500.0)
    assert not v.success and not v.passed
    assert "forward simulation failed" in v.message
    assert math.isnan(v.min_separation_m)
    assert V.screen([a, b], 500.0) is None


def test_a_uav_that_flies_straight_takes_the_two_tracks():
    a, b = _crossing_under_the_law()
    s = FlownUav.straight(b.position_m, (-250.0, 0.0), 9.0)
    sc = V.Scale([a, s])
    assert V.pass_rk4(sc, 64).node_overloads[1].size == 0  # the numpy path's empty history


# ------------------------------------------------------------------------------------- 3D
def _space_uavs(name):
    """The SpaceUav of each UAV of a 3D example's design (its own numbers)."""
    from test_crosscheck_space_rk4 import flown_of

    r = design(Scenario.from_toml(ROOT / "examples" / f"{name}.toml"), phase2=False)
    assert r.success, name
    return flown_of(r)


SPACE = ("space_climb_through", "space_horizontal_crossing", "space_vertical_head_on")


@pytest.fixture(scope="module")
def space_pairs():
    return {name: _space_uavs(name) for name in SPACE}


def _space_tracks(sc, n, inner):
    """A 3D pass on the two plane tracks in numpy (no fused pass given)."""
    from designer.flight import space

    return V.pass_rk4(sc, n, inner=inner, flight=space.SPACE, one_call=False)


def _space_fused(sc, n, inner):
    """A 3D pass as designer.flight.space flies it: in one call where it can."""
    from designer.flight import space

    return V.pass_rk4(sc, n, inner=inner, flight=space.SPACE)


@pytest.mark.parametrize("n", passes.PASS_STEPS)
@pytest.mark.parametrize("inner", [False, True])
def test_a_3d_pass_in_one_call_is_the_two_plane_tracks(space_pairs, n, inner):
    """Each UAV in its own plane, mapped to 3D in the pass (x0 + W t + E q), against
    designer.flight.space.track's numpy mapping (measured: the same bits but for the
    node overloads, 1.1e-16)."""
    from designer.flight import space

    for name, uavs in space_pairs.items():
        sc = space.Scale(uavs)
        out, _ = passes.fly_pass_space(sc.uavs, n, inner=inner)
        assert out["turns"] == 0.0 and "r0z" in out, name
        _same(_space_fused(sc, n, inner), _space_tracks(sc, n, inner))


def test_a_3d_validation_is_the_same_with_the_pass_in_one_call(space_pairs, monkeypatch):
    from designer.flight import space

    for uavs in space_pairs.values():
        req = 2 * 1500.0
        new = space.fly(uavs, req)
        with monkeypatch.context() as m:
            m.setattr(passes, "PASS_STEPS", ())
            old = space.fly(uavs, req)
        _same_validation(new, old)
        # refined past the fused steps: a fused flight compared with a numpy one
        with monkeypatch.context() as m:
            m.setattr(V, "PEAK_ACCURACY", 1e-14)
            m.setattr(passes, "PASS_STEPS", (32, 64))
            mixed = space.fly(uavs, req)
            m.setattr(passes, "PASS_STEPS", ())
            numpy_only = space.fly(uavs, req)
        assert mixed.steps > 64
        _same_validation(mixed, numpy_only)


def _crossing_in_space(t_reach=(60.0, 70.0)):
    """The planar crossing under the law (_crossing_under_the_law) lifted into 3D: each UAV
    in its own tilted plane, its aim point moving with a frame velocity W that has a part
    along the plane's normal; the least range is inside a step, both UAVs under the law."""
    from designer.flight.space import SpaceUav

    out = []
    for u, tilt, W, tr in zip(_crossing_under_the_law(), (0.3, -0.5),
                              ((12.0, -8.0, 20.0), (-15.0, 5.0, -10.0)), t_reach,
                              strict=True):
        e1 = np.array([math.cos(tilt), 0.0, math.sin(tilt)])
        e2 = np.array([0.0, 1.0, 0.0])
        W = np.asarray(W)
        lift = np.array([0.0, 0.0, 100.0])
        p = u.position_m[0] * e1 + u.position_m[1] * e2 + lift
        aim = u.aim_point_m[0] * e1 + u.aim_point_m[1] * e2 + lift
        v = W + u.relative_speed_mps * (math.cos(u.theta0_rad) * e1
                                        + math.sin(u.theta0_rad) * e2)
        out.append(SpaceUav(position_m=p, initial_velocity_mps=v, max_overload_g=9.0,
                            gains=u.gains, aim_point_m=aim, frame_velocity_mps=W,
                            relative_speed_mps=u.relative_speed_mps, theta0_rad=u.theta0_rad,
                            t_reach_s=tr, plane_basis=(e1, e2)))
    return out


@pytest.mark.parametrize("t_reach", [(60.0, 70.0), (60.0, 6000.0)])
@pytest.mark.parametrize("inner", [False, True])
def test_a_3d_least_range_inside_a_step_is_found_on_its_cubic(t_reach, inner):
    """Turn detection, the bracket and the cubic in 3D (the examples' passes all come
    after both t_reach), with two segments of very different lengths."""
    from designer.flight import space

    sc = space.Scale(_crossing_in_space(t_reach))
    out, _ = passes.fly_pass_space(sc.uavs, 64, inner=inner)
    assert out["turns"] == 1.0
    assert out["t0"] < out["t1"] < min(p.planar.t_reach_s for p in sc.uavs)
    new, old = _space_fused(sc, 64, inner), _space_tracks(sc, 64, inner)
    assert old.separation < math.sqrt(out["sq"]) and out["t0"] <= new.time <= out["t1"]
    _same(new, old)


def _perturbed_gains(g, rng):
    """The gains g perturbed at random (N, b0, b1, c in turn)."""
    return OffsetGains(N=g.N * (1 + 0.3 * rng.standard_normal()),
                       b0=g.b0 * (1 + rng.standard_normal()),
                       b1=abs(g.b1 * (1 + 0.5 * rng.standard_normal())),
                       c=g.c + 0.05 * rng.standard_normal())


def test_a_3d_pass_whose_range_rate_turns_twice_is_measured_on_the_two_tracks():
    from dataclasses import replace as copy

    from designer.flight import space

    uavs = _space_uavs("space_climb_through")
    rng = np.random.default_rng(3)
    for _ in range(400):
        trial = [copy(u, gains=_perturbed_gains(OffsetGains.of(u.gains), rng),
                      t_reach_s=u.t_reach_s * rng.uniform(1.5, 4.0)) for u in uavs]
        sc = space.Scale(trial)
        out, _ = passes.fly_pass_space(sc.uavs, 64, inner=False)
        if out["turns"] >= 2 and all(map(math.isfinite, out.values())):
            break
    else:
        raise AssertionError("no 3D pass with two turns of the range rate in 400 draws")
    assert space.SPACE.in_one_call(sc, 64, False) is None
    _same(_space_fused(sc, 64, False), _space_tracks(sc, 64, False))
