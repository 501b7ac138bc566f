"""Certifying a gain table between its points (CONTRACT section 7; docs/tables.md).

Every cell of the grid (the box between adjacent breakpoints of each axis; an axis of one
value is a point) is probed: the table's answer (:meth:`GainTable.answer`, the interpolated
gains built on the probe's own aim geometry) is flown by the designer's validation at

- the cell's centre,
- the centre of each of its faces (one axis at an end, the others at their midpoints),
- ``random_probes`` points drawn uniformly in the cell from a generator seeded by ``seed``
  and the cell's index (the same points whatever the order the cells are probed in).

A cell is certified when every probe is answered and passes: tangency error in the band
−0.1 % … +0.5 % and each UAV's flown peak within its limit. Each cell records its probes,
its worst tangency error (the one nearest to, or furthest past, an end of the band), the
range of its tangency errors and its worst peak overload / limit; an uncertified cell its
reason (the first probe that failed), and how much the probes change across it along each
axis (``axis_change``: what :func:`refine_axis` picks the axis to refine by). A cell whose
worst probe is near an end of the band or its g-limit gets ``extra_probes`` more seeded
points. Refinement itself (new breakpoints, their rows designed) is
:mod:`designer.sweeps.tables.refine`.
"""

import itertools
import math

import numpy as np

from designer.flight.validate import BAND
from designer.inputs.grid import row_scenario

#: The schema of the ``certification`` entry of a table's metadata.
CERT_SCHEMA = "designer.certification/1"


def cell_indices(axes):
    """Every cell's index: one breakpoint index per axis (0 for a one-value axis)."""
    ranges = [range(max(len(v) - 1, 1)) for v in axes.values()]
    return list(itertools.product(*ranges))


def cell_bounds(axes, index):
    """{axis: (low, high)} of the cell ``index``."""
    out = {}
    for (k, vals), j in zip(axes.items(), index, strict=True):
        out[k] = (vals[j], vals[j]) if len(vals) == 1 else (vals[j], vals[j + 1])
    return out


def cell_key(index):
    """The metadata key of a cell: its breakpoint indices joined by commas."""
    return ",".join(str(int(j)) for j in index)


def _cell_seed(bounds):
    """Integers that name a cell by its bounds (not its index, which refinement changes):
    the 64-bit patterns of its breakpoints."""
    out = []
    for a, b in bounds.values():
        for x in (a, b):
            out.extend(divmod(int(np.float64(x).view(np.uint64)), 2**32))
    return out


def probe_points(bounds, index=None, *, random_probes, seed, stream=0):
    """The probes of a cell, as {axis: value}: centre, face centres (stream 0 only), then
    ``random_probes`` points drawn from a generator seeded by ``seed``, the cell's bounds and
    ``stream`` (0: the first probes, 1: the extra probes of a cell near a limit), so the same
    cell gets the same points whatever its index or the order cells are probed in. ``index``
    is accepted for old callers and not used."""
    del index
    mid = {k: 0.5 * (a + b) for k, (a, b) in bounds.items()}
    points = []
    if stream == 0:
        points.append(dict(mid))
        for k, (a, b) in bounds.items():
            if a != b:
                points += [{**mid, k: a}, {**mid, k: b}]
    rng = np.random.default_rng([int(seed) % 2**32, int(stream), *_cell_seed(bounds)])
    for _ in range(random_probes):
        points.append({k: float(a + (b - a) * rng.random()) for k, (a, b) in bounds.items()})
    return points


def _margin(err):
    """How far inside the band a tangency error is (negative: outside)."""
    return min(err - BAND[0], BAND[1] - err)


#: A probe's score when it could not be answered or flown (a passing probe scores <= 1).
FAIL_SCORE = 10.0
#: A cell whose worst probe is within this of an end of the band (or whose peak is above
#: NEAR_RATIO of its limit) gets its ``extra_probes`` ("more where the error is large").
NEAR_MARGIN = 0.25 * (BAND[1] - BAND[0]) / 2
NEAR_RATIO = 0.9


def probe_score(err, ratio):
    """How bad a probe is: the larger of |error - band centre| / half the band and peak /
    limit (a probe passes when it is at most 1); :data:`FAIL_SCORE` unanswered."""
    if err is None:
        return FAIL_SCORE
    mid, half = 0.5 * (BAND[0] + BAND[1]), 0.5 * (BAND[1] - BAND[0])
    return max(abs(err - mid) / half, ratio)


