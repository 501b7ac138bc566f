"""Published values: the paper's section 4 example (Table 1) and the models it rests on.

The encounter of Table 1: A at (0, 30 km) heading -pi/4, B at (30 km, 30 km) heading 5*pi/4,
both 700 m/s, safety radius 1500 m each (r_A + r_B = 3000 m). Seen from A, B is dead ahead
(line of sight 0) and v_AB = (700*sqrt(2), 0): a head-on conflict in relative terms.
"""

import math

import numpy as np
import pytest
from conftest import load_example

from designer.flight import FlownUav, fly
from models.allocation import aim_geometry, velocity_change
from models.cone import judge_conflict
from models.law import paper_gains

V_PAPER = 700.0 * math.sqrt(2.0)  # |v_AB| = 989.95 m/s
ALPHA = math.asin(3000.0 / 30000.0)  # cone half-angle, 0.10017 rad
P_A, P_B = np.array([0.0, 30000.0]), np.array([30000.0, 30000.0])
V_A = 700.0 * np.array([math.cos(-math.pi / 4), math.sin(-math.pi / 4)])
V_B = 700.0 * np.array([math.cos(5 * math.pi / 4), math.sin(5 * math.pi / 4)])

#: The paper prints its gains to 4 decimals (rounding +-5e-5). Its b0 and c are the closed form
#: with t_reach -> infinity, which ignores the drift of theta during the manoeuvre; the NLP
#: imposes eq. (6) at the finite t_reach, which moves them by ~1e-5..1e-4. +-5e-4 (half a unit
#: of the third decimal) accepts both and still rejects a wrong branch, share or sign (those
#: move the values by >= 1e-2).
TABLE_TOL = 5e-4


# ---------------------------------------------------------------- models (paper, sections 2-3)
def test_judge_conflict_paper_encounter():
    c = judge_conflict(P_A, V_A, P_B, V_B, 1500.0, 1500.0)
    assert c.in_conflict
    # closed-form geometry, so only rounding error: 1e-9 relative
    assert c.range_m == pytest.approx(30000.0, rel=1e-12)
    assert c.line_of_sight_rad == pytest.approx(0.0, abs=1e-12)
    assert c.cone_half_angle_rad == pytest.approx(ALPHA, rel=1e-12)
    assert c.cone_half_angle_rad == pytest.approx(0.10017, abs=5e-6)  # the contract's 5 digits
    assert c.relative_speed_mps == pytest.approx(V_PAPER, rel=1e-12)
    assert c.relative_speed_mps == pytest.approx(989.95, abs=5e-3)
    assert c.time_to_closest_approach_s == pytest.approx(30000.0 / V_PAPER, rel=1e-9)
    assert c.time_to_closest_approach_s == pytest.approx(30.30, abs=5e-3)
    assert c.unavoided_miss_m == pytest.approx(0.0, abs=1e-6)
    # head-on: contact when the range has closed from 30 km to 3 km
    assert c.time_to_contact_s == pytest.approx(27000.0 / V_PAPER, rel=1e-9)
    assert c.time_to_contact_s == pytest.approx(27.27, abs=5e-3)
    assert c.required_separation_m == 3000.0


def test_diverging_pair_has_no_conflict():
    # A flies west, away from B; B flies east, away from A: the range only grows
    c = judge_conflict(P_A, [-700.0, 0.0], P_B, [700.0, 0.0], 1500.0, 1500.0)
    assert not c.in_conflict
    assert c.time_to_contact_s is None
    assert c.time_to_closest_approach_s == 0.0  # closest now, at t0
    assert c.unavoided_miss_m == pytest.approx(30000.0, rel=1e-12)


def test_tangent_pass_is_no_conflict_and_too_close_raises():
    # straight-line miss just above r_A + r_B (3000.001 m): outside the cone, nothing to do
    c = judge_conflict([0.0, 0.0], [900.0, 0.0], [30000.0, 3000.001], [0.0, 0.0], 1500.0, 1500.0)
    assert not c.in_conflict
    with pytest.raises(ValueError, match="too late"):
        judge_conflict([0.0, 0.0], [900.0, 0.0], [2999.0, 0.0], [0.0, 0.0], 1500.0, 1500.0)


def test_velocity_change_head_on_tie_goes_left():
    c = judge_conflict(P_A, V_A, P_B, V_B, 1500.0, 1500.0)
    dv, side, tangent = velocity_change(c, "auto")
    assert side == "left"
    assert tangent == pytest.approx(c.line_of_sight_rad + ALPHA, abs=1e-12)
    # the change keeps |v_AB|: the new relative velocity has speed V and points along the tangent
    new = V_PAPER * np.array([1.0, 0.0]) + dv
    assert np.hypot(*new) == pytest.approx(V_PAPER, rel=1e-12)
    assert math.atan2(new[1], new[0]) == pytest.approx(ALPHA, abs=1e-12)
    _, side_r, tangent_r = velocity_change(c, "right")
    assert side_r == "right"
    assert tangent_r == pytest.approx(-ALPHA, abs=1e-12)
    with pytest.raises(ValueError, match="side"):
        velocity_change(c, "up")


