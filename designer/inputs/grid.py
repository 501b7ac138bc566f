"""Grid files of `designer table` (docs/scenario.md, "Grid files"): one encounter per point.

Grid file (TOML)
----------------
::

    name = "grid-small"            # optional, echoed in the metadata

    [axes]                         # every encounter parameter, either here (varied) ...
    range_m = [25000.0, 30000.0]                         # a list of values, or
    bearing_offset_deg = {start = 0.0, stop = 2.0, num = 3}   # num values, ends included
    share = [0.3, 0.5]

    [fixed]                        # ... or here (one value for every row)
    crossing_angle_deg = 90.0
    speed_A_mps = 700.0
    speed_B_mps = 700.0
    radius_A_m = 1500.0
    radius_B_m = 1500.0
    max_overload_A_g = 6.0
    max_overload_B_g = 6.0
    side = "auto"                  # optional, [allocation] side of every row

    [design]                       # optional: the scenario's [design] table, for every row
    N = 4.0
    b1 = 0.4

The encounter of a row, in its canonical frame (line of sight A->B along +x):

- A at (0, 0), B at (``range_m``, 0);
- ``crossing_angle_deg`` = heading_B - heading_A;
- ``bearing_offset_deg`` = direction of A's velocity relative to B, v_AB, measured from the
  line of sight (0: dead on a collision course; the straight-line miss is
  ``range_m * sin|offset|`` while closing); A's heading follows from the speeds;
- A takes ``share`` of the relative-velocity change (docs/law.md).

Rows are the Cartesian product of the axes in the order of :data:`PARAMS` (the last one varies
fastest), numbered from 0: the order is fixed by the grid file alone, whatever the workers.

3D grids (docs/scenario.md, "Grid files"): when any of :data:`SPACE_PARAMS`
(``altitude_difference_m``, ``flight_path_deg_A``, ``flight_path_deg_B``) is given, in
``[axes]`` or ``[fixed]``, the grid is 3D (the absent ones are fixed at 0) and its rows are in
the order of :data:`SPACE_ORDER` (the 2D order with the three inserted before ``share``). The
canonical 3D encounter: A at (0, 0, 0), B at (``range_m``, 0, ``altitude_difference_m``), so
``range_m`` is the horizontal distance and the horizontal line of sight is +x; the headings are
those of the 2D construction with the horizontal speeds s*cos(gamma) (the bearing offset is the
direction of the horizontal part of v_AB from +x); each UAV climbs at its ``flight_path_deg``.
A grid without them is exactly the 2D grid it always was (same rows, columns and digest).
"""

import hashlib
import itertools
import json
import math
import os
from dataclasses import dataclass, field

import numpy as np

from designer.inputs.checks import ScenarioError, _as_float, read_toml
from designer.inputs.scenario import Scenario, parse_design
from models.allocation import TIE_EPS_RAD
from models.angles import wrap_pi

#: Encounter parameters of a grid, in row order (the last varies fastest).
PARAMS = ("range_m", "crossing_angle_deg", "bearing_offset_deg", "speed_A_mps", "speed_B_mps",
          "radius_A_m", "radius_B_m", "max_overload_A_g", "max_overload_B_g", "share")
UNITS = {"range_m": "m", "crossing_angle_deg": "deg", "bearing_offset_deg": "deg",
         "speed_A_mps": "m/s", "speed_B_mps": "m/s", "radius_A_m": "m", "radius_B_m": "m",
         "max_overload_A_g": "g", "max_overload_B_g": "g", "share": "1"}
#: The parameters that make a grid 3D (absent ones are 0 in a 3D grid).
SPACE_PARAMS = ("altitude_difference_m", "flight_path_deg_A", "flight_path_deg_B")
#: Row order of a 3D grid: the 2D order with the 3D parameters before ``share``.
SPACE_ORDER = (*PARAMS[:-1], *SPACE_PARAMS, PARAMS[-1])
UNITS.update({"altitude_difference_m": "m", "flight_path_deg_A": "deg",
              "flight_path_deg_B": "deg"})
GRID_KEYS = {"name", "axes", "fixed", "design", "certify"}
#: The keys of a grid's ``[certify]`` table (``designer table --certify``; docs/tables.md,
#: "Certification") and their defaults: random probes per cell, more probes in a cell whose
#: worst probe is near the band's end or the g-limit, the probes' seed, refinement rounds and
#: breakpoints added at most (over all axes and rounds).
CERTIFY_DEFAULTS = {"random_probes": 4, "extra_probes": 4, "seed": 0, "max_rounds": 3,
                    "max_breakpoints": 6}
