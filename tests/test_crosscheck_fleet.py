"""Fleets (issue 13): designs re-flown from their JSON alone by an independent n-body flight.

The re-flight here knows only the law of docs/law.md ("Fleets"): for each UAV with gains,
theta = atan2(d.e2, d.e1) of the line d to its moving aim point, psi = N*theta + c +
b0*exp(-b1*t), v = frame velocity + relative speed*(cos psi e1 + sin psi e2) until t_reach,
held afterwards; a UAV without gains keeps its initial velocity. It has its
own right-hand side, integrated by scipy's RK45 -- the designer flies DOP853 -- at rtol 1e-11;
no event logic), every pair sampled on a grid of 20000 points and its minimum refined by a
parabola through the three least samples, then the straight lines after the last t_reach in
closed form.

Tolerances: the re-flown least separation agrees with the claim to 1e-4 of the required
separation (0.1 m on 1 km; the band is 6e-3 wide), the peak overload to 1e-3 g.
"""

import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from designer import Scenario
from designer.files import dumps
from designer.gains.fleet import design_fleet
from designer.gains.pair import design as design_pair
from designer.solver.allocation import allocate
from models.law import G0

ROOT = Path(__file__).resolve().parents[1]
FLEETS = ("fleet_three_converging", "fleet_roundabout_four", "fleet_circle_swap_eight",
          "fleet_intruder", "fleet_staggered", "fleet_space_four", "fleet_four_to_targets")
SAMPLES = 20000


def _fly_law(p0, W, V, e1, e2, P0, g, T, theta0, ts):
    """Positions (k, len(ts)) of the law of docs/law.md at times ts (from its own start),
    the velocity it holds after T, and its peak overload."""
    p0, W, P0 = (np.asarray(x, float) for x in (p0, W, P0))

    def law(t, y):
        psi = g["N"] * y[-1] + g["c"] + g["b0"] * math.exp(-g["b1"] * t)
        v = W + V * (math.cos(psi) * e1 + math.sin(psi) * e2)
        d = P0 + W * t - y[:-1]
        dd = W - v
        a, b = d @ e1, d @ e2
        th_dot = (a * (dd @ e2) - b * (dd @ e1)) / (a * a + b * b)
        return v, th_dot

    def rhs(t, y):
        v, th_dot = law(t, y)
        return [*v, th_dot]

    k = len(p0)  # 2 in the plane, 3 in space
    scale = float(np.linalg.norm(P0 - p0))
    sol = solve_ivp(rhs, (0.0, T), [*p0, theta0], method="RK45", rtol=1e-11,
                    atol=[1e-11 * scale] * k + [1e-12], dense_output=True)
    assert sol.status == 0
    y_end = sol.y[:, -1]
    v_end = law(T, y_end)[0]
    out = y_end[:k, None] + v_end[:, None] * (ts - T)
    m = ts <= T
    if m.any():
        out[:, m] = sol.sol(ts[m])[:k]
    # the overload n = V |d psi/dt| / g0 on the steps and a fine grid of the manoeuvre
    tk = np.unique(np.r_[sol.t, np.linspace(0.0, T, 20001)])
    yk = sol.sol(tk)
    th_dot = np.array([law(t, y)[1] for t, y in zip(tk, yk.T, strict=True)])
    psi_dot = g["N"] * th_dot - g["b0"] * g["b1"] * np.exp(-g["b1"] * tk)
    return out, v_end, float(np.max(V * np.abs(psi_dot) / G0))


