"""``designer validate RESULT.json`` (issue 20 part 5): fly any result file's gains.

A design's own file validates to its own numbers (the same flight); gains edited by hand are
judged by the flight of the edited gains, checked against the contract's independent re-flyer
(tests/contract_flight.py); a file without the designer's bookkeeping (no solver entries,
status, kind or tool: "another tool") is flown the same; exit codes as `designer design`.
"""

import json
from pathlib import Path

import pytest
from contract_flight import fly_result

from designer.cli import main

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"


@pytest.fixture(scope="module")
def paper(tmp_path_factory):
    out = tmp_path_factory.mktemp("validate") / "p.json"
    assert main(["design", str(EXAMPLES / "paper_table1.toml"), "--out", str(out),
                 "--reproducible"]) == 0
    return out


def _validate(path, tmp_path, *extra):
    out = tmp_path / "v.json"
    code = main(["validate", str(path), "--out", str(out), *extra])
    return code, (json.loads(out.read_text()) if out.exists() else None)


def test_a_design_validates_to_its_own_numbers(paper, tmp_path, capsys):
    code, data = _validate(paper, tmp_path)
    assert code == 0
    assert capsys.readouterr().out.splitlines()[0] == (
        "scenario paper-table1: flown and validated (designer validate)")
    old = json.loads(paper.read_text())
    assert data["validation"]["tangency_error"] == old["validation"]["tangency_error"]
    assert data["validation"]["peak_overload_g"] == old["validation"]["peak_overload_g"]
    assert data["uavs"][0]["gains"] == old["uavs"][0]["gains"]
    assert "phase2" not in data["uavs"][0] and "mission" not in data
    jsonschema = pytest.importorskip("jsonschema")
    schema = json.loads((ROOT / "docs" / "schemas" / "design-pair.json").read_text())
    jsonschema.Draft202012Validator(schema).validate(data)


@pytest.mark.parametrize("dc, code", [(0.01, 1), (-0.0005, 0)])
def test_gains_edited_by_hand(paper, tmp_path, dc, code):
    d = json.loads(paper.read_text())
    d["uavs"][0]["gains"]["c"] += dc
    edited = tmp_path / "edited.json"
    edited.write_text(json.dumps(d))
    got, data = _validate(edited, tmp_path)
    assert got == code
    assert data["status"] == ("designed" if code == 0 else "validation_failed")
    flown = fly_result(d)
    # the re-flyer's 5 ms RK4: within 1e-5 of r_A + r_B (measured -0.16 % for +0.01 rad)
    assert flown["min_separation_m"] / 3000.0 - 1.0 == pytest.approx(
        data["validation"]["tangency_error"], abs=1e-5)


def test_gains_from_another_tool(paper, tmp_path):
    d = json.loads(paper.read_text())
    for k in ("kind", "tool", "status", "success", "message", "validation", "allocation",
              "conflict", "design"):
        d.pop(k, None)
    for u in d["uavs"]:
        for k in ("solver", "phase2", "peak_overload_g", "energy_g2s"):
            u.pop(k, None)
    d.pop("mission", None)
    d["schema"] = "designer.design/1"
    bare = tmp_path / "bare.json"
    bare.write_text(json.dumps(d))
    code, data = _validate(bare, tmp_path)
    assert code == 0
    old = json.loads(paper.read_text())
    assert data["validation"]["tangency_error"] == old["validation"]["tangency_error"]


def test_a_3d_design_validates(tmp_path):
    out = tmp_path / "s.json"
    assert main(["design", str(EXAMPLES / "space_vertical_head_on.toml"), "--out",
                 str(out)]) == 0
    code, data = _validate(out, tmp_path)
    old = json.loads(out.read_text())
    assert code == 0 and data["schema"] == "designer.design/3"
    # phase 1 only now: the design's pass is over both phases, the same here (closest
    # approach in phase 1), to 1e-6 of r_A + r_B
    assert data["validation"]["tangency_error"] == pytest.approx(
        old["validation"]["tangency_error"], abs=1e-6)


@pytest.mark.parametrize("text", ["{", '{"schema": "x"}', None])
def test_bad_files_are_exit_2_and_nothing_written(tmp_path, capsys, text):
    path = tmp_path / "r.json"
    if text is not None:
        path.write_text(text)
    code, data = _validate(path, tmp_path)
    assert code == 2 and data is None
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


def test_a_result_without_gains_is_not_flown(tmp_path, capsys):
    """An infeasible design (or a refused lookup) holds no gains: flying both UAVs straight
    would only find the conflict again (0 m here, a head-on pass); it is said and exit 1."""
    scenario = tmp_path / "s.toml"
    scenario.write_text((EXAMPLES / "paper_table1.toml").read_text().replace(
        "max_overload_g = 6.0", "max_overload_g = 0.5"))
    out = tmp_path / "d.json"
    assert main(["design", str(scenario), "--out", str(out)]) == 1
    data = json.loads(out.read_text())
    assert data["status"] != "designed" and all(u["gains"] is None for u in data["uavs"])
    capsys.readouterr()
    code, written = _validate(out, tmp_path)
    assert code == 1 and written is None
    assert f"no gains to fly ({data['status']}: " in capsys.readouterr().err
