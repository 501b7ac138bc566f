"""Scenario files (docs/scenario.md): strict loading into frozen
dataclasses.

Every rejection is a :class:`ScenarioError` whose message starts with the key it is about,
e.g. ``uav[2].radius_m: must be > 0, got -3.0``.
"""

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from designer.inputs.checks import (
    MAX_COORD_M,
    MAX_RADIUS_M,
    MAX_SPEED_MPS,
    ScenarioError,
    angle_rad,
    bool_value,
    bounds_value,
    no_unknown,
    number,
    read_toml,
    string,
    table,
    vec2,
)
from models.space import RESOLUTIONS, SIDES
from models.space import velocity as space_velocity

#: Most UAVs a scenario may hold (every pair is constrained: n(n-1)/2 of them).
MAX_UAVS = 4096  # issue 23: a bound on memory; 512 measured (docs/speed.md, "Swarms")
#: Objectives of the gain design ([design] objective).
OBJECTIVES = ("min_peak_overload", "min_energy", "min_time")


# ---------------------------------------------------------------- objects
@dataclass(frozen=True)
class Uav:
    """One UAV at t0 (SI units, heading in rad)."""

    name: str
    position_m: np.ndarray
    speed_mps: float
    heading_rad: float
    radius_m: float
    max_overload_g: float
    target_m: np.ndarray | None = None
    importance: float = 1.0
    #: False: an intruder or obstacle that keeps its initial velocity; the others clear it.
    cooperative: bool = True
    #: Climb angle (rad, + up) of a 3D scenario's UAV; 0 in 2D.
    flight_path_rad: float = 0.0

    @property
    def dimension(self):
        return len(self.position_m)

    @cached_property
    def velocity_mps(self):
        """The velocity at t0 (m/s), from the speed, heading (and climb angle): computed once
        (a design asks for it a dozen times), read-only."""
        if self.dimension == 3:
            v = space_velocity(self.speed_mps, self.heading_rad, self.flight_path_rad)
        else:
            v = self.speed_mps * np.array([np.cos(self.heading_rad), np.sin(self.heading_rad)])
        v = np.array(v, dtype=float)
        v.flags.writeable = False
        return v


@dataclass(frozen=True)
class Allocation:
    """How the velocity change is split (docs/scenario.md, [allocation])."""

    share: float = 0.5
    side: str = "auto"
    rule: str = "share"
    #: "cooperative" (the shares sum to 1) or "alone": each UAV clears the conflict by
    #: itself even if its partner flies straight (each takes the whole change; pairs only).
    guarantee: str = "cooperative"
    #: weights of the comprehensive index for rule "optimal": sum over UAVs of
    #: peak * peak_g/limit_g + energy * int(n^2 dt) + time * t_reach
    index_weights: tuple = (("peak", 1.0), ("energy", 0.0), ("time", 0.0))

    def weight(self, name):
        return dict(self.index_weights)[name]


@dataclass(frozen=True)
class DesignSettings:
    """Settings of the gain design (docs/scenario.md, [design])."""

    objective: str = "min_peak_overload"
    N: float | None = None
    b1: float | None = None
    N_bounds: tuple = (1.5, 10.0)
    b1_bounds: tuple = (0.01, 5.0)
    t_reach_max_s: float | None = None
    refine_aim: bool = True
    aim_distance_m: float | None = None
    terminal_fraction: float = 0.01
    #: 3D only: how the relative velocity is turned onto the cone (models.space.RESOLUTIONS).
    resolution: str = "minimal"

    @property
    def N_range(self):
        return (self.N, self.N) if self.N is not None else self.N_bounds

    @property
    def b1_range(self):
        return (self.b1, self.b1) if self.b1 is not None else self.b1_bounds


UAV_KEYS = {"name", "position_m", "speed_mps", "heading_rad", "heading_deg", "radius_m",
            "max_overload_g", "target_m", "importance", "cooperative", "flight_path_rad",
            "flight_path_deg"}
