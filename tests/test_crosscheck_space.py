"""3D pairs (issue 12): the conflict-plane reduction checked against the plane and re-flown.

- the paper's Table 1 encounter lifted to any height in level flight, and rotated about the
  vertical, gives the 2D gains: N, b1 equal, b0 to 1e-9, c to 1e-9 after the rotation
  covariance c -> c - (N - 1)*phi (the paper's construction, refine_aim = false, so both
  designs solve the same problems; with re-aiming the two flights stop the secant at slightly
  different corrections: gains then agree to 1e-8);
- a random 3D rotation of a 3D encounter (minimal resolution) gives the same N, b1, t_reach,
  and the same b0 and offset in the UAV's own plane, c + (N - 1)*theta0, to 1e-8 -- up to
  their sign when the rotation flips the plane's canonical orientation (normal up);
- every example and a small random campaign re-flown from the JSON alone by the independent
  flight of tests/test_crosscheck_fleet.py: the claimed separation to 1e-4 of required, in the
  contract band, peaks within limits and to 1e-3 g;
- each resolution on the case where only it is natural: vertical keeps the headings,
  horizontal the altitudes;
- a resolution that cannot clear the cone says why (exit 1, result written).
"""

import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from test_crosscheck_fleet import _fly_one, refly

from designer import Scenario
from designer.cli import main
from designer.files import dumps
from designer.gains.pair import design as design_pair
from designer.gains.space import design_space

ROOT = Path(__file__).resolve().parents[1]
SPACE = ("space_climb_through", "space_vertical_head_on", "space_horizontal_crossing")


def table1(height=None, rot=0.0, refine=False, resolution="minimal"):
    c, s = math.cos(rot), math.sin(rot)
    uavs = []
    for name, p, h in (("A", (0.0, 30000.0), -math.pi / 4), ("B", (30000.0, 30000.0),
                                                               5 * math.pi / 4)):
        xy = [c * p[0] - s * p[1], s * p[0] + c * p[1]]
        uavs.append({"name": name, "position_m": xy + ([] if height is None else [height]),
                     "speed_mps": 700.0, "heading_rad": h + rot, "radius_m": 1500.0,
                     "max_overload_g": 6.0})
    design = {"N": 4.0, "b1": 0.4, "refine_aim": refine}
    if height is not None:
        design["resolution"] = resolution
    return Scenario.from_dict({"name": "table1", "uav": uavs, "design": design})


def _c_mod(a, b, N):
    """a - b reduced modulo 2*pi*(N - 1) (c is defined modulo that: theta's 2*pi branch)."""
    return math.remainder(a - b, 2 * math.pi * (N - 1.0))


@pytest.mark.parametrize("height, rot", [(5000.0, 0.0), (12000.0, 1.1), (300.0, -2.4)])
@pytest.mark.parametrize("resolution", ["minimal"])
def test_level_table1_is_the_2d_design(height, rot, resolution):
    flat = design_pair(table1(rot=rot), phase2=False)
    lifted = design_space(table1(height, rot, resolution=resolution))
    assert flat.status == lifted.status  # the construction flown as printed: -0.121 %
    assert lifted.validation.tangency_error == pytest.approx(flat.validation.tangency_error,
                                                             abs=2e-6)
    for a, b in zip(flat.uavs, lifted.uavs, strict=True):
        assert b.gains.N == a.gains.N and b.gains.b1 == a.gains.b1
        assert b.gains.b0 == pytest.approx(a.gains.b0, abs=1e-9)
        assert _c_mod(b.gains.c, a.gains.c, a.gains.N) == pytest.approx(0.0, abs=1e-9)
        assert b.t_reach_s == pytest.approx(a.t_reach_s, rel=1e-9)
        e1, e2 = b.plane_basis  # a level manoeuvre is in the x-y plane
        assert np.allclose(e1, [1, 0, 0]) and np.allclose(e2, [0, 1, 0])


def test_level_table1_refined_as_in_2d():
    """Re-aimed (the default): +0.150 % and 2.771 g, the 2D design's figures (here with the
    horizontal resolution, which in level flight is the minimal one)."""
    flat = design_pair(table1(refine=True), phase2=False)
    lifted = design_space(table1(5000.0, refine=True, resolution="horizontal"))
    assert lifted.success and lifted.schema == "designer.design/3"
    assert lifted.validation.tangency_error == pytest.approx(0.0015, abs=3e-4)
    assert lifted.validation.peak_overload_g[0] == pytest.approx(2.771, abs=1e-3)
    for a, b in zip(flat.uavs, lifted.uavs, strict=True):
        assert b.gains.b0 == pytest.approx(a.gains.b0, abs=1e-8)
        assert _c_mod(b.gains.c, a.gains.c, a.gains.N) == pytest.approx(0.0, abs=1e-8)


