"""The typed design result and its JSON (docs/results.md).

:meth:`DesignResult.to_dict` and :meth:`DesignResult.from_dict` are the only places the JSON
layout lives: the command line, the plots, the report and the tables read the typed object.
"""

import enum
import math
from dataclasses import dataclass, field, fields

import numpy as np

from designer.flight.kinematics import FlownUav
from designer.flight.validate import BAND, Validation
from designer.inputs.scenario import DesignSettings
from designer.solver.problem import GainSolution
from designer.version import __version__
from models.cone import Conflict
from models.law import OffsetGains
from models.space import Conflict3

#: Schemas of a result without and with phase-2 entries (docs/law.md, phase 2).
SCHEMA = "designer.design/1"
SCHEMA_PHASE2 = "designer.design/2"
#: Schema of 3D results (and of fleets, :mod:`designer.gains.fleet_result`).
SCHEMA_3D = "designer.design/3"


class Status(enum.StrEnum):
    """The outcome of a design (``status`` of the result)."""

    DESIGNED = "designed"
    NO_CONFLICT = "no_conflict"
    TOO_LATE = "too_late"
    INFEASIBLE = "infeasible"
    SOLVER_FAILED = "solver_failed"
    VALIDATION_FAILED = "validation_failed"

    @property
    def success(self):
        return self in (Status.DESIGNED, Status.NO_CONFLICT)


def _vec(v):
    return None if v is None else [float(x) for x in v]


def _arr(v):
    return None if v is None else np.asarray(v, dtype=float)


@dataclass(frozen=True, kw_only=True)
class SolverRecord:
    """What IPOPT said of one solve (``uavs[].solver``, ``phase2.solver``)."""

    success: bool
    status: str
    iterations: int
    solve_time_s: float | None
    message: str

    @classmethod
    def of(cls, sol: GainSolution):
        return cls(success=sol.success, status=sol.status, iterations=sol.iterations,
                   solve_time_s=sol.solve_time_s, message=sol.message)

    def to_dict(self, *, reproducible=False):
        return {"success": self.success, "status": self.status, "iterations": self.iterations,
                "solve_time_s": None if reproducible else self.solve_time_s,
                "message": self.message}

    @classmethod
    def from_dict(cls, d):
        return None if d is None else cls(**{f.name: d.get(f.name) for f in fields(cls)})


def _gains_dict(g):
    return None if g is None else {k: float(v) for k, v in g.as_dict().items()}


def _gains(d):
    return None if d is None else OffsetGains(N=d["N"], b0=d["b0"], b1=d["b1"], c=d["c"])


#: The keys docs/law.md, phase 2 names first, in its order; then the others.
_PHASE2_ORDER = ("gains", "switch_time_s", "theta0_rad", "psi0_rad", "speed_mps",
                 "arrival_time_s", "miss_at_target_m", "peak_overload_g", "target_m",
                 "position_at_switch_m", "distance_at_switch_m", "path_at_switch_m", "solver",
                 "t_reach_s", "design_peak_overload_g", "terminal_fraction", "terminal_radius_m",
                 "closest_time_s", "path_length_m", "end", "plane_basis", "error")


