"""The typed design result and its declaration (docs/results.md).

Each type here declares its JSON once, field by field (:mod:`designer.gains.codec`): the
command line, the plots, the report and the tables read the typed object, and ``to_dict``,
``from_dict`` and the JSON Schema (docs/schemas/) all follow from the one declaration.
Verdicts (``passed``, ``tangency_ok``, ``overload_ok``) are read back as written, never
recomputed.
"""

import enum
import math
from dataclasses import dataclass, field

import numpy as np

from designer.flight.kinematics import FlownUav
from designer.flight.validate import BAND, Validation
from designer.gains import codec
from designer.gains.codec import IF_SET, IF_TRUE, Codec, computed, entry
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


class Kind(enum.StrEnum):
    """What a design result holds (its ``kind``, beside the contract's ``schema``).

    ``schema`` is the contract's version of the format and names a 3D pair and a fleet alike
    (``designer.design/3``); ``kind`` says which of the two layouts a file has, so that a
    reader dispatches on it instead of guessing from the keys present.
    """

    PAIR = "pair"
    SPACE_PAIR = "space_pair"
    FLEET = "fleet"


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


# ---------------------------------------------------------------- types of lower layers
codec.declare(OffsetGains, N=dict(form=codec.Float()), b0=dict(form=codec.Float(), unit="rad"),
              b1=dict(form=codec.Float(), unit="1/s"), c=dict(form=codec.Float(), unit="rad"))
codec.declare(DesignSettings,
              order=("objective", "N", "b1", "N_bounds", "b1_bounds", "t_reach_max_s",
                     "refine_aim", "terminal_fraction", "aim_distance_m"),
              N_bounds=dict(form=codec.Listed()), b1_bounds=dict(form=codec.Listed(), unit="1/s"),
              b1=dict(unit="1/s"), t_reach_max_s=dict(unit="s"), aim_distance_m=dict(unit="m"))
codec.declare(Conflict, range_m=dict(unit="m"), line_of_sight_rad=dict(unit="rad"),
              cone_half_angle_rad=dict(unit="rad", nullable=True),
              relative_speed_mps=dict(unit="m/s"), relative_heading_rad=dict(unit="rad"),
              time_to_closest_approach_s=dict(unit="s"), unavoided_miss_m=dict(unit="m"),
              time_to_contact_s=dict(unit="s"), required_separation_m=dict(unit="m"))
codec.declare(Conflict3, range_m=dict(unit="m"), cone_half_angle_rad=dict(unit="rad"),
              relative_speed_mps=dict(unit="m/s"), off_axis_rad=dict(unit="rad"),
              time_to_closest_approach_s=dict(unit="s"), unavoided_miss_m=dict(unit="m"),
              time_to_contact_s=dict(unit="s"), required_separation_m=dict(unit="m"),
              line_of_sight=dict(form=codec.Vec()),
              relative_velocity_mps=dict(form=codec.Vec(), unit="m/s"))


def _finite_error(d):
    err = d.get("tangency_error")
    return err is not None and math.isfinite(err)


_NAN = dict(null=math.nan)
codec.declare(
    Validation,
    order=("min_separation_m", "required_separation_m", "tangency_error",
           "time_of_closest_approach_s", "peak_overload_g", "speed_range_mps", "passed",
           "tangency_ok", "overload_ok", "tangency_uncertainty", "message", "success"),
    build=lambda kw, d: Validation(**{"tangency_ok": None, "overload_ok": None, **kw}),
    min_separation_m=dict(unit="m", **_NAN), required_separation_m=dict(unit="m"),
    tangency_error=dict(doc="min_separation / required_separation - 1", **_NAN),
    time_of_closest_approach_s=dict(unit="s", **_NAN),
    peak_overload_g=dict(form=codec.Numbers(1), unit="g"),
    speed_range_mps=dict(form=codec.Numbers(2), unit="m/s"),
    passed=dict(missing=False), tangency_ok=dict(form=codec.Plain(bool), nullable=True,
                                                 doc="in the band, by more than the uncertainty"),
    overload_ok=dict(form=codec.Plain(bool), nullable=True),
    tangency_uncertainty=dict(write=IF_SET, missing=0.0,
                              doc="how well the flight knows tangency_error"),
    message=dict(missing=""), success=dict(load=_finite_error))


