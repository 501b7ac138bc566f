"""What a gain table answers between its points (issue 20, parts 2 and 3).

Measured on main before the change (grid_small, docs/tables.md): midway between the 90 and
120 degree crossings the interpolated t_reach 19.984 s ran past R/V = 19.807 s (the law flown
past its aim point: 8.5 g against 6 g by the docs/law.md script, a pass off by +0.73 % to
+35 %), and midway in range the answer flew +1.015 %. Now each answer is built on the
scenario's own aim geometry, with t_reach a fraction of R/V and the offset a fraction of the
turn, and it is flown before it is given. Every check below compares with a direct design of
the same encounter (`designer design`) or with the contract re-flyer (tests/contract_flight.py).
"""

import math
from pathlib import Path

import pytest
from contract_flight import fly_result

from designer import GainTable, Grid, Scenario, design
from designer.cli import main
from designer.sweeps.tables import build_table, write_table

ROOT = Path(__file__).resolve().parents[1]
SMALL = ROOT / "examples" / "grid_small.toml"
FIXED = {"speed_A_mps": 700.0, "speed_B_mps": 700.0, "radius_A_m": 1500.0, "radius_B_m": 1500.0,
         "max_overload_A_g": 6.0, "max_overload_B_g": 6.0}


def scenario(heading_a_deg, heading_b_deg, range_m=25000.0, share=0.5, rotate=0.0,
             side="auto"):
    """A at the origin, B at ``range_m`` along the direction ``rotate`` (rad), 700 m/s, 1500 m
    radii, 6 g (grid_small's fixed values); headings given in the frame before rotation."""
    c, s = math.cos(rotate), math.sin(rotate)
    uav = [{"name": n, "position_m": pos, "speed_mps": 700.0, "radius_m": 1500.0,
            "max_overload_g": 6.0, "heading_deg": h + math.degrees(rotate)}
           for n, pos, h in (("A", [0.0, 0.0], heading_a_deg),
                             ("B", [range_m * c, range_m * s], heading_b_deg))]
    return Scenario.from_dict({"name": "lookup", "uav": uav,
                               "allocation": {"share": share, "side": side},
                               "design": {"N": 4.0, "b1": 0.4}})


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    out = tmp_path_factory.mktemp("answers") / "table.csv"
    assert main(["table", str(SMALL), "--out", str(out), "--workers", "1", "--quiet"]) == 0
    return GainTable.load(out)


@pytest.fixture(scope="module")
def across(tmp_path_factory):
    """side auto, bearing offsets -1, 0, 1 degree: the cells on both sides of a collision
    course (the coarse table of the issue refused every lookup in them)."""
    f = {**FIXED, "crossing_angle_deg": 90.0, "share": 0.5}
    g = Grid.from_dict({"name": "across", "axes": {"range_m": [25000.0, 30000.0],
                                                   "bearing_offset_deg": [-1.0, 0.0, 1.0]},
                        "fixed": f, "design": {"N": 4.0, "b1": 0.4}})
    out = tmp_path_factory.mktemp("across") / "t.csv"
    write_table(str(out), g, build_table(g, workers=1), "csv")
    return GainTable.load(out)


def _check_against_direct(answer, sc):
    """The answer passes, flies within 0.1 % of r_A + r_B of the direct design, ends its law
    before its aim point (t_reach < R/V) and is what the contract re-flyer finds."""
    direct = design(sc)
    assert direct.success
    val = answer.validation
    assert val.passed, val.message
    assert abs(val.tangency_error - direct.validation.tangency_error) < 1e-3
    for tag, u in zip("AB", direct.uavs, strict=True):
        a = answer.uavs[tag]
        assert a["t_reach_s"] < a["aim_distance_m"] / a["relative_speed_mps"]
        # t_reach within 0.01 % of the direct design's (measured: 7e-7 s .. 6e-5 s)
        assert a["t_reach_s"] == pytest.approx(u.t_reach_s, rel=1e-4)
        assert a["gains"]["N"] == u.gains.N
    assert answer.side == direct.allocation.side
    return direct


@pytest.mark.parametrize("rotate", [0.0, 0.4, -2.3])
def test_midway_between_crossings_flies_like_the_design(small, rotate):
    # the encounter: 105 deg crossing on a collision course, 25 km
    sc = scenario(37.5, 142.5, rotate=rotate)
    answer = small.answer(sc)
    _check_against_direct(answer, sc)
    # measured: +0.121 % at 4.113 g (the direct design +0.148 % at 4.114 g); before: 8.5 g
    assert max(answer.validation.peak_overload_g) < 4.2
    assert answer.cell == {"range_m": [25000.0, 30000.0], "crossing_angle_deg": [90.0, 120.0],
                           "bearing_offset_deg": [0.0, 1.0], "share": [0.3, 0.5]}


