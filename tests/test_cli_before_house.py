"""CLI: every command gives the outputs it gave before the house move (issue 9).

``tests/data/before_house/`` holds what `designer design --json --reproducible` printed for
every scenario example, what `designer feasibility --out F.json` wrote for the paper's
feasibility example and what `designer table --out T.csv` wrote for the small grid, all
written by the code before the restructuring. The same keys and texts must come out, and the
same numbers to a relative 1e-6 (absolute 1e-6 for quantities near zero): the move changed
how some equations are written (one formula each), which moves results in their last digits,
and IPOPT's iteration counts, a trace of its path rather than a result, may differ.

Issue 10 added to these outputs, and the comparisons say where: the design summary gained
phase-2 and mission lines after the lines it had (the old lines are compared as a prefix);
the feasibility table prints the tangency error in percent like every other printed line (the
column is compared as 100 times the old one); an interval end bound by an overload limit now
names the least limit the designer accepts at that share, re-aiming included ("needs 3.0028 g
... (limit 3 g)", compared as at least the old figure, which came before re-aiming).

Issue 19 added two things to every design result, checked here and then set aside: the
top-level ``kind`` ("pair" for these planar pairs), and the verdicts of the validation stored
as they were found (``tangency_ok``, ``overload_ok``, ``tangency_uncertainty``): ``passed`` is
their conjunction, and the uncertainty is a flight's accuracy, well below the band's width.
Issue 21 added ``law_end`` ("range": the law's end as flown), checked and set aside the same way.
"""

import csv
import json
import math
import re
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
#: The flown peak overloads: the validation flight became more accurate (issue 11: RK4 with
#: the overload also taken inside each step). paper_free_gains peaks at t_reach, where the old
#: flight sampled at 20 Hz and found 0.6656502 g; DOP853 at rtol = atol = 1e-13 (scaled)
#: finds 0.6656953 g, the new flight 0.6656924 g (measured): the old number was 6.8e-5 low.
FLOWN_PEAK_REL = 1e-4
#: Phase 2 and the mission (issue 11): the phase-1 state at the switch and phase 2 are flown by
#: the adaptive RK4 now, within 1.3e-6 m and 3e-7 m/s of a DOP853 at rtol 1e-13 (measured,
#: tests/test_crosscheck_speed_phase2.py checks it), where the old DOP853 (rtol 1e-10, atol 1e-6
#: on metres and on the bearing) was off by up to 4.1e-3 m and 9.5e-4 m/s at the switch
#: (paper_two_thirds B, crossing_unequal B). psi0 at the switch moves by up to 3e-6 rad with
#: it, and the phase-2 gains with psi0: b0 of crossing_unequal B (0.0211 rad) by 1.4e-4 of
#: itself, its peak overload (set by b0 at the switch) with it, and an extra time (a
#: difference of two ~160 s times) by 1.4e-4. The old phase-2 miss of paper_table1 A,
#: 9.3e-4 m, was its atol: the tight DOP853 and the RK4 find 1.0e-5 m.
PHASE2_REL, PHASE2_ABS = 2e-4, 1e-3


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
        rel, tol = (FLOWN_PEAK_REL if ".validation.peak_overload_g[" in where else REL), ABS
        if ".phase2." in where or ".mission." in where:
            rel, tol = PHASE2_REL, PHASE2_ABS
        assert new == pytest.approx(old, rel=rel, abs=tol), where
    else:
        assert new == old, where


def without_issue19_keys(new):
    """``new`` without the keys issue 19 added, after checking them (module notes)."""
    assert new.pop("kind") == "pair"
    assert new.pop("law_end") == "range"  # issue 21: the law's end every flight assumes
    v = new["validation"]
    ok, over, unc = v.pop("tangency_ok"), v.pop("overload_ok"), v.pop("tangency_uncertainty")
    assert v["passed"] is (ok and over) and 0.0 <= unc < 1e-4
    # issue 22: the pair over the whole flight, and the mission's verdict (checked there,
    # tests/test_crosscheck_missions.py); with targets these examples hold and arrive
    w = new.pop("whole_flight", None)
    assert w is None or w["passed"] is True
    # issue 21: each UAV alone with its partner straight (tests/test_crosscheck_alone.py)
    alone = new.pop("alone")
    assert [a["uav"] for a in alone] == [u["name"] for u in new["uavs"]]
    assert all(0.0 < a["separation_ratio"] < 1.0 for a in alone)
    if "mission" in new:
        m = new["mission"]
        assert m.pop("success") is m["all_arrived"] and (m.pop("message", None) is None) is \
            m["all_arrived"]
    return new


