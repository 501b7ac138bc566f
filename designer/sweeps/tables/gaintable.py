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
and for a vertical plane towards +y: a rotation about z can flip it). A row gives c_turn per
UAV; ``gains_for`` interpolates it and, in the scenario's own plane basis,
c = sigma*c_turn - (N - 1)*theta0 and b0 = psi0 - N*theta0 - c.
"""

import csv
import itertools
import json
import math
import os

import numpy as np

from designer.inputs.grid import PARAMS, SPACE_ORDER, SPACE_PARAMS, encounter_parameters
from designer.sweeps.tables.rows import col_name
from models.angles import branch, unwrap_near
from models.law import rotate_offset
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

    def __init__(self, rows, meta):
        self.rows = rows
        self.meta = meta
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
        self._ok = np.array([_truthy(r["success"]) for r in rows]).reshape(shape)
        self._side = np.array([r["side"] or "" for r in rows], dtype=object).reshape(shape)
        self._values = {f: np.array([_num_or_nan(r[f]) for r in rows]).reshape(shape)
                        for f in (*self.FIELDS, "aim_correction_rad")}
        for tag in "AB":
            N, c = self._values[f"N_{tag}"], self._values[f"c_{tag}"]
            theta0, psi0 = self._values[f"theta0_{tag}_rad"], self._values[f"psi0_{tag}_rad"]
            sigma = np.where(theta0 - psi0 >= 0.0, 1.0, -1.0)
            self._values[f"c_turn_{tag}"] = sigma * (c + (N - 1.0) * theta0)

    @classmethod
    def load(cls, path):
        """Load a table written by ``designer table`` (CSV + sidecar, JSON or Parquet)."""
        path = os.fspath(path)
        if path.endswith(".json"):
            with open(path, encoding="utf-8") as fh:
                data = json.load(fh)
            rows = data.pop("table")
            return cls(rows, data)
        with open(f"{path}.meta.json", encoding="utf-8") as fh:
            meta = json.load(fh)
        if path.endswith(".parquet"):
            import pyarrow.parquet as pq

            return cls(pq.read_table(path).to_pylist(), meta)
        with open(path, encoding="utf-8", newline="") as fh:
            rows = list(csv.DictReader(fh))
        return cls(rows, meta)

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

    def _interpolate(self, point):
        """(values, side of the cell's rows) at ``point`` (:meth:`interpolate`)."""
        for k, v in point.items():
            if k not in self.params:
                raise ValueError(f"`{k}` is not a parameter of this {self.dimension}D table "
                                 f"(allowed: {', '.join(self.params)})")
            if k in self.fixed and not math.isclose(v, self.fixed[k], rel_tol=1e-9, abs_tol=1e-9):
                raise ValueError(f"`{k}` is fixed at {self.fixed[k]:g} in this table, got {v!r}")
        idx, wts = [], []
        for k, vals in self.axes.items():
            if k not in point:
                raise ValueError(f"`{k}` is an axis of this table: give it")
            x = float(point[k])
            if not vals[0] - 1e-12 <= x <= vals[-1] + 1e-12:
                raise ValueError(
                    f"`{k}` must be in [{vals[0]:g}, {vals[-1]:g}] (the grid), got {x!r}")
            if len(vals) == 1:
                idx.append((0, 0))
                wts.append(0.0)
                continue
            j = int(np.clip(np.searchsorted(vals, x, side="right") - 1, 0, len(vals) - 2))
            idx.append((j, j + 1))
            wts.append((x - vals[j]) / (vals[j + 1] - vals[j]))
        fields = (*self.FIELDS, *self.EXTRA)
        out = dict.fromkeys(fields, 0.0)
        sides = set()
        for corner in itertools.product((0, 1), repeat=len(idx)):
            w = 1.0
            at = []
            for bit, (j0, j1), t in zip(corner, idx, wts, strict=True):
                w *= t if bit else 1.0 - t
                at.append(j1 if bit else j0)
            if w == 0.0:
                continue
            at = tuple(at)
            if not self._ok[at]:
                raise ValueError(f"the table's row at {dict(zip(self.axes, at, strict=True))} "
                                 "(axis indices) did not design: cannot interpolate there")
            sides.add(self._side[at])
            for f in fields:
                out[f] += w * self._values[f][at]
        if len(sides) > 1:
            raise ValueError(f"the cell spans both sides ({' and '.join(sorted(sides))} "
                             "tangents): its gains do not interpolate; build the table with a "
                             "fixed `side`")
        return out, (sides.pop() if sides else "")

    def gains_for(self, scenario):
        """Gains to fly for ``scenario`` (any frame), interpolated from the table.

        The table's angles are signed: ``crossing_angle_deg`` = heading_B - heading_A and
        ``bearing_offset_deg`` (the direction of v_A - v_B from the line of sight A->B) are
        counter-clockwise positive in (-180, 180]. An encounter whose point is outside the
        table but whose mirror image about the line of sight (both angles negated) is inside
        is answered with the mirrored gains: a reflection negates every angle of the law
        (theta, psi, and with them c and b0), and keeps N, b1, t_reach, R and the peak; the
        mirrored pass is as tangent and as loaded as the tabled one, on the other tangent
        (``mirrored`` in the answer is True).

        Returns
        -------
        dict
            For "A" and "B": ``gains`` {N, b0, b1, c} in the scenario's frame, ``theta0_rad``,
            ``aim_point_m``, ``frame_velocity_mps``, ``relative_speed_mps``, ``t_reach_s``
            (docs/law.md). b0 follows eq. (5) from the actual initial heading, so
            the flown velocity starts on the UAV's own. A 3D table adds ``psi0_rad`` and
            ``plane_basis`` (e1, e2) (docs/space.md), see :meth:`_gains_for_space`.

        Raises
        ------
        ValueError
            A scenario of another dimension than the table's, outside the table (nor its
            mirror image), a cell with a failed row or across two tangents; in 3D also a pair
            not in conflict or already too close, or a resolution that cannot clear the cone.
        """
        if scenario.is_fleet:
            raise ValueError("a gain table answers a pair of cooperative UAVs, not a fleet")
        if scenario.dimension != self.dimension:
            raise ValueError(f"this table is {self.dimension}D, the scenario "
                             f"{scenario.name!r} is {scenario.dimension}D")
        if self.dimension == 3:
            return self._gains_for_space(scenario)
        p, lam = encounter_parameters(scenario)
        v, _, mirrored = self._interpolate_or_mirror(p)
        if mirrored:  # the law reflected is the law with theta, psi, c and b0 negated
            for tag in "AB":
                for f in (f"theta0_{tag}_rad", f"psi0_{tag}_rad", f"c_{tag}", f"b0_{tag}"):
                    v[f] = -v[f]
        ua, ub = scenario.uavs
        v_ab = ua.velocity_mps - ub.velocity_mps
        return {tag: _planar_answer(v, tag, me, other, vrel, lam, mirrored)
                for tag, me, other, vrel in (("A", ua, ub, v_ab), ("B", ub, ua, -v_ab))}

    def _interpolate_or_mirror(self, p):
        """(values, side, mirrored) of :meth:`_interpolate` at the encounter parameters ``p``
        (those of the table's grid), or at their mirror image about the line of sight
        (:data:`MIRRORED` negated) when only that is in the table (then ``mirrored``)."""
        given = {k: v for k, v in p.items() if k in self.axes or k in self.fixed}
        try:
            v, side = self._interpolate(given)
        except ValueError as exc:
            flipped = {k: (-x if k in MIRRORED else x) for k, x in given.items()}
            if flipped == given:
                raise
            try:
                v, side = self._interpolate(flipped)
            except ValueError:
                raise ValueError(f"{exc} (nor is its mirror image about the line of sight, "
                                 f"{_point(flipped)}, in the table)") from None
            return v, side, True
        return v, side, False

    def _gains_for_space(self, scenario):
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
        v, side, mirrored = self._interpolate_or_mirror(p)
        if mirrored:
            side = {"left": "right", "right": "left"}.get(side, side)
        if not all(math.isfinite(v[f]) for f in (*self.FIELDS, *self.EXTRA)
                   if not f.startswith("peak")):
            raise ValueError("the table's rows around this encounter have no gains (no "
                             "conflict there): nothing to interpolate")
        dv = self._space_change(scenario, side, v["aim_correction_rad"])
        share = scenario.allocation.share
        ua, ub = scenario.uavs
        v_ab = ua.velocity_mps - ub.velocity_mps
        return {tag: _space_answer(v, tag, me, other, vrel, vnew, mirrored)
                for tag, me, other, vrel, vnew in (
                    ("A", ua, ub, v_ab, v_ab + share * dv),
                    ("B", ub, ua, -v_ab, -v_ab - (1.0 - share) * dv))}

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


def _planar_answer(v, tag, me, other, vrel, lam, mirrored):
    """UAV ``tag``'s answer of a 2D table (:meth:`GainTable.gains_for`) from the values ``v``
    interpolated in the canonical frame, turned back by the line of sight ``lam``; b0 from
    eq. (5) with the UAV's own initial relative velocity ``vrel``."""
    N = v[f"N_{tag}"]
    theta0 = v[f"theta0_{tag}_rad"] + lam
    c = rotate_offset(v[f"c_{tag}"], N, lam)
    psi0 = unwrap_near(math.atan2(vrel[1], vrel[0]), theta0)
    b0 = psi0 - N * theta0 - c  # eq. (5)
    R = v[f"aim_distance_{tag}_m"]
    return {
        "gains": {"N": N, "b0": b0, "b1": v[f"b1_{tag}"], "c": c},
        "theta0_rad": theta0,
        "aim_point_m": me.position_m + R * np.array([math.cos(theta0), math.sin(theta0)]),
        "frame_velocity_mps": other.velocity_mps.copy(),
        "relative_speed_mps": float(np.hypot(*vrel)),
        "t_reach_s": v[f"t_reach_{tag}_s"],
        "mirrored": mirrored,
    }


def _space_answer(v, tag, me, other, vrel, vnew, mirrored):
    """UAV ``tag``'s answer of a 3D table (:meth:`GainTable._gains_for_space`): its plane
    (e1, e2) of the initial and virtual relative velocities ``vrel`` and ``vnew``, their
    in-plane angles, c from the basis-free c_turn (module notes), b0 from eq. (5)."""
    e1, e2 = plane_basis(vrel, vnew)
    psi0, theta0 = branch(in_plane_angle(vrel, e1, e2), in_plane_angle(vnew, e1, e2))
    sigma = 1.0 if theta0 - psi0 >= 0.0 else -1.0
    N = v[f"N_{tag}"]
    c = sigma * v[f"c_turn_{tag}"] - (N - 1.0) * theta0
    b0 = psi0 - N * theta0 - c  # eq. (5)
    R = v[f"aim_distance_{tag}_m"]
    return {
        "gains": {"N": N, "b0": b0, "b1": v[f"b1_{tag}"], "c": c},
        "theta0_rad": float(theta0),
        "psi0_rad": float(psi0),
        "aim_point_m": me.position_m + R * (math.cos(theta0) * e1 + math.sin(theta0) * e2),
        "frame_velocity_mps": other.velocity_mps.copy(),
        "relative_speed_mps": float(np.linalg.norm(vrel)),
        "t_reach_s": v[f"t_reach_{tag}_s"],
        "plane_basis": (e1, e2),
        "mirrored": mirrored,
    }


#: The grid parameters that change sign in the mirror image about the line of sight.
MIRRORED = ("crossing_angle_deg", "bearing_offset_deg")


def _point(p):
    return ", ".join(f"{k} = {p[k]:g}" for k in MIRRORED if k in p)


def _truthy(v):
    return v is True or v == "true" or v == "True"


def _num_or_nan(v):
    if v is None or v == "":
        return math.nan
    return float(v)
