"""``designer lookup TABLE SCENARIO --out RESULT.json`` (issue 20 part 4, CONTRACT section 7).

The result file is of the design schema (it loads back as a DesignResult), its validation is
the flight of the answered gains (checked against the contract's independent re-flyer,
tests/contract_flight.py), and it carries the key ``lookup``; exit 0 when the answer passes,
1 when the lookup is refused or the answer fails (the file still written, saying why), 2 for
bad input (nothing written). 2D and 3D tables.
"""

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest
from contract_flight import fly_result

from designer import design
from designer.cli import main
from designer.gains.result import DesignResult
from designer.gains.space import design_space
from designer.inputs.grid import Grid, scenario_dict
from designer.inputs.scenario import Scenario

ROOT = Path(__file__).resolve().parents[1]
SMALL = ROOT / "examples" / "grid_small.toml"
SPACE = ROOT / "examples" / "grid_space_small.toml"

PAIR = """name = "{name}"
[[uav]]
name = "A"
position_m = [{ax}, {ay}]
speed_mps = 700.0
heading_deg = {ha}
radius_m = 1500.0
max_overload_g = 6.0
[[uav]]
name = "B"
position_m = [{bx}, {by}]
speed_mps = 700.0
heading_deg = {hb}
radius_m = 1500.0
max_overload_g = 6.0
[allocation]
share = 0.5
[design]
N = 4.0
b1 = 0.4
"""


def pair_file(path, *, range_m=25000.0, ha=37.5, hb=142.5, rotate_deg=0.0, shift=(0.0, 0.0)):
    r = math.radians(rotate_deg)
    text = PAIR.format(name=path.stem, ax=shift[0], ay=shift[1],
                       bx=shift[0] + range_m * math.cos(r), by=shift[1] + range_m * math.sin(r),
                       ha=ha + rotate_deg, hb=hb + rotate_deg)
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    out = tmp_path_factory.mktemp("lookup") / "table.csv"
    assert main(["table", str(SMALL), "--out", str(out), "--workers", "1", "--quiet"]) == 0
    return out


