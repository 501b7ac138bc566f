"""CLI: every command gives the outputs it gave before the house move (issue 9).

``tests/data/before_house/`` holds what `designer design --json --reproducible` printed for
every scenario example, what `designer feasibility --out F.json` wrote for the paper's
feasibility example and what `designer table --out T.csv` wrote for the small grid, all
written by the code before the restructuring. The same keys and texts must come out, and the
same numbers to a relative 1e-6 (absolute 1e-6 for quantities near zero): the move changed
how some equations are written (one formula each), which moves results in their last digits,
and IPOPT's iteration counts, a trace of its path rather than a result, may differ.
"""

import csv
import json
import math
from pathlib import Path

import pytest

from designer.cli import main

ROOT = Path(__file__).resolve().parents[1]
BEFORE = ROOT / "tests" / "data" / "before_house"
SCENARIOS = ("paper_table1", "paper_two_thirds", "paper_free_gains", "crossing_unequal",
             "feasibility_paper")
#: Keys whose values are the solver's path, not the result.
PATH_KEYS = {"iterations", "solve_time_s"}
REL, ABS = 1e-6, 1e-6


def same(new, old, where=""):
    """Assert that two JSON values agree: keys, texts, and numbers to REL/ABS."""
    if isinstance(old, dict):
        assert set(new) == set(old), f"{where}: keys {sorted(set(new) ^ set(old))}"
        for k in old:
            if k not in PATH_KEYS:
                same(new[k], old[k], f"{where}.{k}")
    elif isinstance(old, list):
        assert len(new) == len(old), where
        for i, (a, b) in enumerate(zip(new, old, strict=True)):
            same(a, b, f"{where}[{i}]")
    elif isinstance(old, float) and not isinstance(old, bool):
        assert new == pytest.approx(old, rel=REL, abs=ABS), where
    else:
        assert new == old, where


@pytest.mark.parametrize("name", SCENARIOS)
def test_design_json_and_summary_as_before(name, capsys):
    path = ROOT / "examples" / f"{name}.toml"
    assert main(["design", str(path), "--json", "--reproducible"]) == 0
    same(json.loads(capsys.readouterr().out),
         json.loads((BEFORE / f"design_{name}.json").read_text()), name)
    assert main(["design", str(path)]) == 0
    lines = capsys.readouterr().out.splitlines()
    old = (BEFORE / f"design_{name}.txt").read_text().splitlines()
    # the summary rounds every number: its text is the same line for line
    assert lines == old


def test_feasibility_json_as_before(tmp_path, capsys):
    out = tmp_path / "f.json"
    assert main(["feasibility", str(ROOT / "examples" / "feasibility_paper.toml"),
                 "--out", str(out)]) == 0
    same(json.loads(out.read_text()), json.loads((BEFORE / "feas_paper.json").read_text()))
    old = (BEFORE / "feas_paper.txt").read_text().splitlines()
    new = capsys.readouterr().out.splitlines()
    assert new[:-1] == old[:-1]  # the last line names the output file
    assert new[-1].startswith("written to ")


def _rows(path):
    with open(path, newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


def test_table_as_before(tmp_path):
    out = tmp_path / "t.csv"
    assert main(["table", str(ROOT / "examples" / "grid_small.toml"), "--out", str(out),
                 "--workers", "1", "--quiet"]) == 0
    old_rows, new_rows = _rows(BEFORE / "table_small.csv"), _rows(out)
    assert len(new_rows) == len(old_rows) == 24
    for old, new in zip(old_rows, new_rows, strict=True):
        assert new.keys() == old.keys()
        for k, v in old.items():
            try:
                x = float(v)
            except ValueError:
                assert new[k] == v, k
                continue
            assert math.isclose(float(new[k]), x, rel_tol=REL, abs_tol=ABS), (k, new[k], v)
    meta_old = json.loads((BEFORE / "table_small.csv.meta.json").read_text())
    meta_new = json.loads(Path(f"{out}.meta.json").read_text())
    assert meta_new == meta_old
