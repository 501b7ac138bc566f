"""Building a gain table: every grid point designed, over local processes or Dask.

Rows go to the workers in chunks of :data:`CHUNK` consecutive indices, aligned to multiples
of CHUNK whatever the backend or resume point; inside a chunk each row starts from the
nearest row solved before it, so every row's bits are the same in every run. Locally the
calling process designs chunks too, beside ``workers - 1`` spawned ones (:func:`_run_local`).
"""

import atexit
import contextlib
import os
import sys

import numpy as np

from designer.files import write_atomic
from designer.inputs.checks import ScenarioError
from designer.inputs.grid import grid_from_definition, row_scenario
from designer.solver.program import GainProgram
from designer.sweeps import interrupts
from designer.sweeps.rules import design
from designer.sweeps.tables import prestart
from designer.sweeps.tables.journal import Progress, journal_head, journal_line, read_journal
from designer.sweeps.tables.rows import columns_of, error_row, row_of

TABLE_SCHEMA = "designer.table/1"
#: Rows per task sent to a worker: consecutive row indices, aligned to multiples of CHUNK
#: whatever the backend or resume point, so that the warm-start chain inside a chunk (and so
#: every row's bits) is the same in every run.
CHUNK = 16


_LOCK = None
#: In a local pool worker: the build's chunk claims, shared with the parent (see _run_local).
_CLAIMS = None


def _init_worker(parent_pid=None, claims=None, *, set_up=True):
    """Process-pool initializer: one BLAS thread, one solver built once per process; the
    worker dies with its parent and leaves Ctrl-C to it (:func:`interrupts.worker_setup`).
    ``claims`` are the build's chunk claims (:func:`_run_local`).

    A worker leaves as a forked one does, by ``os._exit`` once multiprocessing's own exit
    has run (:func:`_leave`), not through the interpreter's teardown of NumPy and CasADi:
    30-40 ms that the parent waited for at the end of every build (grid_500). It writes
    nothing but its results, all sent before it exits; no one reads its exit code."""
    global _CLAIMS
    if parent_pid is not None:
        if set_up:  # (done already by a worker the command started: prestart._init)
            interrupts.worker_setup(parent_pid)
        atexit.register(_leave)
    os.environ["OMP_NUM_THREADS"] = "1"
    _CLAIMS = claims
    GainProgram.shared()


def _leave():
    """A pool worker's exit handler (atexit: multiprocessing's exit has run by then, and the
    handlers registered before this one are skipped): flush the streams and leave at once."""
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    os._exit(0)


def run_chunk(grid_def, items):
    """Design the rows ``items`` = [(index, point), ...]; never raises for a row.

    Runs in a worker process (local pool or Dask); the solver is the process's shared one,
    and a lock keeps a multi-threaded worker from entering it twice (MUMPS is not
    thread-safe). Each row starts from the nearest row of the chunk solved before it (in
    grid steps, the latest on a tie): its aim correction and, with N or b1 free, its IPOPT
    solution and multipliers (:class:`designer.gains.result.WarmStart`).
    """
    global _LOCK
    import threading

    os.environ.setdefault("OMP_NUM_THREADS", "1")
    if _LOCK is None:
        _LOCK = threading.Lock()
    grid = grid_from_definition(grid_def)
    shape = tuple(len(v) for _, v in grid.axes)
    solved = []  # (grid position, WarmStart) of the rows designed so far
    out = []
    with _LOCK:
        program = GainProgram.shared()
        for index, p in items:
            here = np.unravel_index(index, shape) if shape else ()
            warm = _nearest(solved, here)
            try:
                result = design(row_scenario(grid, p), program=program, phase2=False, warm=warm)
                row = row_of(index, p, result)
            except Exception as exc:  # a row that breaks is kept, with its reason
                interrupts.check()
                out.append(error_row(index, p, exc))
                continue
            interrupts.check()  # a row designed while an interrupt was pending is not a row
            out.append(row)
            if result.warm is not None:
                solved.append((here, result.warm))
    return out


def _claim(claims, slot):
    """Claim chunk ``slot`` for this process; False when another has claimed it.

    Not atomic: a worker and the parent that test the byte at the same instant both design
    the chunk. That costs the time of a chunk and nothing else: its rows depend only on the
    chunk, and the parent takes each chunk's rows once. Whoever tests first finds it free, so
    every chunk is designed."""
    if claims[slot]:
        return False
    claims[slot] = 1
    return True


