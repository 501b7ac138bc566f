"""Strict reading of TOML input: the file, and checkers for each kind of value.

Every rejection is a :class:`ScenarioError` whose message starts with the key it is about,
e.g. ``uav[2].radius_m: must be > 0, got -3.0``.
"""

import math
import tomllib


class ScenarioError(ValueError):
    """A scenario or grid file is not valid (bad input: exit code 2)."""


def number(d, key, path, *, default=None, required=False, lo=None, hi=None, lo_open=False,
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


def angle_rad(d, key, path, *, default=None, required=False):
    """An angle in radians: any finite number (docs/scenario.md), a direction being periodic
    (``heading_rad = 7.0`` is the direction of 7 - 2*pi). The value is kept as given.
    """
    return number(d, key, path, default=default, required=required)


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


def vec2(d, key, path, *, required=False, bound=MAX_COORD_M):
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
    import numpy as np  # here: reading a scenario's words needs no numpy (the CLI's start)

    return np.array(out)


def bounds_value(d, key, path, default, *, lo, lo_open):
    if key not in d:
        return default
    v = d[key]
    if not isinstance(v, list) or len(v) != 2:
        raise ScenarioError(f"{path}{key}: must be a list [low, high], got {v!r}")
    tmp = {"low": v[0], "high": v[1]}
    low = number(tmp, "low", f"{path}{key}.", lo=lo, lo_open=lo_open)
    high = number(tmp, "high", f"{path}{key}.", lo=lo, lo_open=lo_open)
    if low > high:
        raise ScenarioError(f"{path}{key}: low must be <= high, got [{low:g}, {high:g}]")
    return (low, high)


def string(d, key, path, *, default, choices=None):
    if key not in d:
        return default
    v = d[key]
    if not isinstance(v, str):
        raise ScenarioError(f"{path}{key}: must be a string, got {type(v).__name__} {v!r}")
    if choices is not None and v not in choices:
        allowed = ", ".join(map(repr, choices))
        raise ScenarioError(f"{path}{key}: must be one of {allowed}, got {v!r}")
    return v


def bool_value(d, key, path, *, default):
    if key not in d:
        return default
    v = d[key]
    if not isinstance(v, bool):
        raise ScenarioError(f"{path}{key}: must be true or false, got {v!r}")
    return v


def table(d, key, path):
    if key not in d:
        return {}
    v = d[key]
    if not isinstance(v, dict):
        raise ScenarioError(f"{path}{key}: must be a table [{key}], got {type(v).__name__}")
    return v


def no_unknown(d, allowed, path):
    for k in d:
        if k not in allowed:
            raise ScenarioError(f"{path}{k}: unknown key (allowed: {', '.join(sorted(allowed))})")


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
        # "utf-8-sig": a byte-order mark (some editors write one) is not TOML, but harmless
        return tomllib.loads(raw.decode("utf-8-sig"))
    except UnicodeDecodeError:
        raise ScenarioError(f"{path}: not a TOML file (not UTF-8 text)") from None
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML ({exc})") from None
    except RecursionError:  # tomllib recurses on nested arrays and inline tables
        raise ScenarioError(
            f"{path}: not a usable TOML file (arrays or tables nested too deeply)") from None
