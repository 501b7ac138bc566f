"""The 500-row table of issue 3's "done means": built, killed part-way, resumed, and matched
row for row by a Dask run (about 40 s on 2 cores).

The killed run leaves no table, only its journal, and every complete line of the journal
parses (issue 4, section 5); the resumed run does not redo the journalled rows; the Dask run,
uninterrupted, gives the same bytes as the resumed local one.
"""

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from designer.cli import main
from designer.sweeps.tables import journal_path

ROOT = Path(__file__).resolve().parents[1]
GRID = ROOT / "examples" / "grid_500.toml"


@pytest.fixture(scope="module")
def resumed(tmp_path_factory):
    out = tmp_path_factory.mktemp("t500") / "table.csv"
    journal = Path(journal_path(str(out)))
    proc = subprocess.Popen([sys.executable, "-m", "designer", "table", str(GRID), "--out",
                             str(out), "--workers", "2", "--quiet"], cwd=ROOT,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    # killed once a fifth of the rows are journalled: the whole table takes ~0.3 s of rows
    # now (issue 11), so the journal is watched every 5 ms (at 0.1 s the run had finished
    # its rows by the time the signal came)
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and proc.poll() is None:
        if journal.exists() and journal.read_text().count("\n") >= 1 + 100:
            break
        time.sleep(0.005)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    # killed part-way: no table, no sidecar, a journal whose complete lines all parse
    assert not out.exists() and not Path(f"{out}.meta.json").exists()
    lines = journal.read_text().split("\n")
    # each line is "CHECKSUM JSON"; the last piece may be torn
    kept = [json.loads(line.split(" ", 1)[1]) for line in lines[1:-1]]
    assert json.loads(lines[0])["schema"] == "designer.table/1"
    assert 100 <= len(kept) < 500, len(kept)
    assert main(["table", str(GRID), "--out", str(out), "--workers", "2", "--resume",
                 "--quiet"]) == 0
    assert not journal.exists()
    return out, {r["index"]: r for r in kept}


def test_resumed_table_is_whole_and_keeps_the_journalled_rows(resumed):
    import csv

    out, kept = resumed
    with open(out, newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [int(r["index"]) for r in rows] == list(range(500))
    statuses = {r["status"] for r in rows}
    assert statuses <= {"designed", "infeasible"}, statuses
    # the rows written before the kill are in the table as they were journalled
    for i, r in list(kept.items())[:50]:
        assert rows[i]["status"] == r["status"]
        if r["success"]:
            assert float(rows[i]["b0_A"]) == r["b0_A"] and float(rows[i]["c_B"]) == r["c_B"]
    ok = [r for r in rows if r["status"] == "designed"]
    assert len(ok) >= 400
    assert all(-0.001 <= float(r["tangency_error"]) <= 0.005 for r in ok)


def test_dask_run_matches_the_resumed_run_row_for_row(resumed, tmp_path, dask_scheduler):
    out, _ = resumed
    d = tmp_path / "dask.csv"
    assert main(["table", str(GRID), "--out", str(d), "--dask", dask_scheduler, "--quiet"]) == 0
    assert d.read_bytes() == out.read_bytes()
    assert Path(f"{d}.meta.json").read_bytes() == Path(f"{out}.meta.json").read_bytes()
