"""The command line's contract: exit codes (CONTRACT.md section 5) and the result file's keys
(section 4). Every scenario variant is a text edit of examples/paper_table1.toml.
"""

import json
import re

import pytest
from conftest import example_path

from designer.cli import main

PAPER = example_path("paper_table1")
TEXT = PAPER.read_text()

# CONTRACT.md section 4, key by key
TOP_KEYS = {"schema", "name", "conflict", "allocation", "uavs", "validation", "success", "message"}
CONFLICT_KEYS = {"in_conflict", "range_m", "line_of_sight_rad", "cone_half_angle_rad",
                 "relative_speed_mps", "time_to_closest_approach_s", "unavoided_miss_m",
                 "time_to_contact_s"}
ALLOCATION_KEYS = {"side", "share"}
UAV_KEYS = {"name", "initial_position_m", "max_overload_g", "gains", "psi0_rad", "theta0_rad",
            "aim_point_m", "frame_velocity_mps", "relative_speed_mps", "aim_distance_m",
            "t_reach_s", "peak_overload_g", "solver"}
GAIN_KEYS = {"N", "b0", "b1", "c"}
SOLVER_KEYS = {"success", "status", "iterations", "solve_time_s"}
VALIDATION_KEYS = {"min_separation_m", "required_separation_m", "tangency_error",
                   "time_of_closest_approach_s", "peak_overload_g", "passed"}
PHASE2_KEYS = {"gains", "switch_time_s", "theta0_rad", "psi0_rad", "speed_mps", "arrival_time_s",
               "miss_at_target_m", "peak_overload_g"}

# the lines of the paper example that the variants edit (first occurrence = UAV A)
A_HEADING = "heading_rad = -0.7853981633974483"
B_HEADING = "heading_rad = 3.9269908169872414"


def edit(old, new, text=TEXT, count=1):
    assert old in text, f"the paper example no longer has {old!r}"
    return text.replace(old, new, count)


