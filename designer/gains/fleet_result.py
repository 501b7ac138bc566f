"""The typed result of a fleet design and its JSON, schema ``designer.design/3``
(docs/results.md, "Fleets"). :meth:`FleetResult.to_dict` is the only place that layout lives.
"""

from dataclasses import dataclass, field

import numpy as np

from designer.flight.space import SpaceUav
from designer.gains.result import (
    Mission,
    Phase2Record,
    SolverRecord,
    Status,
    _gains,
    _gains_dict,
    _settings,
    _settings_dict,
    _vec,
)
from designer.gains.space_phase2 import phase2_uav
from designer.inputs.scenario import DesignSettings
from designer.version import __version__
from models.law import OffsetGains

SCHEMA_FLEET = "designer.design/3"
#: The manoeuvre plane of a planar design: the x-y plane (docs/law.md, fleets).
PLANE_2D = ((1.0, 0.0), (0.0, 1.0))


@dataclass(frozen=True, kw_only=True)
class FleetUav:
    """One UAV of a fleet result; ``gains`` None: it keeps its initial velocity."""

    name: str
    cooperative: bool
    importance: float
    initial_position_m: np.ndarray
    initial_velocity_mps: np.ndarray
    radius_m: float
    max_overload_g: float
    gains: OffsetGains | None = None
    new_velocity_mps: np.ndarray | None = None
    psi0_rad: float | None = None
    theta0_rad: float | None = None
    aim_point_m: np.ndarray | None = None
    frame_velocity_mps: np.ndarray | None = None
    relative_speed_mps: float | None = None
    aim_distance_m: float | None = None
    t_reach_s: float | None = None
    peak_overload_g: float | None = None
    needed_overload_g: float | None = None
    solver: SolverRecord | None = None
    message: str | None = None
    #: The manoeuvre plane (e1, e2): x-y in a planar fleet (docs/fleets.md).
    plane_basis: tuple | None = None
    #: Phase 2 back to its target, when it has one.
    phase2: Phase2Record | None = None

    @property
    def manoeuvres(self):
        return self.gains is not None

    def to_dict(self, *, reproducible=False):
        out = {"name": self.name, "cooperative": self.cooperative,
               "importance": self.importance,
               "initial_position_m": _vec(self.initial_position_m),
               "initial_velocity_mps": _vec(self.initial_velocity_mps),
               "radius_m": self.radius_m, "max_overload_g": self.max_overload_g,
               "gains": _gains_dict(self.gains)}
        if self.theta0_rad is not None:
            out.update({
                "plane_basis": [_vec(e) for e in (self.plane_basis or PLANE_2D)],
                "new_velocity_mps": _vec(self.new_velocity_mps),
                "psi0_rad": self.psi0_rad, "theta0_rad": self.theta0_rad,
                "aim_point_m": _vec(self.aim_point_m),
                "frame_velocity_mps": _vec(self.frame_velocity_mps),
                "relative_speed_mps": self.relative_speed_mps,
                "aim_distance_m": self.aim_distance_m, "t_reach_s": self.t_reach_s,
                "peak_overload_g": self.peak_overload_g})
        if self.needed_overload_g is not None:
            out["needed_overload_g"] = self.needed_overload_g
        if self.solver is not None:
            out["solver"] = self.solver.to_dict(reproducible=reproducible)
        if self.message:
            out["message"] = self.message
        if self.phase2 is not None:
            out["phase2"] = self.phase2.to_dict(reproducible=reproducible)
        return out

    @classmethod
    def from_dict(cls, d):
        arr = {k: None if d.get(k) is None else np.asarray(d[k], dtype=float)
               for k in ("initial_position_m", "initial_velocity_mps", "new_velocity_mps",
                         "aim_point_m", "frame_velocity_mps")}
        keep = ("name", "cooperative", "importance", "radius_m", "max_overload_g", "psi0_rad",
                "theta0_rad", "relative_speed_mps", "aim_distance_m", "t_reach_s",
                "peak_overload_g", "needed_overload_g", "message")
        basis = d.get("plane_basis")
        return cls(**arr, **{k: d.get(k) for k in keep}, gains=_gains(d.get("gains")),
                   solver=SolverRecord.from_dict(d.get("solver")),
                   plane_basis=None if basis is None
                   else tuple(np.asarray(e, dtype=float) for e in basis),
                   phase2=Phase2Record.from_dict(d.get("phase2")))


@dataclass(frozen=True, kw_only=True)
class PairRecord:
    """One pair of the fleet (``validation.pairs[]``)."""

    uavs: tuple  # (name_i, name_j)
    in_conflict: bool
    binding: bool
    required_separation_m: float
    min_separation_m: float | None = None
    tangency_error: float | None = None
    time_of_closest_approach_s: float | None = None
    widening_rad: float = 0.0

    def to_dict(self):
        return {"uavs": list(self.uavs), "in_conflict": self.in_conflict,
                "binding": self.binding, "min_separation_m": self.min_separation_m,
                "required_separation_m": self.required_separation_m,
                "tangency_error": self.tangency_error,
                "time_of_closest_approach_s": self.time_of_closest_approach_s,
                "widening_rad": self.widening_rad}

    @classmethod
    def from_dict(cls, d):
        return cls(uavs=tuple(d["uavs"]), in_conflict=d["in_conflict"], binding=d["binding"],
                   required_separation_m=d["required_separation_m"],
                   min_separation_m=d.get("min_separation_m"),
                   tangency_error=d.get("tangency_error"),
                   time_of_closest_approach_s=d.get("time_of_closest_approach_s"),
                   widening_rad=d.get("widening_rad", 0.0))