def _legacy_verdicts(v, d, limits):
    """A result written before the verdicts were stored: the old rule (the band without the
    uncertainty; each flown peak against its limit), stated as such in docs/results.md."""
    if v is None or (v.tangency_ok is not None and v.overload_ok is not None):
        return v
    err = d.get("tangency_error")
    peaks = d.get("peak_overload_g") or []
    v.tangency_ok = v.success and BAND[0] <= err <= BAND[1]
    v.overload_ok = all(p is not None and p <= lim for p, lim in zip(peaks, limits, strict=False))
    return v


# ---------------------------------------------------------------- this layer's records
@dataclass(frozen=True, kw_only=True)
class SolverRecord(Codec):
    """What IPOPT said of one solve (``uavs[].solver``, ``phase2.solver``)."""

    success: bool = entry()
    status: str = entry(doc="the optimiser's status (open set: IPOPT's return statuses, "
                            "Overload_Limit, Infeasible_Time_Bound, Straight_Flight)")
    iterations: int = entry()
    solve_time_s: float | None = entry(unit="s", wallclock=True,
                                       doc="wall-clock; null with --reproducible")
    message: str = entry()

    @classmethod
    def of(cls, sol: GainSolution):
        return cls(success=sol.success, status=sol.status, iterations=sol.iterations,
                   solve_time_s=sol.solve_time_s, message=sol.message)


_BASIS = codec.Basis()


@dataclass(frozen=True, kw_only=True)
class Phase2Record(Codec):
    """One UAV's phase 2 (docs/law.md, phase 2); ``error`` says why when it was not designed."""

    gains: OffsetGains | None = entry(None, write=IF_SET)
    switch_time_s: float | None = entry(None, write=IF_SET, unit="s")
    theta0_rad: float | None = entry(None, write=IF_SET, unit="rad")
    psi0_rad: float | None = entry(None, write=IF_SET, unit="rad")
    speed_mps: float | None = entry(None, write=IF_SET, unit="m/s")
    arrival_time_s: float | None = entry(None, write=IF_SET, unit="s")
    miss_at_target_m: float | None = entry(None, write=IF_SET, unit="m")
    peak_overload_g: float | None = entry(None, write=IF_SET, unit="g")
    target_m: np.ndarray = entry(unit="m")
    position_at_switch_m: np.ndarray | None = entry(None, write=IF_SET, unit="m")
    distance_at_switch_m: float | None = entry(None, write=IF_SET, unit="m")
    path_at_switch_m: float | None = entry(None, write=IF_SET, unit="m")
    solver: SolverRecord | None = entry(None, write=IF_SET)
    t_reach_s: float | None = entry(None, write=IF_SET, unit="s")
    design_peak_overload_g: float | None = entry(None, write=IF_SET, unit="g")
    terminal_fraction: float | None = entry(None, write=IF_SET)
    terminal_radius_m: float | None = entry(None, write=IF_SET, unit="m")
    closest_time_s: float | None = entry(None, write=IF_SET, unit="s")
    path_length_m: float | None = entry(None, write=IF_SET, unit="m")
    end: str | None = entry(None, write=IF_SET)
    #: 3D: the plane (e1, e2) of the velocity and the line to the target (docs/space.md).
    plane_basis: tuple | None = entry(None, write=IF_SET, form=_BASIS)
    #: "paper": the paper's closed form (``[phase2] switch = "paper"``); absent: the NLP's.
    construction: str | None = entry(None, write=IF_SET)
    error: str | None = entry(None, write=IF_SET)

    @property
    def designed(self):
        return self.gains is not None and self.error is None

    @property
    def law_s(self):
        """How long its law flies from the switch: to ``arrival_time_s``, as the entry says
        (CONTRACT.md section 3b; in the plane the flown range's end, which may differ from
        the NLP's ``t_reach_s`` by its discretisation: 0.73 ms on a random pair, whose held
        velocity then turned 3.6e-5 rad, 0.9 m at a pass 83 s on), else ``t_reach_s``."""
        if self.arrival_time_s is not None and self.switch_time_s is not None:
            return float(self.arrival_time_s) - float(self.switch_time_s)
        return self.t_reach_s


