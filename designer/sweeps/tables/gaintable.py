"""Reading a gain table back and interpolating its gains (:class:`GainTable`).

3D tables (docs/results.md, "3D tables"): the in-plane gains do not depend on how the plane
lies in space, only on the planar problem in it, so :meth:`GainTable.gains_for` interpolates
quantities that are the same in every basis of the plane and rebuilds each UAV's plane and
angles from the scenario's own geometry. With theta0, psi0 the in-plane angles of the virtual
and initial relative velocities (eq. (5): b0 = psi0 - N*theta0 - c):

- ``c_own = c + (N - 1)*theta0`` is unchanged when e1 turns in the plane (c -> c + (N - 1)*a,
  theta0 -> theta0 - a) or theta0 moves by 2*pi (the branch), but changes sign when the
  plane's normal flips (every in-plane angle, c and b0 negated);
- sigma = sign(theta0 - psi0), the sense of the UAV's turn in that basis, flips with it.

So ``c_turn = sigma*c_own`` (c_own in the basis in which the turn is counter-clockwise) is
the same whatever the basis, the normal's sign included (plane_basis points the normal up,
and for a vertical plane towards +y: a rotation about z can flip it).

What is interpolated (issue 20; docs/tables.md): an answer is built on the scenario's own aim
geometry (2D: :func:`models.allocation.velocity_change` and ``aim_geometry`` with the
interpolated aim correction; 3D: :func:`models.space.resolve`), and only ratios that keep a
flyable law flyable are interpolated besides N, b1 and the correction: per UAV the offset as
a fraction of its turn, ``turn_ratio = c_own / (theta0 - psi0)`` (the same in every basis:
c_own and the turn change sign together), and ``reach_fraction = t_reach * V / R`` (below 1
at every designed row, so below 1 inside a cell: the law ends before its aim point). Then
c = turn_ratio*(theta0 - psi0) - (N - 1)*theta0, b0 = psi0 - N*theta0 - c (eq. (5)) and
t_reach = reach_fraction*R/V with the scenario's own theta0, psi0, R and V. c_turn remains the
fallback of a corner without a turn. Every answer is flown (:func:`fly_answer`) before
:meth:`GainTable.gains_for` gives it.
"""

import csv
import itertools
import json
import math
import os
from dataclasses import dataclass

import numpy as np

from designer.flight import FlownUav, fly
from designer.inputs.grid import (
    PARAMS,
    SPACE_ORDER,
    SPACE_PARAMS,
    canonical_headings,
    encounter_parameters,
)
from designer.inputs.scenario import parse_design
from designer.sweeps.tables.rows import col_name
from models.allocation import TIE_EPS_RAD, aim_geometry, velocity_change
from models.angles import branch
from models.cone import judge_conflict as judge_planar
from models.space import in_plane_angle, judge_conflict, plane_basis, resolve