@dataclass(frozen=True, kw_only=True)
class Phase2Record:
    """One UAV's phase 2 (docs/law.md, phase 2); ``error`` says why when it was not designed."""

    target_m: np.ndarray
    gains: OffsetGains | None = None
    switch_time_s: float | None = None
    theta0_rad: float | None = None
    psi0_rad: float | None = None
    speed_mps: float | None = None
    arrival_time_s: float | None = None
    miss_at_target_m: float | None = None
    peak_overload_g: float | None = None
    position_at_switch_m: np.ndarray | None = None
    distance_at_switch_m: float | None = None
    path_at_switch_m: float | None = None
    solver: SolverRecord | None = None
    t_reach_s: float | None = None
    design_peak_overload_g: float | None = None
    terminal_fraction: float | None = None
    terminal_radius_m: float | None = None
    closest_time_s: float | None = None
    path_length_m: float | None = None
    end: str | None = None
    error: str | None = None
    #: 3D: the plane (e1, e2) of the velocity and the line to the target (docs/space.md).
    plane_basis: tuple | None = None

    @property
    def designed(self):
        return self.gains is not None and self.error is None

    def to_dict(self, *, reproducible=False):
        out = {}
        for k in _PHASE2_ORDER:
            v = getattr(self, k)
            if v is None:
                continue
            if k == "gains":
                v = _gains_dict(v)
            elif k == "solver":
                v = v.to_dict(reproducible=reproducible)
            elif k == "plane_basis":
                v = [_vec(e) for e in v]
            elif isinstance(v, np.ndarray):
                v = _vec(v)
            out[k] = v
        return out

    @classmethod
    def from_dict(cls, d):
        if d is None:
            return None
        kw = {k: d.get(k) for k in _PHASE2_ORDER}
        kw["gains"] = _gains(d.get("gains"))
        kw["solver"] = SolverRecord.from_dict(d.get("solver"))
        for k in ("target_m", "position_at_switch_m"):
            kw[k] = _arr(kw[k])
        if kw["plane_basis"] is not None:
            kw["plane_basis"] = tuple(np.asarray(e, dtype=float) for e in kw["plane_basis"])
        return cls(**kw)


@dataclass(frozen=True, kw_only=True)
class UavRecord:
    """One UAV of the result: its initial state and, when designed, its gains and aim."""

    name: str
    initial_position_m: np.ndarray
    initial_velocity_mps: np.ndarray
    max_overload_g: float
    radius_m: float | None = None
    #: False: not designed (no conflict, or too late); then only ``message`` follows.
    designed: bool = False
    share: float | None = None
    gains: OffsetGains | None = None
    psi0_rad: float | None = None
    theta0_rad: float | None = None
    aim_point_m: np.ndarray | None = None
    frame_velocity_mps: np.ndarray | None = None
    relative_speed_mps: float | None = None
    aim_distance_m: float | None = None
    t_reach_s: float | None = None
    peak_overload_g: float | None = None
    energy_g2s: float | None = None
    solver: SolverRecord | None = None
    #: When the overload limit binds: the least peak (g) this UAV would need for its share.
    needed_overload_g: float | None = None
    message: str | None = None
    phase2: Phase2Record | None = None
    #: 3D: the manoeuvre plane (e1, e2) of the law (docs/space.md); None in the plane.
    plane_basis: tuple | None = None

    def flown(self):
        """The :class:`FlownUav` of this entry (docs/law.md, from its own numbers)."""
        if self.gains is None:
            return FlownUav.straight(self.initial_position_m, self.initial_velocity_mps,
                                     self.max_overload_g)
        g = self.gains
        return FlownUav(position_m=self.initial_position_m,
                        initial_velocity_mps=self.initial_velocity_mps,
                        max_overload_g=float(self.max_overload_g), gains=g,
                        aim_point_m=self.aim_point_m, frame_velocity_mps=self.frame_velocity_mps,
                        relative_speed_mps=float(self.relative_speed_mps),
                        theta0_rad=float(self.theta0_rad), t_reach_s=float(self.t_reach_s))

    def to_dict(self, *, reproducible=False):
        out = {"name": self.name, "initial_position_m": _vec(self.initial_position_m),
               "initial_velocity_mps": _vec(self.initial_velocity_mps),
               "max_overload_g": self.max_overload_g, "radius_m": self.radius_m}
        if not self.designed:
            out.update({"gains": None, "share": None, "solver": None, "message": self.message})
        else:
            out.update({
                "share": self.share, "gains": _gains_dict(self.gains),
                "psi0_rad": self.psi0_rad, "theta0_rad": self.theta0_rad,
                "aim_point_m": _vec(self.aim_point_m),
                "frame_velocity_mps": _vec(self.frame_velocity_mps),
                **({} if self.plane_basis is None
                   else {"plane_basis": [_vec(e) for e in self.plane_basis]}),
                "relative_speed_mps": self.relative_speed_mps,
                "aim_distance_m": self.aim_distance_m, "t_reach_s": self.t_reach_s,
                "peak_overload_g": self.peak_overload_g, "energy_g2s": self.energy_g2s,
                "solver": None if self.solver is None
                else self.solver.to_dict(reproducible=reproducible)})
            if self.needed_overload_g is not None:
                out["needed_overload_g"] = self.needed_overload_g
            if self.message:
                out["message"] = self.message
        if self.phase2 is not None:
            out["phase2"] = self.phase2.to_dict(reproducible=reproducible)
        return out

    @classmethod
    def from_dict(cls, d):
        designed = d.get("solver") is not None
        kw = {f.name: d.get(f.name) for f in fields(cls) if f.name != "designed"}
        for k in ("initial_position_m", "initial_velocity_mps", "aim_point_m",
                  "frame_velocity_mps"):
            kw[k] = _arr(kw[k])
        kw["gains"] = _gains(d.get("gains"))
        kw["solver"] = SolverRecord.from_dict(d.get("solver"))
        kw["phase2"] = Phase2Record.from_dict(d.get("phase2"))
        if kw["plane_basis"] is not None:
            kw["plane_basis"] = tuple(np.asarray(e, dtype=float) for e in kw["plane_basis"])
        return cls(designed=designed, **kw)