@pytest.mark.parametrize(
    ("offset", "expected_side"),
    [(+0.02, "left"), (-0.02, "right"), (+0.09, "left"), (-0.09, "right")],
)
def test_velocity_change_auto_takes_the_nearer_tangent(offset, expected_side):
    # B at rest dead ahead of A (line of sight 0); v_AB rotated by `offset` inside the cone
    # (alpha = 0.10017). Rotated counter-clockwise, the left tangent is nearer, and so on.
    c = judge_conflict([0.0, 0.0], [900.0 * math.cos(offset), 900.0 * math.sin(offset)],
                       [30000.0, 0.0], [0.0, 0.0], 1500.0, 1500.0)
    assert c.in_conflict
    _, side, tangent = velocity_change(c, "auto")
    assert side == expected_side
    sign = 1.0 if expected_side == "left" else -1.0
    assert math.remainder(tangent - sign * ALPHA, 2 * math.pi) == pytest.approx(0.0, abs=1e-12)


def test_paper_closed_form_gains_reproduce_table1():
    # Section 4: with t_reach -> inf, b0 = psi0 - theta0 and c = (1 - N)*theta0 + ...; the
    # geometry (share 1/2, head-on) gives theta0 = alpha/2 for A and pi + alpha/2 for B.
    c = judge_conflict(P_A, V_A, P_B, V_B, 1500.0, 1500.0)
    dv, _, _ = velocity_change(c, "auto")
    geo_a, geo_b = aim_geometry(P_A, V_A, P_B, V_B, c, dv, 0.5, 27000.0)
    assert geo_a.theta0_rad == pytest.approx(0.0501, abs=TABLE_TOL)
    assert geo_b.theta0_rad == pytest.approx(3.1917, abs=TABLE_TOL)
    g_a = paper_gains(geo_a.theta0_rad, geo_a.psi0_rad, 4.0, 0.4)
    g_b = paper_gains(geo_b.theta0_rad, geo_b.psi0_rad, 4.0, 0.4)
    # the closed form is exactly what the paper computed: its 4 printed decimals (+-5e-5 plus
    # the rounding of theta0 carried through N = 4: 1e-4)
    assert g_a.b0 == pytest.approx(-0.0501, abs=1e-4)
    assert g_a.c == pytest.approx(-0.1503, abs=1e-4)
    assert g_b.b0 == pytest.approx(-0.0501, abs=1e-4)
    assert g_b.c == pytest.approx(-9.5751, abs=1e-4)


# ---------------------------------------------------------------- the designer on Table 1
def test_table1_gains_as_printed(example_design):
    """Section 4, share 1/2, N = 4, b1 = 0.4, the paper's construction (refine_aim = false)."""
    data = example_design("paper_table1", refine_aim=False).to_dict()
    a, b = data["uavs"]
    assert a["theta0_rad"] == pytest.approx(0.0501, abs=TABLE_TOL)
    assert a["gains"]["N"] == 4.0 and a["gains"]["b1"] == 0.4
    assert a["gains"]["b0"] == pytest.approx(-0.0501, abs=TABLE_TOL)
    assert a["gains"]["c"] == pytest.approx(-0.1503, abs=TABLE_TOL)
    assert b["theta0_rad"] == pytest.approx(3.1917, abs=TABLE_TOL)
    assert b["gains"]["N"] == 4.0 and b["gains"]["b1"] == 0.4
    assert b["gains"]["b0"] == pytest.approx(-0.0501, abs=TABLE_TOL)
    assert b["gains"]["c"] == pytest.approx(-9.5751, abs=TABLE_TOL)


def test_table1_reach_time(example_design):
    data = example_design("paper_table1", refine_aim=False).to_dict()
    frac = data["design"]["terminal_fraction"]
    paper_t = 27000.0 / V_PAPER  # the paper's bound; its text prints "= 30s", but it is 27.27 s
    assert paper_t == pytest.approx(27.27, abs=5e-3)
    for u in data["uavs"]:
        r_aim = u["aim_distance_m"]
        t_min = (r_aim - frac * r_aim) / u["relative_speed_mps"]
        # a bound of the NLP: IPOPT may relax bounds by ~1e-8 relative, hence 1e-6
        assert u["t_reach_s"] >= t_min * (1 - 1e-6)
        # the design stops at the terminal radius (1 % of R), so t_reach is 1 % under the
        # paper's R/V at most: 1 % = terminal_fraction is the tolerance
        assert u["t_reach_s"] == pytest.approx(paper_t, rel=0.01)


