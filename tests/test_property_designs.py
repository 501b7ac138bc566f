"""Properties over random encounters (issue 4, section 4).

Hypothesis draws pair encounters in conflict (crossing angles 30-180 deg, speeds 150-900 m/s,
radii 200-3000 m, ranges 15-80 km, shares 0-1, limits 2-9 g, N and b1 fixed or free). For
every design the tool calls a success:

- the flown min separation is inside the tangency band of CONTRACT.md section 4;
- no UAV's flown overload exceeds its limit by more than 0.5 %;
- the JSON carries every key of CONTRACT.md section 4, with the units the names say;
- re-flying the JSON with the small implementation of CONTRACT.md section 3 below (fixed-step
  RK4 written here; it does not use designer.validate) gives the same min separation within
  2 m.

Failures must be failures that say so (success false, a message, no gains presented as
usable); an exception is a bug.
"""

import bisect
import json
import math
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from designer import Scenario, design
from designer.files import dumps

G0 = 9.80665
BAND = (-0.001, 0.005)
OVERLOAD_SLACK = 1.005
REFLY_TOL_M = 2.0
STEPS = 4000  # RK4 steps per UAV over its manoeuvre


# ---------------------------------------------------------------- CONTRACT.md section 3, by hand
def _unwrap(angle, ref):
    return ref + math.remainder(angle - ref, 2.0 * math.pi)


class Flight:
    """One UAV flown from its result entry (CONTRACT.md section 3), in plain floats."""

    def __init__(self, u):
        self.p0 = tuple(u["initial_position_m"])
        self.aim = tuple(u["aim_point_m"])
        self.frame = tuple(u["frame_velocity_mps"])
        self.V = u["relative_speed_mps"]
        self.theta0 = u["theta0_rad"]
        g = u["gains"]
        self.N, self.b0, self.b1, self.c = g["N"], g["b0"], g["b1"], g["c"]
        self.t_reach = u["t_reach_s"]

    def theta(self, tau, x, y, ref):
        """Bearing from the UAV to P(tau), on the branch nearest ``ref`` (continuity)."""
        px = self.aim[0] + self.frame[0] * tau
        py = self.aim[1] + self.frame[1] * tau
        return _unwrap(math.atan2(py - y, px - x), ref)

    def velocity(self, tau, x, y, ref):
        th = self.theta(tau, x, y, ref)
        psi = self.N * th + self.c + self.b0 * math.exp(-self.b1 * tau)
        return (self.frame[0] + self.V * math.cos(psi), self.frame[1] + self.V * math.sin(psi), th)

    def overload(self, tau, x, y, ref):
        vx, vy, th = self.velocity(tau, x, y, ref)
        dx = self.aim[0] + self.frame[0] * tau - x
        dy = self.aim[1] + self.frame[1] * tau - y
        ddx, ddy = self.frame[0] - vx, self.frame[1] - vy
        theta_dot = (dx * ddy - dy * ddx) / (dx * dx + dy * dy)
        psi_dot = self.N * theta_dot - self.b0 * self.b1 * math.exp(-self.b1 * tau)
        return self.V * abs(psi_dot) / G0

    def fly(self, steps=STEPS):
        """RK4 on [0, t_reach]: node times, positions, velocities, and the peak overload."""
        h = self.t_reach / steps
        x, y = self.p0
        ref = self.theta0
        ts, xs, ys, vxs, vys = [], [], [], [], []
        peak = 0.0
        for k in range(steps + 1):
            tau = k * h
            vx, vy, th = self.velocity(tau, x, y, ref)
            ts.append(tau)
            xs.append(x)
            ys.append(y)
            vxs.append(vx)
            vys.append(vy)
            peak = max(peak, self.overload(tau, x, y, ref))
            ref = th
            if k == steps:
                break
            k1 = (vx, vy)
            k2 = self.velocity(tau + h / 2, x + h / 2 * k1[0], y + h / 2 * k1[1], ref)
            k3 = self.velocity(tau + h / 2, x + h / 2 * k2[0], y + h / 2 * k2[1], ref)
            k4 = self.velocity(tau + h, x + h * k3[0], y + h * k3[1], ref)
            x += h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
            y += h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
        self.nodes = (ts, xs, ys, vxs, vys)
        self.hold = (vxs[-1], vys[-1])  # v(tau) = v(t_reach) afterwards
        self.peak = peak
        return self

    def position(self, t):
        """Position at time t: cubic Hermite between RK4 nodes, straight after t_reach."""
        ts, xs, ys, vxs, vys = self.nodes
        if t >= ts[-1]:
            dt = t - ts[-1]
            return xs[-1] + self.hold[0] * dt, ys[-1] + self.hold[1] * dt
        k = min(max(bisect.bisect_right(ts, t) - 1, 0), len(ts) - 2)
        h = ts[k + 1] - ts[k]
        s = (t - ts[k]) / h
        h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
        h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
        return (h00 * xs[k] + h10 * h * vxs[k] + h01 * xs[k + 1] + h11 * h * vxs[k + 1],
                h00 * ys[k] + h10 * h * vys[k] + h01 * ys[k + 1] + h11 * h * vys[k + 1])