@dataclass(frozen=True, kw_only=True)
class RuleChoice:
    """How ``[allocation] rule`` chose the share ("importance" or "optimal")."""

    rule: str
    chosen_share: float | None
    message: str
    importance: tuple | None = None
    importance_share: float | None = None
    index_weights: dict | None = None
    index_value: float | None = None
    feasible_intervals: list | None = None
    evaluations: int | None = None

    def to_dict(self):
        out = {"rule": self.rule}
        if self.rule == "importance":
            out.update(importance=list(self.importance), importance_share=self.importance_share,
                       chosen_share=self.chosen_share)
            if self.feasible_intervals is not None:
                out["feasible_intervals"] = self.feasible_intervals
        else:
            out.update(index_weights=self.index_weights,
                       feasible_intervals=self.feasible_intervals,
                       chosen_share=self.chosen_share, index_value=self.index_value)
            if self.evaluations is not None:
                out["evaluations"] = self.evaluations
        out["message"] = self.message
        return out

    @classmethod
    def from_dict(cls, d):
        kw = {f.name: d.get(f.name) for f in fields(cls)}
        if kw["importance"] is not None:
            kw["importance"] = tuple(kw["importance"])
        return cls(**kw)


@dataclass(frozen=True, kw_only=True)
class AllocationRecord:
    """The split (``allocation``): share, side, the tangent used and the re-aiming."""

    rule: str
    share: float | None
    side: str
    tangent_rad: float | None = None
    aim_correction_rad: float | None = None
    refine_rounds: int | None = None
    choice: RuleChoice | None = None
    #: 3D: the resolution and the new relative velocity v'_AB it chose (docs/space.md).
    resolution: str | None = None
    new_relative_velocity_mps: np.ndarray | None = None

    def to_dict(self):
        out = {"rule": self.rule, "share": self.share, "side": self.side}
        if self.tangent_rad is not None:
            out.update(tangent_rad=self.tangent_rad, aim_correction_rad=self.aim_correction_rad,
                       refine_rounds=self.refine_rounds)
        elif self.resolution is not None:
            out.update(resolution=self.resolution,
                       new_relative_velocity_mps=_vec(self.new_relative_velocity_mps),
                       aim_correction_rad=self.aim_correction_rad,
                       refine_rounds=self.refine_rounds)
        if self.choice is not None:
            out.update(self.choice.to_dict())
        return out

    @classmethod
    def from_dict(cls, d):
        choice = RuleChoice.from_dict(d) if "chosen_share" in d else None
        return cls(rule=d.get("rule", "share"), share=d.get("share"), side=d.get("side"),
                   tangent_rad=d.get("tangent_rad"), aim_correction_rad=d.get("aim_correction_rad"),
                   refine_rounds=d.get("refine_rounds"), choice=choice,
                   resolution=d.get("resolution"),
                   new_relative_velocity_mps=_arr(d.get("new_relative_velocity_mps")))


def validation_to_dict(v: Validation):
    return {
        "min_separation_m": v.min_separation_m,
        "required_separation_m": v.required_separation_m,
        "tangency_error": v.tangency_error,
        "time_of_closest_approach_s": v.time_of_closest_approach_s,
        "peak_overload_g": list(v.peak_overload_g),
        "speed_range_mps": [list(s) for s in v.speed_range_mps],
        "passed": v.passed,
        "message": v.message,
    }