@pytest.mark.parametrize("name", SCENARIOS)
def test_design_json_and_summary_as_before(name, capsys):
    path = ROOT / "examples" / f"{name}.toml"
    # issue 22 (CONTRACT.md section 5): A's phase 2 cannot be designed in feasibility_paper
    # (3.42 g of 3 g): the mission fails, exit 1 (0 before); its numbers are unchanged
    code = 1 if name == "feasibility_paper" else 0
    assert main(["design", str(path), "--json", "--reproducible"]) == code
    same(without_issue19_keys(json.loads(capsys.readouterr().out)),
         json.loads((BEFORE / f"design_{name}.json").read_text()), name)
    assert main(["design", str(path)]) == code
    lines = [line for line in capsys.readouterr().out.splitlines()  # issue 21's line added
             if not line.startswith("if the partner flies straight: ")]
    old = (BEFORE / f"design_{name}.txt").read_text().splitlines()
    if code:  # the first line names the failing part (tests/test_crosscheck_missions.py)
        assert lines[0].startswith(f"{old[0].split(':')[0]}: MISSION FAILED: UAV A")
        lines, old = lines[1:], old[1:]
    # the summary rounds every number: its lines are the same line for line, followed by
    # phase 2's and the mission's (issue 10) when the UAVs have targets
    assert lines[:len(old)] == old
    added = lines[len(old):]
    assert not added or (added[0].startswith("phase 2, back to the targets")
                         and added[-1].startswith("mission: peak overload over both phases"))


def test_feasibility_json_as_before(tmp_path, capsys):
    out = tmp_path / "f.json"
    assert main(["feasibility", str(ROOT / "examples" / "feasibility_paper.toml"),
                 "--out", str(out)]) == 0
    new_json = json.loads(out.read_text())
    old_json = json.loads((BEFORE / "feas_paper.json").read_text())
    for key in ("message", "ends"):  # the needs of the ends: compared below
        new_json.pop(key), old_json.pop(key)
    # Where the re-aiming stopped (issue 11): each share is re-aimed until its flown tangency
    # error is inside the window [+0.03 %, +0.4 %], and the peaks and the error are those of
    # the point where it stopped. The first round's flight is more accurate now (the RK4
    # agrees with a DOP853 at rtol 1e-13 to 1.1e-8 of r_A + r_B at share 0.4; the old flight
    # was off by ~4e-6), so the secant's second round lands elsewhere inside the window: at
    # share 0.4 (row 40) the tangency error is 0.14907 % against 0.14943 % before and both
    # peaks 3.65e-6 lower (measured; Newton's and IPOPT's gains there agree to 1e-13). Inside
    # the window either way: these three are compared to the flight's accuracy of old.
    for a, b in zip(new_json["rows"], old_json["rows"], strict=True):
        for key, rel, tol in (("peak_A_g", 1e-5, ABS), ("peak_B_g", 1e-5, ABS),
                              ("tangency_error", 0.0, 1e-5)):
            x, y = a.pop(key), b.pop(key)
            assert (x is None) == (y is None), key
            if y is not None:
                assert x == pytest.approx(y, rel=rel, abs=tol), (a["share"], key)
    same(new_json, old_json)
    old = (BEFORE / "feas_paper.txt").read_text().splitlines()
    new = capsys.readouterr().out.splitlines()
    assert len(new) == len(old) and new[-1].startswith("written to ")
    head_old, head_new = old[0].split(), new[0].split()
    assert head_new[:-3] == head_old[:-2] and head_new[-3:] == ["tang.", "(%)", "binding"]
    # the tangency error: the 9th field of a row (share, ok, peak and limit of A and B, t_A,
    # t_B, error), then the binding reason
    col = 8
    for a, b in zip(new[1:-2], old[1:-2], strict=True):
        fa, fb = a.split(), b.split()
        assert fa[:col] + fa[col + 1:] == fb[:col] + fb[col + 1:]
        if fb[col] != "-":
            assert float(fa[col]) == pytest.approx(100 * float(fb[col]), abs=6e-4)
    needs = r"needs (\d+\.\d+) g for share [\d.]+"
    a, b = new[-2], old[-2]
    assert re.sub(r"\(UAV A needs.*$", "", a) == re.sub(r"\(UAV A needs.*$", "", b)
    (n_new,), (n_old,) = re.findall(needs, a), re.findall(needs, b)
    assert float(n_new) >= float(n_old) and a.endswith("(limit 3 g))")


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
    # the one change since: the angle convention points at the project's docs/law.md, not at
    # a CONTRACT.md a clone does not have
    meta_old["angle_convention"] = meta_old["angle_convention"].replace(
        "(CONTRACT.md section 3)", "(docs/law.md)")
    meta_new = json.loads(Path(f"{out}.meta.json").read_text())
    assert meta_new == meta_old