class GainTable:
    """A gain table loaded from disk, with multilinear interpolation over its axes.

    Examples
    --------
    >>> t = GainTable.load("table.csv")                       # doctest: +SKIP
    >>> g = t.interpolate(range_m=27000.0, share=0.4)         # doctest: +SKIP
    >>> t.gains_for(scenario)["A"]["gains"]                   # doctest: +SKIP
    """

    #: Columns interpolated; b0 is then taken from eq. (5) for the actual initial heading.
    FIELDS = tuple(col_name(k, u) for u in "AB"
                   for k in ("N", "b0", "b1", "c", "theta0", "psi0", "aim_distance", "t_reach",
                             "peak"))
    #: Also interpolated: the aim correction (3D: the tangent is rebuilt with it) and each
    #: UAV's basis-free offset c_turn (module notes; meaningful in 3D tables).
    EXTRA = ("aim_correction_rad", "c_turn_A", "c_turn_B")
    #: What an answer is made of besides N, b1 and the aim correction (module notes, "What
    #: is interpolated"): per UAV the offset as a fraction of its turn and t_reach as a
    #: fraction of R/V (c_own where a corner has no turn).
    #: Each is a ratio of the rows' own numbers that a flyable row keeps in a flyable range.
    ANSWERED = (*(f"{k}_{u}" for u in "AB" for k in ("turn_ratio", "reach_fraction",
                                                        "c_own")),)
    #: The relative tolerance of the grid's boundary: a point this close (a fraction of the
    #: axis' span, or of its largest |value| when larger) to an end is inside, at that end.
    BOUNDARY_RTOL = 1e-9

    def __init__(self, rows, meta, path=None):
        self.rows = rows
        self.meta = meta
        #: The file it was loaded from (None: built in memory).
        self.path = path
        grid = meta["grid"]
        self.axes = {k: tuple(v) for k, v in grid["axes"].items()}
        self.fixed = dict(grid["fixed"])
        given = set(self.axes) | set(self.fixed)
        self.dimension = 3 if given.intersection(SPACE_PARAMS) else 2
        #: The table's encounter parameters (those :meth:`interpolate` takes).
        self.params = SPACE_ORDER if self.dimension == 3 else PARAMS
        #: 3D: how the relative velocity is turned onto the cone (the grid's [design]).
        self.resolution = grid.get("design", {}).get("resolution", "minimal")
        shape = tuple(len(v) for v in self.axes.values())
        if len(rows) != math.prod(shape):
            raise ValueError(f"the table has {len(rows)} rows, its grid {math.prod(shape)}")
        rows = sorted(rows, key=lambda r: int(r["index"]))
        self._speeds = np.array([_relative_speed(r, self.fixed, self.params)
                                 for r in rows]).reshape(shape)
        #: Each tangent's designs: {"": the rows' own, "other_": the other tangent's}
        #: -> (succeeded, side, values); "other_" only in tables that hold both.
        self._designs = {"": self._design_set(rows, "", shape)}
        if rows and "other_side" in rows[0]:
            self._designs["other_"] = self._design_set(rows, "other_", shape)
        self._ok, self._side, self._values = self._designs[""]

    def _design_set(self, rows, prefix, shape):
        """(succeeded, side, values) of the designs of columns ``prefix`` + name."""
        ok = np.array([_truthy(r[f"{prefix}success"]) for r in rows]).reshape(shape)
        side = np.array([r[f"{prefix}side"] or "" for r in rows], dtype=object).reshape(shape)
        values = {f: np.array([_num_or_nan(r[f"{prefix}{f}"]) for r in rows]).reshape(shape)
                  for f in (*self.FIELDS, "aim_correction_rad")}
        for tag in "AB":
            N, c = values[f"N_{tag}"], values[f"c_{tag}"]
            theta0, psi0 = values[f"theta0_{tag}_rad"], values[f"psi0_{tag}_rad"]
            sigma = np.where(theta0 - psi0 >= 0.0, 1.0, -1.0)
            c_own = c + (N - 1.0) * theta0
            values[f"c_turn_{tag}"] = sigma * c_own
            values[f"c_own_{tag}"] = c_own
            turn = theta0 - psi0
            with np.errstate(divide="ignore", invalid="ignore"):
                values[f"turn_ratio_{tag}"] = np.where(np.abs(turn) > TURN_EPS_RAD,
                                                       c_own / turn, np.nan)
                values[f"reach_fraction_{tag}"] = (values[f"t_reach_{tag}_s"] * self._speeds
                                                   / values[f"aim_distance_{tag}_m"])
        return ok, side, values

    @classmethod
    def load(cls, path):
        """Load a table written by ``designer table`` (CSV + sidecar, JSON or Parquet)."""
        path = os.fspath(path)
        if path.endswith(".json"):
            with open(path, encoding="utf-8") as fh:
                data = json.load(fh)
            rows = data.pop("table")
            return cls(rows, data, path)
        with open(f"{path}.meta.json", encoding="utf-8") as fh:
            meta = json.load(fh)
        if path.endswith(".parquet"):
            import pyarrow.parquet as pq

            return cls(pq.read_table(path).to_pylist(), meta, path)
        with open(path, encoding="utf-8", newline="") as fh:
            rows = list(csv.DictReader(fh))
        return cls(rows, meta, path)

    def interpolate(self, **point):
        """Multilinear interpolation of the gain columns at ``point`` (grid coordinates).

        Every axis of the grid must be given, inside its range; a fixed parameter, when
        given, must equal the table's value. The cell's corner rows must all have succeeded.

        Returns the columns of :attr:`FIELDS` and :attr:`EXTRA`.

        Raises
        ------
        ValueError
            Outside the grid, a wrong fixed value, or a failed corner row.
        """
        return self._interpolate(point)[0]

    def _interpolate(self, point, side=None):
        """(values, side) at ``point`` (:meth:`interpolate`), interpolated within the designs
        of one tangent: ``side``, or by default the one the design turns to there (the
        table's fixed side; with ``side = "auto"`` right below a bearing offset of 0, left
        from it, :func:`models.allocation.velocity_change`). Also sets nothing: the cell is
        :meth:`cell`."""
        values, side, _ = self._locate(point, side)
        return values, side

    def _locate(self, point, side=None):
        """(values, side, cell) of :meth:`_interpolate`; ``cell`` maps each axis to its
        [low, high] breakpoints (a one-value axis: [v, v])."""
        for k, v in point.items():
            if k not in self.params:
                raise ValueError(f"`{k}` is not a parameter of this {self.dimension}D table "
                                 f"(allowed: {', '.join(self.params)})")
            if k in self.fixed and not math.isclose(v, self.fixed[k], rel_tol=1e-9, abs_tol=1e-9):
                raise ValueError(f"`{k}` is fixed at {self.fixed[k]:g} in this table, got {v!r}")
        idx, wts, cell = [], [], {}
        for k, vals in self.axes.items():
            if k not in point:
                raise ValueError(f"`{k}` is an axis of this table: give it")
            x = _inside(float(point[k]), vals, self.BOUNDARY_RTOL)
            if x is None:
                raise ValueError(
                    f"`{k}` must be in [{vals[0]:g}, {vals[-1]:g}] (the grid), got {point[k]!r}")
            if len(vals) == 1:
                idx.append((0, 0))
                wts.append(0.0)
                cell[k] = [vals[0], vals[0]]
                continue
            j = int(np.clip(np.searchsorted(vals, x, side="right") - 1, 0, len(vals) - 2))
            idx.append((j, j + 1))
            wts.append((x - vals[j]) / (vals[j + 1] - vals[j]))
            cell[k] = [vals[j], vals[j + 1]]
        if side is None:
            side = self._side_at(point)
        fields = (*self.FIELDS, *self.EXTRA, *self.ANSWERED)
        out = dict.fromkeys(fields, 0.0)
        seen = set()
        first = {}  # a field equal at every corner is that value exactly (N, b1 fixed)
        for corner in itertools.product((0, 1), repeat=len(idx)):
            w = 1.0
            at = []
            for bit, (j0, j1), t in zip(corner, idx, wts, strict=True):
                w *= t if bit else 1.0 - t
                at.append(j1 if bit else j0)
            if w == 0.0:
                continue
            values = self._corner(tuple(at), side)
            seen.add(self._side[tuple(at)])
            for f in fields:
                x = values[f][tuple(at)]
                out[f] += w * x
                if first.setdefault(f, x) != x:
                    first[f] = math.nan
        for f, x in first.items():
            if not math.isnan(x):
                out[f] = float(x)
        if side is None:  # 3D: the rows' own tangents, which must agree
            if len(seen) > 1:
                raise ValueError(f"the cell spans both sides ({' and '.join(sorted(seen))} "
                                 "tangents): its gains do not interpolate; build the table "
                                 "with a fixed `side`")
            side = seen.pop() if seen else ""
        return out, side, cell

    def _side_at(self, point):
        """The tangent the design turns to at ``point`` (canonical frame): the table's fixed
        side, or "auto"'s choice (docs/law.md: right below -1e-9 rad, else left); "" for a
        3D table's resolution-chosen sides (the rows' own)."""
        side = self.fixed.get("side", self.meta["grid"].get("side", "auto"))
        if side != "auto":
            return side
        if self.dimension == 3:
            return None
        off = math.radians(point.get("bearing_offset_deg", self.fixed.get("bearing_offset_deg",
                                                                           0.0)))
        return "right" if off < -TIE_EPS_RAD else "left"

    def _corner(self, at, side):
        """The values of the design on ``side`` at grid position ``at``: the row's own, or its
        other tangent's (``other_*`` columns); ValueError when neither designed there."""
        where = ", ".join(f"{k}={vals[i]:g}" for (k, vals), i in
                          zip(self.axes.items(), at, strict=True))  # the values, not indices
        tried = []
        for ok, sides, values in self._designs.values():
            if side is not None and sides[at] != side:
                continue
            if ok[at]:
                return values
            tried.append(sides[at])
        if tried:
            raise ValueError(f"the table's row at {where} did not design: "
                             "cannot interpolate there")
        have = sorted({s[at] for _, s, _ in self._designs.values() if s[at]})
        raise ValueError(f"the table's row at {where} has no design on the "
                         f"{side} tangent (only {' and '.join(have) or 'none'}): a lookup "
                         f"interpolates within one side; build the table with `side = "
                         f"\"auto\"` and bearing offsets on both sides of 0")

    def gains_for(self, scenario):
        """Gains to fly for ``scenario`` (any frame), interpolated from the table and flown.

        The table's angles are signed: ``crossing_angle_deg`` = heading_B - heading_A and
        ``bearing_offset_deg`` (the direction of v_A - v_B from the line of sight A->B) are
        counter-clockwise positive in (-180, 180]. An encounter whose point is outside the
        table but whose mirror image about the line of sight (both angles negated) is inside
        is answered with the mirrored gains: a reflection negates every angle of the law
        (theta, psi, and with them c and b0), and keeps N, b1, t_reach, R and the peak; the
        mirrored pass is as tangent and as loaded as the tabled one, on the other tangent
        (``mirrored`` in the answer is True).

        The answer is built as the design builds its aim (module notes, "What is
        interpolated") and flown by the designer's validation before it is given: gains
        whose pass is outside the band or over a g-limit are never answered.

        Returns
        -------
        dict
            For "A" and "B": ``gains`` {N, b0, b1, c} in the scenario's frame, ``theta0_rad``,
            ``psi0_rad``, ``aim_point_m``, ``frame_velocity_mps``, ``relative_speed_mps``,
            ``t_reach_s``, ``aim_distance_m`` (docs/law.md). A 3D table adds ``plane_basis``
            (e1, e2) (docs/space.md), see :meth:`_gains_for_space`.

        Raises
        ------
        ValueError
            A scenario of another dimension than the table's, outside the table (nor its
            mirror image), a cell with a failed row or without a design on the tangent the
            design takes, a pair not in conflict, or answered gains that do not pass
            (:meth:`answer` gives them with their flight instead).
        """
        answer = self.answer(scenario)
        if not answer.validation.passed:
            raise ValueError(f"the answered gains do not pass: {answer.validation.message}")
        return answer.uavs

    def answer(self, scenario, *, values=None):
        """The table's answer for ``scenario`` and its flight (:class:`Answer`); raises
        ValueError when there is none (:meth:`gains_for`), not when it fails its flight.

        ``values``: interpolated values to build the answer from instead of this table's own
        (a mapping of :meth:`interpolate`'s names, e.g. what the exported C returns at the
        scenario's canonical point; docs/onboard.md), in the frame of the point looked up
        (the mirror image's, when ``mirrored``)."""
        if scenario.is_fleet:
            raise ValueError("a gain table answers a pair of cooperative UAVs, not a fleet")
        if scenario.dimension != self.dimension:
            raise ValueError(f"this table is {self.dimension}D, the scenario "
                             f"{scenario.name!r} is {scenario.dimension}D")
        if self.dimension == 3:
            uavs, side, mirrored, cell, corr = self._gains_for_space(scenario, values)
        else:
            uavs, side, mirrored, cell, corr = self._gains_for_plane(scenario, values)
        if self.certified:
            cert = self.certification(cell)
            if not cert.get("certified", False):
                where = ", ".join(f"{k} [{a:g}, {b:g}]" for k, (a, b) in cell.items() if a != b)
                raise ValueError(f"the cell {where} is not certified: "
                                 f"{cert.get('reason', 'not probed')}")
        return Answer(uavs=uavs, side=side, mirrored=mirrored, cell=cell,
                      aim_correction_rad=float(corr),
                      validation=fly_answer(scenario, uavs))

    def lookup(self, scenario, *, record=False):
        """The table's answer for ``scenario`` as a :class:`~designer.gains.result.DesignResult`
        of the design schema, validated by the designer's flight of the answered gains
        (:mod:`designer.sweeps.tables.lookup`); never raises for a refused lookup (the result
        says why). With ``record``: (result, the result file's ``lookup`` entry)."""
        from designer.sweeps.tables.lookup import lookup_result

        result, rec = lookup_result(self, scenario)
        return (result, rec) if record else result

    @property
    def certified(self):
        """Whether the table was certified at build (``designer table --certify``)."""
        return "certification" in self.meta

    def certification(self, cell):
        """The certification record of ``cell`` ({axis: [low, high]}, as in an answer): {}
        for a table built without one (docs/tables.md)."""
        cert = self.meta.get("certification")
        if not cert:
            return {}
        index = [vals.index(cell[k][0]) for k, vals in self.axes.items()]
        return cert["cells"].get(",".join(map(str, index)), {})

    def _gains_for_plane(self, scenario, values=None):
        """The 2D answer of :meth:`answer`: (uavs, side, mirrored, cell, aim correction)."""
        p, _ = encounter_parameters(scenario)
        v, side, mirrored, cell = self._interpolate_or_mirror(p, scenario.allocation.side)
        v = v if values is None else {**v, **values}
        world_side = _FLIP.get(side, side) if mirrored else side
        ua, ub = scenario.uavs
        conflict = judge_planar(ua.position_m, ua.velocity_mps, ub.position_m, ub.velocity_mps,
                                ua.radius_m, ub.radius_m)
        if not conflict.in_conflict:
            raise ValueError(f"no conflict: the straight-line miss "
                             f"{conflict.unavoided_miss_m:.1f} m is not below r_A + r_B = "
                             f"{conflict.required_separation_m:g} m; nothing to fly")
        dv, _, _ = velocity_change(conflict, world_side,
                                   aim_correction_rad=v["aim_correction_rad"])
        geoms = aim_geometry(ua.position_m, ua.velocity_mps, ub.position_m, ub.velocity_mps,
                             conflict, dv, scenario.allocation.share, self._aim_distance())
        uavs = {tag: _planar_answer(v, tag, g, mirrored)
                for tag, g in zip("AB", geoms, strict=True)}
        return uavs, world_side, mirrored, cell, v["aim_correction_rad"]

    def _aim_distance(self):
        """The grid's [design] aim_distance_m (None: the design's default, V*t_touch)."""
        return parse_design(self.meta["grid"].get("design", {})).aim_distance_m

    def _interpolate_or_mirror(self, p, requested="auto"):
        """(values, side, mirrored, cell) of :meth:`_locate` at the encounter parameters
        ``p`` (those of the table's grid), or at their mirror image about the line of sight
        (:data:`MIRRORED` negated) when only that is in the table (then ``mirrored``).
        ``requested``: the scenario's [allocation] side ("auto": the table's choice)."""
        given = {k: v for k, v in p.items() if k in self.axes or k in self.fixed}

        def side_of(mirror):
            if requested in ("left", "right") and self.fixed.get("side", "auto") == "auto":
                return _FLIP[requested] if mirror else requested
            return None

        try:
            v, side, cell = self._locate(given, side_of(False))
        except ValueError as exc:
            flipped = {k: (-x if k in MIRRORED else x) for k, x in given.items()}
            if flipped == given:
                raise
            try:
                v, side, cell = self._locate(flipped, side_of(True))
            except ValueError as exc2:
                raise ValueError(f"{exc}; its mirror image about the line of sight "
                                 f"({_point(flipped)}): {exc2}") from None
            return v, side, True, cell
        return v, side, False, cell

    def _gains_for_space(self, scenario, values=None):
        """The 3D answer of :meth:`gains_for`: the table's in-plane invariants, each UAV's
        plane and angles rebuilt from the scenario's own geometry.

        The grid coordinates (horizontal range, altitude difference, climbs, crossing angle,
        bearing offset of the horizontal v_AB, ...) are interpolated, then, as the design does
        (:mod:`designer.gains.space`): the cone judged in space, v_AB turned onto it by the
        table's resolution and the cell's side with the interpolated aim correction, split by
        the share; each UAV's plane_basis (e1, e2) of its initial and virtual relative
        velocities, psi0/theta0 their in-plane angles (:func:`models.angles.branch`),
        c = sigma*c_turn - (N - 1)*theta0 (module notes), b0 from eq. (5), the aim point
        position + R*(cos theta0 e1 + sin theta0 e2). The mirror image about the vertical
        plane of the line of sight (crossing and bearing offset negated) is answered from the
        tabled encounter with left and right exchanged: c_turn does not change in a mirror.
        """
        p, _ = encounter_parameters(scenario)
        v, side, mirrored, cell = self._interpolate_or_mirror(p)
        v = v if values is None else {**v, **values}
        if mirrored:
            side = _FLIP.get(side, side)
        if not all(math.isfinite(v[f]) for f in (*self.FIELDS, *self.EXTRA)
                   if not f.startswith("peak")):
            raise ValueError("the table's rows around this encounter have no gains (no "
                             "conflict there): nothing to interpolate")
        dv = self._space_change(scenario, side, v["aim_correction_rad"])
        share = scenario.allocation.share
        ua, ub = scenario.uavs
        v_ab = ua.velocity_mps - ub.velocity_mps
        uavs = {tag: _space_answer(v, tag, me, other, vrel, vnew, mirrored)
                for tag, me, other, vrel, vnew in (
                    ("A", ua, ub, v_ab, v_ab + share * dv),
                    ("B", ub, ua, -v_ab, -v_ab - (1.0 - share) * dv))}
        return uavs, side, mirrored, cell, v["aim_correction_rad"]

    def _space_change(self, scenario, side, aim_correction_rad):
        """The change of v_AB of a 3D answer: the cone judged in space from the scenario,
        v_AB turned onto it by the table's resolution, on the cell's ``side`` ("minimal":
        the resolution's own), with the interpolated aim correction.

        Raises ValueError when the pair is not in conflict (or the resolution cannot clear
        the cone: :func:`models.space.resolve`)."""
        ua, ub = scenario.uavs
        conflict = judge_conflict(ua.position_m, ua.velocity_mps, ub.position_m,
                                  ub.velocity_mps, ua.radius_m, ub.radius_m)
        if not conflict.in_conflict:
            raise ValueError(f"no conflict: the straight-line miss "
                             f"{conflict.unavoided_miss_m:.1f} m is not below r_A + r_B = "
                             f"{conflict.required_separation_m:g} m; nothing to fly")
        dv, _ = resolve(conflict, self.resolution, "auto" if side == "minimal" else side,
                        aim_correction_rad=aim_correction_rad)
        return dv