def validation_from_dict(d, limits):
    if d is None:
        return None
    err = d.get("tangency_error")
    peaks = d.get("peak_overload_g") or []
    finite = err is not None and math.isfinite(err)
    return Validation(
        success=finite, message=d.get("message", ""),
        min_separation_m=_num(d.get("min_separation_m")),
        required_separation_m=d["required_separation_m"], tangency_error=_num(err),
        time_of_closest_approach_s=_num(d.get("time_of_closest_approach_s")),
        peak_overload_g=[_num(p) for p in peaks],
        speed_range_mps=[[_num(x) for x in s] for s in d.get("speed_range_mps") or []],
        passed=bool(d.get("passed")),
        overload_ok=all(p is not None and p <= lim for p, lim in zip(peaks, limits, strict=False)),
        tangency_ok=finite and BAND[0] <= err <= BAND[1])


def _num(x):
    return math.nan if x is None else float(x)


@dataclass(frozen=True, kw_only=True)
class MissionUav:
    """One UAV's mission (``mission.uavs[]``): arrival, times and paths against straight."""

    name: str
    target_m: list
    straight_length_m: float
    straight_time_s: float
    arrived: bool
    message: str | None = None
    miss_at_target_m: float | None = None
    total_time_s: float | None = None
    path_length_m: float | None = None
    extra_path_m: float | None = None
    extra_time_s: float | None = None
    peak_overload_g: float | None = None
    max_overload_g: float | None = None

    _ORDER = ("name", "target_m", "straight_length_m", "straight_time_s", "arrived", "message",
              "miss_at_target_m", "total_time_s", "path_length_m", "extra_path_m",
              "extra_time_s", "peak_overload_g", "max_overload_g")

    def to_dict(self):
        return {k: getattr(self, k) for k in self._ORDER if getattr(self, k) is not None}

    @classmethod
    def from_dict(cls, d):
        return cls(**{k: d.get(k) for k in cls._ORDER})


@dataclass(frozen=True, kw_only=True)
class Mission:
    """The whole mission (``mission``): every UAV with a target."""

    uavs: tuple
    all_arrived: bool
    arrival_fraction: float

    def to_dict(self):
        return {"uavs": [m.to_dict() for m in self.uavs], "all_arrived": self.all_arrived,
                "arrival_fraction": self.arrival_fraction}

    @classmethod
    def from_dict(cls, d):
        if d is None:
            return None
        return cls(uavs=tuple(MissionUav.from_dict(m) for m in d["uavs"]),
                   all_arrived=d["all_arrived"], arrival_fraction=d["arrival_fraction"])


@dataclass(frozen=True)
class WarmStart:
    """A start for a design taken from a neighbouring design (tables, sweeps).

    ``solutions`` holds each UAV's :class:`GainSolution` (primal values and multipliers; a
    straight-flying UAV's is ignored); ``aim_correction_rad`` is where re-aiming ended.
    """

    aim_correction_rad: float
    solutions: tuple
    #: The tangent the neighbour passed on; solutions of the other tangent are not used.
    side: str | None = None


def _settings_dict(st: DesignSettings):
    return {"objective": st.objective, "N": st.N, "b1": st.b1,
            "N_bounds": list(st.N_bounds), "b1_bounds": list(st.b1_bounds),
            "t_reach_max_s": st.t_reach_max_s, "refine_aim": st.refine_aim,
            "terminal_fraction": st.terminal_fraction, "aim_distance_m": st.aim_distance_m}


def _settings(d):
    d = dict(d or {})
    for k in ("N_bounds", "b1_bounds"):
        if k in d:
            d[k] = tuple(d[k])
    return DesignSettings(**d)


