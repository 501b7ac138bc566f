"""Many UAVs: every conflict of a fleet resolved cooperatively, proven by one n-body flight.

Steps (:func:`design_fleet`; docs/law.md, "Fleets"):

1. judge every pair at t0 with the collision cone (the pair design's judgement);
2. allocate jointly (:func:`designer.solver.allocation.allocate`): every cooperative UAV's
   new velocity at once, each pair's new relative velocity on or outside its cone (every pair,
   in conflict or not), importance-weighted turns minimised, each UAV keeping its own speed;
   the pairs whose cone constraint is active bind;
3. each manoeuvring UAV gets its gains from the pair design's per-UAV model in the *ground
   frame* (frame velocity 0, V = its own speed: with several partners there is no single
   partner frame, and a UAV that keeps its speed and turns is what its autopilot flies), aimed
   along its new velocity at the distance it covers in :data:`AIM_FRACTION` of its earliest
   binding contact time, so that the turn is over before the conflict;
4. fly all UAVs together and measure every pair over the whole flight;
5. re-aim: each binding pair's cone is widened by a correction found by a secant iteration on
   its flown tangency error (as the pair design's refine_aim, one secant per binding pair), and
   a pair that the flight shows too close although the plan did not bind it is widened too
   (re-planned), until every pair is in the band.
"""

import time
from dataclasses import replace

import numpy as np

from designer.flight.fleet import fly_fleet, verdict
from designer.flight.space import SpaceUav
from designer.gains.fleet_result import PLANE_2D, FleetResult, FleetUav, PairRecord
from designer.gains.pair import REFINE_TARGET, REFINE_WINDOW, Refinement
from designer.gains.phase2 import mission_summary
from designer.gains.result import SolverRecord, Status
from designer.gains.space_phase2 import phase2_from, phase2_uav
from designer.gains.uav import design_uav
from designer.solver.allocation import Allocator, pairs_of
from designer.solver.program import GainProgram
from models.allocation import AimGeometry
from models.angles import branch
from models.cone import judge_conflict
from models.space import in_plane_angle, plane_basis
from models.space import judge_conflict as judge_space

#: The manoeuvre ends after this fraction of the UAV's earliest binding contact time.
AIM_FRACTION = 0.85
#: Re-aiming rounds at most.
MAX_ROUNDS = 10
#: A UAV whose allocated velocity differs from its own by less than this fraction of the
#: fleet's top speed does not manoeuvre (the allocation is solved in velocities scaled by
#: that speed: a change below it is the solver's rounding, not a turn -- measured on a UAV at
#: 1e-6 m/s among 200 m/s ones, which "manoeuvred" by 1e-13 m/s, issue 22).
TURN_EPS = 1e-9


class _Fleet:
    """The scenario's numbers as arrays, and every pair's judgement at t0."""

    def __init__(self, scenario):
        u = scenario.uavs
        self.names = [x.name for x in u]
        self.p = np.array([x.position_m for x in u])
        self.v = np.array([x.velocity_mps for x in u])
        self.s = np.array([x.speed_mps for x in u])
        self.r = np.array([x.radius_m for x in u])
        self.w = np.array([x.importance for x in u])
        self.coop = np.array([x.cooperative for x in u])
        self.limits = [x.max_overload_g for x in u]
        self.pairs = pairs_of(len(u))
        self.dim = self.p.shape[1]
        judge = judge_conflict if self.dim == 2 else judge_space
        self.too_late = []
        self.conflicts = {}
        for i, j in self.pairs:
            try:
                self.conflicts[i, j] = judge(self.p[i], self.v[i], self.p[j], self.v[j],
                                             self.r[i], self.r[j])
            except ValueError:
                self.too_late.append((i, j))

    def pair_name(self, k):
        i, j = k
        return f"({self.names[i]}, {self.names[j]})"

    def contact_time(self, k, new_v):
        """When pair k's straight lines first meet r_i + r_j: the initial velocities' contact
        for a pair in conflict at t0, else the new velocities' closest approach."""
        c = self.conflicts[k]
        if c.in_conflict:
            return c.time_to_contact_s
        i, j = k
        d = self.p[j] - self.p[i]
        w = new_v[i] - new_v[j]
        return max(float(d @ w) / max(float(w @ w), 1e-300), 0.0)