def _fly_one(u, ts):
    """Positions (k, len(ts)) at times ts, the final held velocity and the peak overload of
    one UAV of the JSON: phase 1, then its phase 2 from the switch when it has one."""
    p0 = np.array(u["initial_position_m"], float)
    k = len(p0)
    if not u["gains"]:
        v0 = np.array(u["initial_velocity_mps"], float)
        out, v_end, peak = p0[:, None] + v0[:, None] * ts, v0, 0.0
    else:
        # a planar pair's result may omit the basis (docs/law.md): then e1 = x, e2 = y
        e1, e2 = (np.array(e, float) for e in u.get("plane_basis", ([1.0, 0.0], [0.0, 1.0])))
        out, v_end, peak = _fly_law(p0, u["frame_velocity_mps"], u["relative_speed_mps"], e1,
                                    e2, u["aim_point_m"], u["gains"], u["t_reach_s"],
                                    u["theta0_rad"], ts)
    p2 = u.get("phase2")
    if p2 and p2.get("gains"):  # the heading law to the target: frame 0, aim = target
        e1, e2 = (np.array(e, float) for e in p2["plane_basis"])
        t_sw = p2["switch_time_s"]
        m = ts > t_sw
        leg, v_end, peak2 = _fly_law(p2["position_at_switch_m"], np.zeros(k), p2["speed_mps"],
                                     e1, e2, p2["target_m"], p2["gains"], p2["t_reach_s"],
                                     p2["theta0_rad"], ts[m] - t_sw)
        out[:, m] = leg
        peak = max(peak, peak2)
    return out, v_end, peak


def refly(data, samples=SAMPLES):
    """(pairs {(name_i, name_j): (min separation, t)}, peaks {name: g}) from the JSON alone."""
    uavs = data["uavs"]
    t_end = max([u["t_reach_s"] for u in uavs if u["gains"]] + [1.0]
                + [u["phase2"]["switch_time_s"] + u["phase2"]["t_reach_s"] for u in uavs
                   if (u.get("phase2") or {}).get("gains")])
    ts = np.linspace(0.0, t_end, samples + 1)
    flown = {u["name"]: _fly_one(u, ts) for u in uavs}
    names = [u["name"] for u in uavs]
    out = {}
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            d = flown[a][0] - flown[b][0]
            s = np.linalg.norm(d, axis=0)
            k = int(np.clip(np.argmin(s), 1, samples - 1))
            y0, y1, y2 = s[k - 1], s[k], s[k + 1]
            den = y0 - 2 * y1 + y2
            # a parabola through the least sample and its neighbours, when it is a minimum
            best = y1 - (y2 - y0) ** 2 / (8 * den) if den > 0 and y1 <= min(y0, y2) else y1
            best, t_best = min(best, s[0], s[-1]), ts[k]
            w = flown[a][1] - flown[b][1]
            t_star = max(0.0, -(d[:, -1] @ w) / max(w @ w, 1e-300))
            straight = float(np.linalg.norm(d[:, -1] + w * t_star))
            if straight < best:
                best, t_best = straight, t_end + t_star
            out[a, b] = (float(best), float(t_best))
    return out, {k: v[2] for k, v in flown.items()}


@pytest.fixture(scope="module")
def fleet_results():
    """Each fleet example designed once, its JSON text read back (the re-flight sees no
    Python object of the designer)."""
    out = {}
    for name in FLEETS:
        r = design_fleet(Scenario.from_toml(ROOT / "examples" / f"{name}.toml"))
        assert r.exit_code == 0, (name, r.message)
        out[name] = json.loads(dumps(r.to_dict()))
    return out


@pytest.mark.parametrize("name", FLEETS)
def test_fleet_example_reflown_from_json(fleet_results, name):
    data = fleet_results[name]
    assert data["schema"] == "designer.design/3" and data["success"]
    v = data["validation"]
    assert v["passed"]
    flown, peaks = refly(data)
    for p in v["pairs"]:
        s, _ = flown[tuple(p["uavs"])]
        req = p["required_separation_m"]
        assert s == pytest.approx(p["min_separation_m"], abs=1e-4 * req), p["uavs"]
        assert s / req - 1.0 >= -0.001  # nobody closer than required (contract band)
        if p["binding"]:
            assert -0.001 <= s / req - 1.0 <= 0.005
    for u, claimed in zip(data["uavs"], v["peak_overload_g"], strict=True):
        assert peaks[u["name"]] == pytest.approx(claimed, abs=1e-3)
        assert peaks[u["name"]] <= u["max_overload_g"]
        if u["gains"]:  # a manoeuvring UAV passes its nearest partner within +5 %
            near = min(flown[k][0] / next(p["required_separation_m"] for p in v["pairs"]
                                          if tuple(p["uavs"]) == k)
                       for k in flown if u["name"] in k)
            assert near <= 1.05