@dataclass(kw_only=True)
class DesignResult:
    """The outcome of a design (SciPy's vocabulary: ``success``, ``status``, ``message``).

    Never raised for an infeasible or failed design: ``success`` is False and ``message``
    says why. ``timings`` (solves, validations, rounds, total) and ``warm`` (where the design
    ended, to start a neighbour from) are not part of the JSON.
    """

    name: str
    settings: DesignSettings
    status: Status
    message: str
    conflict: Conflict | None = None
    allocation: AllocationRecord | None = None
    uavs: tuple = ()
    validation: Validation | None = None
    mission: Mission | None = None
    version: str = __version__
    timings: dict = field(default_factory=dict, repr=False, compare=False)
    warm: WarmStart | None = field(default=None, repr=False, compare=False)

    @property
    def success(self):
        return self.status.success

    @property
    def exit_code(self):
        """0 designed and validated, or no conflict; 1 otherwise (docs/cli.md)."""
        return 0 if self.success else 1

    @property
    def dimension(self):
        """2 (the plane) or 3 (docs/space.md)."""
        return len(self.uavs[0].initial_position_m) if self.uavs else 2

    @property
    def schema(self):
        if self.dimension == 3:
            return SCHEMA_3D
        return SCHEMA_PHASE2 if any(u.phase2 is not None for u in self.uavs) else SCHEMA

    @property
    def infeasible(self):
        return self.status is Status.INFEASIBLE

    def to_dict(self, *, reproducible=False):
        """The JSON of docs/results.md (with phase 2 and the mission when designed).

        ``reproducible``: wall-clock times null and ``"reproducible": true``, so that the
        same input gives byte-identical JSON.
        """
        out = {
            "schema": self.schema,
            "name": self.name,
            "tool": {"name": "designer", "version": self.version},
            "design": _settings_dict(self.settings),
            "conflict": None if self.conflict is None else {
                f.name: getattr(self.conflict, f.name) for f in fields(self.conflict)},
            "allocation": None if self.allocation is None else self.allocation.to_dict(),
            "uavs": [u.to_dict(reproducible=reproducible) for u in self.uavs],
            "validation": None if self.validation is None else validation_to_dict(self.validation),
        }
        if self.dimension == 3 and self.validation is not None:
            out["validation"]["pairs"] = [self._pair_entry()]
        if self.mission is not None:
            out["mission"] = self.mission.to_dict()
        out.update(success=self.success, status=str(self.status), message=self.message)
        if reproducible:
            out["reproducible"] = True
        return out

    def _pair_entry(self):
        """``validation.pairs[0]`` of a 3D pair (docs/space.md; the fleet format's entry)."""
        v = self.validation
        ok = v.success
        return {"uavs": [u.name for u in self.uavs],
                "in_conflict": bool(self.conflict is not None and self.conflict.in_conflict),
                "binding": self.status is Status.DESIGNED,
                "min_separation_m": v.min_separation_m if ok else None,
                "required_separation_m": v.required_separation_m,
                "tangency_error": v.tangency_error if ok else None,
                "time_of_closest_approach_s": v.time_of_closest_approach_s if ok else None}

    @classmethod
    def from_dict(cls, d):
        """The typed result of a result file's JSON (inverse of :meth:`to_dict`)."""
        uavs = tuple(UavRecord.from_dict(u) for u in d.get("uavs") or ())
        c = d.get("conflict")
        kind = Conflict3 if c is not None and "line_of_sight" in c else Conflict
        return cls(
            name=d.get("name", "scenario"), settings=_settings(d.get("design")),
            status=Status(d["status"]), message=d.get("message", ""),
            conflict=None if c is None else kind(**{f.name: c.get(f.name)
                                                    for f in fields(kind)}),
            allocation=None if d.get("allocation") is None
            else AllocationRecord.from_dict(d["allocation"]),
            uavs=uavs,
            validation=validation_from_dict(d.get("validation"),
                                            [u.max_overload_g for u in uavs]),
            mission=Mission.from_dict(d.get("mission")),
            version=(d.get("tool") or {}).get("version", __version__))

    def uav(self, name):
        """The entry of the UAV called ``name``."""
        for u in self.uavs:
            if u.name == name:
                return u
        raise KeyError(f"no UAV named {name!r} in this result")


def as_result(result):
    """A :class:`DesignResult` as it is, or the typed form of a result's JSON dict."""
    return result if isinstance(result, DesignResult) else DesignResult.from_dict(result)