def _planar_answer(v, tag, geom, mirrored):
    """UAV ``tag``'s answer of a 2D table (:meth:`GainTable.answer`) on the aim geometry
    ``geom`` built for the scenario itself (:func:`models.allocation.aim_geometry`): theta0
    and psi0 as the design has them; c from the interpolated offset as a fraction of the
    turn (module notes), b0 from eq. (5), t_reach the interpolated fraction of R/V."""
    N = v[f"N_{tag}"]
    theta0, psi0 = geom.theta0_rad, geom.psi0_rad
    c_own = _offset(v, tag, theta0 - psi0, mirrored)
    c = c_own - (N - 1.0) * theta0
    b0 = psi0 - N * theta0 - c  # eq. (5)
    R, V = geom.aim_distance_m, geom.relative_speed_mps
    return {
        "gains": {"N": N, "b0": b0, "b1": v[f"b1_{tag}"], "c": c},
        "theta0_rad": theta0,
        "psi0_rad": psi0,
        "aim_point_m": geom.aim_point_m,
        "aim_distance_m": R,
        "frame_velocity_mps": geom.frame_velocity_mps.copy(),
        "relative_speed_mps": V,
        "t_reach_s": v[f"reach_fraction_{tag}"] * R / V,
        "mirrored": mirrored,
    }


