"""designer feasibility: the sweep, the bisected interval ends and the command line (issue 3).

The reference encounter is the paper's section 4 example with N = 4, b1 = 0.4 fixed and A
limited to 3 g (examples/feasibility_paper.toml). Its published figure: each UAV needs
2.76 g at share 1/2 (Table 1 at equal shares), and A's peak grows about linearly with its
share, so the feasible interval is about [0, 3/5.53] = [0, 0.54].
"""

import csv
import json
from pathlib import Path

import pytest

from designer import Scenario, ScenarioError, design
from designer.cli import main
from designer.cli.feasibility import parse_shares
from designer.sweeps.feasibility import feasibility, share_grid

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "examples" / "feasibility_paper.toml"
TOL = 1e-3


@pytest.fixture(scope="module")
def scenario():
    return Scenario.from_toml(PAPER)


@pytest.fixture(scope="module")
def sweep(scenario):
    return feasibility(scenario, shares=share_grid(0.0, 1.0, 0.05), tol=TOL)


def test_paper_interval_is_close_to_0_054(sweep):
    assert sweep.success and sweep.exit_code == 0
    assert len(sweep.intervals) == 1
    lo, hi = sweep.intervals[0]
    assert lo == 0.0
    # issue 3: "close to [0, 0.54]"; the design keeps 0.1 % under the limit
    assert 0.53 <= hi <= 0.55


def test_peak_of_a_is_linear_in_share_and_276_at_half(sweep):
    rows = {round(r["share"], 6): r for r in sweep.rows}
    # paper, section 4 / Table 1: 2.76 g each at share 1/2 (tolerance: the printed 2 decimals)
    assert rows[0.5]["peak_A_g"] == pytest.approx(2.76, abs=0.015)
    assert rows[0.5]["peak_B_g"] == pytest.approx(2.76, abs=0.015)
    slope = rows[0.5]["peak_A_g"] / 0.5
    for s in (0.1, 0.25, 0.4):  # within 1 % of a straight line through the origin
        assert rows[s]["peak_A_g"] == pytest.approx(slope * s, rel=0.01)
    # so the upper end is where the line reaches A's limit (less the design's 0.1 % margin)
    hi = sweep.intervals[0][1]
    assert hi == pytest.approx(3.0 * (1 - 1e-3) / slope, abs=3e-3)


def test_end_inside_designs_and_outside_does_not(scenario, sweep):
    hi = sweep.intervals[0][1]
    inside = design(scenario, share=hi)
    assert inside.success and inside.to_dict()["validation"]["passed"]
    for s in (hi + TOL, hi + 0.01):
        outside = design(scenario, share=s)
        assert not outside.success
        assert outside.status == "infeasible"
        assert "UAV A needs" in outside.message


def test_every_grid_share_inside_validates(sweep):
    lo, hi = sweep.intervals[0]
    for r in sweep.rows:
        inside = lo <= r["share"] <= hi
        assert r["success"] == inside, r
        if inside:
            assert -0.001 <= r["tangency_error"] <= 0.005
            assert r["peak_A_g"] <= r["limit_A_g"] and r["peak_B_g"] <= r["limit_B_g"]
        else:
            assert "UAV A needs" in r["binding"]


def test_needed_overload_is_the_number_in_the_reason(sweep):
    # above the end A's limit binds: its row says what A would need, and that continues the
    # straight line of the feasible shares (about 5.53 g at share 1)
    rows = {round(r["share"], 6): r for r in sweep.rows}
    slope = rows[0.5]["peak_A_g"] / 0.5
    for s in (0.6, 0.8, 1.0):
        r = rows[s]
        assert r["peak_A_g"] is None and r["needed_B_g"] is None
        assert r["needed_A_g"] == pytest.approx(slope * s, rel=0.01)
        assert f"UAV A needs {r['needed_A_g']:.3f} g" in r["binding"]
    assert rows[0.5]["needed_A_g"] is None  # feasible: nothing is needed beyond the limit