ALLOCATION_KEYS = {"share", "side", "rule", "index_weights", "guarantee"}
GUARANTEES = ("cooperative", "alone")
ALLOCATION_RULES = ("share", "importance", "optimal")
INDEX_KEYS = ("peak", "energy", "time")
DESIGN_KEYS = {"objective", "N", "b1", "N_bounds", "b1_bounds", "t_reach_max_s", "refine_aim",
               "resolution",
               "aim_distance_m", "terminal_fraction"}
TOP_KEYS = {"name", "uav", "allocation", "design"}


def parse_uav(d, index, path=None):
    """Validate one ``[[uav]]`` table (index from 1 in messages)."""
    path = path or f"uav[{index}]."
    if not isinstance(d, dict):
        raise ScenarioError(f"{path[:-1]}: must be a table, got {type(d).__name__}")
    no_unknown(d, UAV_KEYS, path)
    name = string(d, "name", path, default=default_name(index))
    if not name.strip():
        raise ScenarioError(f"{path}name: must be a non-empty name (messages and results name "
                            f"the UAV by it), got {name!r}")
    if "heading_rad" in d and "heading_deg" in d:
        raise ScenarioError(f"{path}heading_deg: give heading_rad or heading_deg, not both")
    if "heading_rad" in d:
        hdg = angle_rad(d, "heading_rad", path)
    elif "heading_deg" in d:
        hdg = math.radians(number(d, "heading_deg", path))
    else:
        raise ScenarioError(f"{path}heading_rad: required key is missing (or give heading_deg)")
    position = vector(d, "position_m", path, required=True)
    target = vector(d, "target_m", path)
    if target is not None and len(target) != len(position):
        raise ScenarioError(f"{path}target_m: must have the dimension of position_m "
                            f"({len(position)}), got {len(target)} numbers")
    fpa = 0.0
    if "flight_path_rad" in d and "flight_path_deg" in d:
        raise ScenarioError(f"{path}flight_path_deg: give flight_path_rad or flight_path_deg, "
                            "not both")
    for key, scale in (("flight_path_rad", 1.0), ("flight_path_deg", math.pi / 180.0)):
        if key in d:
            if len(position) != 3:
                raise ScenarioError(f"{path}{key}: a climb angle needs 3D positions [x, y, z]")
            lim = 90.0 if key.endswith("deg") else math.pi / 2
            fpa = number(d, key, path, lo=-lim, hi=lim, lo_open=True, hi_open=True) * scale
    return Uav(
        name=name,
        position_m=position,
        flight_path_rad=fpa,
        speed_mps=number(d, "speed_mps", path, required=True, lo=0.0, lo_open=True,
                       hi=MAX_SPEED_MPS),
        heading_rad=hdg,
        radius_m=number(d, "radius_m", path, required=True, lo=0.0, lo_open=True,
                      hi=MAX_RADIUS_M),
        max_overload_g=number(d, "max_overload_g", path, required=True, lo=0.0, lo_open=True),
        target_m=target,
        importance=number(d, "importance", path, default=1.0, lo=0.0, lo_open=True),
        cooperative=bool_value(d, "cooperative", path, default=True),
    )


def vector(d, key, path, *, required=False):
    """A position: [x, y] (a planar scenario) or [x, y, z] (3D, z up)."""
    v = d.get(key)
    if isinstance(v, list) and len(v) == 3:
        try:  # each coordinate checked as vec2 checks them
            xy, yz = vec2({key: v[:2]}, key, path), vec2({key: v[1:]}, key, path)
        except ScenarioError:
            raise ScenarioError(f"{path}{key}: must be a list of two or three finite numbers "
                                f"within [-{MAX_COORD_M:g}, {MAX_COORD_M:g}] m, "
                                f"got {v!r}") from None
        return np.array([xy[0], xy[1], yz[1]])
    if isinstance(v, list) and len(v) not in (2, 3):
        raise ScenarioError(f"{path}{key}: must be a list of two numbers [x, y] or three "
                            f"[x, y, z], got {v!r}")
    return vec2(d, key, path, required=required)


