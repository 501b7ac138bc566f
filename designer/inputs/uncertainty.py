"""The ``[uncertainty]`` table of a scenario: the errors of real flight (CONTRACT.md section 8,
docs/dispersion.md).

A scenario may hold ``[uncertainty]`` (every key optional, default 0: no error), and each
``[[uav]]`` may carry the same keys, which override the table's for that UAV.
``--uncertainty FILE.toml`` reads a file holding the same ``[uncertainty]`` table (and,
optionally, ``[[uav]]`` tables of overrides, matched by ``name``). The robust design's keys
``[design] loss_probability`` and ``dispersion_runs`` are read here too (the design's own
settings stay those of :class:`designer.inputs.scenario.DesignSettings`).

Every rejection is a :class:`ScenarioError` whose message starts with the key.
"""

from dataclasses import dataclass, field, fields, replace

from designer.inputs.checks import ScenarioError, no_unknown, number, read_toml, table


@dataclass(frozen=True)
class Errors:
    """One UAV's error model (SI, except the angles in degrees as the file gives them)."""

    lag_s: float = 0.0
    start_delay_s: float = 0.0
    position_sigma_m: float = 0.0
    position_bias_sigma_m: float = 0.0
    los_sigma_deg: float = 0.0
    los_bias_sigma_deg: float = 0.0
    speed_error: float = 0.0
    noncompliance: float = 0.0

    @property
    def zero(self):
        return all(getattr(self, f.name) == 0.0 for f in fields(self))

    def as_dict(self):
        return {f.name: getattr(self, f.name) for f in fields(self)}


#: Keys per UAV (the scenario-wide ones are these plus :data:`GLOBAL_KEYS`), their ranges.
UAV_RANGES = {
    "lag_s": (0.0, 60.0), "start_delay_s": (0.0, 600.0),
    "position_sigma_m": (0.0, 1e5), "position_bias_sigma_m": (0.0, 1e5),
    "los_sigma_deg": (0.0, 90.0), "los_bias_sigma_deg": (0.0, 90.0),
    "speed_error": (0.0, 0.5), "noncompliance": (0.0, 1.0),
}
#: Keys of the whole flight only (one wind, one guidance period).
GLOBAL_KEYS = ("wind_mps", "update_s")
UNCERTAINTY_KEYS = set(UAV_RANGES) | set(GLOBAL_KEYS)
#: The robust design's keys, in ``[design]``.
ROBUST_KEYS = ("loss_probability", "dispersion_runs")
DEFAULT_UPDATE_S = 0.01
DEFAULT_DISPERSION_RUNS = 4000


@dataclass(frozen=True)
class Uncertainty:
    """The errors of a scenario: per UAV (by name), one wind and one guidance update."""

    default: Errors = field(default_factory=Errors)
    per_uav: tuple = ()  # ((name, Errors), ...) for the UAVs with overrides
    wind_mps: float = 0.0
    update_s: float = DEFAULT_UPDATE_S
    #: The robust design's target ([design] loss_probability), None: a plain design.
    loss_probability: float | None = None
    dispersion_runs: int = DEFAULT_DISPERSION_RUNS
    #: Whether the scenario (or file) declared an [uncertainty] table at all.
    declared: bool = False

    def of(self, name):
        """The errors of the UAV called ``name``."""
        return dict(self.per_uav).get(name, self.default)

    @property
    def zero(self):
        return (self.wind_mps == 0.0 and self.default.zero
                and all(e.zero for _, e in self.per_uav))

    def as_dict(self, names=None):
        """The table as written in a dispersion file: the scenario-wide values, and each
        UAV's when it differs."""
        out = {**self.default.as_dict(), "wind_mps": self.wind_mps, "update_s": self.update_s}
        if self.per_uav:
            out["uav"] = {n: e.as_dict() for n, e in self.per_uav}
        return out


def _errors(d, path, base):
    vals = {}
    for k, (lo, hi) in UAV_RANGES.items():
        v = number(d, k, path, lo=lo, hi=hi)
        if v is not None:
            vals[k] = v
    return replace(base, **vals)