def _geometry(fl, i, new_v, t_aim):
    """The aim geometry of UAV i in the ground frame, aimed along its new velocity, and its
    manoeuvre plane (x-y in a planar fleet; in 3D the plane of its old and new velocities)."""
    e1, e2 = (PLANE_2D if fl.dim == 2 else plane_basis(fl.v[i], new_v[i]))
    e1, e2 = np.asarray(e1, dtype=float), np.asarray(e2, dtype=float)
    psi0, theta0 = branch(in_plane_angle(fl.v[i], e1, e2), in_plane_angle(new_v[i], e1, e2))
    R = fl.s[i] * AIM_FRACTION * t_aim
    geom = AimGeometry(psi0_rad=float(psi0), theta0_rad=float(theta0),
                       aim_point_m=fl.p[i] + R * (np.cos(theta0) * e1 + np.sin(theta0) * e2),
                       frame_velocity_mps=np.zeros(fl.dim), relative_speed_mps=float(fl.s[i]),
                       aim_distance_m=float(R))
    return geom, (e1, e2)


def _designs(fl, alloc, program, settings):
    """Each manoeuvring UAV's gains: {i: (UavDesign, earliest binding pair, plane basis)}."""
    new_v = alloc.velocities_mps
    out = {}
    for i in range(len(fl.names)):
        if not fl.coop[i] or np.linalg.norm(new_v[i] - fl.v[i]) <= TURN_EPS * np.max(fl.s):
            continue
        mine = [k for k in alloc.binding if i in k] or [k for k in fl.pairs if i in k]
        k_first = min(mine, key=lambda k: fl.contact_time(k, new_v))
        t_aim = fl.contact_time(k_first, new_v)
        geom, basis = _geometry(fl, i, new_v, t_aim)
        d = design_uav(program, geom, _UavView(fl, i), 1.0, settings)
        out[i] = (d, k_first, basis)
    return out


class _NoAllocation:
    """The allocation of a fleet with no conflict: nobody turns, no pair binds."""

    status = "Nothing_To_Allocate"
    binding = ()

    def __init__(self, v):
        self.velocities_mps = v


class _UavView:
    """What :func:`design_uav` reads of a UAV: its name and limit."""

    def __init__(self, fl, i):
        self.name = fl.names[i]
        self.max_overload_g = fl.limits[i]


def _flown(fl, designs):
    out = []
    for i in range(len(fl.names)):
        if i not in designs:
            out.append(SpaceUav(position_m=fl.p[i], initial_velocity_mps=fl.v[i],
                                max_overload_g=fl.limits[i]))
            continue
        d, _, basis = designs[i]
        g, s = d.geometry, d.solution
        out.append(SpaceUav(position_m=fl.p[i], initial_velocity_mps=fl.v[i],
                            max_overload_g=fl.limits[i],
                            gains=s.gains,
                            aim_point_m=g.aim_point_m, frame_velocity_mps=g.frame_velocity_mps,
                            relative_speed_mps=g.relative_speed_mps, theta0_rad=g.theta0_rad,
                            t_reach_s=s.t_reach_s, plane_basis=basis))
    return out


def _uav_records(fl, alloc, designs, flight, *, undesigned=None):
    """Every UAV's entry; ``undesigned``: the note of a cooperative UAV without a design
    when the design stopped before its gains (default: no conflict needs it to turn)."""
    out = []
    for i, name in enumerate(fl.names):
        base = dict(name=name, cooperative=bool(fl.coop[i]), importance=float(fl.w[i]),
                    initial_position_m=fl.p[i], initial_velocity_mps=fl.v[i],
                    radius_m=float(fl.r[i]), max_overload_g=fl.limits[i])
        if i not in designs:
            why = ("not cooperative: keeps its initial velocity" if not fl.coop[i]
                   else undesigned or "keeps its initial velocity: no conflict needs it to "
                   "turn")
            out.append(FleetUav(**base, message=why))
            continue
        d, k, basis = designs[i]
        g, s = d.geometry, d.solution
        ok = s.gains is not None
        peak = flight.peak_overload_g[i] if flight is not None and ok else None
        out.append(FleetUav(
            **base, gains=s.gains, new_velocity_mps=alloc.velocities_mps[i],
            psi0_rad=g.psi0_rad, theta0_rad=g.theta0_rad, aim_point_m=g.aim_point_m,
            frame_velocity_mps=g.frame_velocity_mps, relative_speed_mps=g.relative_speed_mps,
            aim_distance_m=g.aim_distance_m, t_reach_s=s.t_reach_s if ok else None,
            peak_overload_g=peak, needed_overload_g=d.needed_overload_g,
            solver=SolverRecord.of(s), message=d.explanation or None, plane_basis=basis))
    return tuple(out)