#: The keys of a UAV that was not designed, in their order (docs/results.md, ``uavs[]``).
_UNDESIGNED = ("name", "initial_position_m", "initial_velocity_mps", "max_overload_g",
               "radius_m", "gains!", "share!", "solver!", "message!", "phase2?")


@dataclass(frozen=True, kw_only=True)
class UavRecord(Codec):
    """One UAV of the result: its initial state and, when designed, its gains and aim."""

    JSON_LAYOUTS = codec.layouts("designed", **{"False": _UNDESIGNED})

    name: str = entry()
    initial_position_m: np.ndarray = entry(unit="m")
    initial_velocity_mps: np.ndarray = entry(unit="m/s")
    max_overload_g: float = entry(unit="g")
    radius_m: float | None = entry(None, unit="m")
    #: False: not designed (no conflict, or too late); then only ``message`` follows. Not a
    #: key: a designed entry is one with a ``solver``.
    designed: bool = entry(False, load=lambda d: d.get("solver") is not None)
    share: float | None = entry(None)
    gains: OffsetGains | None = entry(None)
    psi0_rad: float | None = entry(None, unit="rad")
    theta0_rad: float | None = entry(None, unit="rad")
    aim_point_m: np.ndarray | None = entry(None, unit="m")
    frame_velocity_mps: np.ndarray | None = entry(None, unit="m/s")
    #: 3D: the manoeuvre plane (e1, e2) of the law (docs/space.md); None in the plane.
    plane_basis: tuple | None = entry(None, write=IF_SET, form=_BASIS)
    relative_speed_mps: float | None = entry(None, unit="m/s")
    aim_distance_m: float | None = entry(None, unit="m")
    t_reach_s: float | None = entry(None, unit="s")
    peak_overload_g: float | None = entry(None, unit="g")
    energy_g2s: float | None = entry(None, unit="g^2 s")
    solver: SolverRecord | None = entry(None)
    #: When the overload limit binds: the least peak (g) this UAV would need for its share.
    needed_overload_g: float | None = entry(None, write=IF_SET, unit="g")
    message: str | None = entry(None, write=IF_TRUE)
    phase2: Phase2Record | None = entry(None, write=IF_SET)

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


_INTERVALS = codec.Raw({"type": "array", "items": {"type": "array", "items": {"type": "number"},
                                                   "minItems": 2, "maxItems": 2}})
_OPTIMAL = ("rule", "index_weights", "feasible_intervals", "chosen_share", "index_value",
            "evaluations?", "message")


@dataclass(frozen=True, kw_only=True)
class RuleChoice(Codec):
    """How ``[allocation] rule`` chose the share ("importance" or "optimal")."""

    JSON_LAYOUTS = codec.layouts(
        "rule", importance=("rule", "importance", "importance_share", "chosen_share",
                            "feasible_intervals?", "message"),
        optimal=_OPTIMAL, share=_OPTIMAL)

    rule: str = entry()
    importance: tuple | None = entry(None, form=codec.Listed())
    importance_share: float | None = entry(None)
    index_weights: dict | None = entry(None, form=codec.Raw({"type": ["object", "null"]}))
    feasible_intervals: list | None = entry(None, form=_INTERVALS)
    chosen_share: float | None = entry()
    index_value: float | None = entry(None)
    evaluations: int | None = entry(None)
    message: str = entry()


