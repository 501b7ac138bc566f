"""Scenario files (CONTRACT.md section 1): strict loading into frozen dataclasses.

Every rejection is a :class:`ScenarioError` whose message starts with the key it is about,
e.g. ``uav[2].radius_m: must be > 0, got -3.0``.
"""

from dataclasses import dataclass, field
import math
import tomllib

import numpy as np

from designer.nlp import OBJECTIVES


class ScenarioError(ValueError):
    """A scenario or grid file is not valid (bad input: exit code 2)."""


# ---------------------------------------------------------------- checkers
def _num(d, key, path, *, default=None, required=False, lo=None, hi=None, lo_open=False,
         hi_open=False):
    if key not in d:
        if required:
            raise ScenarioError(f"{path}{key}: required key is missing")
        return default
    v = d[key]
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise ScenarioError(f"{path}{key}: must be a number, got {type(v).__name__} {v!r}")
    v = _as_float(v)
    if not math.isfinite(v):
        raise ScenarioError(f"{path}{key}: must be a finite number, got {v!r}")
    if lo is None and hi is None:
        return v
    rng = _range_text(lo, hi, lo_open, hi_open)
    if lo is not None and (v < lo or (lo_open and v == lo)):
        raise ScenarioError(f"{path}{key}: must be {rng}, got {v!r}")
    if hi is not None and (v > hi or (hi_open and v == hi)):
        raise ScenarioError(f"{path}{key}: must be {rng}, got {v!r}")
    return v


def _as_float(v):
    """float(v), with integers too large for a float (TOML allows them) becoming inf."""
    try:
        return float(v)
    except OverflowError:
        return math.inf if v > 0 else -math.inf


def _range_text(lo, hi, lo_open, hi_open):
    if lo is not None and hi is not None:
        return f"in {'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"
    if lo is not None:
        return f"{'>' if lo_open else '>='} {lo:g}"
    return f"{'<' if hi_open else '<='} {hi:g}"


#: Magnitude limits that keep every squared quantity of the geometry finite (a 1e200 m
#: radius overflowed r_sum**2 in the cone); far beyond any UAV encounter.
MAX_COORD_M = 1e9
MAX_RADIUS_M = 1e8
MAX_SPEED_MPS = 1e5


def _vec2(d, key, path, *, required=False, bound=MAX_COORD_M):
    if key not in d:
        if required:
            raise ScenarioError(f"{path}{key}: required key is missing")
        return None
    v = d[key]
    if not isinstance(v, list) or len(v) != 2:
        raise ScenarioError(f"{path}{key}: must be a list of two numbers [x, y], got {v!r}")
    out = []
    for x in v:
        if (isinstance(x, bool) or not isinstance(x, int | float)
                or not math.isfinite(_as_float(x))):
            raise ScenarioError(f"{path}{key}: must be a list of two finite numbers, got {v!r}")
        if abs(float(x)) > bound:
            raise ScenarioError(f"{path}{key}: coordinates must be in [-{bound:g}, {bound:g}] m, "
                                f"got {v!r}")
        out.append(float(x))
    return np.array(out)


def _bounds(d, key, path, default, *, lo, lo_open):
    if key not in d:
        return default
    v = d[key]
    if not isinstance(v, list) or len(v) != 2:
        raise ScenarioError(f"{path}{key}: must be a list [low, high], got {v!r}")
    tmp = {"low": v[0], "high": v[1]}
    low = _num(tmp, "low", f"{path}{key}.", lo=lo, lo_open=lo_open)
    high = _num(tmp, "high", f"{path}{key}.", lo=lo, lo_open=lo_open)
    if low > high:
        raise ScenarioError(f"{path}{key}: low must be <= high, got [{low:g}, {high:g}]")
    return (low, high)


def _str(d, key, path, *, default, choices=None):
    if key not in d:
        return default
    v = d[key]
    if not isinstance(v, str):
        raise ScenarioError(f"{path}{key}: must be a string, got {type(v).__name__} {v!r}")
    if choices is not None and v not in choices:
        raise ScenarioError(f"{path}{key}: must be one of {', '.join(map(repr, choices))}, got {v!r}")
    return v


def _bool(d, key, path, *, default):
    if key not in d:
        return default
    v = d[key]
    if not isinstance(v, bool):
        raise ScenarioError(f"{path}{key}: must be true or false, got {v!r}")
    return v


