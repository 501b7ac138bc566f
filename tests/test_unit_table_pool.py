"""The local build of a table: the parent designs chunks beside its worker processes (issue 11).

With ``workers = n`` the parent process designs chunks from the back of the table while
``n - 1`` spawned workers take them from the front (designer.sweeps.tables.build.run_local).
Checked here: the parent really designs chunks, the workers take the chunks a busy parent
leaves them, every chunk is taken once, the rows are those of one process bit for bit, and no
worker process outlives the build, an interrupted one included. Nothing here is timed.
"""

import time
from pathlib import Path

import pytest
from processes import children, left_after

from designer.inputs.grid import Grid
from designer.sweeps.tables import build, chunks
from designer.sweeps.tables.writers import table_csv

ROOT = Path(__file__).resolve().parents[1]
GRID_500 = ROOT / "examples" / "grid_500.toml"


@pytest.fixture(autouse=True)
def _no_pool_left():
    """A pool a failed test started is not left to the next ones."""
    yield
    from designer.sweeps.tables import prestart

    prestart.discard()


@pytest.fixture(scope="module")
def six_chunks():
    """grid_500.toml cut to its first 6 chunks (96 rows), and their rows designed in this
    process one chunk after another (as ``workers = 1`` does)."""
    grid = Grid.from_toml(GRID_500)
    todo = chunks.split([(i, p) for i, p in grid.points() if i < 6 * chunks.CHUNK], chunks.CHUNK)
    assert len(todo) == 6
    grid_def = grid.definition()
    rows = [r for items in todo for r in chunks.run_chunk(grid_def, items)]
    return grid_def, todo, table_csv(rows)


def run_local(grid_def, todo):
    taken = []
    here, workers = build.run_local(2, grid_def, todo, taken.append)
    return here, workers, taken


def check_rows(taken, todo, expected):
    # every chunk taken once, whole, and the rows those of one process bit for bit
    assert sorted(r[0]["index"] // chunks.CHUNK for r in taken) == list(range(len(todo)))
    assert all(len(chunk) == len(todo[chunk[0]["index"] // chunks.CHUNK]) for chunk in taken)
    rows = sorted((r for chunk in taken for r in chunk), key=lambda r: r["index"])
    assert table_csv(rows) == expected


def test_the_parent_designs_chunks_beside_its_worker(six_chunks):
    grid_def, todo, expected = six_chunks
    before = children()
    here, workers, taken = run_local(grid_def, todo)
    # the parent starts at the last chunk at once, long before a spawned worker is up
    assert here >= 1
    assert here + workers == len(todo) == len(taken)
    check_rows(taken, todo, expected)
    assert not left_after(before)


def test_the_worker_takes_the_chunks_a_busy_parent_leaves(six_chunks, monkeypatch):
    """The parent's chunks slowed by 0.5 s each (in this process only: the spawned worker
    imports its own run_chunk): the worker designs the chunks from the front, the parent
    stops where they meet."""
    grid_def, todo, expected = six_chunks
    real, real_claim = chunks.run_chunk, chunks.claim
    here_slots, shared = [], []

    def claim(claims, slot):  # the parent's claims; the array is the workers' too
        shared.append(claims)
        return real_claim(claims, slot)

    def slow(grid_def, items):
        if not here_slots:  # before its first chunk: wait for the worker's first claim
            deadline = time.monotonic() + 120.0
            while not shared[0][0] and time.monotonic() < deadline:
                time.sleep(0.01)
        here_slots.append(items[0][0] // chunks.CHUNK)
        time.sleep(0.5)
        return real(grid_def, items)

    monkeypatch.setattr(chunks, "claim", claim)
    monkeypatch.setattr(chunks, "run_chunk", slow)
    before = children()
    here, workers, taken = run_local(grid_def, todo)
    assert here == len(here_slots) >= 1 and workers >= 1
    assert here + workers == len(todo)
    # the parent took chunks from the back, one after another down to where it met the worker
    assert here_slots == list(range(len(todo) - 1, len(todo) - 1 - here, -1))
    check_rows(taken, todo, expected)
    assert not left_after(before)


class _Stop(BaseException):
    """An interrupt reaching the parent in the middle of its second chunk."""


def test_an_interrupted_parent_kills_its_worker(six_chunks, monkeypatch):
    grid_def, todo, _ = six_chunks
    real = chunks.run_chunk
    calls = []

    def stopping(grid_def, items):
        calls.append(1)
        if len(calls) == 2:
            raise _Stop
        return real(grid_def, items)

    monkeypatch.setattr(chunks, "run_chunk", stopping)
    before = children()
    taken = []
    with pytest.raises(_Stop):
        build.run_local(2, grid_def, todo, taken.append)
    assert [r[0]["index"] // chunks.CHUNK for r in taken][:1] == [len(todo) - 1]
    # the worker is killed and joined by run_local itself: gone at once, not drained
    assert not left_after(before, wait_s=0.0)


def test_workers_started_before_the_build_are_the_ones_it_uses(six_chunks, monkeypatch):
    """``designer table`` starts its workers at its first line (prestart.start) and the build
    takes that pool: no second pool is made, the rows are the same, nothing is left."""
    from concurrent import futures

    from designer.sweeps.tables import prestart

    grid_def, todo, expected = six_chunks
    before = children()
    prestart.start(1)
    assert len(children() - before) >= 1  # spawned at once, before any build

    def no_new_pool(*args, **kwargs):
        raise AssertionError("the build made a pool of its own")

    monkeypatch.setattr(futures, "ProcessPoolExecutor", no_new_pool)
    here, workers, taken = run_local(grid_def, todo)
    assert prestart.waiting() == 0
    assert here + workers == len(todo) == len(taken)
    check_rows(taken, todo, expected)
    assert not left_after(before)


def test_started_workers_that_are_not_used_are_killed(tmp_path, monkeypatch):
    """A command that fails after starting its workers (here: an --out it refuses) leaves
    no process; so does discard() of a pool nobody took."""
    import os

    from designer.cli import main
    from designer.sweeps.tables import prestart

    monkeypatch.setattr(os, "cpu_count", lambda: 2)  # the command starts one worker early
    real, started = prestart.start, []

    def start(workers):
        started.append(workers)
        real(workers)

    monkeypatch.setattr(prestart, "start", start)
    before = children()
    assert main(["table", str(GRID_500), "--out", str(tmp_path / "t.txt"),
                 "--workers", "2"]) == 2
    assert started == [1]  # the pool was started, then the --out refused
    assert prestart.waiting() == 0
    assert not left_after(before)
    prestart.start(1)
    prestart.discard()
    assert not left_after(before)