def test_table1_flown_pass(example_design):
    """The paper's Fig. 9: the flown pass is (nearly) tangent, 2.76 g each (Fig. 6)."""
    val = example_design("paper_table1", refine_aim=False).to_dict()["validation"]
    # The paper's construction ignores the drift of theta: the pass is ~3.5 m (0.12 %) too
    # close, 2996.5 m. +-3 m is a tenth of the 0.5 % band and ten times the solver's scatter.
    assert val["min_separation_m"] == pytest.approx(2996.5, abs=3.0)
    for peak in val["peak_overload_g"]:
        # read off the paper's overload figure to ~2 %: +-0.05 g
        assert peak == pytest.approx(2.76, abs=0.05)


def test_paper_printed_gains_flown_exactly():
    """Fly the paper's printed numbers themselves (not the designer's) with the validator."""
    c = judge_conflict(P_A, V_A, P_B, V_B, 1500.0, 1500.0)
    theta_a = ALPHA / 2  # direction of v_AB + dv/2 for the head-on case
    theta_b = math.pi + ALPHA / 2
    r_aim = 27000.0
    # the law is singular at the aim point (theta_dot ~ 1/r): fly to the designer's terminal
    # radius, 1 % of R, as the contract's results do
    t_reach = 0.99 * r_aim / c.relative_speed_mps

    def uav(p, v_self, v_frame, theta0, c_gain):
        aim = p + r_aim * np.array([math.cos(theta0), math.sin(theta0)])
        return FlownUav(position_m=p, aim_point_m=aim, frame_velocity_mps=v_frame,
                        relative_speed_mps=c.relative_speed_mps, theta0_rad=theta0,
                        gains=(4.0, -0.0501, 0.4, c_gain), t_reach_s=t_reach,
                        max_overload_g=6.0, initial_velocity_mps=v_self)

    val = fly([uav(P_A, V_A, V_B, theta_a, -0.1503), uav(P_B, V_B, V_A, theta_b, -9.5751)],
              3000.0)
    assert val.success
    # the printed gains are the construction of test_table1_flown_pass to 4 decimals; the
    # rounding of b0 and c moves the pass by < 0.1 m and the peak by < 0.005 g
    assert val.min_separation_m == pytest.approx(2996.5, abs=1.0)
    for peak in val.peak_overload_g:
        assert peak == pytest.approx(2.76, abs=0.02)


def test_two_thirds_share(example_design):
    """Section 3 case (2): A takes 2/3 of the change, B 1/3 (refine_aim = false)."""
    data = example_design("paper_two_thirds", refine_aim=False).to_dict()
    a, b = data["uavs"]
    assert data["allocation"]["share"] == pytest.approx(2 / 3, abs=1e-12)
    assert a["theta0_rad"] == pytest.approx(0.0668, abs=TABLE_TOL)
    assert b["theta0_rad"] == pytest.approx(3.1750, abs=TABLE_TOL)
    pa, pb = data["validation"]["peak_overload_g"]
    # the turn of each relative velocity is proportional to its share, and at fixed N, b1 the
    # overload is (to first order) proportional to the turn: 2/3 : 1/3. 5 % covers the
    # second-order terms (they are < 0.5 % here).
    assert pa / pb == pytest.approx(2.0, rel=0.05)


@pytest.mark.parametrize("name", ["paper_table1", "paper_two_thirds", "paper_free_gains"])
def test_refined_design_lands_in_the_band(example_design, name):
    """With refine_aim = true (the examples as they are) the flown pass is in the band."""
    res = example_design(name)
    data = res.to_dict()
    assert res.success and data["success"], data["message"]
    assert res.exit_code == 0
    val = data["validation"]
    assert val["passed"]
    # CONTRACT.md section 4: the band is exactly [-0.001, 0.005]
    assert -0.001 <= val["tangency_error"] <= 0.005
    for u, peak in zip(data["uavs"], val["peak_overload_g"], strict=True):
        assert peak <= u["max_overload_g"]


def test_free_gains_find_a_much_gentler_law(example_design):
    """N and b1 free: the min-peak optimum (~0.66 g) is far below N = 4, b1 = 0.4 (~2.77 g).

    A factor 3 (the optimum is 4x lower) guards against IPOPT stopping in a poor local
    optimum near its first guess while leaving room for solver changes.
    """
    free = example_design("paper_free_gains")
    fixed = example_design("paper_table1")
    assert free.success, free.message
    peak_free = max(free.to_dict()["validation"]["peak_overload_g"])
    peak_fixed = max(fixed.to_dict()["validation"]["peak_overload_g"])
    assert 3.0 * peak_free <= peak_fixed
    lo, hi = load_example("paper_free_gains")["design"]["N_bounds"]
    for u in free.to_dict()["uavs"]:
        assert lo <= u["gains"]["N"] <= hi
