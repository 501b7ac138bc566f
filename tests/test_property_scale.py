"""Honest at every scale (issue 10, first section; issue 11): a claimed pass is true.

The designer's validation flies in scaled variables (lengths by the range, times by range /
relative speed, in the frame of the pair's mean velocity) and claims a tangency error only
when it knows it to 1e-4 of r_A + r_B. Checked here against an independent re-flight written
in this file from the result's JSON alone (docs/law.md section 4, scipy's DOP853 at
rtol = atol = 1e-13 in its own scaled variables, events on the range rate, the straight tail
in closed form): the four encounters of issue 10's table, a scale that double precision cannot
resolve (it must fail and say why), and the same encounter scaled from 1e-6 to 1e6.
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from designer import Scenario, design
from designer.flight import FlownUav, fly

BAND = (-0.001, 0.005)  # docs/results.md


def reflight(data):
    """Tangency error of a result dict, flown independently (module docstring)."""
    us = data["uavs"]
    p = [np.array(u["initial_position_m"], float) for u in us]
    v = [np.array(u["initial_velocity_mps"], float) for u in us]
    o, f = (p[0] + p[1]) / 2, (v[0] + v[1]) / 2
    L = float(np.linalg.norm(p[1] - p[0]))
    V = max([float(np.linalg.norm(v[1] - v[0]))]
            + [u["relative_speed_mps"] for u in us if u["gains"]])
    T = L / V
    laws = []
    for u, pi, vi in zip(us, p, v, strict=True):
        if not u["gains"]:
            laws.append(dict(p=(pi - o) / L, v=(vi - f) * T / L, t_reach=0.0, law=False))
            continue
        g = u["gains"]
        laws.append(dict(p=(pi - o) / L, a=(np.array(u["aim_point_m"]) - o) / L,
                         w=(np.array(u["frame_velocity_mps"]) - f) * T / L,
                         V=u["relative_speed_mps"] * T / L, N=g["N"], b0=g["b0"],
                         b1=g["b1"] * T, c=g["c"], th0=u["theta0_rad"],
                         t_reach=u["t_reach_s"] / T, law=True))

    def vel(k, t, y):
        law = laws[k]
        if not law["law"]:
            return law["v"], 0.0
        tt = min(t, law["t_reach"])
        psi = law["N"] * y[2] + law["c"] + law["b0"] * math.exp(-law["b1"] * tt)
        vv = law["w"] + law["V"] * np.array([math.cos(psi), math.sin(psi)])
        if t > law["t_reach"]:
            return vv, 0.0
        d = law["a"] + law["w"] * t - y[:2]
        dd = law["w"] - vv
        return vv, (d[0] * dd[1] - d[1] * dd[0]) / (d @ d)

    def rhs(t, y):
        out = []
        for k in range(2):
            vv, th = vel(k, t, y[3 * k:3 * k + 3])
            out += [vv[0], vv[1], th]
        return out

    def rate(t, y):
        d = y[0:2] - y[3:5]
        dv = np.array(rhs(t, y))
        return d @ (dv[0:2] - dv[3:5])

    rate.direction = 1.0
    y = np.r_[laws[0]["p"], laws[0].get("th0", 0.0), laws[1]["p"], laws[1].get("th0", 0.0)]
    best = float(np.linalg.norm(y[0:2] - y[3:5]))
    stops = sorted({0.0, *(law["t_reach"] for law in laws if law["law"])})
    for t_a, t_b in zip(stops[:-1], stops[1:], strict=True):
        sol = solve_ivp(rhs, (t_a, t_b), y, method="DOP853", rtol=1e-13, atol=1e-13,
                        events=rate)
        for ye in sol.y_events[0]:
            best = min(best, float(np.linalg.norm(ye[0:2] - ye[3:5])))
        y = sol.y[:, -1]
        best = min(best, float(np.linalg.norm(y[0:2] - y[3:5])))
    d = y[0:2] - y[3:5]
    dv = np.array(rhs(stops[-1] + 1.0, y))
    w = dv[0:2] - dv[3:5]
    t_star = max(0.0, -(d @ w) / (w @ w))
    best = min(best, float(np.linalg.norm(d + w * t_star)))
    required = sum(u["radius_m"] for u in us)
    return best * L / required - 1.0


def scenario(name, gap_m, speed_mps, radius_m, *, limit_g=6.0, share=0.5):
    """A head-on pair ``gap_m`` apart (N = 4, b1 = 0.4)."""
    uav = dict(radius_m=radius_m, max_overload_g=limit_g, speed_mps=speed_mps)
    return Scenario.from_dict({
        "name": name,
        "uav": [dict(uav, name="A", position_m=[0.0, 0.0], heading_rad=0.0),
                dict(uav, name="B", position_m=[gap_m, 0.0], heading_rad=math.pi)],
        "allocation": {"share": share, "side": "auto"},
        "design": {"N": 4.0, "b1": 0.4}})


def confirmed(result):
    """The claim of a passed design against the independent re-flight."""
    data = result.to_dict()
    true = reflight(data)
    v = result.validation
    # the claim is true to its stated uncertainty (plus the re-flight's own rounding: its
    # tolerance 1e-13 of the range, as a fraction of the required separation)
    slack = 1e-13 * data["conflict"]["range_m"] / v.required_separation_m
    assert abs(v.tangency_error - true) <= v.tangency_uncertainty + slack, (v.tangency_error,
                                                                         true)
    assert BAND[0] <= true <= BAND[1]
    return true


# issue 10's table: claimed +0.134 % / true +0.555 %; +0.14 % / -0.93 %; +0.15 % / +20.6 %;
# +0.35 % / +1.45 % before the validation flew in scaled variables
ISSUE_10 = [
    scenario("50 km apart, radii 5 mm, share 1", 50000.0, 700.0, 0.005, share=1.0),
    scenario("1 mm/s, 1 m apart, radii 1 mm", 1.0, 1e-3, 1e-3, limit_g=1e-3),
    scenario("everything 1e-6, range 1 mm", 1e-3, 1e-6, 1e-6, limit_g=1e-6),
    scenario("radii 1e-6 m at 10 km", 10000.0, 700.0, 1e-6),
]


@pytest.mark.parametrize("sc", ISSUE_10, ids=lambda s: s.name)
def test_issue_10_encounters_are_confirmed(sc):
    r = design(sc, phase2=False)
    if r.success:
        confirmed(r)
    else:  # a failure is allowed only as an honest one, with its reason
        assert r.status == "validation_failed" and "cannot resolve" in r.message


def test_unresolvable_scale_fails_and_says_why():
    # a 1 mm required separation at 1e9 m: 1e-12 of the range, beyond double precision
    r = design(scenario("1 mm at 1e9 m", 1e9, 700.0, 5e-4, limit_g=1e3), phase2=False)
    assert not r.success and r.status == "validation_failed"
    assert r.validation.passed is False and not r.validation.tangency_ok
    assert "cannot resolve the pass" in r.message and "double precision" in r.message


def test_flight_is_scale_free():
    # one designed pass flown at 1e-6 .. 1e6 times its size: the same tangency error
    base = design(ISSUE_10[0], phase2=False)
    uavs = [u.flown() for u in base.uavs]
    req = base.validation.required_separation_m
    errors = []
    for k in 10.0 ** np.arange(-6, 7, 3):
        scaled = []
        for u in uavs:
            scaled.append(FlownUav(
                position_m=k * u.position_m, initial_velocity_mps=k * u.initial_velocity_mps,
                max_overload_g=k * u.max_overload_g, gains=u.gains,
                aim_point_m=k * np.asarray(u.aim_point_m),
                frame_velocity_mps=k * np.asarray(u.frame_velocity_mps),
                relative_speed_mps=k * u.relative_speed_mps, theta0_rad=u.theta0_rad,
                t_reach_s=u.t_reach_s))
        v = fly(scaled, k * req)
        assert v.passed
        errors.append(v.tangency_error)
    assert np.ptp(errors) <= 1e-9  # the scaled flight is the same flight, to rounding


@settings(max_examples=8, deadline=None, derandomize=True)
@given(exponent=st.floats(min_value=-6.0, max_value=2.0))
def test_scaled_encounter_keeps_its_tangency_error(exponent):
    # the same encounter (lengths and speeds times k, overload limits times k) at the scales
    # the loader accepts (speeds up to 1e5 m/s: k <= 100 here; the flight alone is checked
    # up to 1e6 above): the designer's claim does not move beyond its uncertainty
    k = 10.0**exponent
    base = design(scenario("base", 30000.0, 700.0, 1500.0), phase2=False)
    r = design(scenario("scaled", k * 30000.0, k * 700.0, k * 1500.0, limit_g=6.0 * k),
               phase2=False)
    assert base.success and r.success, r.message
    tol = base.validation.tangency_uncertainty + r.validation.tangency_uncertainty + 1e-9
    assert abs(r.validation.tangency_error - base.validation.tangency_error) <= tol
    confirmed(r)