def test_lookup_writes_a_validated_result_of_the_design_schema(small, tmp_path, capsys):
    sc_file = pair_file(tmp_path / "mid.toml", rotate_deg=23.0, shift=(4e3, -7e3))
    out = tmp_path / "r.json"
    assert main(["lookup", str(small), str(sc_file), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert text.splitlines()[0] == "scenario mid: answered by the table and validated"
    assert "lookup: cell range_m [25000, 30000], crossing_angle_deg [90, 120]" in text
    data = json.loads(out.read_text())
    assert data["schema"] == "designer.design/1" and data["status"] == "designed"
    lk = data["lookup"]
    assert lk["table"] == str(small) and lk["mirrored"] is False and lk["side"] == "left"
    assert lk["cell"]["bearing_offset_deg"] == [0.0, 1.0]
    assert set(lk) >= {"certified", "cell_worst_tangency_error", "cell_worst_overload_ratio"}
    back = DesignResult.from_dict(data)
    assert back.success and back.uavs[0].gains.N == 4.0
    # the committed schema of a pair result holds (the `lookup` key is an extra one)
    jsonschema = pytest.importorskip("jsonschema")
    schema = json.loads((ROOT / "docs" / "schemas" / "design-pair.json").read_text())
    jsonschema.Draft202012Validator(schema).validate(data)
    # the validation is the flight of these gains: the contract's re-flyer agrees
    flown = fly_result(data)
    val = data["validation"]
    assert flown["min_separation_m"] == pytest.approx(val["min_separation_m"], abs=0.03)
    assert flown["peak_overload_g"] == pytest.approx(val["peak_overload_g"], rel=1e-3)
    # and it is close to a direct design of the same scenario (measured +0.121 % / +0.148 %)
    direct = design(Scenario.from_toml(sc_file))
    assert abs(val["tangency_error"] - direct.validation.tangency_error) < 1e-3


def test_a_refused_lookup_is_exit_1_with_the_reason(small, tmp_path, capsys):
    sc_file = pair_file(tmp_path / "far.toml", range_m=40000.0)
    out = tmp_path / "r.json"
    assert main(["lookup", str(small), str(sc_file), "--out", str(out)]) == 1
    first = capsys.readouterr().out.splitlines()[0]
    assert "lookup refused: `range_m` must be in [25000, 30000]" in first
    data = json.loads(out.read_text())
    assert data["success"] is False and data["message"].startswith("lookup refused")
    jsonschema = pytest.importorskip("jsonschema")
    schema = json.loads((ROOT / "docs" / "schemas" / "design-pair.json").read_text())
    jsonschema.Draft202012Validator(schema).validate(data)
    assert data["lookup"]["refused"] == data["message"]


def test_an_answer_that_does_not_pass_is_exit_1(small, tmp_path):
    # a table whose t_reach columns run 3 % past R/V: the answer is flown and fails
    bad = tmp_path / "bad.csv"
    with open(small, newline="") as fh:
        rows = list(csv.DictReader(fh))
    for r in rows:
        for tag in "AB":
            if r[f"t_reach_{tag}_s"]:
                r[f"t_reach_{tag}_s"] = repr(1.03 * float(r[f"aim_distance_{tag}_m"]) / 989.949)
    with open(bad, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    Path(f"{bad}.meta.json").write_text(Path(f"{small}.meta.json").read_text())
    out = tmp_path / "r.json"
    assert main(["lookup", str(bad), str(pair_file(tmp_path / "s.toml", range_m=27500.0,
                                                   ha=45.0, hb=135.0)),
                 "--out", str(out)]) == 1
    data = json.loads(out.read_text())
    assert data["status"] == "validation_failed" and not data["validation"]["passed"]


@pytest.mark.parametrize("args", [["nope.csv", "S"], ["T", "nope.toml"]])
def test_bad_input_is_exit_2_and_writes_nothing(small, tmp_path, capsys, args):
    sc_file = pair_file(tmp_path / "s.toml")
    args = [str(small) if a == "T" else str(sc_file) if a == "S" else str(tmp_path / a)
            for a in args]
    out = tmp_path / "r.json"
    assert main(["lookup", *args, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("designer: error:") and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_lookup_in_a_3d_table(tmp_path):
    table = tmp_path / "t3.csv"
    assert main(["table", str(SPACE), "--out", str(table), "--workers", "1", "--quiet"]) == 0
    g = Grid.from_toml(SPACE)
    p = {**dict(g.points())[0], "altitude_difference_m": 150.0, "flight_path_deg_A": 0.25,
         "share": 0.5}
    sd = scenario_dict(g, p)
    c, s = math.cos(0.8), math.sin(0.8)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    lines = ['name = "space-mid"']
    for u in sd["uav"]:
        pos = rot @ np.array(u["position_m"]) + np.array([1e3, 2e3, 500.0])
        lines += ["[[uav]]", f'name = "{u["name"]}"', f"position_m = {list(map(float, pos))}",
                  f"speed_mps = {u['speed_mps']}", f"heading_rad = {u['heading_rad'] + 0.8}",
                  f"flight_path_deg = {u['flight_path_deg']}", f"radius_m = {u['radius_m']}",
                  f"max_overload_g = {u['max_overload_g']}"]
    lines += ["[allocation]", "share = 0.5", "[design]", "N = 4.0", "b1 = 0.4",
              'resolution = "minimal"']
    sc_file = tmp_path / "s3.toml"
    sc_file.write_text("\n".join(lines) + "\n")
    out = tmp_path / "r3.json"
    assert main(["lookup", str(table), str(sc_file), "--out", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["schema"] == "designer.design/3" and data["status"] == "designed"
    jsonschema = pytest.importorskip("jsonschema")
    schema = json.loads((ROOT / "docs" / "schemas" / "design-space-pair.json").read_text())
    jsonschema.Draft202012Validator(schema).validate(data)
    assert all(len(u["plane_basis"]) == 2 for u in data["uavs"])
    direct = design_space(Scenario.from_toml(sc_file), phase2=False)
    # measured: within 1.1e-5 of the direct design (tests/test_crosscheck_tables_space.py)
    assert abs(data["validation"]["tangency_error"] - direct.validation.tangency_error) < 1e-4