def refly(data):
    """Min separation (m) and peak overloads (g) of both UAVs flown from the result JSON."""
    a, b = (Flight(u).fly() for u in data["uavs"])

    def sep(t):
        xa, ya = a.position(t)
        xb, yb = b.position(t)
        return math.hypot(xa - xb, ya - yb)

    t_end = max(a.t_reach, b.t_reach)
    grid = np.linspace(0.0, t_end, 20001)
    seps = np.array([sep(t) for t in grid])
    k = int(np.argmin(seps))
    best = float(seps[k])
    # golden-section refinement around the grid minimum
    lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, len(grid) - 1)]
    gr = (math.sqrt(5) - 1) / 2
    for _ in range(60):
        m1, m2 = hi - gr * (hi - lo), lo + gr * (hi - lo)
        if sep(m1) < sep(m2):
            hi = m2
        else:
            lo = m1
    best = min(best, sep(0.5 * (lo + hi)))
    # after both manoeuvres: two straight lines, closest approach in closed form
    pa, pb = a.position(t_end), b.position(t_end)
    dx, dy = pa[0] - pb[0], pa[1] - pb[1]
    wx, wy = a.hold[0] - b.hold[0], a.hold[1] - b.hold[1]
    ww = wx * wx + wy * wy
    if ww > 0:
        t_star = max(0.0, -(dx * wx + dy * wy) / ww)
        best = min(best, math.hypot(dx + wx * t_star, dy + wy * t_star))
    return best, (a.peak, b.peak)


# ---------------------------------------------------------------- CONTRACT.md section 4 keys
CONFLICT_KEYS = {"in_conflict", "range_m", "line_of_sight_rad", "cone_half_angle_rad",
                 "relative_speed_mps", "time_to_closest_approach_s", "unavoided_miss_m",
                 "time_to_contact_s"}
UAV_KEYS = {"name", "initial_position_m", "max_overload_g", "gains", "psi0_rad", "theta0_rad",
            "aim_point_m", "frame_velocity_mps", "relative_speed_mps", "aim_distance_m",
            "t_reach_s", "peak_overload_g", "solver"}
SOLVER_KEYS = {"success", "status", "iterations", "solve_time_s"}
VALIDATION_KEYS = {"min_separation_m", "required_separation_m", "tangency_error",
                   "time_of_closest_approach_s", "peak_overload_g", "passed"}
TOP_KEYS = {"schema", "name", "conflict", "allocation", "uavs", "validation", "success",
            "message"}


def _finite(x):
    return isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)


def _vec2(x):
    return isinstance(x, list) and len(x) == 2 and all(_finite(v) for v in x)


def check_contract_json(d):
    assert TOP_KEYS <= d.keys(), TOP_KEYS - d.keys()
    assert d["schema"] in ("designer.design/1", "designer.design/2")
    assert CONFLICT_KEYS <= d["conflict"].keys(), CONFLICT_KEYS - d["conflict"].keys()
    c = d["conflict"]
    assert isinstance(c["in_conflict"], bool)
    for k in CONFLICT_KEYS - {"in_conflict", "time_to_contact_s"}:
        assert _finite(c[k]), k
    assert c["range_m"] > 0 and 0 < c["cone_half_angle_rad"] < math.pi / 2
    assert {"side", "share"} <= d["allocation"].keys()
    assert d["allocation"]["side"] in ("left", "right")
    assert 0.0 <= d["allocation"]["share"] <= 1.0
    assert len(d["uavs"]) == 2
    for u in d["uavs"]:
        assert UAV_KEYS <= u.keys(), UAV_KEYS - u.keys()
        assert set(u["gains"]) >= {"N", "b0", "b1", "c"}
        assert all(_finite(v) for v in u["gains"].values())
        for k in ("initial_position_m", "aim_point_m", "frame_velocity_mps"):
            assert _vec2(u[k]), k
        for k in ("psi0_rad", "theta0_rad", "relative_speed_mps", "aim_distance_m", "t_reach_s",
                  "peak_overload_g", "max_overload_g"):
            assert _finite(u[k]), k
        assert u["relative_speed_mps"] > 0 and u["aim_distance_m"] > 0 and u["t_reach_s"] > 0
        assert 0 <= u["psi0_rad"] < 2 * math.pi  # the branch of CONTRACT.md section 2
        assert abs(u["theta0_rad"] - u["psi0_rad"]) <= math.pi
        assert SOLVER_KEYS <= u["solver"].keys()
    v = d["validation"]
    assert VALIDATION_KEYS <= v.keys(), VALIDATION_KEYS - v.keys()
    assert v["tangency_error"] == pytest.approx(
        v["min_separation_m"] / v["required_separation_m"] - 1.0, abs=1e-12)
    assert len(v["peak_overload_g"]) == 2