@dataclass(frozen=True, kw_only=True)
class AllocationRecord(Codec):
    """The split (``allocation``): share, side, the tangent used and the re-aiming."""

    rule: str = entry(missing="share")
    share: float | None = entry()
    side: str = entry()
    tangent_rad: float | None = entry(None, write=IF_SET, unit="rad")
    #: 3D: the resolution and the new relative velocity v'_AB it chose (docs/space.md).
    resolution: str | None = entry(None, write=IF_SET)
    new_relative_velocity_mps: np.ndarray | None = entry(None, when="resolution", unit="m/s")
    aim_correction_rad: float | None = entry(None, when="changed", unit="rad")
    refine_rounds: int | None = entry(None, when="changed")
    #: The rule's choice, its keys written beside these (present when ``chosen_share`` is).
    choice: RuleChoice | None = entry(None, write=IF_SET, flatten="chosen_share")

    @property
    def changed(self):
        """A velocity change was computed (planar: the tangent; 3D: the resolution)."""
        return self.tangent_rad is not None or self.resolution is not None


@dataclass(frozen=True, kw_only=True)
class MissionUav(Codec):
    """One UAV's mission (``mission.uavs[]``): arrival, times and paths against straight."""

    name: str = entry()
    target_m: list = entry(form=codec.Listed(as_tuple=False), unit="m")
    straight_length_m: float = entry(unit="m")
    straight_time_s: float = entry(unit="s")
    arrived: bool = entry()
    message: str | None = entry(None, write=IF_SET)
    miss_at_target_m: float | None = entry(None, write=IF_SET, unit="m")
    total_time_s: float | None = entry(None, write=IF_SET, unit="s")
    path_length_m: float | None = entry(None, write=IF_SET, unit="m")
    extra_path_m: float | None = entry(None, write=IF_SET, unit="m")
    extra_time_s: float | None = entry(None, write=IF_SET, unit="s")
    peak_overload_g: float | None = entry(None, write=IF_SET, unit="g")
    max_overload_g: float | None = entry(None, write=IF_SET, unit="g")


@dataclass(frozen=True, kw_only=True)
class Mission(Codec):
    """The whole mission (``mission``): every UAV with a target.

    ``success`` (CONTRACT.md section 5): phase 1 designed and validated over the whole
    flight, every UAV's phase 2 designed and every UAV arrived; ``message`` names the part
    that failed (None when it succeeded). A result written before they were added reads
    back with ``success`` = ``all_arrived``.
    """

    uavs: tuple = entry(form=codec.Listed(codec.Record(MissionUav)))
    all_arrived: bool = entry()
    arrival_fraction: float = entry()
    success: bool = entry(True, missing=None,
                          doc="phase 1 and every phase 2 designed, every UAV arrived")
    message: str | None = entry(None, write=IF_SET, doc="the part of the mission that failed")

    @classmethod
    def _from_json(cls, kw, data):
        if kw.get("success") is None:  # written before issue 22: its arrivals say it
            kw["success"] = bool(kw["all_arrived"])
        return cls(**kw)


@dataclass(frozen=True, kw_only=True)
class WholeFlightRecord(Codec):
    """A pair over the whole flight, phase 2 included (``whole_flight`` of a pair's result
    with targets; docs/results.md): its least separation, when and in which phase, and the
    least separation from the first switch on."""

    min_separation_m: float | None = entry(unit="m")
    required_separation_m: float = entry(unit="m")
    tangency_error: float | None = entry()
    time_of_closest_approach_s: float | None = entry(unit="s")
    phase: int = entry(doc="1: up to the first switch; 2: after it; 0: not flown")
    phase2_min_separation_m: float | None = entry(None, unit="m")
    phase2_tangency_error: float | None = entry(None)
    switch_delay: float = entry(1.0, doc="factor on the first switch time the phase 2 uses")
    passed: bool = entry(doc="no separation below the band's lower edge after the switch")
    message: str = entry("")