def _offset(v, tag, turn, mirrored):
    """c_own = c + (N - 1)*theta0 of UAV ``tag`` for the turn theta0 - psi0 = ``turn``: the
    interpolated fraction of the turn, or (a row without a turn at a corner) the interpolated
    c_own itself, negated in a mirror."""
    ratio = v[f"turn_ratio_{tag}"]
    if math.isfinite(ratio):
        return ratio * turn
    return -v[f"c_own_{tag}"] if mirrored else v[f"c_own_{tag}"]


def _space_answer(v, tag, me, other, vrel, vnew, mirrored):
    """UAV ``tag``'s answer of a 3D table (:meth:`GainTable._gains_for_space`): its plane
    (e1, e2) of the initial and virtual relative velocities ``vrel`` and ``vnew``, their
    in-plane angles, c from the basis-free c_turn (module notes), b0 from eq. (5)."""
    e1, e2 = plane_basis(vrel, vnew)
    psi0, theta0 = branch(in_plane_angle(vrel, e1, e2), in_plane_angle(vnew, e1, e2))
    sigma = 1.0 if theta0 - psi0 >= 0.0 else -1.0
    N = v[f"N_{tag}"]
    ratio = v[f"turn_ratio_{tag}"]
    c_own = ratio * (theta0 - psi0) if math.isfinite(ratio) else sigma * v[f"c_turn_{tag}"]
    c = c_own - (N - 1.0) * theta0
    b0 = psi0 - N * theta0 - c  # eq. (5)
    R = v[f"aim_distance_{tag}_m"]
    V = float(np.linalg.norm(vrel))
    return {
        "gains": {"N": N, "b0": b0, "b1": v[f"b1_{tag}"], "c": c},
        "theta0_rad": float(theta0),
        "psi0_rad": float(psi0),
        "aim_point_m": me.position_m + R * (math.cos(theta0) * e1 + math.sin(theta0) * e2),
        "frame_velocity_mps": other.velocity_mps.copy(),
        "relative_speed_mps": V,
        "aim_distance_m": R,
        "t_reach_s": v[f"reach_fraction_{tag}"] * R / V,
        "plane_basis": (e1, e2),
        "mirrored": mirrored,
    }