def certify_cell(table, grid, index, *, random_probes=4, seed=0, extra_probes=0):
    """The certification record of one cell (module notes)."""
    bounds = cell_bounds(table.axes, index)
    fixed = dict(grid.fixed)
    state = {"worst": None, "lo": math.inf, "hi": -math.inf, "ratio": 0.0, "reason": None,
             "flown": 0, "count": 0}
    scores = []

    def fly(points):
        for q in points:
            scores.append(_probe(table, grid, fixed, bounds, q, state))

    fly(probe_points(bounds, random_probes=random_probes, seed=seed))
    extra = 0
    worst = state["worst"]
    if extra_probes and worst is not None and (_margin(worst) < NEAR_MARGIN
                                               or state["ratio"] > NEAR_RATIO):
        extra = extra_probes
        fly(probe_points(bounds, random_probes=extra_probes, seed=seed, stream=1))
    flown = state["flown"]
    worst = state["worst"]
    return {
        "index": [int(j) for j in index],
        "cell": {k: [float(a), float(b)] for k, (a, b) in bounds.items()},
        "certified": state["reason"] is None,
        "probes": flown,
        "extra_probes": extra,
        "worst_tangency_error": worst,
        "tangency_error_range": None if worst is None else [state["lo"], state["hi"]],
        "worst_overload_ratio": state["ratio"] if flown else None,
        "reason": state["reason"],
        "axis_change": _axis_change(bounds, scores),
    }


def _probe(table, grid, fixed, bounds, q, state):
    """Fly the table's answer at probe ``q``, fold it into ``state``; its score."""
    p = {k: q.get(k, fixed.get(k)) for k in grid.params}
    where = ", ".join(f"{k} = {q[k]:.6g}" for k in q if bounds[k][0] != bounds[k][1])
    try:
        answer = table.answer(row_scenario(grid, p))
    except ValueError as exc:
        state["reason"] = state["reason"] or f"probe at {where or 'the point'}: no answer: {exc}"
        return FAIL_SCORE
    state["flown"] += 1
    val = answer.validation
    if not val.success:
        state["reason"] = state["reason"] or f"probe at {where}: the flight failed: {val.message}"
        return FAIL_SCORE
    err = float(val.tangency_error)
    state["lo"], state["hi"] = min(state["lo"], err), max(state["hi"], err)
    if state["worst"] is None or _margin(err) < _margin(state["worst"]):
        state["worst"] = err
    limits = [u["max_overload_g"] for u in grid_limits(p)]
    ratio = max(pk / lim for pk, lim in zip(val.peak_overload_g, limits, strict=True))
    state["ratio"] = max(state["ratio"], ratio)
    if not val.passed and state["reason"] is None:
        state["reason"] = f"probe at {where}: {val.message}"
    return probe_score(err, ratio)


def _axis_change(bounds, scores):
    """{axis: how much the probe score changes across the cell along it}: the larger of
    |score(face) - score(centre)| over the axis' two face centres (the probes after the
    centre, two per varied axis, in axis order)."""
    out = {}
    centre = scores[0]
    n = 1
    for k, (a, b) in bounds.items():
        if a == b:
            continue
        out[k] = max(abs(scores[n] - centre), abs(scores[n + 1] - centre))
        n += 2
    return out


def refine_axis(record):
    """The axis a failing cell is refined along: the one whose probe score changes most
    across it (the first in grid order on a tie); None when no axis can be split."""
    change = record.get("axis_change") or {}
    best = None
    for k, v in change.items():
        if best is None or v > change[best]:
            best = k
    return best


def grid_limits(p):
    """The UAVs' g-limits of a grid point, as [{"max_overload_g": ...}, ...] for A and B."""
    return [{"max_overload_g": p["max_overload_A_g"]}, {"max_overload_g": p["max_overload_B_g"]}]


def probes_of(bounds, *, random_probes, extra=0):
    """How many probes a cell of ``bounds`` is flown at (answered or not): its centre, two
    per face axis, ``random_probes`` and the ``extra`` it got."""
    return 1 + 2 * sum(1 for a, b in bounds.values() if a != b) + random_probes + extra


def certify(table, grid, *, random_probes=4, seed=0, extra_probes=0, progress=None,
            known=None, pool=None, take=None):
    """The ``certification`` entry of a table's metadata: every cell's record and the
    totals (``certified_cells`` of ``cells``; the worst probe over the certified cells).

    ``known`` maps a cell's bounds (:func:`bounds_key`) to a record already made for the
    same cell of the same rows (refinement keeps the cells it did not split; a resumed build
    those of its probe journal): reused, its index updated; the new records are added to it.

    The cells still to probe go out in groups (:func:`probe_cells`): to ``pool`` when given
    (a :class:`designer.sweeps.tables.build.Workers`: this process and the build's
    workers), else one after another here. Each group's records are passed to ``take``
    (the probe journal) and then to ``progress`` as they come in. A record depends only on
    the table and the cell, so the entry is the same whoever probes which cell."""
    indices = cell_indices(table.axes)
    known = {} if known is None else known
    settings = {"random_probes": random_probes, "seed": seed, "extra_probes": extra_probes}
    todo = [index for index in indices if bounds_key(cell_bounds(table.axes, index))
            not in known]

    def took(records):
        for rec in records:
            known[bounds_key(rec["cell"])] = rec
        if take is not None:
            take(records)
        if progress is not None:
            progress(records)

    if todo:
        groups = _groups(todo, 1 if pool is None else pool.threads)
        if pool is None:
            for items in groups:
                took([certify_cell(table, grid, index, **settings) for index in items])
        else:
            from designer.sweeps.tables.chunks import Job

            const = (grid.digest(), table.rows, table.meta, grid.definition(), settings)
            pool.run(Job(probe_cells, const,
                         here=lambda items: [certify_cell(table, grid, index, **settings)
                                             for index in items]),
                     groups, took)
    cells = []
    for index in indices:
        rec = known[bounds_key(cell_bounds(table.axes, index))]
        cells.append({**rec, "index": [int(j) for j in index]})
    return totals(cells, random_probes=random_probes, seed=seed, extra_probes=extra_probes)