# ---------------------------------------------------------------- encounters
@st.composite
def encounters(draw):
    crossing = math.radians(draw(st.floats(30.0, 180.0)))
    sa = draw(st.floats(150.0, 900.0))
    sb = draw(st.floats(150.0, 900.0))
    ra = draw(st.floats(200.0, 3000.0))
    rb = draw(st.floats(200.0, 3000.0))
    rng = draw(st.floats(15000.0, 80000.0))
    share = draw(st.one_of(st.floats(0.0, 1.0), st.sampled_from([0.0, 0.5, 1.0])))
    ga = draw(st.floats(2.0, 9.0))
    gb = draw(st.floats(2.0, 9.0))
    rot = draw(st.floats(0.0, 2 * math.pi))
    offset = draw(st.floats(-0.95, 0.95))  # where inside the cone v_AB points
    N = draw(st.one_of(st.none(), st.floats(2.0, 6.0)))
    b1 = draw(st.one_of(st.none(), st.floats(0.1, 1.0)))
    side = draw(st.sampled_from(["auto", "auto", "left", "right"]))
    # headings within one turn (the loader refuses radians beyond 2*pi as likely degrees)
    ha, hb = math.remainder(rot, 2 * math.pi), math.remainder(rot + crossing, 2 * math.pi)
    va = sa * np.array([math.cos(ha), math.sin(ha)])
    vb = sb * np.array([math.cos(hb), math.sin(hb)])
    w = va - vb
    alpha = math.asin((ra + rb) / rng)
    los = math.atan2(w[1], w[0]) - offset * alpha  # v_AB is offset*alpha off the sight line
    pb = rng * np.array([math.cos(los), math.sin(los)])
    design_keys = {}
    if N is not None:
        design_keys["N"] = N
    if b1 is not None:
        design_keys["b1"] = b1
    return Scenario.from_dict({
        "name": "property",
        "uav": [
            {"name": "A", "position_m": [0.0, 0.0], "speed_mps": sa, "heading_rad": ha,
             "radius_m": ra, "max_overload_g": ga},
            {"name": "B", "position_m": [float(pb[0]), float(pb[1])], "speed_mps": sb,
             "heading_rad": hb, "radius_m": rb, "max_overload_g": gb},
        ],
        "allocation": {"share": share, "side": side},
        "design": design_keys,
    })


def check_design(s):
    """Design ``s`` and check every promise; returns the result (for counting)."""
    r = design(s)
    d = json.loads(dumps(r.to_dict()))
    assert d["success"] is r.success and isinstance(r.message, str) and r.message
    if not r.success:
        failures = ("infeasible", "solver_failed", "validation_failed", "too_late")
        assert r.status in failures, r.status
        if r.status != "validation_failed":
            # the UAV the failure is about has no gains
            assert any(u.get("gains") is None for u in d["uavs"]), d["uavs"]
        return r
    assert d["conflict"]["in_conflict"] is True, "the strategy draws conflicts only"
    assert r.status == "designed"
    check_contract_json(d)
    v = d["validation"]
    assert v["passed"] is True
    assert BAND[0] <= v["tangency_error"] <= BAND[1], v
    for peak, u in zip(v["peak_overload_g"], d["uavs"], strict=True):
        assert peak <= u["max_overload_g"] * OVERLOAD_SLACK, (peak, u["max_overload_g"])
    min_sep, peaks = refly(d)
    assert min_sep == pytest.approx(v["min_separation_m"], abs=REFLY_TOL_M), (min_sep, v)
    for peak, u in zip(peaks, d["uavs"], strict=True):
        assert peak <= u["max_overload_g"] * OVERLOAD_SLACK, ("re-flown", peak, u["max_overload_g"])
    return r


def test_refly_paper_example():
    """The independent re-flight lands on the package's numbers for the paper's Table 1 case."""
    s = Scenario.from_toml(Path(__file__).resolve().parents[1] / "examples" / "paper_table1.toml")
    check_design(s)


def campaign(n):
    """Run ``n`` random encounters through :func:`check_design`; returns the status counts.

    A campaign where few designs succeed would check little: at least 70 % must design
    (measured: 300 examples, 271 designed and 29 infeasible with the binding limit named;
    1000 examples, 902 designed and 98 infeasible).
    """
    counts = Counter()

    @settings(max_examples=n, deadline=None, suppress_health_check=[HealthCheck.too_slow])
    @given(s=encounters())
    def one(s):
        status = check_design(s).status
        event(status)
        counts[status] += 1

    one()
    total = sum(counts.values())
    print(f"{total} encounters: {dict(counts)}")
    assert total >= n // 2, counts  # hypothesis ran (most of) the examples asked for
    assert counts["designed"] >= 0.7 * total, counts
    return counts


def test_random_encounters():
    # 40 by default (about 12 s here; every design with targets is also flown over its whole
    # mission, issue 22); 1000 with -m slow
    campaign(40)


@pytest.mark.slow
class TestSlow:
    """About a thousand encounters; run with ``pytest -m slow`` (skipped otherwise)."""

    @pytest.fixture(scope="class", autouse=True)
    @classmethod
    def _only_with_m_slow(cls, request):
        if "slow" not in (request.config.option.markexpr or ""):
            pytest.skip("slow: run with -m slow")

    def test_random_encounters_slow(self):
        campaign(1000)