def test_rings_are_tangent_without_delay(fleet_results):
    """The peers' rings (issue 13's table): every ring at 1.000-1.005 of required, nobody
    slowed down (each keeps its speed: the law turns, never brakes), limits held."""
    for name in ("fleet_three_converging", "fleet_roundabout_four", "fleet_circle_swap_eight"):
        data = fleet_results[name]
        ratio = data["validation"]["least_separation_ratio"]
        assert 1.0 <= ratio <= 1.005, (name, ratio)
        for u in data["uavs"]:
            assert u["relative_speed_mps"] == pytest.approx(np.hypot(*u["initial_velocity_mps"]))
            assert u["frame_velocity_mps"] == [0.0, 0.0]


def test_non_cooperative_uav_is_never_turned(fleet_results):
    b = next(u for u in fleet_results["fleet_intruder"]["uavs"] if u["name"] == "B")
    assert b["cooperative"] is False and b["gains"] is None


def test_two_uavs_in_the_pair_frame_give_the_pair_design():
    """The joint allocation for n = 2 in the pair's frame is the paper's construction: v_AB
    turned at constant length onto the nearer tangent, split by importance; the pair design
    (no re-aiming, share w_B/(w_A + w_B)) aims each UAV along exactly that, to 1e-9 rad."""
    for weights in ((1.0, 1.0), (1.0, 3.0), (2.5, 1.0)):
        sc = Scenario.from_toml(ROOT / "examples" / "paper_table1.toml")
        ua, ub = sc.uavs
        share = weights[1] / sum(weights)
        from dataclasses import replace

        sc = replace(sc, design=replace(sc.design, refine_aim=False))
        pair = design_pair(sc, share=share, phase2=False)
        alloc = allocate([ua.position_m, ub.position_m], [ua.velocity_mps, ub.velocity_mps],
                         [ua.radius_m, ub.radius_m], weights=weights, frame="pair")
        va, vb = alloc.velocities_mps
        theta_a = math.atan2(*(va - ub.velocity_mps)[::-1])
        theta_b = math.atan2(*(vb - ua.velocity_mps)[::-1])
        a, b = pair.uavs
        assert math.remainder(theta_a - a.theta0_rad, 2 * math.pi) == pytest.approx(0, abs=1e-9)
        assert math.remainder(theta_b - b.theta0_rad, 2 * math.pi) == pytest.approx(0, abs=1e-9)
        assert alloc.binding == ((0, 1),)


def test_permuting_the_uavs_permutes_the_result():
    import tomllib

    raw = tomllib.loads((ROOT / "examples" / "fleet_staggered.toml").read_text())
    base = design_fleet(Scenario.from_dict(raw))
    raw["uav"] = raw["uav"][::-1]
    perm = design_fleet(Scenario.from_dict(raw))
    assert base.success and perm.success
    for u in base.uavs:
        w = perm.uav(u.name)
        assert (u.gains is None) == (w.gains is None)
        if u.gains is not None:
            for k in ("N", "b0", "b1", "c"):
                assert getattr(w.gains, k) == pytest.approx(getattr(u.gains, k), abs=1e-7)


def test_rotated_and_translated_fleet_gives_the_same_gains():
    """Rotating the whole fleet by phi and translating it changes no gain but c, by
    -(N - 1)*phi (the law's rotation covariance), and theta0 by phi."""
    import tomllib

    raw = tomllib.loads((ROOT / "examples" / "fleet_three_converging.toml").read_text())
    base = design_fleet(Scenario.from_dict(raw))
    phi, shift = 0.7, np.array([12345.0, -6789.0])
    rot = np.array([[math.cos(phi), -math.sin(phi)], [math.sin(phi), math.cos(phi)]])
    for u in raw["uav"]:
        u["position_m"] = list(rot @ np.array(u["position_m"]) + shift)
        u["heading_deg"] = u["heading_deg"] + math.degrees(phi)
    moved = design_fleet(Scenario.from_dict(raw))
    assert base.success and moved.success
    for u, w in zip(base.uavs, moved.uavs, strict=True):
        assert w.gains.N == u.gains.N and w.gains.b1 == u.gains.b1
        assert w.gains.b0 == pytest.approx(u.gains.b0, abs=1e-8)
        dc = w.gains.c - (u.gains.c - (u.gains.N - 1.0) * phi)
        assert math.remainder(dc, 2 * math.pi * (u.gains.N - 1.0)) == pytest.approx(0, abs=1e-7)
        assert w.t_reach_s == pytest.approx(u.t_reach_s, rel=1e-8)