#: The grid parameters that change sign in the mirror image about the line of sight.
MIRRORED = ("crossing_angle_deg", "bearing_offset_deg")


def _point(p):
    return ", ".join(f"{k} = {p[k]:g}" for k in MIRRORED if k in p)


#: Left and right exchanged (a mirror image).
_FLIP = {"left": "right", "right": "left"}
#: A turn theta0 - psi0 below this (rad) has no offset fraction (c_own is interpolated).
TURN_EPS_RAD = 1e-9


@dataclass(frozen=True)
class Answer:
    """A table's answer (:meth:`GainTable.answer`): ``uavs`` as :meth:`GainTable.gains_for`
    returns them, the tangent ``side`` in the scenario's frame, ``mirrored``, the ``cell``
    ({axis: [low, high]}) and ``validation``, the designer's flight of the answered gains."""

    uavs: dict
    side: str
    mirrored: bool
    cell: dict
    aim_correction_rad: float
    validation: object


def fly_answer(scenario, uavs):
    """The designer's validation flight of answered gains ``uavs`` (2D or 3D)."""
    required = sum(u.radius_m for u in scenario.uavs)
    if scenario.dimension == 3:
        from designer.flight.space import SpaceUav
        from designer.flight.space import fly as fly_space

        flown = [SpaceUav(position_m=u.position_m, initial_velocity_mps=u.velocity_mps,
                          max_overload_g=u.max_overload_g, aim_point_m=a["aim_point_m"],
                          gains=tuple(a["gains"][k] for k in ("N", "b0", "b1", "c")),
                          frame_velocity_mps=a["frame_velocity_mps"],
                          relative_speed_mps=a["relative_speed_mps"],
                          theta0_rad=a["theta0_rad"], t_reach_s=a["t_reach_s"],
                          plane_basis=a["plane_basis"])
                 for u, a in zip(scenario.uavs, (uavs["A"], uavs["B"]), strict=True)]
        return fly_space(flown, required)
    flown = [FlownUav(position_m=u.position_m, initial_velocity_mps=u.velocity_mps,
                      max_overload_g=u.max_overload_g, aim_point_m=a["aim_point_m"],
                      gains=tuple(a["gains"][k] for k in ("N", "b0", "b1", "c")),
                      frame_velocity_mps=a["frame_velocity_mps"],
                      relative_speed_mps=a["relative_speed_mps"], theta0_rad=a["theta0_rad"],
                      t_reach_s=a["t_reach_s"])
             for u, a in zip(scenario.uavs, (uavs["A"], uavs["B"]), strict=True)]
    return fly(flown, required)