#: The [allocation] sides a grid may fix (2D: the first three; 3D: all, checked per row
#: against the resolution by the scenario loader).
SIDES_2D = ("auto", "left", "right")
SIDES_3D = (*SIDES_2D, "up", "down")


@dataclass(frozen=True)
class Grid:
    """A parsed grid file: axes (varied), fixed values and the common [design] table."""

    name: str
    axes: tuple  # ((param, (values...)), ...) in PARAMS order, only the varied ones
    fixed: tuple  # ((param, value), ...)
    side: str
    design: dict  # the raw [design] table (validated by parse_design)
    #: The [certify] settings (:data:`CERTIFY_DEFAULTS` filled in): not part of the rows, so
    #: not of :meth:`definition` nor of the digest.
    certify: dict = field(default_factory=dict, compare=False)
    #: A slab of refinement rows (designer.sweeps.tables.refine): the bearing offsets whose
    #: rows hold both tangents, as the refined grid needs them (None: computed from the axes).
    other_side_offsets: tuple | None = None

    @property
    def dimension(self):
        """3 when any of :data:`SPACE_PARAMS` is an axis or fixed, else 2."""
        given = {k for k, _ in self.axes} | {k for k, _ in self.fixed}
        return 3 if given.intersection(SPACE_PARAMS) else 2

    @property
    def params(self):
        """The encounter parameters in row order: :data:`PARAMS` or :data:`SPACE_ORDER`."""
        return SPACE_ORDER if self.dimension == 3 else PARAMS

    @property
    def n_rows(self):
        return math.prod(len(v) for _, v in self.axes)

    def other_side_rows(self):
        """The rows that also hold the other tangent's design (``other_*`` columns): with
        ``side = "auto"``, a 2D grid whose bearing offsets straddle 0 has cells whose corners
        turn to different tangents (auto turns right below 0 and left from it, as the design
        does: :func:`models.allocation.velocity_change`); each corner of such a cell is
        designed on both, so that a lookup interpolates within one side. A frozenset of row
        indices (empty otherwise, and the table is what it always was)."""
        if self.side != "auto" or self.dimension == 3:
            return frozenset()
        names = [k for k, _ in self.axes]
        if "bearing_offset_deg" not in names:
            return frozenset()
        offsets = dict(self.axes)["bearing_offset_deg"]
        if self.other_side_offsets is not None:
            wanted = {j for j, x in enumerate(offsets) if x in self.other_side_offsets}
        else:
            wanted = {offsets.index(x) for x in both_sides_offsets(offsets)}
        if not wanted:
            return frozenset()
        at = names.index("bearing_offset_deg")
        shape = [len(v) for _, v in self.axes]
        return frozenset(i for i in range(self.n_rows)
                         if int(np.unravel_index(i, shape)[at]) in wanted)

    def definition(self):
        """The grid as plain data (for metadata and the resume check)."""
        d = {"name": self.name, "axes": {k: list(v) for k, v in self.axes},
             "fixed": dict(self.fixed), "side": self.side, "design": self.design}
        if self.other_side_offsets is not None:
            d["other_side_offsets"] = list(self.other_side_offsets)
        return d

    def digest(self):
        text = json.dumps(self.definition(), sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def points(self):
        """(index, {param: value}) of every row, in row order."""
        fixed = dict(self.fixed)
        names = [k for k, _ in self.axes]
        for i, combo in enumerate(itertools.product(*(v for _, v in self.axes))):
            p = dict(fixed)
            p.update(zip(names, combo, strict=True))
            yield i, {k: p[k] for k in self.params}

    @classmethod
    def from_dict(cls, data, *, default_name="grid"):
        if not isinstance(data, dict):
            raise ScenarioError("grid: must be a TOML table")
        for k in data:
            if k not in GRID_KEYS:
                raise ScenarioError(f"{k}: unknown key (allowed: {', '.join(sorted(GRID_KEYS))})")
        name = data.get("name", default_name)
        if not isinstance(name, str):
            raise ScenarioError(f"name: must be a string, got {name!r}")
        axes_in = data.get("axes", {})
        fixed_in = data.get("fixed", {})
        design = data.get("design", {})
        for key, tbl in (("axes", axes_in), ("fixed", fixed_in), ("design", design)):
            if not isinstance(tbl, dict):
                raise ScenarioError(f"{key}: must be a table [{key}]")
        space = any(k in axes_in or k in fixed_in for k in SPACE_PARAMS)
        order = SPACE_ORDER if space else PARAMS
        side = fixed_in.get("side", "auto")
        sides = SIDES_3D if space else SIDES_2D
        if side not in sides:
            raise ScenarioError(f"fixed.side: must be one of {', '.join(map(repr, sides))}, "
                                f"got {side!r}")
        for k in axes_in:
            if k not in SPACE_ORDER:
                raise ScenarioError(f"axes.{k}: unknown parameter (allowed: {', '.join(order)})")
        for k in fixed_in:
            if k not in (*SPACE_ORDER, "side"):
                raise ScenarioError(f"fixed.{k}: unknown parameter (allowed: "
                                    f"{', '.join((*order, 'side'))})")
        axes, fixed = [], []
        for k in order:
            if k in axes_in and k in fixed_in:
                raise ScenarioError(f"axes.{k}: given in both [axes] and [fixed]")
            if k in axes_in:
                vals = _axis_values(axes_in[k], f"axes.{k}")
                axes.append((k, vals))
            elif k in fixed_in:
                fixed.append((k, _number(fixed_in[k], f"fixed.{k}")))
            elif k in SPACE_PARAMS:  # a 3D grid: level flight, one level, unless given
                fixed.append((k, 0.0))
            else:
                raise ScenarioError(f"{k}: required: give it in [axes] or in [fixed]")
        parse_design(design)  # validates the [design] table with the scenario's rules
        certify = parse_certify(data.get("certify", {}))
        grid = cls(name=name, axes=tuple(axes), fixed=tuple(fixed), side=side, design=design,
                   certify=certify)
        for i, p in grid.points():  # every row must be a valid scenario (exit 2 otherwise)
            try:
                row_scenario(grid, p)
            except ScenarioError as exc:
                raise ScenarioError(f"grid row {i} ({_point_text(p)}): {exc}") from None
        return grid

    @classmethod
    def from_toml(cls, path):
        stem = os.path.basename(str(path)).rsplit(".", 1)[0]
        return cls.from_dict(read_toml(path), default_name=stem)


def parse_certify(tbl):
    """The grid's ``[certify]`` table checked, :data:`CERTIFY_DEFAULTS` filled in
    (ScenarioError naming the key)."""
    if not isinstance(tbl, dict):
        raise ScenarioError("certify: must be a table [certify]")
    out = dict(CERTIFY_DEFAULTS)
    for k, v in tbl.items():
        if k not in CERTIFY_DEFAULTS:
            raise ScenarioError(f"certify.{k}: unknown key (allowed: "
                                f"{', '.join(CERTIFY_DEFAULTS)})")
        if isinstance(v, bool) or not isinstance(v, int) or (v < 0 and k != "seed"):
            raise ScenarioError(f"certify.{k}: must be an integer >= 0, got {v!r}")
        out[k] = int(v)
    return out


def both_sides_offsets(offsets, tie_deg=None):
    """The bearing offsets (deg, increasing) whose rows need both tangents with ``side =
    "auto"``: the two ends of each cell that straddles -1e-9 rad (auto's tie)."""
    tie = math.degrees(TIE_EPS_RAD) if tie_deg is None else tie_deg
    out = set()
    for j in range(len(offsets) - 1):
        if offsets[j] < -tie <= offsets[j + 1]:
            out.update((offsets[j], offsets[j + 1]))
    return sorted(out)


def _point_text(p):
    return ", ".join(f"{k}={v:g}" for k, v in p.items())


def _number(v, key):
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(_as_float(v)):
        raise ScenarioError(f"{key}: must be a finite number, got {v!r}")
    return float(v)


def _axis_values(v, key):
    if isinstance(v, list):
        if not v:
            raise ScenarioError(f"{key}: must not be empty")
        vals = [_number(x, key) for x in v]
    elif isinstance(v, dict):
        extra = set(v) - {"start", "stop", "num"}
        if extra or len(v) != 3:
            raise ScenarioError(
                f"{key}: a range is {{start = ..., stop = ..., num = ...}}, got {v!r}")
        num = v["num"]
        if isinstance(num, bool) or not isinstance(num, int) or num < 1:
            raise ScenarioError(f"{key}.num: must be an integer >= 1, got {num!r}")
        start, stop = _number(v["start"], f"{key}.start"), _number(v["stop"], f"{key}.stop")
        vals = [float(x) for x in np.linspace(start, stop, num)]
    else:
        vals = [_number(v, key)]
    if any(b <= a for a, b in zip(vals, vals[1:], strict=False)):
        raise ScenarioError(f"{key}: values must be strictly increasing, got {vals!r}")
    return tuple(vals)


def canonical_headings(p):
    """(heading_A, heading_B) in rad for a grid point (line of sight along +x).

    In 3D the horizontal speeds s*cos(gamma) take the place of the speeds: the bearing offset
    is that of the horizontal part of v_AB.
    """
    chi = math.radians(p["crossing_angle_deg"])
    delta = math.radians(p["bearing_offset_deg"])
    s_a, s_b = p["speed_A_mps"], p["speed_B_mps"]
    if "flight_path_deg_A" in p:
        s_a *= math.cos(math.radians(p["flight_path_deg_A"]))
        s_b *= math.cos(math.radians(p["flight_path_deg_B"]))
    rel = s_a - s_b * complex(math.cos(chi), math.sin(chi))
    # v_AB = e^{i h_A} (v_A - v_B e^{i chi}): its direction is h_A + arg(rel)
    h_a = delta - (math.atan2(rel.imag, rel.real) if abs(rel) > 0 else 0.0)
    return h_a, h_a + chi


def scenario_dict(grid, p, side=None):
    """The scenario (docs/scenario.md, as parsed TOML) of a grid point (``side``: instead of
    the grid's, for the other tangent of :meth:`Grid.other_side_rows`)."""
    h_a, h_b = canonical_headings(p)
    if "altitude_difference_m" in p:
        return _space_scenario_dict(grid, p, h_a, h_b)
    side = grid.side if side is None else side
    return {
        "name": grid.name,
        "uav": [
            {"name": "A", "position_m": [0.0, 0.0], "speed_mps": p["speed_A_mps"],
             "heading_rad": h_a, "radius_m": p["radius_A_m"],
             "max_overload_g": p["max_overload_A_g"]},
            {"name": "B", "position_m": [p["range_m"], 0.0], "speed_mps": p["speed_B_mps"],
             "heading_rad": h_b, "radius_m": p["radius_B_m"],
             "max_overload_g": p["max_overload_B_g"]},
        ],
        "allocation": {"share": p["share"], "side": side},
        "design": dict(grid.design),
    }


def _space_scenario_dict(grid, p, h_a, h_b):
    """The canonical 3D encounter of a grid point (module notes)."""
    return {
        "name": grid.name,
        "uav": [
            {"name": "A", "position_m": [0.0, 0.0, 0.0], "speed_mps": p["speed_A_mps"],
             "heading_rad": h_a, "flight_path_deg": p["flight_path_deg_A"],
             "radius_m": p["radius_A_m"], "max_overload_g": p["max_overload_A_g"]},
            {"name": "B", "position_m": [p["range_m"], 0.0, p["altitude_difference_m"]],
             "speed_mps": p["speed_B_mps"], "heading_rad": h_b,
             "flight_path_deg": p["flight_path_deg_B"], "radius_m": p["radius_B_m"],
             "max_overload_g": p["max_overload_B_g"]},
        ],
        "allocation": {"share": p["share"], "side": grid.side},
        "design": dict(grid.design),
    }


def row_scenario(grid, p, side=None):
    """The :class:`Scenario` of a grid point (``side``: :func:`scenario_dict`)."""
    return Scenario.from_dict(scenario_dict(grid, p, side))


def encounter_parameters(scenario):
    """The grid coordinates of a scenario, and its line of sight lambda0 (rad).

    In 3D: the horizontal range, the altitude difference z_B - z_A, the climbs, and the
    bearing offset of the horizontal part of v_AB from the horizontal line of sight lambda0.
    """
    ua, ub = scenario.uavs
    d = ub.position_m - ua.position_m
    lam = math.atan2(d[1], d[0])
    v_ab = ua.velocity_mps - ub.velocity_mps
    p = {
        "range_m": float(np.hypot(d[0], d[1])),
        "crossing_angle_deg": math.degrees(wrap_pi(ub.heading_rad - ua.heading_rad)),
        "bearing_offset_deg": math.degrees(wrap_pi(math.atan2(v_ab[1], v_ab[0]) - lam)),
        "speed_A_mps": ua.speed_mps, "speed_B_mps": ub.speed_mps,
        "radius_A_m": ua.radius_m, "radius_B_m": ub.radius_m,
        "max_overload_A_g": ua.max_overload_g, "max_overload_B_g": ub.max_overload_g,
        "share": scenario.allocation.share,
    }
    if scenario.dimension == 3:
        share = p.pop("share")
        p.update({"altitude_difference_m": float(d[2]),
                  "flight_path_deg_A": math.degrees(ua.flight_path_rad),
                  "flight_path_deg_B": math.degrees(ub.flight_path_rad), "share": share})
    return p, lam

def grid_from_definition(d):
    """The :class:`Grid` of :meth:`Grid.definition` (as sent to the workers)."""
    both = d.get("other_side_offsets")
    return Grid(name=d["name"], axes=tuple((k, tuple(v)) for k, v in d["axes"].items()),
                fixed=tuple(d["fixed"].items()), side=d["side"], design=d["design"],
                other_side_offsets=None if both is None else tuple(both))