def test_space_fleet_manoeuvres_in_inclined_planes(fleet_results):
    """The 3D fleet: every UAV turns in the plane of its old and new velocity, which for a
    climbing or descending UAV is not the horizontal one."""
    data = fleet_results["fleet_space_four"]
    normals = [np.cross(*np.array(u["plane_basis"])) for u in data["uavs"]]
    assert all(abs(np.linalg.norm(n) - 1.0) < 1e-12 for n in normals)
    assert any(abs(n[2]) < 0.999 for n in normals)


def test_fleet_phase2_arrives_and_every_pair_holds_over_the_whole_flight(fleet_results):
    """Phase 2 of a fleet: the re-flight of the whole mission (phase 1, hold, the phase-2
    law from the JSON's switch state) agrees with every pair's claim, and each arrives (miss
    below 1 % of its straight distance); the switch position is where phase 1 is then."""
    data = fleet_results["fleet_four_to_targets"]
    assert data["mission"]["all_arrived"]
    for u in data["uavs"]:
        p2 = u["phase2"]
        phase1_only = {**u, "phase2": None}
        at = _fly_one(phase1_only, np.array([p2["switch_time_s"]]))[0][:, 0]
        assert np.allclose(at, p2["position_at_switch_m"], atol=1e-3)
        assert p2["miss_at_target_m"] < 0.01 * np.linalg.norm(
            np.array(p2["target_m"]) - u["initial_position_m"])


def test_fleet_phase2_rk4_against_dop853(monkeypatch):
    """A fleet's phase 2 (state at the switch and the leg) is flown by the planar RK4 in each
    UAV's plane, as a pair's is (designer/gains/space_phase2.py); against the same design with
    both flown by DOP853 (``method="precise"``) it agrees within the planar phase 2's stated
    tolerances: switch position 1e-5 m and path there 1e-5 m, miss 1e-6 m, closest time
    1e-8 s, path 1e-6 m, peak 1e-6 of itself (measured on the four UAVs: switch position
    1.9e-7 m, path there 9e-12 m, miss 2.8e-10 m, closest time 3.0e-10 s, path 6.0e-8 m,
    peak 1.1e-9 of itself)."""
    import designer.gains.fleet as fleet_mod
    from designer.gains import space_phase2

    sc = Scenario.from_toml(ROOT / "examples" / "fleet_four_to_targets.toml")
    fast = design_fleet(sc)
    methods = []

    def precise(*args, **kwargs):
        methods.append("precise")
        return space_phase2.phase2_from(*args, **{**kwargs, "method": "precise"})

    monkeypatch.setattr(fleet_mod, "phase2_from", precise)
    slow = design_fleet(sc)
    assert methods and len(methods) == sum(u.phase2 is not None for u in slow.uavs)
    assert fast.exit_code == slow.exit_code == 0
    for a, b in zip(fast.uavs, slow.uavs, strict=True):
        pa, pb = a.phase2, b.phase2
        assert pa.switch_time_s == pb.switch_time_s
        assert np.max(np.abs(pa.position_at_switch_m - pb.position_at_switch_m)) < 1e-5
        assert pa.path_at_switch_m == pytest.approx(pb.path_at_switch_m, rel=0, abs=1e-5)
        assert pa.miss_at_target_m == pytest.approx(pb.miss_at_target_m, rel=0, abs=1e-6)
        assert pa.closest_time_s == pytest.approx(pb.closest_time_s, rel=0, abs=1e-8)
        assert pa.path_length_m == pytest.approx(pb.path_length_m, rel=0, abs=1e-6)
        assert pa.peak_overload_g == pytest.approx(pb.peak_overload_g, rel=1e-6)