def _random_rotation(rng):
    q = rng.normal(size=4)
    a, b, c, d = q / np.linalg.norm(q)
    return np.array([[a * a + b * b - c * c - d * d, 2 * (b * c - a * d), 2 * (b * d + a * c)],
                     [2 * (b * c + a * d), a * a - b * b + c * c - d * d, 2 * (c * d - a * b)],
                     [2 * (b * d - a * c), 2 * (c * d + a * b), a * a - b * b - c * c + d * d]])


def _rotated(sc, R):
    """The scenario with every position and velocity rotated by R (about the origin)."""
    uavs = []
    for u in sc.uavs:
        v = R @ u.velocity_mps
        uavs.append({"name": u.name, "position_m": list(R @ u.position_m),
                     "speed_mps": u.speed_mps, "heading_rad": math.atan2(v[1], v[0]),
                     "flight_path_rad": math.asin(np.clip(v[2] / u.speed_mps, -1, 1)),
                     "radius_m": u.radius_m, "max_overload_g": u.max_overload_g})
    return Scenario.from_dict({"name": "rotated", "uav": uavs,
                               "design": {"N": 4.0, "b1": 0.4, "refine_aim": False}})


def test_random_rotation_gives_the_same_gains():
    base = Scenario.from_toml(ROOT / "examples" / "space_climb_through.toml")
    ref = design_space(_rotated(base, np.eye(3)))
    rng = np.random.default_rng(12)
    for _ in range(4):
        R = _random_rotation(rng)
        if abs((R @ [0, 0, 1])[2]) > 0.99:
            continue
        new = design_space(_rotated(base, R))
        assert new.status == ref.status
        for a, b in zip(ref.uavs, new.uavs, strict=True):
            # the plane's canonical orientation (normal up) may flip under a rotation; angles
            # in the plane then change sign, and with them b0 and the law's own offset
            flip = float(np.sign((R @ np.cross(*a.plane_basis)) @ np.cross(*b.plane_basis)))
            assert b.gains.N == a.gains.N and b.gains.b1 == a.gains.b1
            assert b.gains.b0 == pytest.approx(flip * a.gains.b0, abs=1e-8)
            assert b.t_reach_s == pytest.approx(a.t_reach_s, rel=1e-8)
            own_a = a.gains.c + (a.gains.N - 1.0) * a.theta0_rad  # the offset in its plane
            own_b = b.gains.c + (b.gains.N - 1.0) * b.theta0_rad
            assert _c_mod(own_b, flip * own_a, a.gains.N) == pytest.approx(0.0, abs=1e-8)
        assert new.validation.tangency_error == pytest.approx(ref.validation.tangency_error,
                                                              abs=1e-6)


def _check_reflown(data):
    # a pair's validation is its avoidance (phase 1): re-fly that (phase 2 has its own test)
    data = {**data, "uavs": [{**u, "phase2": None} for u in data["uavs"]]}
    flown, peaks = refly(data)
    (key, (s, _)), = flown.items()
    v = data["validation"]
    req = v["required_separation_m"]
    assert s == pytest.approx(v["min_separation_m"], abs=1e-4 * req)
    assert -0.001 <= s / req - 1.0 <= 0.005
    for u, p in zip(data["uavs"], v["peak_overload_g"], strict=True):
        assert peaks[u["name"]] == pytest.approx(p, abs=1e-3)
        assert peaks[u["name"]] <= u["max_overload_g"]