def _pair_records(fl, binding, flight, widening):
    by_pair = {pp.uavs: pp for pp in flight.pairs} if flight is not None else {}
    out = []
    for k in fl.pairs:
        i, j = k
        pp = by_pair.get(k)
        c = fl.conflicts.get(k)
        out.append(PairRecord(
            uavs=(fl.names[i], fl.names[j]), in_conflict=bool(c is None or c.in_conflict),
            binding=k in binding, required_separation_m=float(fl.r[i] + fl.r[j]),
            min_separation_m=None if pp is None else pp.min_separation_m,
            tangency_error=None if pp is None else pp.tangency_error,
            time_of_closest_approach_s=None if pp is None else pp.time_of_closest_approach_s,
            widening_rad=float(widening.get(k, 0.0))))
    return tuple(out)


class _Widening:
    """The widening of each pair's cone: one :class:`~designer.gains.pair.Refinement` (the
    pair design's secant on the flown tangency error) per pair that needed one."""

    def __init__(self, fl):
        self.fl = fl
        self.refs = {}

    @property
    def delta(self):
        return {k: r.correction for k, r in self.refs.items()}

    def step(self, k, err):
        if k not in self.refs:
            self.refs[k] = Refinement(self.fl.conflicts[k], 0.0)
        self.refs[k].step(err)


def _in_window(e):
    return REFINE_WINDOW[0] <= e <= REFINE_WINDOW[1]


def _result(scenario, status, message, t0, **kw):
    return FleetResult(name=scenario.name, settings=scenario.design, status=status,
                       message=message, timings={"total_s": time.perf_counter() - t0}, **kw)


def _early_answer(fl, scenario, t0):
    """The result when there is nothing to design (too late, no conflict, nobody can turn)."""
    if fl.too_late:
        names = ", ".join(fl.pair_name(k) for k in fl.too_late)
        return _result(scenario, Status.TOO_LATE, f"already within the required separation: "
                       f"{names}: too late to avoid", t0,
                       uavs=_uav_records(fl, None, {}, None, undesigned="not designed: too "
                                         "late to avoid"))
    conflicts = [k for k in fl.pairs if fl.conflicts[k].in_conflict]
    if not conflicts and any(u.target_m is not None for u in scenario.uavs):
        return None  # nothing to avoid, but phase 2 to the targets (design_fleet)
    if not conflicts:
        flight = fly_fleet(_flown(fl, {}), fl.r)
        return _result(scenario, Status.NO_CONFLICT, "no conflict: no pair's relative velocity "
                       "is inside its collision cone; nothing to do", t0,
                       uavs=_uav_records(fl, None, {}, flight),
                       pairs=_pair_records(fl, (), flight, {}), passed=True,
                       validation_message="flown straight")
    stuck = [k for k in conflicts if not (fl.coop[k[0]] or fl.coop[k[1]])]
    if stuck:
        return _result(scenario, Status.INFEASIBLE, "in conflict and neither UAV cooperates: "
                       + ", ".join(fl.pair_name(k) for k in stuck), t0,
                       uavs=_uav_records(fl, None, {}, None, undesigned="not designed: a "
                                         "conflict of two non-cooperative UAVs"),
                       pairs=_pair_records(fl, (), None, {}))
    return None