def _table(d, key, path):
    if key not in d:
        return {}
    v = d[key]
    if not isinstance(v, dict):
        raise ScenarioError(f"{path}{key}: must be a table [{key}], got {type(v).__name__}")
    return v


def _no_unknown(d, allowed, path):
    for k in d:
        if k not in allowed:
            raise ScenarioError(f"{path}{k}: unknown key (allowed: {', '.join(sorted(allowed))})")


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

    @property
    def velocity_mps(self):
        return self.speed_mps * np.array([np.cos(self.heading_rad), np.sin(self.heading_rad)])


@dataclass(frozen=True)
class Allocation:
    """How the velocity change is split (CONTRACT.md, [allocation])."""

    share: float = 0.5
    side: str = "auto"
    rule: str = "share"
    #: weights of the comprehensive index for rule "optimal": sum over UAVs of
    #: peak * peak_g/limit_g + energy * int(n^2 dt) + time * t_reach
    index_weights: tuple = (("peak", 1.0), ("energy", 0.0), ("time", 0.0))

    def weight(self, name):
        return dict(self.index_weights)[name]


@dataclass(frozen=True)
class DesignSettings:
    """Settings of the gain design (CONTRACT.md, [design])."""

    objective: str = "min_peak_overload"
    N: float | None = None
    b1: float | None = None
    N_bounds: tuple = (1.5, 10.0)
    b1_bounds: tuple = (0.01, 5.0)
    t_reach_max_s: float | None = None
    refine_aim: bool = True
    aim_distance_m: float | None = None
    terminal_fraction: float = 0.01

    @property
    def N_range(self):
        return (self.N, self.N) if self.N is not None else self.N_bounds

    @property
    def b1_range(self):
        return (self.b1, self.b1) if self.b1 is not None else self.b1_bounds


UAV_KEYS = {"name", "position_m", "speed_mps", "heading_rad", "heading_deg", "radius_m",
            "max_overload_g", "target_m", "importance"}
ALLOCATION_KEYS = {"share", "side", "rule", "index_weights"}
ALLOCATION_RULES = ("share", "importance", "optimal")
INDEX_KEYS = ("peak", "energy", "time")
DESIGN_KEYS = {"objective", "N", "b1", "N_bounds", "b1_bounds", "t_reach_max_s", "refine_aim",
               "aim_distance_m", "terminal_fraction"}
TOP_KEYS = {"name", "uav", "allocation", "design"}


def parse_uav(d, index, path=None):
    """Validate one ``[[uav]]`` table (index from 1 in messages)."""
    path = path or f"uav[{index}]."
    if not isinstance(d, dict):
        raise ScenarioError(f"{path[:-1]}: must be a table, got {type(d).__name__}")
    _no_unknown(d, UAV_KEYS, path)
    name = _str(d, "name", path, default="AB"[index - 1] if index <= 2 else f"U{index}")
    if "heading_rad" in d and "heading_deg" in d:
        raise ScenarioError(f"{path}heading_deg: give heading_rad or heading_deg, not both")
    if "heading_rad" in d:
        hdg = _num(d, "heading_rad", path)
    elif "heading_deg" in d:
        hdg = math.radians(_num(d, "heading_deg", path))
    else:
        raise ScenarioError(f"{path}heading_rad: required key is missing (or give heading_deg)")
    return Uav(
        name=name,
        position_m=_vec2(d, "position_m", path, required=True),
        speed_mps=_num(d, "speed_mps", path, required=True, lo=0.0, lo_open=True,
                       hi=MAX_SPEED_MPS),
        heading_rad=hdg,
        radius_m=_num(d, "radius_m", path, required=True, lo=0.0, lo_open=True,
                      hi=MAX_RADIUS_M),
        max_overload_g=_num(d, "max_overload_g", path, required=True, lo=0.0, lo_open=True),
        target_m=_vec2(d, "target_m", path),
        importance=_num(d, "importance", path, default=1.0, lo=0.0, lo_open=True),
    )