def _pool_chunk(slot, grid_def, items):
    """A local pool worker's task: chunk ``slot`` unless the parent has claimed it; returns
    (this worker's pid, the rows or None)."""
    rows = run_chunk(grid_def, items) if _claim(_CLAIMS, slot) else None
    return os.getpid(), rows


def _nearest(solved, here):
    """The WarmStart of the solved row fewest grid steps from ``here`` (latest on a tie)."""
    best, best_d = None, None
    for pos, warm in solved:
        d = sum(abs(int(a) - int(b)) for a, b in zip(pos, here, strict=True))
        if best_d is None or d <= best_d:
            best, best_d = warm, d
    return best


def _chunks(items, size):
    """Group (index, point) pairs by ``index // size`` (aligned chunks, in row order)."""
    groups = {}
    for item in items:
        groups.setdefault(item[0] // size, []).append(item)
    return [groups[k] for k in sorted(groups)]


def build_table(grid, *, workers=None, dask_address=None, journal=None, resume=False,
                progress=False, chunk=CHUNK):
    """Design every row of ``grid``; returns the rows in row order.

    Parameters
    ----------
    grid : Grid
    workers : int, optional
        Processes that design rows (default: all cores): this one and ``workers - 1``
        spawned worker processes; 1 (or a single chunk to do) runs in this process only.
    dask_address : str, optional
        Send the rows to this Dask distributed scheduler instead.
    journal : str, optional
        Append each finished row here (JSON lines) so that ``resume`` can continue.
    resume : bool
        Skip the rows already in ``journal``.
    progress : bool
        Show a progress line on stderr.
    """
    digest = grid.digest()
    done = (read_journal(journal, digest, columns=columns_of(grid), n_rows=grid.n_rows)
            if (resume and journal) else {})
    # a chunk is journalled in one write; one torn by the interruption is redone whole, so
    # that its warm-start chain, and with it every row's bits, is that of an uninterrupted run
    for k in {i // chunk for i in done}:
        span = range(k * chunk, min((k + 1) * chunk, grid.n_rows))
        if not all(i in done for i in span):
            for i in span:
                done.pop(i, None)
    points = [(i, p) for i, p in grid.points() if i not in done]
    todo = list(_chunks(points, chunk))
    jf = None
    if journal:
        # (re)start the journal with the rows kept: a torn last line is not appended to
        head = journal_head(digest, TABLE_SCHEMA)
        write_atomic(journal, head + "".join(journal_line(digest, done[i]) for i in sorted(done)))
        jf = open(journal, "a", encoding="utf-8")  # noqa: SIM115 - closed below
    bar = Progress(grid.n_rows, len(done), progress)
    grid_def = grid.definition()

    def take(rows):
        for r in rows:
            done[r["index"]] = r
        if jf is not None:
            jf.write("".join(journal_line(digest, r) for r in rows))
            jf.flush()
        bar.update(len(rows))

    try:
        if not todo:
            pass
        elif dask_address:
            _run_dask(dask_address, grid_def, todo, take)
        else:
            n = workers or os.cpu_count() or 1
            if n <= 1 or len(todo) == 1:
                for items in todo:
                    take(run_chunk(grid_def, items))
            else:
                _run_local(n, grid_def, todo, take)
    finally:
        bar.close()
        if jf is not None:
            jf.close()
    return [done[i] for i in range(grid.n_rows)]


def _run_local(n, grid_def, todo, take):
    """Rows over this process and ``n - 1`` fresh worker processes ("spawn": no solver or BLAS
    state copied by fork); returns (chunks designed here, chunks designed by the workers).

    Every chunk is queued for the pool, whose workers take them from the front; meanwhile this
    process, which has everything imported and built already, designs chunks from the back,
    collecting the workers' rows between two of its chunks. Each chunk is claimed in a byte
    array shared with the workers (:func:`_claim`): a worker skips a chunk the parent has
    claimed, and the parent passes over the chunks the workers hold and waits for them at the
    end. Once every chunk's rows are in, the chunks still queued (claimed: the workers would
    skip them) are cancelled; workers still starting (a table done before they were up) are
    killed, having nothing left to do.

    OMP_NUM_THREADS=1 is in the environment the workers start with, so their BLAS reads it
    at import; the initializer then builds each worker's solver once.
    """
    import multiprocessing as mp
    import queue
    from concurrent.futures import ProcessPoolExecutor, as_completed

    ctx = mp.get_context("spawn")
    claims = None
    old = os.environ.get("OMP_NUM_THREADS")
    os.environ["OMP_NUM_THREADS"] = "1"
    pool = None
    taken = bytearray(len(todo))  # the chunks whose rows are in
    count = {"here": 0, "workers": 0}
    answered = set()  # pids of the workers that have answered (started, solver built)
    finished = queue.SimpleQueue()

    def collect(f):
        pid, rows = f.result()
        answered.add(pid)
        slot = slots[f]
        if rows is not None and not taken[slot]:
            taken[slot] = 1
            count["workers"] += 1
            take(rows)

    spawned = min(n - 1, len(todo) - 1)  # the parent does a chunk at least: no idle worker
    try:
        started = prestart.take(len(todo))  # workers the command started at its first line
        if started is not None:
            pool, claims, spawned = started
        else:
            claims = ctx.RawArray("b", len(todo))
            pool = ProcessPoolExecutor(max_workers=spawned, initializer=_init_worker,
                                       initargs=(os.getpid(), claims), mp_context=ctx)
        futs = [pool.submit(_pool_chunk, slot, grid_def, items)
                for slot, items in enumerate(todo)]
        slots = {f: slot for slot, f in enumerate(futs)}
        for f in futs:
            f.add_done_callback(finished.put)
        for slot in range(len(todo) - 1, -1, -1):
            while True:  # the workers' rows so far
                try:
                    f = finished.get_nowait()
                except queue.Empty:
                    break
                collect(f)
            if _claim(claims, slot):  # (a worker's rows for it come later if at all)
                rows = run_chunk(grid_def, todo[slot])
                taken[slot] = 1
                count["here"] += 1
                take(rows)
        for f in as_completed([futs[s] for s in range(len(todo)) if not taken[s]]):
            collect(f)
        if len(answered) < spawned:
            with interrupts.deferred():
                prestart.kill(pool)
        else:  # the chunks still queued are claimed: skipped at once by the workers
            pool.shutdown(wait=True, cancel_futures=True)
    except BaseException:
        # interrupted (or a worker lost): no draining of the queue, the workers are killed
        if pool is not None:
            with interrupts.deferred():
                prestart.kill(pool)
        raise
    finally:
        if old is None:
            os.environ.pop("OMP_NUM_THREADS", None)
        else:
            os.environ["OMP_NUM_THREADS"] = old
    return count["here"], count["workers"]


#: Dask tasks per worker thread: consecutive chunks go to a worker in one task (each chunk
#: keeps its own warm-start chain: the same rows), so that the ~9 ms a task costs in Dask's
#: scheduling (measured on 16-row chunks of ~25 ms) is paid a few times per worker, not per
#: chunk; a few tasks per thread keep the load balanced, and a task holds at most
#: DASK_MOST_CHUNKS chunks (~0.2 s of rows), so that progress and the journal keep up and
#: an interruption loses little. Measured on grid_500 (LocalCluster, 2 cores): 1 worker
#: 354-376 -> 497-525 rows/s, 2 workers 625-717 -> 684-789 rows/s.
DASK_TASKS_PER_THREAD = 4
DASK_MOST_CHUNKS = 8


def run_chunks(grid_def, chunks):
    """:func:`run_chunk` of each chunk in turn (one Dask task): the rows of all of them."""
    return [row for items in chunks for row in run_chunk(grid_def, items)]


def _run_dask(address, grid_def, todo, take):
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise ScenarioError("--dask: needs the optional extra: pip install '.[dask]'") from None
    try:
        client = Client(address, timeout="10s")
    except OSError as exc:
        raise ScenarioError(f"--dask: cannot reach the scheduler at {address} ({exc})") from None
    try:
        threads = max(sum(client.nthreads().values()), 1)
        per = min(DASK_MOST_CHUNKS,
                  max(1, -(-len(todo) // (DASK_TASKS_PER_THREAD * threads))))
        futs = [client.submit(run_chunks, grid_def, todo[k:k + per], pure=False)
                for k in range(0, len(todo), per)]
        for f in as_completed(futs):
            take(f.result())
    finally:
        client.close()
