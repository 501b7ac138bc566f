"""Building a gain table: every grid point designed, over local processes or Dask.

Rows go to the workers in chunks of :data:`~designer.sweeps.tables.chunks.CHUNK`
consecutive indices (:mod:`~designer.sweeps.tables.chunks`: what a worker does with one);
this module decides who designs which chunk. Locally the calling process designs chunks
too, beside ``workers - 1`` spawned ones; with a Dask scheduler the chunks go to its
workers in a few tasks per thread. :class:`Workers` holds those processes (or the Dask
client) for a whole build: the first rows, and with ``--certify`` each round's probes
(:mod:`~designer.sweeps.tables.certify`) and every refinement slab, are batches
(:class:`Job`) on the same workers.
"""

import os

from designer.files import write_atomic
from designer.inputs.checks import ScenarioError
from designer.sweeps import interrupts
from designer.sweeps.tables import chunks, prestart
from designer.sweeps.tables.chunks import CHUNK, Job
from designer.sweeps.tables.journal import Progress, journal_head, journal_line, read_journal
from designer.sweeps.tables.rows import columns_of

TABLE_SCHEMA = "designer.table/1"


class Workers:
    """The processes of one build, started once and kept for all its batches: the first
    rows, each round's probes and every refinement slab (a context manager; closing it
    ends them).

    Locally: this process and up to ``n - 1`` spawned ones (the pool the command started at
    its first line when there is one, :mod:`~designer.sweeps.tables.prestart`), started at
    the first batch of more than one group; with ``dask_address``, one Dask client,
    connected at the first batch. A batch of one group, or ``n`` = 1, runs here only.
    """

    def __init__(self, n=None, dask_address=None):
        self.n = n if n is not None else (os.cpu_count() or 1)
        self.dask_address = dask_address
        self.client = None
        self.pool = None  # the local pool and its chunk claims, once started
        self.claims = None
        self.spawned = 0
        self.base = 0  # the first claim slot of the next batch
        self.answered = set()  # pids of the workers that have answered
        self.futures = []  # the pool's futures of past batches (cancelled or done)
        self.count = {"here": 0, "workers": 0}

    @property
    def threads(self):
        """Processes (or Dask threads) that share a batch."""
        if self.dask_address:
            if self.client is None:
                self._connect()
            return max(sum(self.client.nthreads().values()), 1)
        return max(self.n, 1)

    def run(self, job, todo, take):
        """Run ``job`` on each group of ``todo``; ``take`` is called with each group's
        results once, as they come in (in no fixed order)."""
        if not todo:
            return
        if self.dask_address:
            self._run_dask(job, todo, take)
        elif self.n <= 1 or len(todo) == 1:
            for items in todo:
                take(job.here(items))
                self.count["here"] += 1
        else:
            self._run_local(job, todo, take)

    # -- local -------------------------------------------------------------------------

    def _ensure_pool(self, n_groups):
        """The pool, started (or taken from prestart) with claims for ``n_groups`` groups
        from :attr:`base` on; restarts the claims (or the pool) when they run out."""
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor, wait

        if self.pool is not None and self.base + n_groups > len(self.claims):
            # claims run out: the past batches' tasks all end (each skips at once, its slot
            # claimed), then the claims start again from 0
            wait(self.futures)
            self.futures = []
            if n_groups > len(self.claims):
                self._end_pool()
            else:
                self.claims[:] = bytes(len(self.claims))
                self.base = 0
        if self.pool is not None:
            return
        self.base = 0
        started = prestart.take(n_groups)
        if started is not None:
            self.pool, self.claims, self.spawned = started
            return
        old = os.environ.get("OMP_NUM_THREADS")
        os.environ["OMP_NUM_THREADS"] = "1"  # read by the workers' BLAS at import
        try:
            ctx = mp.get_context("spawn")
            self.claims = ctx.RawArray("b", max(prestart.CAPACITY, n_groups))
            self.spawned = self.n - 1
            self.pool = ProcessPoolExecutor(max_workers=self.spawned,
                                            initializer=chunks.init_worker,
                                            initargs=(os.getpid(), self.claims),
                                            mp_context=ctx)
        finally:
            if old is None:
                os.environ.pop("OMP_NUM_THREADS", None)
            else:
                os.environ["OMP_NUM_THREADS"] = old

    def _run_local(self, job, todo, take):
        self._ensure_pool(len(todo))
        batch = _LocalBatch(self, job, todo, take, self.base)
        self.base += len(todo)
        try:
            batch.start()
            batch.work_from_the_back()
            batch.finish()
        except BaseException:
            self.kill()
            raise

    def _end_pool(self):
        """Shut the pool down: killed when some worker never answered (still starting),
        else shut down (the tasks still queued are claimed: skipped at once)."""
        pool, self.pool, self.claims = self.pool, None, None
        if pool is None:
            return
        if len(self.answered) < self.spawned:
            with interrupts.deferred():
                prestart.kill(pool)
        else:
            pool.shutdown(wait=True, cancel_futures=True)
        self.answered, self.futures = set(), []

    def kill(self):
        """Interrupted (or a worker lost): the workers killed at once, if started."""
        pool, self.pool, self.claims = self.pool, None, None
        if pool is not None:
            with interrupts.deferred():
                prestart.kill(pool)
        self._close_client()

    # -- Dask --------------------------------------------------------------------------

    def _connect(self):
        try:
            from distributed import Client
        except ImportError:
            raise ScenarioError(
                "--dask: needs the optional extra: pip install '.[dask]'") from None
        try:
            self.client = Client(self.dask_address, timeout="10s")
        except OSError as exc:
            raise ScenarioError(f"--dask: cannot reach the scheduler at {self.dask_address} "
                                f"({exc})") from None

    def _run_dask(self, job, todo, take):
        from distributed import as_completed

        threads = self.threads
        per = min(DASK_MOST_CHUNKS, max(1, -(-len(todo) // (DASK_TASKS_PER_THREAD * threads))))
        const = self.client.scatter([job.const], broadcast=True)[0]
        futs = [self.client.submit(chunks.run_groups, job.fn, const, todo[k:k + per],
                                   pure=False)
                for k in range(0, len(todo), per)]
        for f in as_completed(futs):
            take(f.result())
            self.count["workers"] += 1

    def _close_client(self):
        client, self.client = self.client, None
        if client is not None:
            client.close()

    # -- the session -------------------------------------------------------------------

    def close(self):
        try:
            self._end_pool()
        finally:
            self._close_client()

    def __enter__(self):
        return self

    def __exit__(self, kind, exc, tb):
        if kind is not None:
            self.kill()
        else:
            self.close()


def build_table(grid, *, workers=None, dask_address=None, journal=None, resume=False,
                progress=False, chunk=CHUNK, pool=None):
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
    pool : Workers, optional
        The build's processes, kept for its other batches (``workers`` and
        ``dask_address`` are then not used); default: started for this table and ended.
    """
    digest = grid.digest()
    done = _journalled_rows(grid, journal, chunk) if (resume and journal) else {}
    todo = chunks.split([(i, p) for i, p in grid.points() if i not in done], chunk)
    rows = _Rows(done, digest, journal, Progress(grid.n_rows, len(done), progress))
    try:
        if todo:
            if pool is None:
                with Workers(workers, dask_address) as own:
                    own.run(_rows_job(grid.definition()), todo, rows.take)
            else:
                pool.run(_rows_job(grid.definition()), todo, rows.take)
    finally:
        rows.close()
    return [done[i] for i in range(grid.n_rows)]


def _rows_job(grid_def):
    """The :class:`Job` of designing rows: :func:`chunks.run_chunk` (here: looked up when
    called)."""
    return Job(chunks.design_chunk, (grid_def,),
               here=lambda items: chunks.run_chunk(grid_def, items))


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


def run_local(n, grid_def, todo, take):
    """Design the chunks ``todo`` over this process and ``n - 1`` fresh worker processes
    ("spawn": no solver or BLAS state copied by fork), then end them (a build keeps one
    :class:`Workers` for all its batches instead).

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
    with Workers(max(n, 2)) as pool:
        pool._run_local(_rows_job(grid_def), todo, take)
    return pool.count["here"], pool.count["workers"]


class _LocalBatch:
    """One batch of :class:`Workers` on its local pool: which groups' results are in, and
    who made them. Its claims are the pool's slots ``base`` .. ``base + len(todo) - 1``."""

    def __init__(self, owner, job, todo, take, base):
        self.owner, self.job, self.todo, self.take, self.base = owner, job, todo, take, base
        self.futures = []
        self.slots = {}  # future -> its group's slot in the batch
        self.taken = bytearray(len(todo))  # the groups whose results are in
        self.finished = None  # the workers' futures as they finish

    def start(self):
        """Queue every group for the pool."""
        import queue

        pool = self.owner.pool
        self.finished = queue.SimpleQueue()
        self.futures = [pool.submit(chunks.pool_call, self.base + slot, self.job.fn,
                                    *self.job.const, items)
                        for slot, items in enumerate(self.todo)]
        self.slots = {f: slot for slot, f in enumerate(self.futures)}
        for f in self.futures:
            f.add_done_callback(self.finished.put)

    def collect(self, future):
        """A worker's answer: its results kept unless the group's are in already."""
        if future.cancelled():
            return
        pid, out = future.result()
        self.owner.answered.add(pid)
        slot = self.slots[future]
        if out is not None and not self.taken[slot]:
            self.taken[slot] = 1
            self.owner.count["workers"] += 1
            self.take(out)

    def work_from_the_back(self):
        """This process's part: the last group first, down to where it meets the workers,
        the workers' results collected before each group it claims."""
        import queue

        for slot in range(len(self.todo) - 1, -1, -1):
            while True:  # the workers' results so far
                try:
                    f = self.finished.get_nowait()
                except queue.Empty:
                    break
                self.collect(f)
            if chunks.claim(self.owner.claims, self.base + slot):
                out = self.job.here(self.todo[slot])
                self.taken[slot] = 1
                self.owner.count["here"] += 1
                self.take(out)

    def finish(self):
        """Wait for the groups the workers hold; the tasks still queued (their slots
        claimed) are cancelled, or skipped at once by the workers."""
        from concurrent.futures import as_completed

        for f in as_completed([self.futures[s] for s in range(len(self.todo))
                               if not self.taken[s]]):
            self.collect(f)
        for f in self.futures:
            f.cancel()
        self.owner.futures = [f for f in self.owner.futures + self.futures if not f.done()]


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
    A build keeps one client for all its batches instead (:class:`Workers`).

    Only a client connects: nothing here listens on a port of this machine.

    Raises
    ------
    ScenarioError
        distributed not installed, or no scheduler reachable at ``address`` (10 s).
    """
    with Workers(dask_address=address) as pool:
        pool.run(_rows_job(grid_def), todo, take)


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
