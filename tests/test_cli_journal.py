"""CLI: the journal of a table is checked line by line, and one table is built by one run at
a time (issue 10).

A hand-corrupted journal once gave tracebacks (UnicodeDecodeError, KeyError, TypeError) or
was trusted silently (edited gains, a flipped success flag, swapped indices). Every journal
line now carries a checksum of its row and the grid: a line that does not check is not a row,
its chunk is redone, and the resumed table equals an uninterrupted one byte for byte. Two
builds to one --out at once: the second once died at its end with a traceback; it is now
refused at once (exit 2) with the reason.
"""

import json
from pathlib import Path

import pytest

from designer.cli import main
from designer.inputs.grid import Grid
from designer.sweeps.tables import CHUNK, COLUMNS, build_table, journal_path
from designer.sweeps.tables.build import TABLE_SCHEMA
from designer.sweeps.tables.journal import (
    TableLock,
    journal_head,
    journal_line,
    read_journal,
)

ROOT = Path(__file__).resolve().parents[1]
SMALL = ROOT / "examples" / "grid_small.toml"


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The small grid's table built whole (workers 1), and the journal of that build."""
    d = tmp_path_factory.mktemp("journal")
    out = d / "t.csv"
    assert main(["table", str(SMALL), "--out", str(out), "--workers", "1", "--quiet"]) == 0
    grid = Grid.from_toml(SMALL)
    journal = d / "full.partial.jsonl"
    build_table(grid, workers=1, journal=str(journal))  # the CLI removes its journal
    return out.read_bytes(), Path(f"{out}.meta.json").read_bytes(), journal.read_bytes(), grid


def _lines(blob):
    return blob.decode().split("\n")


# ---------------------------------------------------------------- read_journal, line by line
def _corrupt(line):
    """Corruptions of one journal line, each of which must make the line not a row."""
    check, text = line.split(" ", 1)
    row = json.loads(text)
    edited = dict(row, b0_A=(row["b0_A"] or 0.0) + 1e-9)
    flipped = dict(row, success=not row["success"])
    swapped = dict(row, index=row["index"] + 1)
    return {
        "edited gains": f"{check} {json.dumps(edited)}",
        "flipped success": f"{check} {json.dumps(flipped)}",
        "swapped index": f"{check} {json.dumps(swapped)}",
        "no checksum (old format)": text,
        "torn": line[: len(line) // 2],
        "not UTF-8": line[:40] + "\udcff",
        "checksum of another line": "0123456789abcdef " + text,
        "a list": f"{check} [1, 2]",
        "empty checksum": f" {text}",
        "bad JSON": f"{check} {text[:-1]}",
    }


def test_each_corruption_is_not_a_row(reference, tmp_path):
    *_, full, grid = reference
    lines = _lines(full)
    good = read_journal_of(tmp_path, lines, grid)
    assert sorted(good) == list(range(grid.n_rows))
    for name, bad in _corrupt(lines[3]).items():
        rows = read_journal_of(tmp_path, [*lines[:3], bad, *lines[4:]], grid)
        victim = json.loads(lines[3].split(" ", 1)[1])["index"]
        assert victim not in rows, name
        assert len(rows) == grid.n_rows - 1, name


def read_journal_of(tmp_path, lines, grid):
    path = tmp_path / "j.partial.jsonl"
    path.write_bytes("\n".join(lines).encode("utf-8", "surrogateescape"))
    return read_journal(str(path), grid.digest(), columns=COLUMNS, n_rows=grid.n_rows)


@pytest.mark.parametrize("head", [b"", b"\xff\xfe", b"[1, 2]", b"null", b'{"grid_digest": 5',
                                  b'"text"'])
def test_an_unusable_head_means_nothing_is_trusted(reference, tmp_path, head):
    *_, full, grid = reference
    lines = full.split(b"\n")
    path = tmp_path / "j.partial.jsonl"
    path.write_bytes(b"\n".join([head, *lines[1:]]))
    assert read_journal(str(path), grid.digest(), columns=COLUMNS) == {}


def test_journal_lines_round_trip():
    row = dict.fromkeys(COLUMNS)
    row.update(index=3, status="designed", success=True, message="ünïcode ✓")
    digest = "0" * 16
    line = journal_line(digest, row)
    assert line.endswith("\n") and line.count("\n") == 1
    assert json.loads(journal_head(digest, TABLE_SCHEMA))["grid_digest"] == digest


# ---------------------------------------------------------------- resume over a corrupted journal
def test_resume_over_a_hand_corrupted_journal_redoes_only_the_bad_chunk(reference, tmp_path):
    table, meta, full, grid = reference
    out = tmp_path / "t.csv"
    lines = _lines(full)
    # corrupt rows of the first chunk in every way at once; the second chunk stays intact
    first = [i for i, ln in enumerate(lines[1:], 1)
             if ln and json.loads(ln.split(" ", 1)[1])["index"] < CHUNK]
    kinds = list(_corrupt(lines[first[0]]).values())
    for k, i in enumerate(first[: len(kinds)]):
        lines[i] = list(_corrupt(lines[i]).values())[k]
    lines.insert(5, "garbage that is no line at all")
    Path(journal_path(str(out))).write_bytes("\n".join(lines).encode("utf-8", "surrogateescape"))
    from designer.sweeps.tables import chunks

    calls = []
    real = chunks.design

    def counting(*a, **k):
        calls.append(1)
        return real(*a, **k)

    chunks.design = counting
    try:
        assert main(["table", str(SMALL), "--out", str(out), "--workers", "1", "--resume",
                     "--quiet"]) == 0
    finally:
        chunks.design = real
    assert len(calls) == CHUNK  # the corrupted chunk, redone whole; never the intact one
    assert out.read_bytes() == table
    assert Path(f"{out}.meta.json").read_bytes() == meta
    assert not Path(journal_path(str(out))).exists()


# ---------------------------------------------------------------- one build per table
def test_a_second_build_to_the_same_out_is_refused(tmp_path, capsys):
    out = tmp_path / "t.csv"
    with TableLock(str(out)):  # a first build holds the table
        assert main(["table", str(SMALL), "--out", str(out), "--workers", "1"]) == 2
        err = capsys.readouterr().err
        assert err.startswith("designer: error: --out: another `designer table` is writing")
        assert err.count("\n") == 1 and "Traceback" not in err
        assert not out.exists() and not Path(journal_path(str(out))).exists()
    assert not Path(f"{out}.lock").exists()  # released: the lock file goes with it


def test_a_lock_left_by_a_killed_build_is_taken_over(tmp_path, reference):
    table, *_ = reference
    out = tmp_path / "t.csv"
    Path(f"{out}.lock").write_text("999999")  # the file of a killed holder: no lock held
    assert main(["table", str(SMALL), "--out", str(out), "--workers", "1", "--quiet"]) == 0
    assert out.read_bytes() == table and not Path(f"{out}.lock").exists()