def _inside(x, vals, rtol):
    """``x`` on the axis ``vals``, moved onto a breakpoint (an end included, from outside)
    when within ``rtol`` of the axis' scale (its span, or its largest |value| when larger)
    of it; None when outside."""
    lo, hi = vals[0], vals[-1]
    tol = rtol * max(hi - lo, abs(lo), abs(hi), 1.0 if lo == hi == 0.0 else 0.0)
    if not lo - tol <= x <= hi + tol:
        return None
    near = min(vals, key=lambda v: abs(v - x))  # on a breakpoint, to rounding: at it
    return near if abs(near - x) <= tol else x


def _relative_speed(row, fixed, params):
    """|v_A - v_B| (m/s) of a row's canonical encounter (its parameters, else ``fixed``)."""
    p = {k: float(row[k]) if row.get(k) not in (None, "") else fixed.get(k) for k in params}
    h_a, h_b = canonical_headings(p)
    gam_a = math.radians(p.get("flight_path_deg_A", 0.0))
    gam_b = math.radians(p.get("flight_path_deg_B", 0.0))
    s_a, s_b = p["speed_A_mps"], p["speed_B_mps"]
    v_a = s_a * np.array([math.cos(gam_a) * math.cos(h_a), math.cos(gam_a) * math.sin(h_a),
                          math.sin(gam_a)])
    v_b = s_b * np.array([math.cos(gam_b) * math.cos(h_b), math.cos(gam_b) * math.sin(h_b),
                          math.sin(gam_b)])
    return float(np.linalg.norm(v_a - v_b))


def _truthy(v):
    return v is True or v == "true" or v == "True"


def _num_or_nan(v):
    if v is None or v == "":
        return math.nan
    return float(v)