def parse(data, uav_tables, *, where="", design=None):
    """The :class:`Uncertainty` of an ``[uncertainty]`` table ``data`` (a dict, maybe empty),
    the per-UAV override dicts ``uav_tables`` ((path, name, dict) each) and the robust keys
    of ``design`` (a dict)."""
    path = f"{where}uncertainty."
    if not isinstance(data, dict):
        raise ScenarioError(f"{path[:-1]}: must be a table [uncertainty]")
    no_unknown(data, UNCERTAINTY_KEYS, path)
    default = _errors(data, path, Errors())
    wind = number(data, "wind_mps", path, default=0.0, lo=0.0, hi=200.0)
    update = number(data, "update_s", path, default=DEFAULT_UPDATE_S, lo=1e-4, hi=10.0)
    per = []
    for upath, name, d in uav_tables:
        if d:
            per.append((name, _errors(d, upath, default)))
    lp, runs = None, DEFAULT_DISPERSION_RUNS
    if design:
        lp = number(design, "loss_probability", "design.", lo=0.0, hi=1.0, lo_open=True,
                    hi_open=True)
        r = design.get("dispersion_runs", DEFAULT_DISPERSION_RUNS)
        if isinstance(r, bool) or not isinstance(r, int) or not 100 <= r <= 10_000_000:
            raise ScenarioError("design.dispersion_runs: must be an integer in [100, 10000000], "
                                f"got {r!r}")
        runs = r
        if "dispersion_runs" in design and lp is None:
            raise ScenarioError("design.dispersion_runs: belongs to a robust design; give "
                                "design.loss_probability too")
    return Uncertainty(default=default, per_uav=tuple(per), wind_mps=wind, update_s=update,
                       loss_probability=lp, dispersion_runs=runs,
                       declared=bool(data) or bool(per))


def split(data):
    """Take the uncertainty keys out of a parsed scenario document: returns (the document
    without them, its :class:`Uncertainty`). The hook of
    :meth:`designer.inputs.scenario.Scenario.from_dict`."""
    if not isinstance(data, dict):
        return data, Uncertainty()
    data = dict(data)
    unc = data.pop("uncertainty", {})
    design = data.get("design")
    robust = {}
    if isinstance(design, dict) and any(k in design for k in ROBUST_KEYS):
        design = dict(design)
        robust = {k: design.pop(k) for k in ROBUST_KEYS if k in design}
        data["design"] = design
    uavs = data.get("uav")
    overrides = []
    if isinstance(uavs, list):
        cleaned = []
        for i, u in enumerate(uavs):
            if isinstance(u, dict) and any(k in u for k in UAV_RANGES):
                u = dict(u)
                own = {k: u.pop(k) for k in list(u) if k in UAV_RANGES}
                name = u.get("name") if isinstance(u.get("name"), str) else _default(i + 1)
                overrides.append((f"uav[{i + 1}].", name, own))
            cleaned.append(u)
        data["uav"] = cleaned
    out = parse(unc, overrides, design=robust)
    if out.loss_probability is not None and not out.declared:
        raise ScenarioError("design.loss_probability: a robust design needs an [uncertainty] "
                            "table (the errors it must hold under)")
    return data, out


def _default(index):
    return chr(ord("A") + index - 1) if index <= 26 else f"U{index}"


def from_file(path, names):
    """The :class:`Uncertainty` of ``--uncertainty FILE.toml``: an ``[uncertainty]`` table,
    optionally ``[[uav]]`` tables of overrides (each with the ``name`` of a scenario UAV)."""
    data = read_toml(path)
    no_unknown(data, {"uncertainty", "uav"}, f"{path}: ")
    unc = table(data, "uncertainty", f"{path}: ")
    tables = data.get("uav", [])
    if not isinstance(tables, list):
        raise ScenarioError(f"{path}: uav: must be an array of tables [[uav]]")
    overrides = []
    for i, u in enumerate(tables):
        p = f"{path}: uav[{i + 1}]."
        if not isinstance(u, dict):
            raise ScenarioError(f"{p[:-1]}: must be a table")
        no_unknown(u, set(UAV_RANGES) | {"name"}, p)
        name = u.get("name")
        if name is None:
            raise ScenarioError(f"{p}name: required (the UAV of the scenario this override "
                                f"is for: {', '.join(names)})")
        if name not in names:
            raise ScenarioError(f"{p}name: must name a UAV of the scenario "
                                f"({', '.join(names)}), got {name!r}")
        overrides.append((p, name, {k: v for k, v in u.items() if k != "name"}))
    return parse(unc, overrides, where=f"{path}: ")
