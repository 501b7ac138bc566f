"""A chunk of table rows designed in one process: the work of every table worker.

Rows are designed in chunks of :data:`CHUNK` consecutive indices, aligned to multiples of
CHUNK whatever the backend or resume point; inside a chunk each row starts from the nearest
row solved before it, so every row's bits are the same in every run (:func:`run_chunk`).

This is what a worker process runs, whoever started it: the local pool of
:func:`designer.sweeps.tables.build.run_local` (its initializer :func:`init_worker`, its
task :func:`pool_chunk`), the pool :mod:`~designer.sweeps.tables.prestart` starts before the
command's imports, and Dask (:func:`run_chunks`). It imports neither of those two modules,
so that both can import it.
"""

import atexit
import contextlib
import os
import sys
import threading

import numpy as np

from designer.inputs.grid import grid_from_definition, row_scenario
from designer.solver.program import GainProgram
from designer.sweeps import interrupts
from designer.sweeps.rules import design
from designer.sweeps.tables.rows import error_row, other_columns, row_of

#: Rows per task sent to a worker: consecutive row indices, aligned to multiples of CHUNK
#: whatever the backend or resume point, so that the warm-start chain inside a chunk (and so
#: every row's bits) is the same in every run.
CHUNK = 16

#: Keeps a multi-threaded worker (Dask's) from entering the shared solver twice.
_LOCK = threading.Lock()
#: In a local pool worker: the build's chunk claims, shared with the parent (:func:`claim`).
_CLAIMS = None


class Job:
    """One batch of work for :class:`designer.sweeps.tables.build.Workers`:
    ``fn(*const, items)`` -> a list of results, for each group ``items`` of its ``todo``.

    ``fn`` is a module-level function (a worker imports it by name); ``here`` is what this
    process calls instead (the same computation, on objects it holds already, e.g. the
    table it just built), ``fn`` itself when not given."""

    def __init__(self, fn, const, *, here=None):
        self.fn, self.const = fn, tuple(const)
        self._here = here

    def here(self, items):
        if self._here is not None:
            return self._here(items)
        return self.fn(*self.const, items)


def init_worker(parent_pid=None, claims=None, *, set_up=True):
    """Process-pool initializer: one BLAS thread, one solver built once per process; the
    worker dies with its parent and leaves Ctrl-C to it (:func:`interrupts.worker_setup`).
    ``claims`` are the build's chunk claims (:func:`claim`).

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

    Runs in a worker process (local pool or Dask) or in the building process itself; the
    solver is the process's shared one, and a lock keeps a multi-threaded worker from
    entering it twice (MUMPS is not thread-safe). Each row starts from the nearest row of the
    chunk solved before it (in grid steps, the latest on a tie): its aim correction and, with
    N or b1 free, its IPOPT solution and multipliers (:class:`designer.gains.result.WarmStart`).

    Returns
    -------
    list of dict
        The rows (:func:`~designer.sweeps.tables.rows.row_of`; a row whose design raised is
        :func:`~designer.sweeps.tables.rows.error_row`), in the order of ``items``.
    """
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    grid = grid_from_definition(grid_def)
    shape = tuple(len(v) for _, v in grid.axes)
    solved = []  # (grid position, WarmStart) of the rows designed so far
    out = []
    both = grid.other_side_rows()
    with _LOCK:
        program = GainProgram.shared()
        for index, p in items:
            here = np.unravel_index(index, shape) if shape else ()
            warm = _nearest(solved, here)
            try:
                result = design(row_scenario(grid, p), program=program, phase2=False, warm=warm)
                row = row_of(index, p, result)
                if both:
                    row.update(_other_side(grid, index in both, p, result, program))
            except Exception as exc:  # a row that breaks is kept, with its reason
                interrupts.check()
                row = error_row(index, p, exc)
                if both:
                    row.update(other_columns(None))
                out.append(row)
                continue
            interrupts.check()  # a row designed while an interrupt was pending is not a row
            out.append(row)
            if result.warm is not None:
                solved.append((here, result.warm))
    return out


def _other_side(grid, wanted, p, result, program):
    """The ``other_*`` columns of a row (:meth:`~designer.inputs.grid.Grid.other_side_rows`):
    the design on the tangent the row's own design did not take, when ``wanted``."""
    side = result.allocation.side if result.allocation is not None else None
    if not wanted or side not in ("left", "right"):
        return other_columns(None)
    other = {"left": "right", "right": "left"}[side]
    try:
        alt = design(row_scenario(grid, p, side=other), program=program, phase2=False)
    except Exception:  # noqa: BLE001 - the row keeps its own design; the other stays empty
        return other_columns(None)
    return other_columns(alt)


def design_chunk(grid_def, items):
    """:func:`run_chunk`, looked up when called: the rows task sent to workers by name."""
    return run_chunk(grid_def, items)


def run_chunks(grid_def, chunks):
    """:func:`run_chunk` of each chunk in turn (one Dask task): the rows of all of them."""
    return [row for items in chunks for row in run_chunk(grid_def, items)]


def claim(claims, slot):
    """Claim chunk ``slot`` for this process; False when another has claimed it.

    ``claims`` is a byte array shared by the building process and its pool's workers, a
    byte per chunk. Not atomic: a worker and the parent that test the byte at the same
    instant both design the chunk. That costs the time of a chunk and nothing else: its rows
    depend only on the chunk, and the parent takes each chunk's rows once. Whoever tests
    first finds it free, so every chunk is designed."""
    if claims[slot]:
        return False
    claims[slot] = 1
    return True


def pool_chunk(slot, grid_def, items):
    """A local pool worker's task: chunk ``slot`` unless the parent has claimed it; returns
    (this worker's pid, the rows or None)."""
    return pool_call(slot, run_chunk, grid_def, items)


def pool_call(slot, fn, *args):
    """A local pool worker's task of any kind (rows: :func:`run_chunk`; a table's probes:
    :func:`designer.sweeps.tables.certify.probe_cells`): ``fn(*args)`` unless the parent has
    claimed ``slot``; returns (this worker's pid, the results or None)."""
    out = fn(*args) if claim(_CLAIMS, slot) else None
    return os.getpid(), out


def run_groups(fn, const, groups):
    """One Dask task: ``fn(*const, items)`` of each group in turn, the results joined."""
    return [r for items in groups for r in fn(*const, items)]


def split(items, size=CHUNK):
    """Group (index, point) pairs by ``index // size``: the aligned chunks, in row order."""
    groups = {}
    for item in items:
        groups.setdefault(item[0] // size, []).append(item)
    return [groups[k] for k in sorted(groups)]


def _nearest(solved, here):
    """The WarmStart of the solved row fewest grid steps from ``here`` (latest on a tie)."""
    best, best_d = None, None
    for pos, warm in solved:
        d = sum(abs(int(a) - int(b)) for a, b in zip(pos, here, strict=True))
        if best_d is None or d <= best_d:
            best, best_d = warm, d
    return best