@dataclass(frozen=True, kw_only=True)
class AloneRecord(Codec):
    """Non-compliance (``alone`` of a pair's result; docs/results.md): the separation a UAV
    achieves by its own manoeuvre when its partner flies straight instead of its gains."""

    uav: str = entry(doc="the UAV that manoeuvres")
    partner_straight: str = entry(doc="the partner that keeps its initial velocity")
    min_separation_m: float = entry(unit="m")
    separation_ratio: float = entry(doc="min_separation_m over the required separation")
    time_of_closest_approach_s: float = entry(unit="s")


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


@dataclass(frozen=True, kw_only=True)
class PassRecord(Codec):
    """One pair's flown pass (``validation.pairs[]``: a 3D pair's one entry; a fleet's are
    :class:`~designer.gains.fleet_result.PairRecord`, with the widening of its cone)."""

    uavs: tuple = entry(form=codec.Listed())  # (name_i, name_j)
    in_conflict: bool = entry()
    binding: bool = entry()
    min_separation_m: float | None = entry(None, unit="m")
    required_separation_m: float = entry(unit="m")
    tangency_error: float | None = entry(None)
    time_of_closest_approach_s: float | None = entry(None, unit="s")


def _conflict_type(value, ctx):
    """Conflict3 in a 3D pair's result; a result without ``kind`` (written before it was
    added) is told by its keys, as it was then."""
    kind = (ctx.root or {}).get("kind")
    if kind is not None:
        return Conflict3 if kind == Kind.SPACE_PAIR else Conflict
    return Conflict3 if "line_of_sight" in value else Conflict


def tool_name(obj, reproducible):
    """``tool.name`` of every result file."""
    return "designer"


def reproducible_mark(obj, reproducible):
    """``reproducible``: true, written only with ``reproducible``."""
    return True if reproducible else None


