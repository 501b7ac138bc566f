"""Certifying a table at build, refining the cells that fail (``designer table --certify``;
CONTRACT section 7; docs/tables.md, "Certification").

A round: every cell of the current grid is probed (:func:`~designer.sweeps.tables.certify
.certify`; a cell not split since the last round keeps its record: same corner rows, same
seeded probes). Each failing cell that some probe could fly proposes a new breakpoint: the
midpoint of its interval on the axis along which its probes change most
(:func:`~designer.sweeps.tables.certify.refine_axis`); the proposals of the worst cells
first (highest probe score, then cell order), at most ``max_breakpoints`` over all rounds
and ``max_rounds`` rounds. A breakpoint on a tensor grid adds a whole slab of rows: the grid
points whose coordinate on that axis is the new value. The slabs of a round are disjoint:
the slab of a new value on axis k holds the points whose first new coordinate (in axis
order) is on axis k, i.e. the axes before k at their old values, the axes after k at their
old and new ones.

Each slab is a grid of its own (the axis at one value) designed by :func:`~designer.sweeps
.tables.build.build_table` exactly like the first rows: chunks aligned in the slab, over
``--workers`` or ``--dask``, journalled in ``OUT.partial.<slab digest>.jsonl`` and resumed
from it with ``--resume``. A row's bits depend only on its slab and chunk, the probes only on
the rows and the seed, so the rounds and the table written are the same whatever the split
and whether the build was interrupted.

The probes go to the same workers (:class:`~designer.sweeps.tables.build.Workers`: one pool
or Dask client for the whole build), in groups of cells; each group's records are journalled
in ``OUT.partial.probes.jsonl`` as they come in, under a head naming the grid file's digest
and every certify setting, so that a resumed build flies only the cells it lacks (a record
depends only on the rows and the seeded probes: the cell's bounds name it).
"""

import dataclasses
import sys

from designer.inputs.grid import both_sides_offsets
from designer.sweeps.tables.certify import (
    FAIL_SCORE,
    bounds_key,
    cell_bounds,
    cell_indices,
    certify,
    probe_score,
    probes_of,
    refine_axis,
)
from designer.sweeps.tables.journal import ProbeJournal, Progress, probe_journal_path
from designer.sweeps.tables.rows import columns_of, other_columns


def slab_journal(out_journal, slab):
    """Where the rows of refinement slab ``slab`` are journalled, beside the first rows'
    journal ``OUT.partial.jsonl``."""
    stem = out_journal[:-len(".jsonl")] if out_journal.endswith(".jsonl") else out_journal
    return f"{stem}.{slab.digest()}.jsonl"


def build_certified(grid, *, build, settings, journal=None, progress=False, pool=None,
                    resume=False):
    """The rows of ``grid`` designed, certified and refined (module notes).

    Parameters
    ----------
    grid : Grid
    build : callable
        ``build(grid, journal)`` -> the rows of ``grid`` in row order (build_table with the
        command's workers, Dask, resume and progress).
    settings : dict
        random_probes, extra_probes, seed, max_rounds, max_breakpoints (the grid's
        [certify] table, :data:`designer.inputs.grid.CERTIFY_DEFAULTS`).
    journal : str, optional
        The first rows' journal; the slabs' are beside it (:func:`slab_journal`), and the
        probes' (:func:`~designer.sweeps.tables.journal.probe_journal_path`).
    progress : bool
        A progress line for each round's probes.
    pool : Workers, optional
        The build's processes (:class:`designer.sweeps.tables.build.Workers`), which fly the
        probes beside this one; without, they are flown here.
    resume : bool
        Keep the cells' records of the probe journal (when it is this grid's, with these
        settings) instead of probing them again.

    Returns
    -------
    (Grid, list, dict, list)
        The refined grid, its rows (``index`` its own), the certification entry, and the
        journals written (to remove once the table is).
    """
    from designer.sweeps.tables.gaintable import GainTable
    from designer.sweeps.tables.writers import metadata

    journals = [journal] if journal else []
    rows = build(grid, journal)
    probe_log = None
    known = {}
    if journal:
        path = probe_journal_path(journal)
        journals.append(path)
        probe_log = ProbeJournal(path, grid.digest(), settings, key=bounds_key, resume=resume)
        known = probe_log.records
    try:
        return _rounds(grid, rows, build, settings, journal, progress, pool, known,
                       probe_log, journals, GainTable, metadata)
    finally:
        if probe_log is not None:
            probe_log.close()


