"""The typed result of a fleet design and its declaration, schema ``designer.design/3`` and
kind ``fleet`` (docs/results.md, "Fleets"; the JSON follows from the fields' entries,
:mod:`designer.gains.codec`)."""

from dataclasses import dataclass, field

import numpy as np

from designer.flight.space import SpaceUav
from designer.gains import codec
from designer.gains.codec import IF_SET, IF_TRUE, Codec, computed, entry
from designer.gains.result import (
    Kind,
    Mission,
    PassRecord,
    Phase2Record,
    SolverRecord,
    Status,
    mission_exit_code,
    reproducible_mark,
    tool_name,
)
from designer.gains.space_phase2 import phase2_uav
from designer.inputs.scenario import DesignSettings
from designer.version import __version__
from models.law import OffsetGains

SCHEMA_FLEET = "designer.design/3"
#: The manoeuvre plane of a planar design: the x-y plane (docs/law.md, fleets).
PLANE_2D = ((1.0, 0.0), (0.0, 1.0))


@dataclass(frozen=True, kw_only=True)
class FleetUav(Codec):
    """One UAV of a fleet result; ``gains`` None: it keeps its initial velocity."""

    name: str = entry()
    cooperative: bool = entry()
    importance: float = entry()
    initial_position_m: np.ndarray = entry(unit="m")
    initial_velocity_mps: np.ndarray = entry(unit="m/s")
    radius_m: float = entry(unit="m")
    max_overload_g: float = entry(unit="g")
    gains: OffsetGains | None = entry(None)
    #: The manoeuvre plane (e1, e2): x-y in a planar fleet (docs/fleets.md).
    plane_basis: tuple | None = entry(None, when="planned", fill="plane_2d", form=codec.Basis())
    new_velocity_mps: np.ndarray | None = entry(None, when="planned", unit="m/s")
    psi0_rad: float | None = entry(None, when="planned", unit="rad")
    theta0_rad: float | None = entry(None, when="planned", unit="rad")
    aim_point_m: np.ndarray | None = entry(None, when="planned", unit="m")
    frame_velocity_mps: np.ndarray | None = entry(None, when="planned", unit="m/s")
    relative_speed_mps: float | None = entry(None, when="planned", unit="m/s")
    aim_distance_m: float | None = entry(None, when="planned", unit="m")
    t_reach_s: float | None = entry(None, when="planned", unit="s")
    peak_overload_g: float | None = entry(None, when="planned", unit="g")
    needed_overload_g: float | None = entry(None, write=IF_SET, unit="g")
    solver: SolverRecord | None = entry(None, write=IF_SET)
    message: str | None = entry(None, write=IF_TRUE)
    #: Phase 2 back to its target, when it has one.
    phase2: Phase2Record | None = entry(None, write=IF_SET)

    plane_2d = PLANE_2D

    @property
    def manoeuvres(self):
        return self.gains is not None

    @property
    def planned(self):
        """An aim was computed for it (its manoeuvre's keys are written)."""
        return self.theta0_rad is not None


@dataclass(frozen=True, kw_only=True)
class PairRecord(PassRecord):
    """One pair of the fleet (``validation.pairs[]``): its pass, and its cone's widening."""

    widening_rad: float = entry(0.0, unit="rad")


def _least_ratio(obj, reproducible):
    return obj.least_ratio()



def legs2_of(uavs):
    """Per UAV of a pair or a fleet result: None, or (switch time, the SpaceUav of its
    phase 2) when its phase 2 was designed (the figures and the whole-flight judge)."""
    out = []
    for u in uavs:
        p2 = getattr(u, "phase2", None)
        if p2 is None or not p2.designed:
            out.append(None)
            continue
        at = {k: getattr(p2, k) for k in ("position_at_switch_m", "target_m", "speed_mps",
                                          "psi0_rad", "theta0_rad", "plane_basis")}
        out.append((p2.switch_time_s, phase2_uav(at, p2.gains, p2.t_reach_s,
                                                  u.max_overload_g)))
    return out