def write(tmp_path, text, name="scenario.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def _blocks(text):
    """(header, [uav blocks], rest) of the paper example."""
    head, *uavs = text.split("[[uav]]\n")
    last, rest = uavs[-1].split("[allocation]", 1)
    return head, [*uavs[:-1], last], "[allocation]" + rest


def _one_uav(text):
    head, uavs, rest = _blocks(text)
    return head + "[[uav]]\n" + uavs[0] + rest


def _three_uavs(text):
    head, uavs, rest = _blocks(text)
    third = uavs[1].replace('name = "B"', 'name = "C"').replace("[30000.0, 30000.0]",
                                                                "[15000.0, 60000.0]")
    return head + "".join("[[uav]]\n" + u for u in (*uavs, third)) + rest


# ---------------------------------------------------------------- exit code 0
def test_paper_example_exit_0_and_result_file(tmp_path, capsys):
    out = tmp_path / "result.json"
    assert main(["design", str(PAPER), "--out", str(out)]) == 0
    data = json.loads(out.read_text())
    assert TOP_KEYS <= data.keys()
    # schema 1, or 2 exactly when phase-2 entries are present (section 3b)
    has_phase2 = any("phase2" in u for u in data["uavs"])
    assert data["schema"] == ("designer.design/2" if has_phase2 else "designer.design/1")
    assert data["name"] == "paper-table1"
    assert CONFLICT_KEYS <= data["conflict"].keys()
    assert data["conflict"]["in_conflict"] is True
    assert ALLOCATION_KEYS <= data["allocation"].keys()
    assert data["allocation"]["side"] == "left"  # head-on tie goes left (section 1)
    assert data["allocation"]["share"] == 0.5
    assert len(data["uavs"]) == 2
    assert [u["name"] for u in data["uavs"]] == ["A", "B"]
    for u in data["uavs"]:
        assert UAV_KEYS <= u.keys()
        assert GAIN_KEYS <= u["gains"].keys()
        assert SOLVER_KEYS <= u["solver"].keys()
        assert u["solver"]["success"] is True
        assert len(u["initial_position_m"]) == 2 and len(u["aim_point_m"]) == 2
        if "phase2" in u:
            assert PHASE2_KEYS <= u["phase2"].keys()
            assert GAIN_KEYS <= u["phase2"]["gains"].keys()
    assert VALIDATION_KEYS <= data["validation"].keys()
    assert len(data["validation"]["peak_overload_g"]) == 2
    assert data["validation"]["passed"] is True
    assert data["success"] is True
    assert data["message"] == "designed and validated"
    assert capsys.readouterr().err == ""


def test_json_flag_prints_the_result(tmp_path, capsys):
    out = tmp_path / "result.json"
    assert main(["design", str(PAPER), "--json", "--out", str(out)]) == 0
    printed = json.loads(capsys.readouterr().out)  # the whole of stdout is one JSON document
    assert printed == json.loads(out.read_text())
    assert printed["success"] is True


def test_no_conflict_exit_0_says_so(tmp_path, capsys):
    # A turned west (away from B), B turned east (away from A): diverging
    text = edit(B_HEADING, "heading_rad = 0.0", edit(A_HEADING, "heading_rad = 3.141592653589793"))
    out = tmp_path / "result.json"
    assert main(["design", str(write(tmp_path, text)), "--out", str(out)]) == 0
    assert "no conflict" in capsys.readouterr().out
    data = json.loads(out.read_text())
    assert data["success"] is True
    assert data["conflict"]["in_conflict"] is False
    assert "no conflict" in data["message"]


# ---------------------------------------------------------------- exit code 1
def test_infeasible_exit_1_writes_the_reason(tmp_path):
    # N = 4, b1 = 0.4 fixed need ~2.76 g for share 1/2 (Table 1); A may fly only 1 g
    text = edit("max_overload_g = 6.0", "max_overload_g = 1.0")
    out = tmp_path / "result.json"
    assert main(["design", str(write(tmp_path, text)), "--out", str(out)]) == 1
    data = json.loads(out.read_text())
    assert data["success"] is False
    assert re.search(r"\bUAV A\b", data["message"]), data["message"]
    assert re.search(r"\blimit\b.*\b1(\.0+)? g\b", data["message"]), data["message"]
    assert "UAV B" not in data["message"]  # B's 6 g suffice: it is not the reason


def test_time_bound_below_the_least_reach_time_is_infeasible(tmp_path, capsys):
    # t_reach >= (1 - 0.01)*27000/989.95 = 27.0 s (section 4): 5 s cannot be met
    text = edit("refine_aim = true", "refine_aim = true\nt_reach_max_s = 5.0")
    out = tmp_path / "result.json"
    code = main(["design", str(write(tmp_path, text)), "--out", str(out)])
    assert code == 1
    data = json.loads(out.read_text())
    assert data["success"] is False
    assert "t_reach" in data["message"]


# ---------------------------------------------------------------- exit code 2
BAD_INPUTS = [
    # (id, text -> edited text, key the message must name, range it must state or None)
    ("not-toml", lambda t: "this is [not toml\n" + t, r"TOML", None),
    ("missing-speed", lambda t: edit("speed_mps = 700.0\n", "", t), r"speed_mps", None),
    ("unknown-key", lambda t: edit("radius_m = 1500.0", "raduis_m = 1500.0", t), r"raduis_m",
     None),
    ("speed-string", lambda t: edit("speed_mps = 700.0", 'speed_mps = "fast"', t), r"speed_mps",
     None),
    ("speed-nan", lambda t: edit("speed_mps = 700.0", "speed_mps = nan", t), r"speed_mps", None),
    ("speed-zero", lambda t: edit("speed_mps = 700.0", "speed_mps = 0.0", t), r"speed_mps",
     r"> ?0|\(0,"),
    ("speed-negative", lambda t: edit("speed_mps = 700.0", "speed_mps = -700.0", t),
     r"speed_mps", r"> ?0|\(0,"),
    ("radius-zero", lambda t: edit("radius_m = 1500.0", "radius_m = 0.0", t), r"radius_m",
     r"> ?0|\(0,"),
    ("radius-negative", lambda t: edit("radius_m = 1500.0", "radius_m = -1500.0", t),
     r"radius_m", r"> ?0|\(0,"),
    ("overload-zero", lambda t: edit("max_overload_g = 6.0", "max_overload_g = 0.0", t),
     r"max_overload_g", r"> ?0|\(0,"),
    ("overload-negative", lambda t: edit("max_overload_g = 6.0", "max_overload_g = -6.0", t),
     r"max_overload_g", r"> ?0|\(0,"),
    ("share-above-1", lambda t: edit("share = 0.5", "share = 1.5", t), r"share",
     r"\[0(\.0)?, ?1(\.0)?\]"),
    ("share-below-0", lambda t: edit("share = 0.5", "share = -0.25", t), r"share",
     r"\[0(\.0)?, ?1(\.0)?\]"),
    ("both-headings", lambda t: edit(A_HEADING, A_HEADING + "\nheading_deg = -45.0", t),
     r"heading_(rad|deg)", None),
    ("one-uav", _one_uav, r"uav", None),
    # three UAVs are a fleet: it splits by importance, so the pair's share is refused
    ("three-uavs", _three_uavs, r"allocation\.share", None),
    ("N-bounds-reversed", lambda t: edit("[design]\n", "[design]\nN_bounds = [5.0, 2.0]\n", t),
     r"N_bounds", None),
]


@pytest.mark.parametrize(("edit_fn", "key", "allowed"), [b[1:] for b in BAD_INPUTS],
                         ids=[b[0] for b in BAD_INPUTS])
def test_bad_input_exit_2(tmp_path, capsys, edit_fn, key, allowed):
    path = write(tmp_path, edit_fn(TEXT))
    out = tmp_path / "result.json"
    assert main(["design", str(path), "--out", str(out)]) == 2
    captured = capsys.readouterr()
    _assert_one_line_error(captured, key)
    if allowed is not None:
        assert re.search(allowed, captured.err), captured.err
    assert not out.exists()
    assert list(tmp_path.iterdir()) == [path]  # not even a temporary file left behind


def test_nonexistent_file_exit_2(tmp_path, capsys):
    missing = tmp_path / "no-such-scenario.toml"
    out = tmp_path / "result.json"
    assert main(["design", str(missing), "--out", str(out)]) == 2
    _assert_one_line_error(capsys.readouterr(), re.escape("no-such-scenario.toml"))
    assert not out.exists()


@pytest.mark.parametrize("argv", [[], ["design"], ["design", str(PAPER), "--bogus"], ["fly"]],
                         ids=["no-command", "no-scenario", "unknown-option", "unknown-command"])
def test_usage_errors_exit_2(capsys, argv):
    assert main(argv) == 2
    _assert_one_line_error(capsys.readouterr(), r"usage|invalid|required|unrecognized")


def _assert_one_line_error(captured, key):
    err = captured.err
    assert "Traceback" not in err
    assert err.endswith("\n") and err.count("\n") == 1, repr(err)
    assert re.search(key, err), err
    assert captured.out == ""


def test_validate_precise_gives_the_same_design(tmp_path):
    """`--validate precise` flies DOP853 near double precision instead of the adaptive RK4:
    the same pass to 1e-6 of r_A + r_B (the RK4 is within 3.4e-5 m of it on this encounter,
    benchmarks/bench_design.py) and the same gains to 1e-6 (re-aiming may stop one ulp-level
    secant step apart)."""
    import json

    out = {}
    for how in ("rk4", "precise"):
        path = tmp_path / f"{how}.json"
        assert main(["design", str(example_path("paper_table1")), "--out", str(path),
                     "--validate", how]) == 0
        out[how] = json.loads(path.read_text())
    a, b = out["rk4"]["validation"], out["precise"]["validation"]
    assert a["tangency_error"] == pytest.approx(b["tangency_error"], abs=1e-6)
    for ua, ub in zip(out["rk4"]["uavs"], out["precise"]["uavs"], strict=True):
        for k in ("N", "b0", "b1", "c"):
            assert ua["gains"][k] == pytest.approx(ub["gains"][k], rel=1e-6, abs=1e-9)
    assert main(["design", str(example_path("paper_table1")), "--validate", "exact"]) == 2