def test_cli_plot(tmp_path, capsys):
    import matplotlib.image as mpimg

    png = tmp_path / "figs" / "feasibility.png"
    assert main(["feasibility", str(PAPER), "--shares", "0.3:0.7:0.2", "--plot", str(png),
                 "--quiet"]) == 0
    img = mpimg.imread(png)
    assert img.shape[0] > 200 and img.shape[1] > 300
    assert img[..., :3].std() > 0.05  # drawn, not blank
    bad = tmp_path / "f.gif"
    assert main(["feasibility", str(PAPER), "--plot", str(bad)]) == 2
    assert not bad.exists()
    assert "--plot: must end in .png, .svg or .pdf" in capsys.readouterr().err


def test_message_explains_both_ends(sweep):
    m = sweep.message
    assert m.startswith("feasible for share in [0, 0.54")
    assert "at 0 B takes the whole change" in m  # the low end: the range itself
    assert "A's 3 g limit binds" in m and "UAV A needs" in m  # the high end: A's limit
    assert sweep.ends[0]["high"].startswith("above 0.54")


def test_cli_json_and_csv(tmp_path, capsys):
    out = tmp_path / "f.json"
    assert main(["feasibility", str(PAPER), "--shares", "0.4:0.6:0.1", "--out", str(out),
                 "--quiet"]) == 0
    data = json.loads(out.read_text())
    assert [r["share"] for r in data["rows"]] == [0.4, 0.5, 0.6]
    assert [r["success"] for r in data["rows"]] == [True, True, False]
    (lo, hi), = data["feasible_intervals"]
    assert lo == 0.4 and 0.53 <= hi <= 0.55
    assert "feasible for share in [0.4, 0.54" in capsys.readouterr().out
    out_csv = tmp_path / "f.csv"
    assert main(["feasibility", str(PAPER), "--shares", "0.5:0.6:0.1", "--out", str(out_csv),
                 "--quiet"]) == 0
    with out_csv.open() as fh:
        rows = list(csv.DictReader(fh))
    assert [r["success"] for r in rows] == ["True", "False"]
    assert rows[1]["peak_A_g"] == "" and "UAV A needs" in rows[1]["binding"]


def test_cli_exit_1_when_nothing_is_feasible(tmp_path, capsys):
    # the whole change needs 5.5 g, half of it 2.8 g: 1 g each is never enough
    text = PAPER.read_text().replace("max_overload_g = 3.0", "max_overload_g = 1.0").replace(
        "max_overload_g = 6.0", "max_overload_g = 1.0")
    sc = tmp_path / "hard.toml"
    sc.write_text(text)
    out = tmp_path / "f.json"
    assert main(["feasibility", str(sc), "--shares", "0:1:0.5", "--out", str(out)]) == 1
    data = json.loads(out.read_text())
    assert data["feasible_intervals"] == [] and data["success"] is False
    assert "no share in [0, 1] designs and validates" in capsys.readouterr().out


@pytest.mark.parametrize("bad, match", [
    ("0:1", "START:STOP:STEP"), ("a:1:0.1", "three numbers"), ("0:1.5:0.1", r"\[0, 1\]"),
    ("0.5:0.2:0.1", "stop"), ("0:1:0", "step"),
])
def test_bad_shares_are_usage_errors(bad, match, tmp_path, capsys):
    with pytest.raises(ScenarioError, match=match):
        parse_shares(bad)
    out = tmp_path / "f.json"
    assert main(["feasibility", str(PAPER), "--shares", bad, "--out", str(out)]) == 2
    assert not out.exists()
    err = capsys.readouterr().err
    assert err.startswith("designer: error: --shares") and err.count("\n") == 1


def test_share_grid():
    assert share_grid(0, 1, 0.25) == [0.0, 0.25, 0.5, 0.75, 1.0]
    assert share_grid(0, 1, 0.3) == [0.0, 0.3, 0.6, 0.9, 1.0]  # the stop is always included
    assert len(share_grid()) == 101