def _rounds(grid, rows, build, settings, journal, progress, pool, known, probe_log, journals,
            GainTable, metadata):  # noqa: N803 - the classes imported by the caller
    """:func:`build_certified`'s rounds: probe, propose, design the slabs, again."""
    by_point = {_key(grid, r): r for r in rows}
    current = grid
    spans = {k: (v[-1] - v[0]) for k, v in grid.axes}
    added = {k: [] for k, _ in grid.axes}
    n_added, rows_added, rounds, log = 0, 0, 0, []
    probes = {k: settings[k] for k in ("random_probes", "seed", "extra_probes")}
    while True:
        rows = _ordered(current, by_point)
        table = GainTable(rows, metadata(current, rows))
        todo = [cell_bounds(table.axes, index) for index in cell_indices(table.axes)]
        todo = [b for b in todo if bounds_key(b) not in known]
        total = sum(probes_of(b, random_probes=probes["random_probes"]) for b in todo)
        bar = Progress(total, 0, progress and bool(todo), unit="probe",
                       desc=f"certify round {rounds}" if rounds else "certify")

        def tick(records, bar=bar):
            extra = sum(r["extra_probes"] for r in records)
            if extra:
                bar.grow(extra)
            bar.update(sum(probes_of(r["cell"], random_probes=probes["random_probes"],
                                     extra=r["extra_probes"]) for r in records))

        try:
            cert = certify(table, current, progress=tick, known=known, pool=pool,
                           take=None if probe_log is None else probe_log.add, **probes)
        finally:
            bar.close()
        failing = [c for c in cert["cells"].values() if not c["certified"]]
        budget = settings["max_breakpoints"] - n_added
        if not failing or rounds >= settings["max_rounds"] or budget <= 0:
            break
        new = _proposals(current, failing, budget, spans)
        if not new:
            break
        rounds += 1
        refined = _with_values(current, new)
        slabs = _slabs(current, refined, new)
        if progress:
            print(f"refinement round {rounds}: "
                  + ", ".join(f"{k} + {', '.join(f'{v:g}' for v in vs)}" for k, vs in new.items())
                  + f" ({sum(s.n_rows for s in slabs)} rows)", file=sys.stderr)
        for slab in slabs:
            path = slab_journal(journal, slab) if journal else None
            if path:
                journals.append(path)
            for r in build(slab, path):
                by_point[_key(refined, r)] = r
                rows_added += 1
        for k, vs in new.items():
            added[k].extend(vs)
            n_added += len(vs)
        log.append({"round": rounds, "breakpoints": {k: list(v) for k, v in new.items()},
                    "rows": sum(s.n_rows for s in slabs),
                    "failing_cells": len(failing)})
        current = refined
    cert["refinement"] = {
        "rounds": rounds,
        "max_rounds": settings["max_rounds"],
        "max_breakpoints": settings["max_breakpoints"],
        "breakpoints_added": {k: sorted(v) for k, v in added.items() if v},
        "rows_added": rows_added,
        "base_axes": {k: list(v) for k, v in grid.axes},
        "source_grid_digest": grid.digest(),
        "log": log,
        "rule": ("a failing cell some probe could fly proposes the midpoint of its interval "
                 "on the axis whose probe score changes most across it, one none could fly "
                 "on its longest axis relative to the grid's span; worst cells first, the "
                 "cells no probe could fly last"),
    }
    return current, rows, cert, journals


def _key(grid, row):
    """A row's place in the refined grid: its axis values."""
    return tuple(float(row[k]) for k, _ in grid.axes)


def _ordered(grid, by_point):
    """The rows of ``grid`` in its row order, ``index`` its own, columns :func:`columns_of`
    (a slab that needed no other tangent lacks the ``other_*`` columns: empty)."""
    columns = columns_of(grid)
    empty = other_columns(None)
    out = []
    for i, p in grid.points():
        row = by_point[tuple(float(p[k]) for k, _ in grid.axes)]
        full = {**empty, **row, "index": i}
        out.append({c: full.get(c) for c in columns})
    return out


def _proposals(grid, failing, budget, spans):
    """{axis: [new values]} from the failing cells (module notes), at most ``budget``.

    A cell that some probe could fly splits along :func:`refine_axis`; one none could fly
    (every probe unanswered: e.g. a corner row that did not design) along its longest axis
    relative to the grid file's span of it (``spans``), so that refinement can still carve
    the part that answers out of it; those go after the cells that flew."""
    scored = []
    for c in failing:
        if c["probes"]:
            axis = refine_axis(c)
            score = probe_score(c["worst_tangency_error"], c["worst_overload_ratio"] or 0.0)
            blind = 0
        else:
            axis = longest_axis(c, spans)
            score, blind = FAIL_SCORE, 1
        if axis is None:
            continue
        lo, hi = c["cell"][axis]
        scored.append((blind, -score, tuple(c["index"]), axis, 0.5 * (lo + hi)))
    new = {}
    taken = 0
    for _, _, _, axis, v in sorted(scored):
        if taken >= budget:
            break
        vals = new.setdefault(axis, [])
        if v not in vals:
            vals.append(v)
            taken += 1
    order = [k for k, _ in grid.axes]
    return {k: sorted(new[k]) for k in order if new.get(k)}


def longest_axis(record, spans):
    """The axis along which the cell of ``record`` is longest relative to ``spans`` (the
    grid file's extent of each axis; the first in grid order on a tie); None when the cell
    is a point."""
    best, best_len = None, 0.0
    for k, (a, b) in record["cell"].items():
        span = spans.get(k) or 0.0
        if b > a and span > 0 and (b - a) / span > best_len:
            best, best_len = k, (b - a) / span
    return best


def _with_values(grid, new):
    """``grid`` with the breakpoints ``new`` inserted."""
    axes = tuple((k, tuple(sorted({*v, *new.get(k, ())}))) for k, v in grid.axes)
    return dataclasses.replace(grid, axes=axes)


def _slabs(grid, refined, new):
    """The disjoint slabs of new rows (module notes), each a :class:`Grid` whose rows hold
    both tangents where the refined grid needs them."""
    both = None
    offsets = dict(refined.axes).get("bearing_offset_deg")
    if refined.other_side_rows() and offsets is not None:
        both = tuple(both_sides_offsets(offsets))
    old, full = dict(grid.axes), dict(refined.axes)
    order = [k for k, _ in grid.axes]
    slabs = []
    for n, k in enumerate(order):
        for v in new.get(k, ()):
            axes = tuple((j, old[j] if m < n else ((v,) if m == n else full[j]))
                         for m, j in enumerate(order))
            slabs.append(dataclasses.replace(grid, axes=axes, other_side_offsets=both))
    return slabs