def default_name(index):
    """"A", "B", ... "Z" for the first 26 UAVs (index from 1), then "U27", ..."""
    return chr(ord("A") + index - 1) if index <= 26 else f"U{index}"


def parse_allocation(d, path="allocation.", *, fleet=False):
    no_unknown(d, ALLOCATION_KEYS, path)
    if fleet:  # a fleet splits every conflict by importance (docs/scenario.md, "Fleets")
        if "share" in d:
            raise ScenarioError(f"{path}share: belongs to pair designs; a fleet (more than two "
                                "UAVs, or a non-cooperative one) splits each conflict by "
                                "importance")
        rule = string(d, "rule", path, default="importance", choices=("importance",))
        if string(d, "guarantee", path, default="cooperative",
                  choices=GUARANTEES) == "alone":
            raise ScenarioError(f"{path}guarantee: \"alone\" is for pair designs; a fleet's "
                                "joint allocation shares each conflict (more than two UAVs, or "
                                "a non-cooperative one): use \"cooperative\", and read each "
                                "UAV's separation alone in a pair's `alone`")
        return Allocation(share=0.5, side=string(d, "side", path, default="auto",
                                                 choices=("auto",)), rule=rule)
    w = table(d, "index_weights", path)
    no_unknown(w, set(INDEX_KEYS), f"{path}index_weights.")
    defaults = {"peak": 1.0, "energy": 0.0, "time": 0.0}
    weights = tuple((k, number(w, k, f"{path}index_weights.", default=defaults[k], lo=0.0))
                    for k in INDEX_KEYS)
    if "index_weights" in d and not any(v > 0 for _, v in weights):
        raise ScenarioError(f"{path}index_weights: at least one weight must be > 0")
    return Allocation(
        share=number(d, "share", path, default=0.5, lo=0.0, hi=1.0),
        side=string(d, "side", path, default="auto",
                    choices=("auto", "left", "right", "up", "down")),
        rule=string(d, "rule", path, default="share", choices=ALLOCATION_RULES),
        index_weights=weights,
        guarantee=_guarantee(d, path),
    )


def _guarantee(d, path):
    g = string(d, "guarantee", path, default="cooperative", choices=GUARANTEES)
    if g == "alone" and "share" in d:
        raise ScenarioError(f"{path}guarantee: \"alone\" gives each UAV the whole change "
                            f"(the shares sum to 2); remove {path}share")
    if g == "alone" and d.get("rule", "share") != "share":
        raise ScenarioError(f"{path}guarantee: \"alone\" fixes each UAV's share at 1; the "
                            f"rule {d.get('rule')!r} chooses a share: remove {path}rule")
    return g


def parse_design(d, path="design."):
    no_unknown(d, DESIGN_KEYS, path)
    return DesignSettings(
        objective=string(d, "objective", path, default="min_peak_overload", choices=OBJECTIVES),
        N=number(d, "N", path, lo=1.0, lo_open=True),
        b1=number(d, "b1", path, lo=0.0, lo_open=True),
        N_bounds=bounds_value(d, "N_bounds", path, (1.5, 10.0), lo=1.0, lo_open=True),
        b1_bounds=bounds_value(d, "b1_bounds", path, (0.01, 5.0), lo=0.0, lo_open=True),
        t_reach_max_s=number(d, "t_reach_max_s", path, lo=0.0, lo_open=True),
        refine_aim=bool_value(d, "refine_aim", path, default=True),
        aim_distance_m=number(d, "aim_distance_m", path, lo=0.0, lo_open=True),
        terminal_fraction=number(d, "terminal_fraction", path, default=0.01, lo=1e-4, hi=0.2),
        resolution=string(d, "resolution", path, default="minimal", choices=RESOLUTIONS),
    )


