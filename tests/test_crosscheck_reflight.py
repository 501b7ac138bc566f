"""Cross-check: the result files, re-flown by an independent implementation of CONTRACT.md
section 3 (tests/contract_flight.py: hand-written RK4, dt = 5 ms, atan2 bearings), land where
the result says.

The package's validator integrates with DOP853 at rtol 1e-10 and samples the overload at
20 Hz; the re-flyer is fixed-step and samples every 5 ms. They agree to ~1 mm and ~1e-4
relative here, so the tolerances below (2 m, 1 %) are loose for the numerics and tight for
any misreading of the contract (a wrong frame, branch, sign or hold after t_reach moves the
pass by tens of metres or more).
"""

import json
import math

import pytest
from conftest import PAPER_EXAMPLES, design_data, example_path, load_example
from contract_flight import fly_result

from designer.cli import main

SEPARATION_TOL_M = 2.0
PEAK_REL_TOL = 0.01


@pytest.fixture(scope="module", params=PAPER_EXAMPLES)
def cli_result(request, tmp_path_factory):
    """The JSON written by ``designer design EXAMPLE --out FILE``."""
    out = tmp_path_factory.mktemp("reflight") / f"{request.param}.json"
    code = main(["design", str(example_path(request.param)), "--out", str(out)])
    assert code == 0
    return json.loads(out.read_text())


@pytest.fixture(scope="module")
def reflown(cli_result):
    return fly_result(cli_result)


def test_min_separation_matches(cli_result, reflown):
    val = cli_result["validation"]
    assert reflown["min_separation_m"] == pytest.approx(val["min_separation_m"],
                                                        abs=SEPARATION_TOL_M)
    # and the re-flown pass itself is tangent within the contract's band (section 4)
    required = val["required_separation_m"]
    assert -0.001 <= reflown["min_separation_m"] / required - 1.0 <= 0.005
    # the closest approach happens when the result says (1 mm/s of relative speed at
    # ~990 m/s over 2 m of separation tolerance: 0.05 s is generous)
    assert reflown["time_of_closest_approach_s"] == pytest.approx(
        val["time_of_closest_approach_s"], abs=0.05)


def test_peak_overloads_match(cli_result, reflown):
    flown = cli_result["validation"]["peak_overload_g"]
    for mine, theirs, u in zip(reflown["peak_overload_g"], flown, cli_result["uavs"], strict=True):
        assert mine == pytest.approx(theirs, rel=PEAK_REL_TOL)
        # the NLP's own claim (peak over its 61 nodes) is the flown one too
        assert mine == pytest.approx(u["peak_overload_g"], rel=PEAK_REL_TOL)
        assert mine <= u["max_overload_g"]


def test_law_ends_on_the_aim_direction(cli_result, reflown):
    # eq. (6)/(10): psi(t_reach) = theta0. The NLP's RK4 grid meets it to ~1e-7 rad; 1e-4 rad
    # would shift the pass at 27 km by ~3 m, at the edge of the separation tolerance.
    for psi_end, u in zip(reflown["psi_at_reach_rad"], cli_result["uavs"], strict=True):
        assert math.remainder(psi_end - u["theta0_rad"], 2 * math.pi) == pytest.approx(0.0,
                                                                                      abs=1e-4)
    # the law keeps |v_i - frame_velocity| = relative_speed by construction: rounding only
    assert reflown["max_speed_error_mps"] < 1e-6


def test_result_is_self_consistent(cli_result):
    val = cli_result["validation"]
    # CONTRACT.md section 4: tangency_error = min_separation / required_separation - 1
    assert val["tangency_error"] == pytest.approx(
        val["min_separation_m"] / val["required_separation_m"] - 1.0, abs=1e-12)
    radii = sum(u["radius_m"] for u in cli_result["uavs"])
    assert val["required_separation_m"] == pytest.approx(radii, rel=1e-12)
    in_band = -0.001 <= val["tangency_error"] <= 0.005
    within = all(p <= u["max_overload_g"]
                 for p, u in zip(val["peak_overload_g"], cli_result["uavs"], strict=True))
    assert val["passed"] == (in_band and within)
    assert cli_result["success"] is True


def test_reflight_of_the_unrefined_design(example_design):
    """The paper's construction (refine_aim = false) fails the band, and the re-flyer agrees."""
    data = example_design("paper_table1", refine_aim=False).to_dict()
    mine = fly_result(data)
    assert mine["min_separation_m"] == pytest.approx(data["validation"]["min_separation_m"],
                                                     abs=SEPARATION_TOL_M)
    for a, b in zip(mine["peak_overload_g"], data["validation"]["peak_overload_g"], strict=True):
        assert a == pytest.approx(b, rel=PEAK_REL_TOL)
    assert data["validation"]["tangency_error"] < -0.001
    assert data["success"] is False


def test_flyer_on_a_straight_law():
    """Self-test of the re-flyer on a case with a closed form: b0 = 0, psi0 = theta0.

    The law then holds psi = theta = theta0 (a pursuit of a point straight ahead); each UAV
    flies at constant velocity, so the miss is that of two straight lines and the overload 0.
    """
    speed = 1000.0
    theta0 = 0.3
    n_gain = 3.0
    frame = [-200.0, 50.0]

    def uav(p, th):
        aim = [p[0] + 20000.0 * math.cos(th), p[1] + 20000.0 * math.sin(th)]
        return {"initial_position_m": p, "aim_point_m": aim, "frame_velocity_mps": frame,
                "relative_speed_mps": speed, "theta0_rad": th, "t_reach_s": 19.8,
                "gains": {"N": n_gain, "b0": 0.0, "b1": 0.5, "c": (1.0 - n_gain) * th}}

    pa, pb = [0.0, 0.0], [5000.0, -3000.0]
    res = fly_result({"uavs": [uav(pa, theta0), uav(pb, theta0 + math.pi)]})
    assert res["peak_overload_g"] == pytest.approx([0.0, 0.0], abs=1e-9)
    # closed form: velocities frame + speed*u and frame - speed*u, relative 2*speed*u
    wx, wy = 2 * speed * math.cos(theta0), 2 * speed * math.sin(theta0)
    dx, dy = pa[0] - pb[0], pa[1] - pb[1]
    t_star = max(0.0, -(dx * wx + dy * wy) / (wx * wx + wy * wy))
    miss = math.hypot(dx + wx * t_star, dy + wy * t_star)
    assert res["min_separation_m"] == pytest.approx(miss, abs=1e-6)
    assert res["time_of_closest_approach_s"] == pytest.approx(t_star, abs=1e-6)


@pytest.mark.parametrize("share", [0.0, 0.3, 1.0])
def test_reflight_of_other_shares(program, share):
    """Other splits, including one UAV flying straight (share 0 or 1: b0 = 0, psi = theta0)."""
    data = load_example("paper_table1")
    data["allocation"]["share"] = share
    res = design_data(data, program=program)
    assert res.success, res.message
    mine = fly_result(res.to_dict())
    val = res.to_dict()["validation"]
    assert mine["min_separation_m"] == pytest.approx(val["min_separation_m"], abs=SEPARATION_TOL_M)
    for a, b in zip(mine["peak_overload_g"], val["peak_overload_g"], strict=True):
        # a straight UAV flies 0 g: relative tolerance plus 1e-6 g of rounding
        assert a == pytest.approx(b, rel=PEAK_REL_TOL, abs=1e-6)
