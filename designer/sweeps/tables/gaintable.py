"""Reading a gain table back and interpolating its gains (:class:`GainTable`)."""

import csv
import itertools
import json
import math
import os

import numpy as np

from designer.inputs.grid import PARAMS, encounter_parameters
from designer.sweeps.tables.rows import col_name
from models.angles import unwrap_near
from models.law import rotate_offset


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

    def __init__(self, rows, meta):
        self.rows = rows
        self.meta = meta
        grid = meta["grid"]
        self.axes = {k: tuple(v) for k, v in grid["axes"].items()}
        self.fixed = dict(grid["fixed"])
        shape = tuple(len(v) for v in self.axes.values())
        if len(rows) != math.prod(shape):
            raise ValueError(f"the table has {len(rows)} rows, its grid {math.prod(shape)}")
        rows = sorted(rows, key=lambda r: int(r["index"]))
        self._ok = np.array([_truthy(r["success"]) for r in rows]).reshape(shape)
        self._side = np.array([r["side"] or "" for r in rows], dtype=object).reshape(shape)
        self._values = {f: np.array([_num_or_nan(r[f]) for r in rows]).reshape(shape)
                        for f in self.FIELDS}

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

        Raises
        ------
        ValueError
            Outside the grid, a wrong fixed value, or a failed corner row.
        """
        for k, v in point.items():
            if k not in PARAMS:
                raise ValueError(f"`{k}` is not a grid parameter (allowed: {', '.join(PARAMS)})")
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
        out = dict.fromkeys(self.FIELDS, 0.0)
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
            for f in self.FIELDS:
                out[f] += w * self._values[f][at]
        if len(sides) > 1:
            raise ValueError("the cell spans both sides (left and right tangents): its gains do "
                             "not interpolate; build the table with a fixed `side`")
        return out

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
            the flown velocity starts on the UAV's own.
        """
        p, lam = encounter_parameters(scenario)
        given = {k: v for k, v in p.items() if k in self.axes or k in self.fixed}
        try:
            v = self.interpolate(**given)
            mirror = 1.0
        except ValueError as exc:
            # the mirror image of a tabled encounter (reflected about the line of sight):
            # the law reflected is the law with theta, psi, c and b0 negated
            flipped = {k: (-x if k in MIRRORED else x) for k, x in given.items()}
            if flipped == given:
                raise
            try:
                v = self.interpolate(**flipped)
            except ValueError:
                raise ValueError(f"{exc} (nor is its mirror image about the line of sight, "
                                 f"{_point(flipped)}, in the table)") from None
            mirror = -1.0
            for tag in "AB":
                for f in (f"theta0_{tag}_rad", f"psi0_{tag}_rad", f"c_{tag}", f"b0_{tag}"):
                    v[f] = -v[f]
        ua, ub = scenario.uavs
        v_ab = ua.velocity_mps - ub.velocity_mps
        out = {}
        for tag, me, other, vrel in (("A", ua, ub, v_ab), ("B", ub, ua, -v_ab)):
            N = v[f"N_{tag}"]
            theta0 = v[f"theta0_{tag}_rad"] + lam
            c = rotate_offset(v[f"c_{tag}"], N, lam)
            psi0 = unwrap_near(math.atan2(vrel[1], vrel[0]), theta0)
            b0 = psi0 - N * theta0 - c  # eq. (5)
            R = v[f"aim_distance_{tag}_m"]
            out[tag] = {
                "gains": {"N": N, "b0": b0, "b1": v[f"b1_{tag}"], "c": c},
                "theta0_rad": theta0,
                "aim_point_m": me.position_m + R * np.array([math.cos(theta0), math.sin(theta0)]),
                "frame_velocity_mps": other.velocity_mps.copy(),
                "relative_speed_mps": float(np.hypot(*vrel)),
                "t_reach_s": v[f"t_reach_{tag}_s"],
                "mirrored": mirror < 0,
            }
        return out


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