@dataclass(kw_only=True)
class FleetResult:
    """The outcome of a fleet design (SciPy's vocabulary: ``success``, ``status``, ``message``)."""

    name: str
    settings: DesignSettings
    status: Status
    message: str
    uavs: tuple = ()
    pairs: tuple = ()
    passed: bool = False
    validation_message: str = ""
    allocation: dict = field(default_factory=dict)
    #: Phase 2 and arrivals, when UAVs have targets.
    mission: Mission | None = None
    #: Each UAV's flown peak over the whole flight (phase 2 included); default: phase 1's.
    peaks: tuple | None = None
    version: str = __version__
    timings: dict = field(default_factory=dict, repr=False, compare=False)

    schema = SCHEMA_FLEET

    @property
    def success(self):
        return self.status.success

    @property
    def exit_code(self):
        return 0 if self.success else 1

    def uav(self, name):
        for u in self.uavs:
            if u.name == name:
                return u
        raise KeyError(f"no UAV named {name!r} in this result")

    def flown(self):
        """The :class:`SpaceUav` of every UAV (the law of its own entry, docs/fleets.md)."""
        out = []
        for u in self.uavs:
            if u.gains is None:
                out.append(SpaceUav(position_m=u.initial_position_m,
                                    initial_velocity_mps=u.initial_velocity_mps,
                                    max_overload_g=u.max_overload_g))
                continue
            g = u.gains
            out.append(SpaceUav(position_m=u.initial_position_m,
                                initial_velocity_mps=u.initial_velocity_mps,
                                max_overload_g=u.max_overload_g, gains=g,
                                aim_point_m=u.aim_point_m,
                                frame_velocity_mps=u.frame_velocity_mps,
                                relative_speed_mps=u.relative_speed_mps,
                                theta0_rad=u.theta0_rad, t_reach_s=u.t_reach_s,
                                plane_basis=tuple(np.asarray(e, float) for e in
                                                  (u.plane_basis or PLANE_2D))))
        return out

    def legs2(self):
        """Per UAV: None, or (switch time, the SpaceUav of its phase 2) when designed."""
        out = []
        for u in self.uavs:
            p2 = u.phase2
            if p2 is None or not p2.designed:
                out.append(None)
                continue
            at = {k: getattr(p2, k) for k in ("position_at_switch_m", "target_m", "speed_mps",
                                              "psi0_rad", "theta0_rad", "plane_basis")}
            out.append((p2.switch_time_s, phase2_uav(at, p2.gains, p2.t_reach_s,
                                                      u.max_overload_g)))
        return out

    def least_ratio(self):
        """The fleet's least pair separation / required (None when not flown)."""
        vals = [p.min_separation_m / p.required_separation_m for p in self.pairs
                if p.min_separation_m is not None]
        return min(vals) if vals else None

    def to_dict(self, *, reproducible=False):
        out = {
            "schema": SCHEMA_FLEET,
            "name": self.name,
            "tool": {"name": "designer", "version": self.version},
            "design": _settings_dict(self.settings),
            "allocation": dict(self.allocation),
            "uavs": [u.to_dict(reproducible=reproducible) for u in self.uavs],
            "validation": {
                "pairs": [p.to_dict() for p in self.pairs],
                "peak_overload_g": list(self.peaks) if self.peaks is not None else
                [u.peak_overload_g if u.manoeuvres else 0.0 for u in self.uavs],
                "least_separation_ratio": self.least_ratio(),
                "passed": self.passed,
                "message": self.validation_message,
            },
        }
        if self.mission is not None:
            out["mission"] = self.mission.to_dict()
        out.update(success=self.success, status=str(self.status), message=self.message)
        if reproducible:
            out["allocation"].pop("solve_time_s", None)
            out["reproducible"] = True
        return out

    @classmethod
    def from_dict(cls, d):
        v = d.get("validation") or {}
        return cls(name=d.get("name", "scenario"), settings=_settings(d.get("design")),
                   status=Status(d["status"]), message=d.get("message", ""),
                   uavs=tuple(FleetUav.from_dict(u) for u in d.get("uavs") or ()),
                   pairs=tuple(PairRecord.from_dict(p) for p in v.get("pairs") or ()),
                   passed=bool(v.get("passed")), validation_message=v.get("message", ""),
                   allocation=dict(d.get("allocation") or {}),
                   mission=Mission.from_dict(d.get("mission")),
                   peaks=tuple(v["peak_overload_g"]) if v.get("peak_overload_g") else None,
                   version=(d.get("tool") or {}).get("version", __version__))