@dataclass(frozen=True)
class Scenario:
    """An encounter to design for (docs/scenario.md): a pair, or a fleet."""

    uavs: tuple
    name: str = "scenario"
    allocation: Allocation = field(default_factory=Allocation)
    design: DesignSettings = field(default_factory=DesignSettings)
    #: The errors of real flight ([uncertainty], designer.inputs.uncertainty), if declared.
    uncertainty: object = None
    #: How a pair switches back to its targets ([phase2], designer.inputs.phase2).
    phase2: object = None

    @property
    def dimension(self):
        """2 (the plane) or 3 (z up)."""
        return self.uavs[0].dimension

    @property
    def is_fleet(self):
        """More than two UAVs, or a non-cooperative one: designed by :mod:`designer.gains.fleet`."""
        return len(self.uavs) > 2 or not all(u.cooperative for u in self.uavs)

    @classmethod
    def from_dict(cls, data, *, default_name="scenario"):
        """Validate a parsed TOML document."""
        if not isinstance(data, dict):
            raise ScenarioError("scenario: must be a TOML table")
        from designer.inputs import phase2, uncertainty  # [uncertainty], [phase2]

        data, errors = uncertainty.split(data)
        data, switching = phase2.split(data)
        no_unknown(data, TOP_KEYS, "")
        name = string(data, "name", "", default=default_name)
        uavs = data.get("uav")
        if uavs is None:
            raise ScenarioError("uav: required: two or more [[uav]] tables")
        if not isinstance(uavs, list):
            raise ScenarioError("uav: must be an array of tables [[uav]]")
        if len(uavs) < 2:
            raise ScenarioError(f"uav: a design needs two or more [[uav]] tables, got {len(uavs)}")
        if len(uavs) > MAX_UAVS:
            raise ScenarioError(f"uav: at most {MAX_UAVS} [[uav]] tables, got {len(uavs)}")
        parsed = tuple(parse_uav(u, i + 1) for i, u in enumerate(uavs))
        seen = {}
        for i, u in enumerate(parsed):
            if u.name in seen:
                raise ScenarioError(f"uav[{i + 1}].name: UAV names must differ; "
                                    f"uav[{seen[u.name]}] "
                                    f"is {u.name!r} too")
            seen[u.name] = i + 1
        dims = {u.dimension for u in parsed}
        if len(dims) > 1:
            first = next(i for i, u in enumerate(parsed) if u.dimension != parsed[0].dimension)
            raise ScenarioError(f"uav[{first + 1}].position_m: every UAV needs the dimension of "
                                f"uav[1] ({parsed[0].dimension}); one dimension per scenario")
        design = table(data, "design", "")
        fleet = len(parsed) > 2 or not all(u.cooperative for u in parsed)
        side = table(data, "allocation", "").get("side", "auto")
        if dims == {3}:
            res = design.get("resolution", "minimal")  # its type is checked by parse_design
            if isinstance(res, str) and res in SIDES and side not in SIDES[res]:
                raise ScenarioError(f"allocation.side: with resolution {res!r} the side is one "
                                    f"of {', '.join(map(repr, SIDES[res]))}, got {side!r}")
        else:
            if "resolution" in design:
                raise ScenarioError("design.resolution: only for 3D scenarios (positions "
                                    "[x, y, z])")
            if side in ("up", "down"):
                raise ScenarioError(f"allocation.side: {side!r} is for 3D vertical resolutions; "
                                    "in the plane the side is 'auto', 'left' or 'right'")
        phase2.check(switching, parsed, fleet=fleet, dimension=parsed[0].dimension)
        return cls(
            uavs=parsed,
            name=name,
            allocation=parse_allocation(table(data, "allocation", ""), fleet=fleet),
            design=parse_design(design),
            uncertainty=errors,
            phase2=switching,
        )

    @classmethod
    def from_toml(cls, path):
        """Read and validate a scenario file; raises ScenarioError for any problem."""
        data = read_toml(path)
        stem = str(path).replace("\\", "/").rsplit("/", 1)[-1].rsplit(".", 1)[0]
        return cls.from_dict(data, default_name=stem)