@pytest.mark.parametrize("name", SPACE)
def test_space_example_reflown_from_json(name, tmp_path):
    out = tmp_path / "r.json"
    assert main(["design", str(ROOT / "examples" / f"{name}.toml"), "--out", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["schema"] == "designer.design/3" and data["success"]
    _check_reflown(data)


def test_each_resolution_where_it_is_natural():
    vert = design_space(Scenario.from_toml(ROOT / "examples" / "space_vertical_head_on.toml"))
    for u in vert.uavs:  # in the vertical plane of its velocity: the heading never changes
        e1, e2 = u.plane_basis
        assert abs(np.cross(e1, e2)[2]) < 1e-12  # a vertical plane
    a, b = vert.uavs
    assert vert.allocation.side == "up" and a.gains.b0 > 0
    hor = design_space(Scenario.from_toml(ROOT / "examples" / "space_horizontal_crossing.toml"))
    for u in hor.uavs:  # in the horizontal plane: the altitude never changes
        e1, e2 = u.plane_basis
        assert abs(e1[2]) < 1e-12 and abs(e2[2]) < 1e-12
    assert hor.success and vert.success


def test_a_resolution_that_cannot_clear_says_why(tmp_path):
    """B straight above A, A climbing at it: no change of heading alone moves v_AB off the
    vertical line of sight."""
    sc = tmp_path / "s.toml"
    sc.write_text('''
[[uav]]
position_m = [0.0, 0.0, 1000.0]
speed_mps = 200.0
heading_deg = 0.0
flight_path_deg = 60.0
radius_m = 300.0
max_overload_g = 3.0
[[uav]]
position_m = [0.0, 0.0, 9000.0]
speed_mps = 100.0
heading_deg = 0.0
radius_m = 300.0
max_overload_g = 3.0
[design]
resolution = "horizontal"
''')
    out = tmp_path / "r.json"
    assert main(["design", str(sc), "--out", str(out)]) == 1
    data = json.loads(out.read_text())
    assert data["status"] == "infeasible"
    assert "horizontal resolution cannot clear the cone" in data["message"]


def test_random_3d_encounters_reflown():
    """Random 3D conflicts (8 by default): each designs -- and is confirmed by the re-flight
    -- or says why; at least 6 of 8 design."""
    rng = np.random.default_rng(2026)
    designed = 0
    for _ in range(8):
        p_b = rng.uniform(-1.0, 1.0, 3) * [25000, 25000, 3000]
        p_b[0] += 30000.0
        speeds = rng.uniform(150.0, 400.0, 2)
        t_hit = rng.uniform(60.0, 120.0)
        meet = p_b * rng.uniform(0.3, 0.7) + rng.uniform(-200, 200, 3)
        uavs = []
        for name, p, s in (("A", np.zeros(3), speeds[0]), ("B", p_b, speeds[1])):
            d = meet - p
            v = d / t_hit
            s = float(np.linalg.norm(v))
            uavs.append({"name": name, "position_m": list(p), "speed_mps": s,
                         "heading_rad": math.atan2(v[1], v[0]),
                         "flight_path_rad": math.asin(v[2] / s), "radius_m": 500.0,
                         "max_overload_g": 4.0})
        r = design_space(Scenario.from_dict({"uav": uavs, "design": {"N": 4.0}}))
        if r.success and str(r.status) == "designed":
            designed += 1
            _check_reflown(json.loads(dumps(r.to_dict())))
        else:
            assert r.message
    assert designed >= 6


def test_phase2_in_space_reflown_from_json(tmp_path):
    """The climb-through example's phase 2, re-flown from its JSON entry alone: the law of
    docs/law.md section 6 in the entry's plane, from position_at_switch_m (itself where the
    phase-1 re-flight is at switch_time_s, to 1e-3 m) to t_reach, then held: the claimed
    miss at the target to 1e-3 m, the peak to 1e-3 g."""
    out = tmp_path / "r.json"
    assert main(["design", str(ROOT / "examples" / "space_climb_through.toml"), "--out",
                 str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["mission"]["all_arrived"]
    for u in data["uavs"]:
        p2 = u["phase2"]
        at_switch = _fly_one(u, np.array([p2["switch_time_s"]]))[0][:, 0]
        assert np.allclose(at_switch, p2["position_at_switch_m"], atol=1e-3)
        g, (e1, e2) = p2["gains"], (np.array(e, float) for e in p2["plane_basis"])
        target, s_ = np.array(p2["target_m"]), p2["speed_mps"]

        def rhs(t, y, g=g, e1=e1, e2=e2, target=target, s_=s_):
            chi = g["N"] * y[3] + g["c"] + g["b0"] * math.exp(-g["b1"] * t)
            v = s_ * (math.cos(chi) * e1 + math.sin(chi) * e2)
            d = target - y[:3]
            a, b = d @ e1, d @ e2
            return [*v, (a * (-v @ e2) - b * (-v @ e1)) / (a * a + b * b)]

        sol = solve_ivp(rhs, (0.0, p2["t_reach_s"]), [*p2["position_at_switch_m"],
                        p2["theta0_rad"]], method="RK45", rtol=1e-11, atol=1e-8)
        y = sol.y[:, -1]
        v = np.array(rhs(p2["t_reach_s"], y)[:3])
        w = target - y[:3]
        t_star = max(0.0, w @ v / (v @ v))
        assert np.linalg.norm(w - v * t_star) == pytest.approx(p2["miss_at_target_m"],
                                                               abs=1e-3)
        assert p2["miss_at_target_m"] < 0.01 * np.linalg.norm(target - u["initial_position_m"])


def test_feasibility_of_a_3d_pair():
    """The vertical head-on with A limited to 0.25 g: A's peak grows about linearly with its
    share (0.186 g at 1/2, so ~0.372 g at 1): the flyable shares are about [0, 0.67]; the
    end is A's limit, and both UAVs turn in vertical planes at every share."""
    import tomllib

    from designer import feasibility
    from designer.sweeps.feasibility import share_grid

    raw = tomllib.loads((ROOT / "examples" / "space_vertical_head_on.toml").read_text())
    raw["uav"][0]["max_overload_g"] = 0.25
    result = feasibility(Scenario.from_dict(raw), shares=share_grid(0.0, 1.0, 0.25), tol=1e-2)
    (lo, hi), = result.intervals
    assert lo == 0.0 and hi == pytest.approx(0.67, abs=0.03)
    assert "A's 0.25 g limit binds" in result.ends[0]["high"]
