"""Certification's probes on the build's workers, journalled and resumed (issue 20, part 1).

A ``designer table --certify`` flies its probes on the same processes as its rows (this one
and ``--workers`` - 1 spawned ones, or Dask) and journals each group of cells' records in
``OUT.partial.probes.jsonl``; ``--resume`` flies only the cells the journal lacks. Checked:

- the records are the same whoever flies which cell (a worker flies some: the parent is
  slowed), and no worker outlives the build;
- a real ``designer table --certify`` subprocess stopped by SIGINT (one process) or SIGKILL
  (two workers) once its probe journal holds records, then resumed: the table and its
  metadata byte for byte those of an uninterrupted build, only the cells the journal lacks
  probed again, no process of the run left;
- ``--resume`` of a finished table checks the [certify] settings, not only the grid;
- a torn or edited journal line is probed again, a journal of other settings is not used;
- a cell none of whose probes could fly still proposes a split (its longest axis relative to
  the grid's span), after the cells that flew.
"""

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest
from processes import children, left_after, tagged
from tables_common import run_table, tiny_grid

from designer.inputs.grid import CERTIFY_DEFAULTS, Grid
from designer.sweeps.tables import build, certify
from designer.sweeps.tables.journal import (
    ProbeJournal,
    _read_probes,
    probe_journal_path,
    probes_key,
)
from designer.sweeps.tables.refine import _proposals

ROOT = Path(__file__).resolve().parents[1]
SMALL = ROOT / "examples" / "grid_small.toml"
TAG = "DESIGNER_TEST_PROBES"


_table = run_table


def _probed(args):
    """Run ``designer table ARGS`` in this process (one worker: the cells are probed here)
    and count the cells it probed."""
    real, probed = certify.certify_cell, []

    def counted(*a, **k):
        probed.append(1)
        return real(*a, **k)

    certify.certify_cell = counted
    try:
        _table(args)
    finally:
        certify.certify_cell = real
    return probed


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """grid_small certified and refined in one process, uninterrupted, and the number of
    cells it probed."""
    out = tmp_path_factory.mktemp("probes") / "ref.csv"
    probed = _probed([SMALL, "--out", out, "--workers", "1", "--certify", "--quiet"])
    return out.read_bytes(), Path(f"{out}.meta.json").read_bytes(), len(probed)


def test_probes_on_a_worker_are_the_probes_here(monkeypatch):
    """The first rows' table of grid_small (two cells) certified here alone, and over this
    process and a worker, this process waiting for the worker's first claim: the worker
    flies a cell, the entry is the same, nothing is left."""
    from designer.sweeps.tables import GainTable, build_table
    from designer.sweeps.tables.writers import metadata

    grid = Grid.from_toml(SMALL)
    rows = build_table(grid, workers=1)
    table = GainTable(rows, metadata(grid, rows))
    alone = certify.certify(table, grid, random_probes=2)
    real = certify.certify_cell
    pool = build.Workers(2)

    def slow(*a, **k):  # this process only: a worker imports its own
        deadline = time.monotonic() + 120.0
        while not pool.claims[0] and time.monotonic() < deadline:  # the worker's claim
            time.sleep(0.01)
        return real(*a, **k)

    monkeypatch.setattr(certify, "certify_cell", slow)
    before = children()
    taken = []
    with pool:
        shared = certify.certify(table, grid, random_probes=2, pool=pool, take=taken.append)
        assert pool.count["workers"] >= 1 and pool.count["here"] >= 1
    assert json.dumps(shared) == json.dumps(alone)
    assert sorted(r["cell"]["bearing_offset_deg"] for group in taken for r in group) == \
        sorted(c["cell"]["bearing_offset_deg"] for c in alone["cells"].values())
    assert not left_after(before)


