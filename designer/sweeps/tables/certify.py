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
reason (the first probe that failed). Adaptive refinement of failing cells is not done by
this version (docs/tables.md, "Certification"): a failing cell is marked uncertified.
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


def probe_points(bounds, index, *, random_probes, seed):
    """The probes of a cell, as {axis: value}: centre, face centres, seeded random points."""
    mid = {k: 0.5 * (a + b) for k, (a, b) in bounds.items()}
    points = [dict(mid)]
    for k, (a, b) in bounds.items():
        if a != b:
            points += [{**mid, k: a}, {**mid, k: b}]
    rng = np.random.default_rng([int(seed), *(int(j) for j in index)])
    for _ in range(random_probes):
        points.append({k: float(a + (b - a) * rng.random()) for k, (a, b) in bounds.items()})
    return points


def _margin(err):
    """How far inside the band a tangency error is (negative: outside)."""
    return min(err - BAND[0], BAND[1] - err)


def certify_cell(table, grid, index, *, random_probes=4, seed=0):
    """The certification record of one cell (module notes)."""
    bounds = cell_bounds(table.axes, index)
    fixed = dict(grid.fixed)
    worst, lo, hi, ratio, reason, flown = None, math.inf, -math.inf, 0.0, None, 0
    for q in probe_points(bounds, index, random_probes=random_probes, seed=seed):
        p = {k: q.get(k, fixed.get(k)) for k in grid.params}
        where = ", ".join(f"{k} = {q[k]:.6g}" for k in q if bounds[k][0] != bounds[k][1])
        try:
            answer = table.answer(row_scenario(grid, p))
        except ValueError as exc:
            reason = reason or f"probe at {where or 'the point'}: no answer: {exc}"
            continue
        flown += 1
        val = answer.validation
        if not val.success:
            reason = reason or f"probe at {where}: the flight failed: {val.message}"
            continue
        err = float(val.tangency_error)
        lo, hi = min(lo, err), max(hi, err)
        if worst is None or _margin(err) < _margin(worst):
            worst = err
        limits = [u["max_overload_g"] for u in grid_limits(p)]
        ratio = max(ratio, *(pk / lim for pk, lim in zip(val.peak_overload_g, limits,
                                                         strict=True)))
        if not val.passed and reason is None:
            reason = f"probe at {where}: {val.message}"
    return {
        "index": [int(j) for j in index],
        "cell": {k: [float(a), float(b)] for k, (a, b) in bounds.items()},
        "certified": reason is None,
        "probes": flown,
        "worst_tangency_error": worst,
        "tangency_error_range": None if worst is None else [lo, hi],
        "worst_overload_ratio": ratio if flown else None,
        "reason": reason,
    }


def grid_limits(p):
    """The UAVs' g-limits of a grid point, as [{"max_overload_g": ...}, ...] for A and B."""
    return [{"max_overload_g": p["max_overload_A_g"]}, {"max_overload_g": p["max_overload_B_g"]}]


def certify(table, grid, *, random_probes=4, seed=0, progress=None):
    """The ``certification`` entry of a table's metadata: every cell's record and the
    totals (``certified_cells`` of ``cells``; the worst probe over the certified cells)."""
    cells = []
    for n, index in enumerate(cell_indices(table.axes)):
        cells.append(certify_cell(table, grid, index, random_probes=random_probes, seed=seed))
        if progress is not None:
            progress(n + 1)
    ok = [c for c in cells if c["certified"]]
    worst = None
    for c in ok:
        if worst is None or _margin(c["worst_tangency_error"]) < _margin(worst):
            worst = c["worst_tangency_error"]
    return {
        "schema": CERT_SCHEMA,
        "band": list(BAND),
        "probes_per_cell": ("centre, the centre of each face, and random_probes seeded "
                            "points"),
        "random_probes": int(random_probes),
        "seed": int(seed),
        "refinement": "none: a failing cell is marked uncertified (docs/tables.md)",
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