def design_fleet(scenario, *, program=None):
    """Design and validate the gains of every UAV of a fleet (module notes).

    Returns
    -------
    FleetResult
        Never raises for an infeasible or failed design: ``success`` is False and
        ``message`` says why (which UAV's limit binds, for which pair, how many g).
    """
    t0 = time.perf_counter()
    program = program or GainProgram.shared()
    fl = _Fleet(scenario)
    early = _early_answer(fl, scenario, t0)
    if early is not None:
        return early
    if not any(fl.conflicts[k].in_conflict for k in fl.pairs):
        # no conflict, targets given: every UAV flies straight, then phase 2 (issue 22: it
        # was skipped silently), checked over the whole flight like any other
        none = _NoAllocation(fl.v)
        flight = fly_fleet(_flown(fl, {}), fl.r)
        info = {"rule": "importance", "frame": "ground", "refine_rounds": 0,
                "allocation_status": none.status, "binding_pairs": []}
        out = _with_phase2(scenario, fl, none, {}, flight, info, {}, program, t0)
        if out.success:
            out.message = ("no conflict: no pair's relative velocity is inside its collision "
                           "cone; phase 2 to the targets designed and validated")
        return out
    best = _rounds(fl, scenario, program, t0)
    if isinstance(best, FleetResult):  # a round that could not be designed or flown
        return best
    alloc, designs, flight, info, passed, reasons, delta = best
    uavs = _uav_records(fl, alloc, designs, flight)
    pairs = _pair_records(fl, alloc.binding, flight, delta)
    if passed and any(u.target_m is not None for u in scenario.uavs):
        return _with_phase2(scenario, fl, alloc, designs, flight, info, delta, program, t0)
    if passed:
        return _result(scenario, Status.DESIGNED, "designed and validated", t0, uavs=uavs,
                       pairs=pairs, passed=True, allocation=info,
                       validation_message="every pair at or beyond its required separation, "
                                          "the binding pairs tangent, overloads within limits")
    text = "; ".join(reasons)
    return _result(scenario, Status.VALIDATION_FAILED, f"validation failed: {text}", t0,
                   uavs=uavs, pairs=pairs, passed=False, allocation=info,
                   validation_message=text)


def _rounds(fl, scenario, program, t0):
    """Allocate, design, fly and re-aim until every pair is in the band (module notes, step
    5): the best round (alloc, designs, flight, info, passed, reasons, widening), or the
    :class:`FleetResult` of a round that could not be designed or flown."""
    widen = _Widening(fl)
    res = scenario.design.resolution if fl.dim == 3 else "minimal"
    allocator = Allocator(fl.p, fl.v, fl.r, weights=fl.w, cooperative=fl.coop,
                          resolution=res)  # built once
    best = None
    for rnd in range(1, MAX_ROUNDS + 1):
        alloc = allocator.solve(widen.delta)
        info = {"rule": "importance", "frame": "ground", "refine_rounds": rnd,
                **({"resolution": res} if fl.dim == 3 else {}),
                "allocation_status": alloc.status, "binding_pairs":
                [[fl.names[i], fl.names[j]] for i, j in alloc.binding]}
        if not alloc.success:
            return _result(scenario, Status.SOLVER_FAILED, f"the joint allocation failed: "
                           f"{alloc.message}", t0, allocation=info,
                           uavs=_uav_records(fl, None, {}, None, undesigned="not designed: "
                                             "the joint allocation failed"),
                           pairs=_pair_records(fl, (), None, widen.delta))
        designs = _designs(fl, alloc, program, scenario.design)
        failed = [(i, dk) for i, dk in designs.items() if not dk[0].solution.success]
        if failed:
            why = "; ".join(_failure_text(fl, i, d, k) for i, (d, k, _) in failed)
            status = (Status.INFEASIBLE if any(d.infeasible for _, (d, _k, _b) in failed)
                      else Status.SOLVER_FAILED)
            return _result(scenario, status, why, t0, allocation=info,
                           uavs=_uav_records(fl, alloc, designs, None),
                           pairs=_pair_records(fl, alloc.binding, None, widen.delta))
        flight = fly_fleet(_flown(fl, designs), fl.r)
        if not flight.success:
            return _result(scenario, Status.VALIDATION_FAILED, flight.message, t0,
                           allocation=info)
        passed, reasons = verdict(flight, alloc.binding, list(designs), fl.limits,
                                  names=fl.names)
        cand = (alloc, designs, flight, info, passed, reasons, dict(widen.delta))
        bind_ok = all(_in_window(pp.tangency_error) for pp in flight.pairs
                      if pp.uavs in alloc.binding)
        if passed and (bind_ok or not scenario.design.refine_aim):
            return cand
        if best is None or _badness(flight, alloc) < _badness(best[2], best[0]):
            best = cand
        if not scenario.design.refine_aim:
            break
        for pp in flight.pairs:
            if pp.uavs in alloc.binding or pp.tangency_error < 0.0:
                widen.step(pp.uavs, pp.tangency_error)  # binds, or shown too close: re-plan
    return best