@dataclass(kw_only=True)
class FleetResult(Codec):
    """The outcome of a fleet design (SciPy's vocabulary: ``success``, ``status``, ``message``)."""

    schema_key: str = computed("schema", "schema")
    kind_key: str = computed("kind", "kind", form=codec.Enum(Kind))
    name: str = entry(missing="scenario")
    tool_name: str = computed("tool.name", tool_name)
    version: str = entry(__version__, key="tool.version")
    settings: DesignSettings = entry(key="design", missing=DesignSettings())
    allocation: dict = entry(default_factory=dict, form=codec.Raw(
        {"type": "object"}, drop_when_reproducible=("solve_time_s",)))
    uavs: tuple = entry((), form=codec.Listed(codec.Record(FleetUav)))
    pairs: tuple = entry((), key="validation.pairs", form=codec.Listed(codec.Record(PairRecord)))
    #: Each UAV's flown peak over the whole flight (phase 2 included); default: phase 1's.
    peaks: tuple | None = entry(None, key="validation.peak_overload_g", fill="phase1_peaks",
                                form=codec.Listed(), unit="g")
    least_ratio_key: float = computed("validation.least_separation_ratio", _least_ratio,
                                      value_type=float, nullable=True)
    passed: bool = entry(False, key="validation.passed")
    validation_message: str = entry("", key="validation.message")
    #: Phase 2 and arrivals, when UAVs have targets.
    mission: Mission | None = entry(None, write=IF_SET)
    #: The law's end as flown (CONTRACT.md section 8): "range", t_reach as the backstop.
    law_end_key: str = computed("law_end", "law_end",
                                doc="the law ends on range to the aim point, t_reach the backstop")
    #: A robust design's aim margin and the dispersion that chose it (docs/dispersion.md).
    margin: dict | None = entry(None, write=IF_SET, form=codec.Raw({"type": "object"}))
    dispersion: dict | None = entry(None, write=IF_SET, form=codec.Raw({"type": "object"}))
    success_key: bool = computed("success", "success", value_type=bool)
    status: Status = entry()
    message: str = entry(missing="")
    reproducible_key: bool = computed("reproducible", reproducible_mark, write=IF_SET,
                                      value_type=bool)
    timings: dict = field(default_factory=dict, repr=False, compare=False)

    schema = SCHEMA_FLEET
    kind = Kind.FLEET

    #: The law's end every flight of this result assumes (docs/law.md, "The law's end").
    law_end = "range"

    @property
    def success(self):
        return self.status.success

    @property
    def exit_code(self):
        """CONTRACT.md section 5: 0 only when designed and, with targets, the mission too."""
        return mission_exit_code(self)

    @property
    def phase1_peaks(self):
        return [u.peak_overload_g if u.manoeuvres else 0.0 for u in self.uavs]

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
        return legs2_of(self.uavs)

    def clusters(self):
        """The clusters of the pairs listed (the reachable pairs, docs/fleets.md "Swarms"):
        lists of UAV names, connected by a listed pair, largest first."""
        parent = {u.name: u.name for u in self.uavs}

        def root(a):
            while parent[a] != a:
                parent[a] = parent[parent[a]]
                a = parent[a]
            return a

        for p in self.pairs:
            a, b = root(p.uavs[0]), root(p.uavs[1])
            if a != b:
                parent[max(a, b)] = min(a, b)
        groups = {}
        for u in self.uavs:
            groups.setdefault(root(u.name), []).append(u.name)
        return sorted(groups.values(), key=lambda g: -len(g))

    def counts(self):
        """What a swarm's summary leads with: UAVs, manoeuvring UAVs, pairs listed
        (reachable), conflicts at t0, clusters, binding pairs, pairs below the required
        separation, the least separation ratio and the largest flown peak (g)."""
        peaks = [p for p in (self.peaks if self.peaks is not None else self.phase1_peaks)
                 if p is not None]
        n = len(self.uavs)
        return {"uavs": n, "manoeuvring": sum(u.manoeuvres for u in self.uavs),
                "all_pairs": n * (n - 1) // 2, "reachable_pairs": len(self.pairs),
                "conflicts": sum(bool(p.in_conflict) for p in self.pairs),
                "clusters": len(self.clusters()),
                "binding_pairs": sum(bool(p.binding) for p in self.pairs),
                "too_close": sum(p.tangency_error is not None and p.tangency_error < -0.001
                                 for p in self.pairs),
                "least_ratio": self.least_ratio(),
                # a fleet not flown (its allocation or a design failed) has no flown peak
                "peak_overload_g": max(peaks) if peaks and self.least_ratio() is not None
                else None}

    def least_ratio(self):
        """The fleet's least pair separation / required (None when not flown)."""
        vals = [p.min_separation_m / p.required_separation_m for p in self.pairs
                if p.min_separation_m is not None]
        return min(vals) if vals else None