#: Cells per task sent to a worker at most (each ~10-40 probes of ~1-3 ms): enough to pay
#: for sending the table with each task, few enough that the journal and the progress line
#: keep up and the work stays balanced.
CELLS_PER_TASK = 8


def _groups(todo, procs):
    """The cells to probe in groups: one cell a group in one process (the journal after
    each cell), else about four groups per process, at most CELLS_PER_TASK cells each."""
    if procs <= 1:
        size = 1
    else:
        size = min(CELLS_PER_TASK, max(1, -(-len(todo) // (4 * procs))))
    return [todo[k:k + size] for k in range(0, len(todo), size)]


#: A worker's last table: (its key, the GainTable, its grid). A build sends the same table
#: with each of a round's tasks; a worker builds it once a round.
_CACHE = {}


def probe_cells(key, rows, meta, grid_def, settings, items):
    """A worker's task: the records of the cells ``items`` (indices) of the table of
    ``rows`` and ``meta`` (:func:`certify_cell` with ``settings``); ``key`` names the table
    (the grid's digest: the rows follow from it), so a worker builds it once. A Dask
    worker of several threads flies one task at a time (the rows' lock)."""
    from designer.inputs.grid import grid_from_definition
    from designer.sweeps.tables.chunks import _LOCK
    from designer.sweeps.tables.gaintable import GainTable

    with _LOCK:
        cached = _CACHE.get("table")
        if cached is None or cached[0] != key:
            cached = (key, GainTable(rows, meta), grid_from_definition(grid_def))
            _CACHE["table"] = cached
        _, table, grid = cached
        return [certify_cell(table, grid, index, **settings) for index in items]


def bounds_key(bounds):
    """A hashable name of a cell by its bounds."""
    return tuple((k, float(a), float(b)) for k, (a, b) in bounds.items())


def totals(cells, *, random_probes, seed, extra_probes):
    """The certification entry of the cell records ``cells`` (in cell order)."""
    ok = [c for c in cells if c["certified"]]
    worst = None
    for c in ok:
        if worst is None or _margin(c["worst_tangency_error"]) < _margin(worst):
            worst = c["worst_tangency_error"]
    return {
        "schema": CERT_SCHEMA,
        "band": list(BAND),
        "probes_per_cell": ("centre, the centre of each face, and random_probes seeded "
                            "points; extra_probes more where the worst is near a limit"),
        "random_probes": int(random_probes),
        "extra_probes": int(extra_probes),
        "seed": int(seed),
        "refinement": None,
        "cells_total": len(cells),
        "certified_cells": len(ok),
        "probes": sum(c["probes"] for c in cells),
        "worst_tangency_error": worst,
        "worst_overload_ratio": max((c["worst_overload_ratio"] for c in ok), default=None),
        "cells": {cell_key(c["index"]): c for c in cells},
    }


def summary_line(cert):
    """The ``designer table`` summary's last line for a certified build."""
    n, m = cert["certified_cells"], cert["cells_total"]
    if not n:
        return f"certified 0 of {m} cells ({cert['probes']} probes flown)"
    return (f"certified {n} of {m} cells ({cert['probes']} probes flown); worst probe over the "
            f"certified cells: tangency error {100 * cert['worst_tangency_error']:+.3f}%, "
            f"peak overload {cert['worst_overload_ratio']:.3f} of the limit")


def refinement_line(cert):
    """The summary's line before the last: what refinement did (None when nothing)."""
    ref = cert.get("refinement") or {}
    if not ref.get("rounds"):
        return None
    added = ref["breakpoints_added"]
    what = "; ".join(f"{k} + {', '.join(f'{v:g}' for v in vs)}" for k, vs in added.items())
    n = sum(len(v) for v in added.values())
    return (f"refined in {ref['rounds']} round{'s' if ref['rounds'] > 1 else ''}: {n} "
            f"breakpoint{'s' if n > 1 else ''} added ({what}), {ref['rows_added']} rows "
            f"designed (caps: {ref['max_rounds']} rounds, {ref['max_breakpoints']} "
            "breakpoints)")