def _with_phase2(scenario, fl, alloc, designs, flight, info, delta, program, t0):
    """Phase 2 to the targets, and every pair checked again over the whole flight.

    Each UAV with a target switches after its t_reach and after the closest approach of
    every pair it is in that was in conflict or binds; its phase 2 is the heading law in the
    plane of its velocity and the line to its target (:mod:`designer.gains.space_phase2`).
    A pair that phase 2 brings closer than required fails the validation (said so).
    """
    flown = _flown(fl, designs)
    by_pair = {pp.uavs: pp for pp in flight.pairs}
    legs2, records = [None] * len(fl.names), [None] * len(fl.names)
    for i, uav in enumerate(scenario.uavs):
        if uav.target_m is None:
            continue
        t_ca = [by_pair[k].time_of_closest_approach_s for k in fl.pairs if i in k
                and (k in alloc.binding or fl.conflicts[k].in_conflict)]
        t_sw = max([flown[i].t_reach_s] + t_ca)
        rec = phase2_from(uav.name, uav, flown[i], t_sw, scenario.design, program)
        records[i] = rec
        if rec.designed:
            at = {k: getattr(rec, k) for k in ("position_at_switch_m", "target_m", "speed_mps",
                                               "psi0_rad", "theta0_rad", "plane_basis")}
            legs2[i] = (t_sw, phase2_uav(at, rec.gains, rec.t_reach_s, uav.max_overload_g))
    whole = fly_fleet(flown, fl.r, legs2=legs2)
    manoeuvring = list(designs)
    passed, reasons = verdict(whole, alloc.binding, manoeuvring, fl.limits, names=fl.names)
    uavs = tuple(u if rec is None else replace(u, phase2=rec)
                 for u, rec in zip(_uav_records(fl, alloc, designs, flight), records,
                                   strict=True))
    pairs = _pair_records(fl, alloc.binding, whole, delta)
    failed_p2 = [r.error for r in records if r is not None and r.error]
    kw = dict(uavs=uavs, pairs=pairs, allocation=info,
              peaks=tuple(whole.peak_overload_g))
    out = _result(scenario, Status.DESIGNED if passed else Status.VALIDATION_FAILED,
                  "designed and validated" if passed else
                  "validation failed over the whole flight (phase 2 included): "
                  + "; ".join(reasons), t0, passed=passed,
                  validation_message=("every pair at or beyond its required separation over "
                                      "the whole flight, phase 2 included; binding pairs "
                                      "tangent; overloads within limits") if passed
                  else "; ".join(reasons), **kw)
    out.mission = mission_summary(out, [u.peak_overload_g or 0.0 for u in uavs])
    if failed_p2:
        out.message += "; " + "; ".join(failed_p2)
    return out


def _badness(flight, alloc):
    """How far a round is from done: the worst distance of a pair from where it should be."""
    worst = 0.0
    for pp in flight.pairs:
        e = pp.tangency_error
        if pp.uavs in alloc.binding:
            worst = max(worst, abs(e - REFINE_TARGET))
        elif e < REFINE_TARGET:
            worst = max(worst, REFINE_TARGET - e)
    return worst


def _failure_text(fl, i, d, k):
    partner = fl.names[k[1] if k[0] == i else k[0]]
    turn = np.degrees(abs(d.geometry.theta0_rad - d.geometry.psi0_rad))
    if d.needed_overload_g is not None:
        return (f"UAV {fl.names[i]} needs {d.needed_overload_g:.4f} g (limit {fl.limits[i]:g} g) "
                f"to turn {turn:.2f} deg for its conflict with {partner}")
    return f"UAV {fl.names[i]} (conflict with {partner}): {d.explanation}"