def parse_allocation(d, path="allocation."):
    _no_unknown(d, ALLOCATION_KEYS, path)
    w = _table(d, "index_weights", path)
    _no_unknown(w, set(INDEX_KEYS), f"{path}index_weights.")
    defaults = {"peak": 1.0, "energy": 0.0, "time": 0.0}
    weights = tuple((k, _num(w, k, f"{path}index_weights.", default=defaults[k], lo=0.0))
                    for k in INDEX_KEYS)
    if "index_weights" in d and not any(v > 0 for _, v in weights):
        raise ScenarioError(f"{path}index_weights: at least one weight must be > 0")
    return Allocation(
        share=_num(d, "share", path, default=0.5, lo=0.0, hi=1.0),
        side=_str(d, "side", path, default="auto", choices=("auto", "left", "right")),
        rule=_str(d, "rule", path, default="share", choices=ALLOCATION_RULES),
        index_weights=weights,
    )


def parse_design(d, path="design."):
    _no_unknown(d, DESIGN_KEYS, path)
    return DesignSettings(
        objective=_str(d, "objective", path, default="min_peak_overload", choices=OBJECTIVES),
        N=_num(d, "N", path, lo=1.0, lo_open=True),
        b1=_num(d, "b1", path, lo=0.0, lo_open=True),
        N_bounds=_bounds(d, "N_bounds", path, (1.5, 10.0), lo=1.0, lo_open=True),
        b1_bounds=_bounds(d, "b1_bounds", path, (0.01, 5.0), lo=0.0, lo_open=True),
        t_reach_max_s=_num(d, "t_reach_max_s", path, lo=0.0, lo_open=True),
        refine_aim=_bool(d, "refine_aim", path, default=True),
        aim_distance_m=_num(d, "aim_distance_m", path, lo=0.0, lo_open=True),
        terminal_fraction=_num(d, "terminal_fraction", path, default=0.01, lo=1e-4, hi=0.2),
    )


@dataclass(frozen=True)
class Scenario:
    """A pair encounter to design for (CONTRACT.md section 1)."""

    uavs: tuple
    name: str = "scenario"
    allocation: Allocation = field(default_factory=Allocation)
    design: DesignSettings = field(default_factory=DesignSettings)

    @classmethod
    def from_dict(cls, data, *, default_name="scenario"):
        """Validate a parsed TOML document."""
        if not isinstance(data, dict):
            raise ScenarioError("scenario: must be a TOML table")
        _no_unknown(data, TOP_KEYS, "")
        name = _str(data, "name", "", default=default_name)
        uavs = data.get("uav")
        if uavs is None:
            raise ScenarioError("uav: required: two [[uav]] tables")
        if not isinstance(uavs, list):
            raise ScenarioError("uav: must be an array of tables [[uav]]")
        if len(uavs) != 2:
            raise ScenarioError(f"uav: a pair design needs exactly two [[uav]] tables, got {len(uavs)}")
        parsed = tuple(parse_uav(u, i + 1) for i, u in enumerate(uavs))
        if parsed[0].name == parsed[1].name:
            raise ScenarioError(f"uav[2].name: the two UAVs need different names, both are {parsed[0].name!r}")
        return cls(
            uavs=parsed,
            name=name,
            allocation=parse_allocation(_table(data, "allocation", "")),
            design=parse_design(_table(data, "design", "")),
        )

    @classmethod
    def from_toml(cls, path):
        """Read and validate a scenario file; raises ScenarioError for any problem."""
        data = read_toml(path)
        stem = str(path).replace("\\", "/").rsplit("/", 1)[-1].rsplit(".", 1)[0]
        return cls.from_dict(data, default_name=stem)


def read_toml(path):
    """Parse a TOML file; every failure becomes a ScenarioError naming the file."""
    try:
        with open(path, "rb") as fh:
            raw = fh.read()
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read the file ({exc.strerror or exc})") from None
    except ValueError as exc:  # e.g. an embedded NUL byte in the path
        raise ScenarioError(f"{path!r}: cannot read the file ({exc})") from None
    try:
        return tomllib.loads(raw.decode("utf-8"))
    except UnicodeDecodeError:
        raise ScenarioError(f"{path}: not a TOML file (not UTF-8 text)") from None
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML ({exc})") from None
    except RecursionError:  # tomllib recurses on nested arrays and inline tables
        raise ScenarioError(f"{path}: not a usable TOML file (arrays or tables nested too deeply)") from None