def _stop_while_probing(folder, workers, sig):
    """``designer table --certify`` in a subprocess, stopped by ``sig`` as soon as its
    probe journal holds a record; (exit code, stderr, the run's marker)."""
    folder.mkdir()
    out = folder / "t.csv"
    tag = uuid.uuid4().hex
    env = dict(os.environ, **{TAG: tag}, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen([sys.executable, "-m", "designer", "table", str(SMALL), "--out",
                             str(out), "--workers", str(workers), "--certify", "--quiet"],
                            cwd=folder, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, start_new_session=True)
    probes = Path(probe_journal_path(f"{out}.partial.jsonl"))
    deadline = time.monotonic() + 120
    try:
        while proc.poll() is None and time.monotonic() < deadline:
            if probes.exists() and probes.read_bytes().count(b"\n") >= 2:
                proc.send_signal(sig)
                break
            time.sleep(0.005)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    return proc.returncode, err.decode(errors="replace"), tag, out


@pytest.mark.parametrize("workers, sig", [(1, signal.SIGINT), (2, signal.SIGKILL)])
def test_a_stopped_certified_build_resumes_to_the_same_bytes(reference, tmp_path, workers,
                                                             sig):
    table, meta, all_cells = reference
    rc, err, tag, out = _stop_while_probing(tmp_path / "run", workers, sig)
    try:
        deadline = time.monotonic() + 8
        while tagged(f"{TAG}={tag}") and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not tagged(f"{TAG}={tag}"), "processes of the stopped run left"
    finally:
        for pid in tagged(f"{TAG}={tag}"):
            with contextlib.suppress(OSError):
                os.kill(pid, signal.SIGKILL)
    assert "Traceback" not in err, err
    if sig == signal.SIGINT:
        assert rc == 130, (rc, err)
        assert err.startswith("designer: interrupted; ") and "cells probed" in err, err
        assert "--resume" in err
    else:
        assert rc == -signal.SIGKILL, (rc, err)
    assert not out.exists()
    grid = Grid.from_toml(SMALL)
    settings = {**CERTIFY_DEFAULTS, **grid.certify}
    kept, _ = _read_probes(probe_journal_path(f"{out}.partial.jsonl"),
                           probes_key(grid.digest(), settings), certify.bounds_key)
    assert kept
    probed = _probed([SMALL, "--out", out, "--workers", "1", "--certify", "--resume",
                      "--quiet"])
    assert len(probed) == all_cells - len(kept)  # only the cells the journal lacked
    assert out.read_bytes() == table
    assert Path(f"{out}.meta.json").read_bytes() == meta
    # no journal left (a SIGKILL inside an atomic write can leave its ``.tmp-`` file: a
    # kill cannot be cleaned up after, and no build reads those)
    assert not [p.name for p in out.parent.iterdir()
                if ".partial" in p.name and not p.name.startswith(".tmp-")]


TINY = tiny_grid(certify="random_probes = 2\nmax_rounds = 2\nmax_breakpoints = 2\n")


def test_resume_of_a_finished_table_checks_the_certify_settings(tmp_path, capsys):
    grid = tmp_path / "tiny.toml"
    grid.write_text(TINY)
    out = tmp_path / "t.csv"
    _table([grid, "--out", out, "--workers", "1", "--certify", "--max-rounds", "0",
            "--quiet"])
    capsys.readouterr()
    # the same settings: complete
    assert _table([grid, "--out", out, "--certify", "--max-rounds", "0", "--resume"]) == [
        f"{out}: already complete; nothing to do"]
    # other caps (the grid file's max_rounds = 2): built again, and said so
    lines = _table([grid, "--out", out, "--workers", "1", "--certify", "--resume"])
    err = capsys.readouterr().err
    assert (f"designer: --resume: {out} was certified with other [certify] settings "
            "(max_rounds 0 -> 2); building it again") in err
    assert lines[-2].startswith("refined in 2 rounds")
    ref = json.loads(Path(f"{out}.meta.json").read_text())["certification"]["refinement"]
    assert ref["max_rounds"] == 2 and ref["rounds"] == 2
    assert _table([grid, "--out", out, "--certify", "--resume"]) == [
        f"{out}: already complete; nothing to do"]
    # another seed is another certification too
    _table([grid, "--out", out, "--workers", "1", "--certify", "--resume", "--seed", "3"])
    assert "(seed 0 -> 3)" in capsys.readouterr().err


def _record(cell, *, probes, worst=None, ratio=None, change=None):
    return {"index": [0] * len(cell), "cell": cell, "certified": False, "probes": probes,
            "extra_probes": 0, "worst_tangency_error": worst,
            "tangency_error_range": None if worst is None else [worst, worst],
            "worst_overload_ratio": ratio, "reason": "probe at ...: no answer",
            "axis_change": change or {k: 0.0 for k in cell}}


def test_probe_journal_keeps_only_lines_that_check(tmp_path):
    settings = dict(CERTIFY_DEFAULTS)
    path = str(tmp_path / "t.csv.partial.probes.jsonl")
    recs = [_record({"range_m": [25000.0, 27500.0 + k], "share": [0.3, 0.5]}, probes=3,
                    worst=0.001 * k, ratio=0.5, change={"range_m": 0.1, "share": 0.2})
            for k in range(3)]
    log = ProbeJournal(path, "d" * 16, settings, key=certify.bounds_key)
    log.add(recs[:2])
    log.add(recs[2:])
    log.close()
    lines = Path(path).read_text().splitlines(keepends=True)
    assert len(lines) == 4
    # the second record edited by hand, the last torn: both probed again
    edited = lines[2].replace('"probes": 3', '"probes": 4')
    Path(path).write_text(lines[0] + lines[1] + edited + lines[3][:40])
    again = ProbeJournal(path, "d" * 16, settings, key=certify.bounds_key, resume=True)
    again.close()
    assert list(again.records.values()) == [recs[0]] and not again.discarded
    # the journal rewritten with the kept record only; other settings: not trusted
    assert len(Path(path).read_text().splitlines()) == 2
    other = ProbeJournal(path, "d" * 16, {**settings, "seed": 1}, key=certify.bounds_key,
                         resume=True)
    other.close()
    assert other.records == {} and other.discarded


def test_a_cell_no_probe_could_fly_still_proposes_a_split():
    spans = {"range_m": 5000.0, "crossing_angle_deg": 30.0, "share": 0.2}
    # relative to the grid's spans: range 2500/5000 and crossing 15/30 are half of theirs,
    # share 0.05/0.2 a quarter: range, the first in grid order on a tie
    blind = _record({"range_m": [25000.0, 27500.0], "crossing_angle_deg": [90.0, 105.0],
                     "share": [0.3, 0.35]}, probes=0)
    assert _proposals(Grid.from_toml(SMALL), [blind], 6, spans) == {"range_m": [26250.0]}
    blind["cell"]["range_m"] = [25000.0, 26000.0]  # now 0.2 of the span: crossing's 0.5
    assert _proposals(Grid.from_toml(SMALL), [blind], 6, spans) == {
        "crossing_angle_deg": [97.5]}
    # a cell that flew goes first: with a budget of one breakpoint, its split is taken
    flown = _record({"range_m": [27500.0, 30000.0], "crossing_angle_deg": [105.0, 120.0],
                     "share": [0.3, 0.35]}, probes=5, worst=0.008, ratio=0.9,
                    change={"range_m": 0.0, "crossing_angle_deg": 0.0, "share": 0.7})
    assert _proposals(Grid.from_toml(SMALL), [blind, flown], 1, spans) == {
        "share": [0.5 * (0.3 + 0.35)]}
