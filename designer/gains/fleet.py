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
   binding contact time (binding pairs, and pairs a flight has shown too close), so that
   the turn is over before the conflict;
4. fly all UAVs together and measure every pair over the whole flight;
5. re-aim: each binding pair's cone is widened by a correction found by a secant iteration on
   its flown tangency error (as the pair design's refine_aim, one secant per binding pair), and
   a pair that the flight shows too close although the plan did not bind it is widened too
   (re-planned), until every pair is in the band.

Swarms (issue 23, docs/fleets.md "Swarms"): "every pair" above is every *reachable* pair, the
pairs that can come within reach during the look-ahead horizon under any turn
(:mod:`designer.flight.screening`, a k-d tree); a small fleet has every pair reachable, and
its design is the one it always had. The reachable-pair graph's clusters cannot reach each
other: a fleet of several is designed cluster by cluster (steps 2-5 each, in parallel with
``workers`` or on Dask), then flown and validated together.
"""

import time
from dataclasses import replace

import numpy as np

from designer.flight.fleet import fly_fleet, verdict
from designer.flight.screening import HORIZON_S, clusters, reachable_pairs
from designer.flight.space import SpaceUav
from designer.gains.fleet_result import PLANE_2D, FleetResult, FleetUav, PairRecord
from designer.gains.pair import REFINE_TARGET, REFINE_WINDOW, Refinement
from designer.gains.phase2 import mission_summary
from designer.gains.result import SolverRecord, Status
from designer.gains.space_phase2 import phase2_from, phase2_uav
from designer.gains.uav import design_uav
from designer.solver.allocation import Allocator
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
#: 1e-6 m/s among 200 m/s ones, which "manoeuvred" by 1e-13 m/s, issue 22; and in a
#: 46-UAV random airspace on one "turned" by 1.3e-9 of 300 m/s, its aim distance 0 m: a turn
#: of 1e-7 rad moves a UAV 30 mm in 1000 s).
TURN_EPS = 1e-7
#: A fleet of more UAVs than this is a swarm: its allocation re-solves warm between rounds,
#: and its summary leads with counts (docs/fleets.md, "Swarms").
SWARM_SIZE = 16
#: A cluster with more reachable pairs than this is refused as too dense for one NLP
#: (IPOPT's KKT system grows with the rows; measured ~30k rows solve in ~1 min here).
MAX_CLUSTER_PAIRS = 200_000


class _Fleet:
    """The scenario's numbers as arrays, and every pair's judgement at t0."""

    def __init__(self, scenario, horizon_s=HORIZON_S):
        u = scenario.uavs
        self.names = [x.name for x in u]
        self.p = np.array([x.position_m for x in u])
        self.v = np.array([x.velocity_mps for x in u])
        self.s = np.array([x.speed_mps for x in u])
        self.r = np.array([x.radius_m for x in u])
        self.w = np.array([x.importance for x in u])
        self.coop = np.array([x.cooperative for x in u])
        self.limits = [x.max_overload_g for x in u]
        self.horizon_s = float(horizon_s)
        # the reachable pairs (module notes, "Swarms"), in the order of pairs_of
        self.pairs = reachable_pairs(self.p, self.s, self.r, self.horizon_s)
        self.all_pairs = len(self.pairs) == len(u) * (len(u) - 1) // 2
        self.clusters = clusters(len(u), self.pairs)
        self.of_uav = {i: [] for i in range(len(u))}
        for k in self.pairs:
            self.of_uav[k[0]].append(k)
            self.of_uav[k[1]].append(k)
        self.dim = self.p.shape[1]
        self.timing = timing_spread(scenario)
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


def timing_spread(scenario):
    """Each UAV's timing spread for the robust allocation (docs/dispersion.md, "Fleets"): its
    declared speed error plus the wind over its speed (the wind's along-track part, taken as
    a speed error over the whole time to the encounter: an upper bound, the wind being
    common to all once the laws have ended), or None when the scenario asks no robust design
    (no ``[design] loss_probability``) or declares neither error."""
    unc = getattr(scenario, "uncertainty", None)
    if unc is None or unc.loss_probability is None:
        return None
    eps = np.array([unc.of(u.name).speed_error + unc.wind_mps / max(u.speed_mps, 1e-9)
                    for u in scenario.uavs])
    return eps if np.any(eps > 0.0) else None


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


def _designs(fl, alloc, program, settings, reuse=None, close=()):
    """Each manoeuvring UAV's gains: {i: (UavDesign, earliest binding pair, plane basis)};
    ``reuse``: {i: that entry} of the UAVs whose velocity a swarm's round kept (frozen);
    ``close``: the pairs a flight has shown too close although they did not bind
    (:class:`_Widening`), whose contact times the turn as a binding pair's does."""
    new_v = alloc.velocities_mps
    out = {}
    reuse = reuse or {}
    close = set(close)
    for i in range(len(fl.names)):
        if not fl.coop[i] or np.linalg.norm(new_v[i] - fl.v[i]) <= TURN_EPS * np.max(fl.s):
            continue
        if i in reuse:
            out[i] = reuse[i]
            continue
        # the turn is over before the earliest contact of its binding pairs, and of the
        # pairs shown too close: a conflict at t0 that its turn for a later one resolves
        # in the plan (not binding) is flown too close when that turn is timed by the later
        # one alone; timed by the binding pairs only, such a pair flips between binding
        # (turn early, wide) and not (turn late, too close) from round to round; a shown
        # pair whose new straight lines part at once (contact time 0) times nothing
        mine = [k for k in alloc.binding if i in k] + sorted(
            k for k in close if i in k and k not in alloc.binding
            and fl.contact_time(k, new_v) > 0.0) or fl.of_uav[i]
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
        self.close = set()  # pairs a flight showed too close while not binding
        self.bound = {}  # whether each pair bound in the flight of its last step

    @property
    def delta(self):
        return {k: r.correction for k, r in self.refs.items()}

    def step(self, k, err, binding=True):
        if not binding and err < 0.0:
            self.close.add(k)
        if k not in self.refs:
            self.refs[k] = Refinement(self.fl.conflicts[k], 0.0)
        ref = self.refs[k]
        h = ref.history
        if h and (not (binding and self.bound[k])
                  or (err - h[-1][1]) * (ref.correction - h[-1][0]) <= 0.0):
            # the secant only between two flights in which the pair bound, and only while
            # widening passes it wider (its slope > 0): an error flown while it did not bind
            # is not on its curve (random_airspace(58, seed=13): a -59.6 % unbound flight
            # made the secant of (U8, U51) step the wrong way, 10 rounds at -0.8 %), and
            # nor is a slope the other pairs' changes turned over; else the first step's
            # geometric slope, from here
            h.clear()
        self.bound[k] = binding
        ref.step(err)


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
        flight = fly_fleet(_flown(fl, {}), fl.r, pairs=None if fl.all_pairs else fl.pairs)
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


def design_fleet(scenario, *, program=None, workers=1, dask_address=None,
                 horizon_s=HORIZON_S):
    """Design and validate the gains of every UAV of a fleet (module notes).

    Parameters
    ----------
    scenario : Scenario
    program : GainProgram, optional
    workers : int
        Processes designing the clusters of a fleet of several (this one and ``workers - 1``
        spawned; default 1: all here). The result does not depend on it.
    dask_address : str, optional
        A Dask scheduler's address: the clusters are designed on its workers instead.
    horizon_s : float
        The look-ahead horizon of the screening (:data:`designer.flight.screening.HORIZON_S`).

    Returns
    -------
    FleetResult
        Never raises for an infeasible or failed design: ``success`` is False and
        ``message`` says why (which UAV's limit binds, for which pair, how many g).
    """
    t0 = time.perf_counter()
    if workers < 1:
        raise ValueError(f"`workers` must be >= 1, got {workers}")
    program = program or GainProgram.shared()
    fl = _Fleet(scenario, horizon_s)
    early = _early_answer(fl, scenario, t0)
    if early is not None:
        return early
    if not any(fl.conflicts[k].in_conflict for k in fl.pairs):
        # no conflict, targets given: every UAV flies straight, then phase 2 (issue 22: it
        # was skipped silently), checked over the whole flight like any other
        none = _NoAllocation(fl.v)
        flight = fly_fleet(_flown(fl, {}), fl.r, pairs=None if fl.all_pairs else fl.pairs)
        info = {"rule": "importance", "frame": "ground", "refine_rounds": 0,
                "allocation_status": none.status, "binding_pairs": []}
        out = _with_phase2(scenario, fl, none, {}, flight, info, {}, program, t0)
        if out.success:
            out.message = ("no conflict: no pair's relative velocity is inside its collision "
                           "cone; phase 2 to the targets designed and validated")
        return out
    if len(fl.clusters) == 1:
        best = _rounds(fl, scenario, program, t0)
    else:
        best = _by_clusters(fl, scenario, program, t0, workers, dask_address)
    if isinstance(best, FleetResult):  # a round that could not be designed or flown
        return best
    alloc, designs, flight, info, passed, reasons, delta = best
    if len(scenario.uavs) > SWARM_SIZE or len(fl.clusters) > 1:
        info = {**info, "screening": _screening_info(fl, alloc)}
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
    if len(fl.pairs) > MAX_CLUSTER_PAIRS:
        return _result(scenario, Status.SOLVER_FAILED, f"too dense for one allocation: "
                       f"{len(fl.names)} UAVs with {len(fl.pairs)} pairs that can meet within "
                       f"{fl.horizon_s:g} s (at most {MAX_CLUSTER_PAIRS} in one NLP); "
                       "spread the fleet or shorten the horizon", t0,
                       uavs=_uav_records(fl, None, {}, None, undesigned="not designed: its "
                                         "cluster is too dense for one allocation"))
    swarm = len(fl.names) > SWARM_SIZE
    robust = fl.timing is not None
    allocator = Allocator(fl.p, fl.v, fl.r, weights=fl.w, cooperative=fl.coop,
                          resolution=res, pairs=None if fl.all_pairs else fl.pairs,
                          warm=swarm, timing=fl.timing)  # built once
    best = None
    frozen, reuse = (), None
    rnd = 0
    while rnd < MAX_ROUNDS:
        rnd += 1
        alloc = allocator.solve(widen.delta, frozen=frozen)
        info = {"rule": "importance", "frame": "ground", "refine_rounds": rnd,
                **({"resolution": res} if fl.dim == 3 else {}),
                "allocation_status": alloc.status, "binding_pairs":
                [[fl.names[i], fl.names[j]] for i, j in alloc.binding],
                **({"timing_spread": {n: float(e) for n, e in zip(fl.names, fl.timing,
                                                                    strict=True)}}
                   if robust else {})}
        if swarm or len(fl.clusters) > 1:  # the counts, on a failure too
            info["screening"] = _screening_info(fl, alloc)
        if not alloc.success:
            return _result(scenario, Status.SOLVER_FAILED, f"the joint allocation failed: "
                           f"{alloc.message}", t0, allocation=info,
                           uavs=_uav_records(fl, None, {}, None, undesigned="not designed: "
                                             "the joint allocation failed"),
                           pairs=_pair_records(fl, (), None, widen.delta))
        designs = _designs(fl, alloc, program, scenario.design, reuse, widen.close)
        failed = [(i, dk) for i, dk in designs.items() if not dk[0].solution.success]
        if failed and allocator.working:
            # the working set's optimum is another local optimum than every row's, and one
            # its UAVs cannot fly (measured before the re-aiming fix of _designs: a 115 deg
            # turn in a 91-UAV airspace; tests/test_allocation_working_set.py injects it): the
            # design again from its first round with every row, as without a working set
            allocator.every_row()
            allocator.last, frozen, reuse, best, rnd = None, (), None, None, 0
            widen = _Widening(fl)
            continue
        if failed:
            why = "; ".join(_failure_text(fl, i, d, k) for i, (d, k, _) in failed)
            status = (Status.INFEASIBLE if any(d.infeasible for _, (d, _k, _b) in failed)
                      else Status.SOLVER_FAILED)
            return _result(scenario, status, why, t0, allocation=info,
                           uavs=_uav_records(fl, alloc, designs, None),
                           pairs=_pair_records(fl, alloc.binding, None, widen.delta))
        flight = fly_fleet(_flown(fl, designs), fl.r, pairs=None if fl.all_pairs else fl.pairs)
        if not flight.success:
            return _result(scenario, Status.VALIDATION_FAILED, flight.message, t0,
                           allocation=info)
        passed, reasons = _verdict(fl, flight, alloc, designs)
        cand = (alloc, designs, flight, info, passed, reasons, dict(widen.delta))
        # timing-robust: the binding rows are the extreme speed ratios, the nominal pass is
        # wider by design; only a pair the flight shows at its cone (below the refine
        # window) or too close is re-aimed
        bind_ok = (all(pp.tangency_error >= REFINE_WINDOW[0] for pp in flight.pairs)
                   if robust else all(_in_window(pp.tangency_error) for pp in flight.pairs
                                      if pp.uavs in alloc.binding))
        if passed and (bind_ok or not scenario.design.refine_aim):
            return cand
        # a round that passed before any that did not (the badness alone could prefer a
        # round with a pair 0.11 % too close to one whose binding pair is 0.45 % wide)
        if best is None or (not passed, _badness(flight, alloc)) < (not best[4],
                                                                    _badness(best[2], best[0])):
            best = cand
        if not scenario.design.refine_aim:
            break
        if swarm and not robust:  # re-plan near the pairs out of their band (_swarm_step)
            frozen, reuse = _swarm_step(fl, alloc, flight, widen, designs)
            continue
        for pp in flight.pairs:
            if (pp.tangency_error < REFINE_WINDOW[0] if robust  # at its cone, or too close
                    else pp.uavs in alloc.binding or pp.tangency_error < 0.0):
                widen.step(pp.uavs, pp.tangency_error,  # binds, or shown too close: re-plan
                           pp.uavs in alloc.binding)
    return best


def _verdict(fl, flight, alloc, designs):
    """:func:`designer.flight.fleet.verdict`; for a timing-robust allocation (its binding
    pairs bind at the extreme speed ratios, so their nominal pass is wide by design) every
    pair at or beyond its required separation and every peak within its limit."""
    if fl.timing is None:
        return verdict(flight, alloc.binding, list(designs), fl.limits, names=fl.names)
    return verdict(flight, (), (), fl.limits, names=fl.names)


def _swarm_step(fl, alloc, flight, widen, designs):
    """A swarm's re-aiming step: only the pairs out of their band are widened (a binding
    pair outside the refine window, a pair shown too close), and only the UAVs joined to
    them through binding pairs are re-planned; the others keep their velocities and designs
    (frozen), so that a round does not disturb the parts of the swarm already done.
    Returns (frozen UAVs, their designs)."""
    bind = set(alloc.binding)
    out = [pp for pp in flight.pairs
           if (pp.uavs in bind and not _in_window(pp.tangency_error))
           or pp.tangency_error < 0.0]
    for pp in out:
        widen.step(pp.uavs, pp.tangency_error, pp.uavs in bind)
    free = {i for pp in out for i in pp.uavs}
    grow = list(free)
    partners = {}
    for i, j in bind:
        partners.setdefault(i, []).append(j)
        partners.setdefault(j, []).append(i)
    while grow:  # the binding components of the widened pairs
        i = grow.pop()
        for j in partners.get(i, ()):
            if j not in free:
                free.add(j)
                grow.append(j)
    frozen = [i for i in range(len(fl.names)) if i not in free]
    return frozen, {i: designs[i] for i in frozen if i in designs}


def _with_phase2(scenario, fl, alloc, designs, flight, info, delta, program, t0):
    """Phase 2 to the targets, and every pair checked again over the whole flight.

    Each UAV with a target switches after its t_reach and after the closest approach of
    every pair it is in that was in conflict or binds; its phase 2 is the heading law in the
    plane of its velocity and the line to its target (:mod:`designer.gains.space_phase2`).
    A pair that phase 2 brings closer than required (its closest approach after a switch)
    makes the fleet try again with every switch later
    (:data:`designer.gains.whole_flight.SWITCH_DELAYS` times the time from t0 to it: the UAVs
    fly straight, apart, for longer before they turn back); when none keeps every pair the
    first is kept and fails the validation with the reason.
    """
    from designer.flight.validate import BAND
    from designer.gains.whole_flight import SWITCH_DELAYS

    flown = _flown(fl, designs)
    by_pair = {pp.uavs: pp for pp in flight.pairs}
    base_sw = {}
    for i, uav in enumerate(scenario.uavs):
        if uav.target_m is not None:
            t_ca = [by_pair[k].time_of_closest_approach_s for k in fl.pairs if i in k
                    and (k in alloc.binding or fl.conflicts[k].in_conflict)]
            base_sw[i] = max([flown[i].t_reach_s] + t_ca)

    def attempt(delay):
        legs2, records = [None] * len(fl.names), [None] * len(fl.names)
        for i, uav in enumerate(scenario.uavs):
            if i not in base_sw:
                continue
            t_sw = delay * base_sw[i]
            rec = phase2_from(uav.name, uav, flown[i], t_sw, scenario.design, program)
            records[i] = rec
            if rec.designed:
                at = {k: getattr(rec, k) for k in ("position_at_switch_m", "target_m",
                                                   "speed_mps", "psi0_rad", "theta0_rad",
                                                   "plane_basis")}
                legs2[i] = (t_sw, phase2_uav(at, rec.gains, rec.t_reach_s,
                                             uav.max_overload_g))
        whole = fly_fleet(flown, fl.r, legs2=legs2, pairs=_mission_pairs(fl, flown, legs2))
        passed, reasons = _verdict(fl, whole, alloc, designs)
        switch = {i: leg[0] for i, leg in enumerate(legs2) if leg is not None}
        lost = [pp for pp in whole.pairs
                if pp.tangency_error < BAND[0] and any(
                    i in switch and pp.time_of_closest_approach_s > switch[i]
                    for i in pp.uavs)]
        return records, whole, passed, reasons, lost

    first = attempt(1.0)
    records, whole, passed, reasons, lost = first
    note = ""
    if not passed and lost and all(r.designed for r in records if r is not None):
        for f in SWITCH_DELAYS:
            cand = attempt(f)
            if cand[2] and all(r.designed for r in cand[0] if r is not None):
                records, whole, passed, reasons, _ = cand
                worst = min(lost, key=lambda pp: pp.tangency_error)
                note = (f"; phase 2 switched {f:g} times as late: the first switch brought "
                        f"{fl.names[worst.uavs[0]]} and {fl.names[worst.uavs[1]]} to "
                        f"{100 * worst.tangency_error:+.2f}% of their separation")
                break
        else:
            reasons = [*reasons, f"no later switch (up to {max(SWITCH_DELAYS):g} times as "
                       "late) keeps every pair"] if SWITCH_DELAYS else reasons
    uavs = tuple(u if rec is None else replace(u, phase2=rec)
                 for u, rec in zip(_uav_records(fl, alloc, designs, flight), records,
                                   strict=True))
    pairs = _pair_records(fl, alloc.binding, whole, delta)
    failed_p2 = [r.error for r in records if r is not None and r.error]
    kw = dict(uavs=uavs, pairs=pairs, allocation=info,
              peaks=tuple(whole.peak_overload_g))
    out = _result(scenario, Status.DESIGNED if passed else Status.VALIDATION_FAILED,
                  "designed and validated" + note if passed else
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


def _mission_pairs(fl, flown, legs2):
    """The pairs flown over a whole mission: every pair when every pair is reachable,
    else those that can meet by the end of the last law (phase 2 included) or the horizon,
    whichever is later (the same reach bound: each UAV keeps its speed in both phases)."""
    if fl.all_pairs:
        return None
    ends = [u.t_reach_s for u in flown] + [leg[0] + leg[1].t_reach_s for leg in legs2
                                           if leg is not None]
    return reachable_pairs(fl.p, fl.s, fl.r, max([fl.horizon_s, *ends]))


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


class _Merged:
    """The clusters' allocations as one fleet's (the attributes a round's allocation has)."""

    def __init__(self, fl, velocities, binding, statuses):
        self.velocities_mps = velocities
        order = {k: n for n, k in enumerate(fl.pairs)}
        self.binding = tuple(sorted(binding, key=order.__getitem__))
        worst = [st for st in statuses if st not in ("Solve_Succeeded",
                                                     "Nothing_To_Allocate")]
        self.status = worst[0] if worst else (statuses[0] if statuses else "Nothing_To_Allocate")
        self.success = True


def _cluster_scenario(scenario, idx):
    return replace(scenario, name=f"{scenario.name}[{idx[0] + 1}..]",
                   uavs=tuple(scenario.uavs[i] for i in idx))


def design_cluster(scenario, horizon_s=HORIZON_S):
    """Steps 2-5 for one cluster's scenario (a worker's task): the best round as picklable
    parts (velocities, binding pairs, designs, widening, refine rounds, allocation status),
    or the :class:`FleetResult` of a round that could not be designed or flown."""
    t0 = time.perf_counter()
    fl = _Fleet(scenario, horizon_s)
    out = _rounds(fl, scenario, GainProgram.shared(), t0)
    if isinstance(out, FleetResult):
        return out
    alloc, designs, _flight, info, _passed, _reasons, delta = out
    return (alloc.velocities_mps, tuple(alloc.binding), designs, delta,
            info["refine_rounds"], alloc.status)


def _map_clusters(tasks, workers, dask_address, horizon_s):
    """Each (scenario) of ``tasks`` designed by :func:`design_cluster`: here, in
    ``workers - 1`` spawned processes and here, or on Dask; results in the tasks' order."""
    if dask_address is not None:
        from designer.inputs.checks import ScenarioError

        try:
            from distributed import Client  # the optional extra, as for tables
        except ImportError:
            raise ScenarioError("--dask: needs the optional extra: pip install '.[dask]'") \
                from None
        try:
            client = Client(dask_address, timeout="10s")
        except OSError as exc:
            raise ScenarioError(f"--dask: cannot reach the scheduler at {dask_address} "
                                f"({exc})") from None
        with client:
            futs = client.map(design_cluster, tasks, [horizon_s] * len(tasks), pure=False)
            return client.gather(futs)
    if workers <= 1 or len(tasks) < 2:
        return [design_cluster(sc, horizon_s) for sc in tasks]
    import multiprocessing as mp
    import os
    from concurrent.futures import ProcessPoolExecutor

    os.environ.setdefault("OMP_NUM_THREADS", "1")
    out = [None] * len(tasks)
    ctx = mp.get_context("spawn")
    # the largest clusters first, to the pool; the parent designs from the smallest end
    order = sorted(range(len(tasks)), key=lambda k: -len(tasks[k].uavs))
    with ProcessPoolExecutor(max_workers=min(workers - 1, len(tasks)), mp_context=ctx) as pool:
        futs = {k: pool.submit(design_cluster, tasks[k], horizon_s)
                for k in order[: max(1, len(order) * (workers - 1) // workers)]}
        try:
            for k in reversed(order):
                if k not in futs:
                    out[k] = design_cluster(tasks[k], horizon_s)
            for k, f in futs.items():
                out[k] = f.result()
        except BaseException:
            for f in futs.values():
                f.cancel()
            for p in list(getattr(pool, "_processes", {}).values()):
                p.kill()  # interrupted: the workers end now, not after their cluster
            raise
    return out


def _by_clusters(fl, scenario, program, t0, workers, dask_address):
    """Each cluster with a conflict designed on its own (module notes, "Swarms"), then the
    whole fleet flown and judged together: the round tuple of :func:`_rounds`."""
    busy = [c for c in fl.clusters if len(c) > 1
            and any(fl.conflicts[k].in_conflict for i in c for k in fl.of_uav[i])]
    tasks = [_cluster_scenario(scenario, c) for c in busy]
    parts = _map_clusters(tasks, workers, dask_address, fl.horizon_s)
    velocities = fl.v.copy()
    binding, designs, delta, rounds, statuses = [], {}, {}, 0, []
    for c, part in zip(busy, parts, strict=True):
        if isinstance(part, FleetResult):  # the cluster's failure is the fleet's
            return _result(scenario, part.status, f"the cluster of {fl.names[c[0]]} "
                           f"({len(c)} UAVs): {part.message}", t0,
                           allocation=dict(part.allocation or {}),
                           uavs=_uav_records(fl, None, {}, None, undesigned="not designed: "
                                             "a cluster's design failed"))
        v, bind, des, dl, rnd, status = part
        velocities[c] = v
        binding += [(c[i], c[j]) for i, j in bind]
        for i, (d, (a, b), basis) in des.items():
            designs[c[i]] = (d, (c[a], c[b]), basis)
        delta.update({(c[i], c[j]): x for (i, j), x in dl.items()})
        rounds = max(rounds, rnd)
        statuses.append(status)
    alloc = _Merged(fl, velocities, binding, statuses)
    info = {"rule": "importance", "frame": "ground", "refine_rounds": rounds,
            **({"resolution": scenario.design.resolution} if fl.dim == 3 else {}),
            "allocation_status": alloc.status, "binding_pairs":
            [[fl.names[i], fl.names[j]] for i, j in alloc.binding]}
    flight = fly_fleet(_flown(fl, designs), fl.r, pairs=fl.pairs)
    if not flight.success:
        return _result(scenario, Status.VALIDATION_FAILED, flight.message, t0, allocation=info)
    passed, reasons = _verdict(fl, flight, alloc, designs)
    return alloc, designs, flight, info, passed, reasons, delta


def _screening_info(fl, alloc):
    """The counts of a swarm's screening (``allocation.screening``)."""
    sizes = sorted((len(c) for c in fl.clusters), reverse=True)
    return {"horizon_s": fl.horizon_s, "reachable_pairs": len(fl.pairs),
            "all_pairs": len(fl.names) * (len(fl.names) - 1) // 2,
            "conflicts_t0": sum(c.in_conflict for c in fl.conflicts.values()),
            "clusters": len(sizes), "largest_cluster": sizes[0] if sizes else 0,
            "binding_pairs": len(alloc.binding)}
