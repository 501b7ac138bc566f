"""Building a gain table: every grid point designed, over local processes or Dask.

Rows go to the workers in chunks of :data:`~designer.sweeps.tables.chunks.CHUNK`
consecutive indices (:mod:`~designer.sweeps.tables.chunks`: what a worker does with one);
this module decides who designs which chunk. Locally the calling process designs chunks
too, beside ``workers - 1`` spawned ones (:func:`run_local`); with a Dask scheduler the
chunks go to its workers in a few tasks per thread (:func:`run_dask`).
"""

import os

from designer.files import write_atomic
from designer.inputs.checks import ScenarioError
from designer.sweeps import interrupts
from designer.sweeps.tables import chunks, prestart
from designer.sweeps.tables.chunks import CHUNK, run_chunks
from designer.sweeps.tables.journal import Progress, journal_head, journal_line, read_journal
from designer.sweeps.tables.rows import columns_of

TABLE_SCHEMA = "designer.table/1"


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
    done = _journalled_rows(grid, journal, chunk) if (resume and journal) else {}
    todo = chunks.split([(i, p) for i, p in grid.points() if i not in done], chunk)
    rows = _Rows(done, digest, journal, Progress(grid.n_rows, len(done), progress))
    try:
        if not todo:
            pass
        elif dask_address:
            run_dask(dask_address, grid.definition(), todo, rows.take)
        else:
            _run_here_or_local(workers or os.cpu_count() or 1, grid.definition(), todo,
                               rows.take)
    finally:
        rows.close()
    return [done[i] for i in range(grid.n_rows)]