def test_midway_in_range_is_inside_the_band(small):
    sc = scenario(45.0, 135.0, range_m=27500.0)
    answer = small.answer(sc)
    _check_against_direct(answer, sc)
    # measured +0.180 % (was +1.015 %); independently re-flown by the contract's lines
    flown = fly_result(_result_dict(sc, answer))
    # the re-flyer's 5 ms steps and sampled minimum: within 1e-5 of r_A + r_B
    assert flown["min_separation_m"] / 3000.0 - 1.0 == pytest.approx(
        answer.validation.tangency_error, abs=1e-5)
    assert max(flown["peak_overload_g"]) == pytest.approx(
        max(answer.validation.peak_overload_g), rel=1e-3)


@pytest.mark.parametrize("offset_deg", [-0.5, -0.02, 0.0, 0.3, 0.9])
def test_both_tangents_across_a_collision_course(across, offset_deg):
    # the design turns right below offset 0 and left from it; the table answers each
    sc = _offset_scenario(27000.0, offset_deg)
    answer = across.answer(sc)
    _check_against_direct(answer, sc)
    assert answer.side == ("right" if offset_deg < 0 else "left")


def test_mirror_image_inside_the_table_is_answered(across):
    # crossing -90 deg is outside the table (90 only); its mirror about the line of sight,
    # crossing +90 and the offset negated, is inside
    sc = _offset_scenario(26000.0, 0.4, crossing_deg=-90.0, rotate=1.1)
    answer = across.answer(sc)
    assert answer.mirrored
    _check_against_direct(answer, sc)


def test_boundary_within_1e_9_relative_is_inside(small):
    edge = scenario(45.0, 135.0, range_m=30000.0)
    past = scenario(45.0, 135.0, range_m=30000.0 + 4e-15 * 30000.0)
    a, b = small.answer(edge), small.answer(past)
    assert b.cell["range_m"] == [25000.0, 30000.0]
    assert b.uavs["A"]["gains"]["c"] == pytest.approx(a.uavs["A"]["gains"]["c"], abs=1e-12)
    with pytest.raises(ValueError, match=r"range_m` must be in \[25000, 30000\]"):
        small.answer(scenario(45.0, 135.0, range_m=30000.0 * (1 + 1e-8)))


def test_gains_that_do_not_pass_are_never_answered(small, tmp_path):
    # rows whose t_reach is pushed past R/V (what interpolating t_reach itself did): the
    # answer is flown, fails, and gains_for refuses it with the flight's reason
    rows = [dict(r) for r in small.rows]
    for r in rows:
        for tag in "AB":
            r[f"t_reach_{tag}_s"] = str(1.03 * float(r[f"aim_distance_{tag}_m"]) / 989.949)
    bad = GainTable(rows, small.meta)
    sc = scenario(45.0, 135.0, range_m=27500.0)
    assert not bad.answer(sc).validation.passed
    with pytest.raises(ValueError, match="the answered gains do not pass"):
        bad.gains_for(sc)
    assert small.gains_for(sc)["A"]["gains"]["N"] == 4.0


def _offset_scenario(range_m, offset_deg, *, crossing_deg=90.0, rotate=0.0):
    """The canonical encounter of (range, crossing, offset) turned by ``rotate``."""
    from designer.inputs.grid import canonical_headings

    h_a, h_b = canonical_headings({"crossing_angle_deg": crossing_deg,
                                   "bearing_offset_deg": offset_deg,
                                   "speed_A_mps": 700.0, "speed_B_mps": 700.0})
    return scenario(math.degrees(h_a), math.degrees(h_b), range_m=range_m, rotate=rotate)


def _result_dict(sc, answer):
    """The contract's result-file keys of an answer (what tests/contract_flight.py reads)."""
    uavs = []
    for u, tag in zip(sc.uavs, "AB", strict=True):
        a = answer.uavs[tag]
        uavs.append({"name": tag, "initial_position_m": list(u.position_m),
                     "initial_velocity_mps": list(u.velocity_mps),
                     "max_overload_g": u.max_overload_g,
                     "gains": {k: float(v) for k, v in a["gains"].items()},
                     "theta0_rad": a["theta0_rad"], "aim_point_m": list(a["aim_point_m"]),
                     "frame_velocity_mps": list(a["frame_velocity_mps"]),
                     "relative_speed_mps": a["relative_speed_mps"], "t_reach_s": a["t_reach_s"]})
    return {"uavs": uavs, "validation": {"required_separation_m": 3000.0}}
