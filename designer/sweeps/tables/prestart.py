"""Table workers started at the command's first line, before its imports (issue 11).

A spawned worker needs ~0.2 s before its first row (a fresh interpreter importing NumPy and
CasADi and building its solver). Started where :func:`designer.sweeps.tables.build.run_local`
starts it, after the command's own imports and the grid, it joins ~0.18 s after the parent
began designing rows: on the 500-row benchmark table (0.5 s of rows) the worker took 12 of
32 chunks. ``designer table --workers n`` therefore spawns its ``n - 1`` workers first
(:func:`start`, importing nothing heavy), so that their start overlaps the command's;
:func:`~designer.sweeps.tables.build.run_local` then takes this pool (:func:`take`) instead
of starting its own, and the command discards it (:func:`discard`: killed) when the build
does not use it -- an error, an interruption, nothing left to design. This module imports
neither NumPy nor the designer's computation; the workers import
:mod:`~designer.sweeps.tables.chunks` in their initializer (which imports neither this
module nor the build's: no import cycle).
"""

import os

#: Chunks a started pool can share (its claims array is made before the grid is read; a
#: table of more chunks, 1 048 576 rows at 16 a chunk, builds its own pool).
CAPACITY = 1 << 16

_STARTED = []  # [(pool, claims, workers)] while started and not taken


def start(workers):
    """Spawn ``workers`` table workers now (each builds its solver, then waits for chunks)."""
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    discard()
    ctx = mp.get_context("spawn")
    claims = ctx.RawArray("b", CAPACITY)
    old = os.environ.get("OMP_NUM_THREADS")
    os.environ["OMP_NUM_THREADS"] = "1"  # read by the workers' BLAS at import
    try:
        pool = ProcessPoolExecutor(max_workers=workers, initializer=_init,
                                   initargs=(os.getpid(), claims), mp_context=ctx)
        _STARTED.append((pool, claims, workers))
        for _ in range(workers):  # a task each: the pool spawns its processes now
            pool.submit(os.getpid)
    finally:
        if old is None:
            os.environ.pop("OMP_NUM_THREADS", None)
        else:
            os.environ["OMP_NUM_THREADS"] = old


def take(n_chunks):
    """The started pool, if any and ``n_chunks`` fit its claims: (pool, claims, workers),
    now the caller's to shut down; else None (and a started pool is discarded)."""
    if not _STARTED:
        return None
    if n_chunks > CAPACITY:
        discard()
        return None
    return _STARTED.pop()


def waiting():
    """The started pools not taken yet (0 or 1): each is killed by :func:`discard`."""
    return len(_STARTED)


def discard():
    """Kill a started pool that was not taken (nothing to do, an error, an interruption)."""
    while _STARTED:
        kill(_STARTED.pop()[0])


def kill(pool):
    """Stop a process pool at once: pending chunks cancelled, running workers killed."""
    procs = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        try:
            p.kill()
        except (OSError, ValueError, AttributeError):
            pass
    for p in procs:
        try:
            p.join(timeout=5)
        except (OSError, ValueError, AssertionError):
            pass


def _init(parent_pid, claims):
    # Ctrl-C is the parent's and the worker dies with it from here on, before the imports
    # (0.2 s: where an interrupt of the starting command falls)
    from designer.sweeps import interrupts

    interrupts.worker_setup(parent_pid)
    from designer.sweeps.tables.chunks import init_worker

    init_worker(parent_pid, claims, set_up=False)