@dataclass(kw_only=True)
class DesignResult(Codec):
    """The outcome of a design (SciPy's vocabulary: ``success``, ``status``, ``message``).

    Never raised for an infeasible or failed design: ``success`` is False and ``message``
    says why. ``timings`` (solves, validations, rounds, total) and ``warm`` (where the design
    ended, to start a neighbour from) are not part of the JSON.
    """

    schema_key: str = computed("schema", "schema", doc="designer.design/1, /2 or /3")
    kind_key: str = computed("kind", "kind", form=codec.Enum(Kind))
    name: str = entry(missing="scenario")
    tool_name: str = computed("tool.name", tool_name)
    version: str = entry(__version__, key="tool.version")
    settings: DesignSettings = entry(key="design", missing=DesignSettings())
    conflict: Conflict | None = entry(None, form=codec.OneOf(Conflict, Conflict3,
                                                             choose=_conflict_type))
    allocation: AllocationRecord | None = entry(None)
    uavs: tuple = entry((), form=codec.Listed(codec.Record(UavRecord)))
    validation: Validation | None = entry(None)
    pairs_key: list = computed("validation.pairs", "pair_entries", when="writes_pairs",
                               form=codec.Listed(codec.Record(PassRecord)))
    whole_flight: WholeFlightRecord | None = entry(None, write=IF_SET)
    alone: tuple | None = entry(None, write=IF_SET,
                                form=codec.Listed(codec.Record(AloneRecord)))
    mission: Mission | None = entry(None, write=IF_SET)
    #: The law's end as flown (CONTRACT.md section 8): "range", t_reach as the backstop.
    law_end_key: str = computed("law_end", "law_end",
                                doc="the law ends on range to the aim point, t_reach the backstop")
    #: A robust design's aim margin and the dispersion that chose it (docs/dispersion.md).
    margin: dict | None = entry(None, write=IF_SET, form=codec.Raw({"type": "object"}))
    dispersion: dict | None = entry(None, write=IF_SET, form=codec.Raw({"type": "object"}))
    #: ``[allocation] guarantee = "alone"``: the shares, each UAV's separation alone and
    #: the cost against the cooperative design (docs/results.md).
    guarantee: dict | None = entry(None, write=IF_SET, form=codec.Raw({"type": "object"}))
    success_key: bool = computed("success", "success", value_type=bool)
    status: Status = entry()
    message: str = entry(missing="")
    reproducible_key: bool = computed("reproducible", reproducible_mark, write=IF_SET,
                                      value_type=bool, doc="true: wall-clock times written null")
    timings: dict = field(default_factory=dict, repr=False, compare=False)
    warm: WarmStart | None = field(default=None, repr=False, compare=False)

    #: The law's end every flight of this result assumes (docs/law.md, "The law's end").
    law_end = "range"

    @property
    def success(self):
        return self.status.success

    @property
    def exit_code(self):
        """0 designed and validated, or no conflict, and with targets the whole mission
        (every UAV's phase 2 designed and arriving); 1 otherwise (CONTRACT.md section 5)."""
        return mission_exit_code(self)

    @property
    def dimension(self):
        """2 (the plane) or 3 (docs/space.md)."""
        return len(self.uavs[0].initial_position_m) if self.uavs else 2

    @property
    def kind(self):
        return Kind.SPACE_PAIR if self.dimension == 3 else Kind.PAIR

    @property
    def schema(self):
        if self.dimension == 3:
            return SCHEMA_3D
        return SCHEMA_PHASE2 if any(u.phase2 is not None for u in self.uavs) else SCHEMA

    @property
    def infeasible(self):
        return self.status is Status.INFEASIBLE

    @property
    def writes_pairs(self):
        return self.dimension == 3 and self.validation is not None

    @property
    def pair_entries(self):
        """``validation.pairs`` of a 3D pair (docs/space.md; the fleet format's entry): over
        the whole flight (CONTRACT.md section 6), the pass's numbers unless phase 2 comes
        closer (``whole_flight``)."""
        v = self.validation
        ok = v.success
        s, e, t = v.min_separation_m, v.tangency_error, v.time_of_closest_approach_s
        w = self.whole_flight
        if ok and w is not None and w.phase == 2 and w.min_separation_m is not None \
                and w.min_separation_m < s:
            s, e, t = w.min_separation_m, w.tangency_error, w.time_of_closest_approach_s
        return [PassRecord(
            uavs=tuple(u.name for u in self.uavs),
            in_conflict=bool(self.conflict is not None and self.conflict.in_conflict),
            binding=self.status is Status.DESIGNED,
            min_separation_m=s if ok else None,
            required_separation_m=v.required_separation_m,
            tangency_error=e if ok else None,
            time_of_closest_approach_s=t if ok else None)]

    @classmethod
    def _from_json(cls, kw, data):
        out = cls(**kw)
        _legacy_verdicts(out.validation, data.get("validation") or {},
                         [u.max_overload_g for u in out.uavs])
        return out

    def uav(self, name):
        """The entry of the UAV called ``name``."""
        for u in self.uavs:
            if u.name == name:
                return u
        raise KeyError(f"no UAV named {name!r} in this result")


def mission_exit_code(result):
    """CONTRACT.md section 5 for any result (pair, 3D pair, fleet): 0 when it succeeded and,
    with a ``mission``, the mission succeeded too; 1 otherwise."""
    m = getattr(result, "mission", None)
    return 0 if result.success and (m is None or m.success) else 1


def as_result(result):
    """A :class:`DesignResult` as it is, or the typed form of a result's JSON dict."""
    return result if isinstance(result, DesignResult) else DesignResult.from_dict(result)