def _journalled_rows(grid, journal, chunk):
    """The rows of ``journal`` to keep on a resume, by index: whole chunks only.

    A chunk is journalled in one write; one torn by the interruption is redone whole, so that
    its warm-start chain, and with it every row's bits, is that of an uninterrupted run."""
    done = read_journal(journal, grid.digest(), columns=columns_of(grid), n_rows=grid.n_rows)
    for k in {i // chunk for i in done}:
        span = range(k * chunk, min((k + 1) * chunk, grid.n_rows))
        if not all(i in done for i in span):
            for i in span:
                done.pop(i, None)
    return done


class _Rows:
    """Where a build's rows go as chunks finish: the ``done`` mapping (index -> row), the
    journal (restarted with the rows kept: a torn last line is not appended to) and the
    progress line."""

    def __init__(self, done, digest, journal, bar):
        self.done, self.digest, self.bar = done, digest, bar
        self.file = None
        if journal:
            head = journal_head(digest, TABLE_SCHEMA)
            write_atomic(journal, head + "".join(journal_line(digest, done[i])
                                                 for i in sorted(done)))
            self.file = open(journal, "a", encoding="utf-8")  # noqa: SIM115 - see close()

    def take(self, rows):
        """Keep a finished chunk's rows: in ``done``, journalled in one write, counted."""
        for r in rows:
            self.done[r["index"]] = r
        if self.file is not None:
            self.file.write("".join(journal_line(self.digest, r) for r in rows))
            self.file.flush()
        self.bar.update(len(rows))

    def close(self):
        self.bar.close()
        if self.file is not None:
            self.file.close()


def _run_here_or_local(n, grid_def, todo, take):
    """``n`` processes: this one alone when 1 (or a single chunk to do), else
    :func:`run_local`."""
    if n <= 1 or len(todo) == 1:
        for items in todo:
            take(chunks.run_chunk(grid_def, items))
    else:
        run_local(n, grid_def, todo, take)


def run_local(n, grid_def, todo, take):
    """Design the chunks ``todo`` over this process and ``n - 1`` fresh worker processes
    ("spawn": no solver or BLAS state copied by fork).

    Every chunk is queued for the pool, whose workers take them from the front; meanwhile this
    process, which has everything imported and built already, designs chunks from the back,
    collecting the workers' rows between two of its chunks. Each chunk is claimed in a byte
    array shared with the workers (:func:`~designer.sweeps.tables.chunks.claim`): a worker
    skips a chunk the parent has claimed, and the parent passes over the chunks the workers
    hold and waits for them at the end. Once every chunk's rows are in, the chunks still
    queued (claimed: the workers would skip them) are cancelled; workers still starting (a
    table done before they were up) are killed, having nothing left to do. An interrupt (or a
    lost worker) kills the workers at once, without draining the queue.

    OMP_NUM_THREADS=1 is in the environment the workers start with, so their BLAS reads it
    at import; the initializer then builds each worker's solver once. The pool is the one the
    command started at its first line when there is one (:func:`prestart.take`).

    Parameters
    ----------
    n : int
        Processes designing chunks, this one included (>= 2).
    grid_def : dict
        The grid's definition (:meth:`Grid.definition`), sent to the workers.
    todo : list
        The chunks, each a list of (index, point) (:func:`~designer.sweeps.tables.chunks.split`).
    take : callable
        Called with each chunk's rows once, as they come in (in no fixed order).

    Returns
    -------
    (int, int)
        The chunks designed in this process, and by the workers.
    """
    old = os.environ.get("OMP_NUM_THREADS")
    os.environ["OMP_NUM_THREADS"] = "1"
    build = _LocalBuild(grid_def, todo, take)
    try:
        build.start(min(n - 1, len(todo) - 1))  # the parent does a chunk at least
        build.design_from_the_back()
        build.finish()
    except BaseException:
        build.kill()
        raise
    finally:
        if old is None:
            os.environ.pop("OMP_NUM_THREADS", None)
        else:
            os.environ["OMP_NUM_THREADS"] = old
    return build.count["here"], build.count["workers"]


class _LocalBuild:
    """The state of one :func:`run_local`: the pool, the claims it shares with it, which
    chunks' rows are in, and who designed them."""

    def __init__(self, grid_def, todo, take):
        self.grid_def, self.todo, self.take = grid_def, todo, take
        self.pool = None
        self.claims = None
        self.spawned = 0
        self.futures = []
        self.slots = {}  # future -> its chunk's slot
        self.taken = bytearray(len(todo))  # the chunks whose rows are in
        self.count = {"here": 0, "workers": 0}
        self.answered = set()  # pids of the workers that have answered (started, solver built)
        self.finished = None  # the workers' futures as they finish

    def start(self, spawned):
        """Take the started pool or spawn ``spawned`` workers, and queue every chunk."""
        import multiprocessing as mp
        import queue
        from concurrent.futures import ProcessPoolExecutor

        started = prestart.take(len(self.todo))  # workers the command started at its first line
        if started is not None:
            self.pool, self.claims, self.spawned = started
        else:
            ctx = mp.get_context("spawn")
            self.claims = ctx.RawArray("b", len(self.todo))
            self.spawned = spawned
            self.pool = ProcessPoolExecutor(max_workers=spawned, initializer=chunks.init_worker,
                                            initargs=(os.getpid(), self.claims), mp_context=ctx)
        self.finished = queue.SimpleQueue()
        self.futures = [self.pool.submit(chunks.pool_chunk, slot, self.grid_def, items)
                        for slot, items in enumerate(self.todo)]
        self.slots = {f: slot for slot, f in enumerate(self.futures)}
        for f in self.futures:
            f.add_done_callback(self.finished.put)

    def collect(self, future):
        """A worker's answer: its rows kept unless the chunk's are in already."""
        pid, rows = future.result()
        self.answered.add(pid)
        slot = self.slots[future]
        if rows is not None and not self.taken[slot]:
            self.taken[slot] = 1
            self.count["workers"] += 1
            self.take(rows)

    def design_from_the_back(self):
        """This process's part: the last chunk first, down to where it meets the workers,
        the workers' rows collected before each chunk it claims."""
        import queue

        for slot in range(len(self.todo) - 1, -1, -1):
            while True:  # the workers' rows so far
                try:
                    f = self.finished.get_nowait()
                except queue.Empty:
                    break
                self.collect(f)
            if chunks.claim(self.claims, slot):  # (a worker's rows for it come later if at all)
                rows = chunks.run_chunk(self.grid_def, self.todo[slot])
                self.taken[slot] = 1
                self.count["here"] += 1
                self.take(rows)

    def finish(self):
        """Wait for the chunks the workers hold, then end the pool: killed when some worker
        never answered (still starting), else shut down (the chunks still queued are claimed:
        skipped at once by the workers)."""
        from concurrent.futures import as_completed

        for f in as_completed([self.futures[s] for s in range(len(self.todo))
                               if not self.taken[s]]):
            self.collect(f)
        if len(self.answered) < self.spawned:
            with interrupts.deferred():
                prestart.kill(self.pool)
        else:
            self.pool.shutdown(wait=True, cancel_futures=True)

    def kill(self):
        """Interrupted (or a worker lost): the workers killed at once, if started."""
        if self.pool is not None:
            with interrupts.deferred():
                prestart.kill(self.pool)


#: Dask tasks per worker thread: consecutive chunks go to a worker in one task (each chunk
#: keeps its own warm-start chain: the same rows), so that the ~9 ms a task costs in Dask's
#: scheduling (measured on 16-row chunks of ~25 ms) is paid a few times per worker, not per
#: chunk; a few tasks per thread keep the load balanced, and a task holds at most
#: DASK_MOST_CHUNKS chunks (~0.2 s of rows), so that progress and the journal keep up and
#: an interruption loses little. Measured on grid_500 (LocalCluster, 2 cores): 1 worker
#: 354-376 -> 497-525 rows/s, 2 workers 625-717 -> 684-789 rows/s.
DASK_TASKS_PER_THREAD = 4
DASK_MOST_CHUNKS = 8


def run_dask(address, grid_def, todo, take):
    """Design the chunks ``todo`` on the Dask scheduler at ``address``; ``take`` is called
    with the rows of each task as it finishes (:func:`run_local`'s arguments otherwise).

    Only a client connects: nothing here listens on a port of this machine.

    Raises
    ------
    ScenarioError
        distributed not installed, or no scheduler reachable at ``address`` (10 s).
    """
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


def local_cluster(n_workers, *, dashboard_address=None):
    """A Dask ``LocalCluster`` on this machine for ``--dask`` (benchmarks, tests, a first try):
    ``n_workers`` single-threaded worker processes, every port chosen free by the system.

    The scheduler listens on 127.0.0.1, port 0 (any free one), and serves no dashboard
    unless ``dashboard_address`` asks for one. (distributed's own default, even with
    ``dashboard_address=None``, is an HTTP server on port 8787: taken by another dashboard on
    the machine, it warns and moves, and under warnings-as-errors the cluster fails to
    start.) Close it (a context manager) to stop its processes.

    Parameters
    ----------
    n_workers : int
    dashboard_address : str, optional
        ``[HOST]:PORT`` of a dashboard wanted (e.g. ``":8787"``; needs bokeh).
    """
    from distributed import LocalCluster

    dashboard = dashboard_address is not None
    return LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                        host="127.0.0.1", scheduler_port=0,
                        dashboard_address=dashboard_address if dashboard else "127.0.0.1:0",
                        scheduler_kwargs={"dashboard": dashboard})
