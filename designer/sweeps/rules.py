"""The allocation rules: how ``[allocation] rule`` chooses A's share (issue 3).

- ``"share"``: the share given;
- ``"importance"``: the more important UAV manoeuvres less, share_A = w_B / (w_A + w_B);
- ``"optimal"``: the share that minimises the comprehensive index over the feasible
  interval(s), by default ``sum_i peak_i / limit_i``; in general
  ``sum_i (w_peak * peak_i/limit_i + w_energy * energy_i + w_time * t_reach_i)``
  (energy = int n^2 dt in g^2 s, t_reach in s), the weights from ``[allocation.index_weights]``.

:func:`design` is the design a user runs (``designer design``): the rule's share, then the
pair design at that share, the rule's choice recorded in ``allocation``; a fleet (more than
two UAVs, or a non-cooperative one) goes to :func:`designer.gains.fleet.design_fleet`.
"""

import math
import time
from dataclasses import replace

from designer.gains.encounter import design_pair
from designer.gains.result import AllocationRecord, DesignResult, RuleChoice, Status
from designer.solver.program import GainProgram
from designer.sweeps import interrupts
from designer.sweeps.feasibility import (
    TOL,
    accepted_needs,
    design_at,
    feasibility,
    share_grid,
)

#: Grid step of the sweep that the allocation rules use to find the feasible interval(s).
RULE_GRID_STEP = 0.05
#: Index of a share that does not design (the minimiser must never settle there).
PENALTY = 1e6


def design(scenario, *, program=None, share=None, phase2=True, warm=None, exact_needs=False,
           validate="rk4"):
    """Design and validate the gains of both UAVs (the scenario's allocation rule applied).

    As :func:`designer.gains.pair.design`; with ``[allocation] rule`` "importance" or
    "optimal" (and no ``share`` given) the share is chosen first by :func:`choose_share`,
    and the choice is recorded in ``result.allocation.choice``. When the rule finds no
    feasible share, the result is infeasible and says why.

    With ``exact_needs`` (the command line), a UAV of a pair stopped by its overload limit
    is given the least limit at which the designer then accepts its share, re-aiming
    included (:func:`designer.sweeps.feasibility.accepted_needs`), in
    ``needed_overload_g`` and the message. ``validate`` ("rk4" or "precise") is a pair's
    validation flight, planar or 3D (a fleet's joint flight is always DOP853's).
    Raises ``KeyboardInterrupt`` rather than return
    a design run while an interrupt was pending (:mod:`designer.sweeps.interrupts`).
    """
    result = _design(scenario, program=program, share=share, phase2=phase2, warm=warm,
                     validate=validate)
    interrupts.check()
    if (exact_needs and not scenario.is_fleet and result.status is Status.INFEASIBLE
            and result.uavs):
        result = accepted_needs(scenario, result, program or GainProgram.shared())
    return result


def _design(scenario, *, program, share, phase2, warm, validate="rk4"):
    if scenario.is_fleet:  # more than two UAVs, or an intruder: every conflict jointly
        from designer.gains.fleet import design_fleet  # a pair's design does not load fleets

        return design_fleet(scenario, program=program)
    if share is not None or scenario.allocation.rule == "share":
        return design_pair(scenario, program=program, share=share, phase2=phase2, warm=warm,
                           validate=validate)
    t_start = time.perf_counter()
    if not _needs_design(scenario):  # too close already, or no conflict: whatever the rule,
        # the same status as under "share" (issue 22, part 3), before any share is swept
        return design_pair(scenario, program=program, phase2=phase2, validate=validate)
    program = program or GainProgram.shared()
    chosen, choice = choose_share(scenario, program=program)
    if chosen is None:
        alloc = AllocationRecord(rule=scenario.allocation.rule, share=None,
                                 side=scenario.allocation.side, choice=choice)
        return DesignResult(name=scenario.name, settings=scenario.design,
                            status=Status.INFEASIBLE, message=choice.message, allocation=alloc,
                            timings={"total_s": time.perf_counter() - t_start})
    result = design_pair(scenario, program=program, share=chosen, phase2=phase2, warm=warm,
                         validate=validate)
    alloc = replace(result.allocation, choice=choice)
    out = replace(result, allocation=alloc)
    out.warm = result.warm
    out.timings["total_s"] = time.perf_counter() - t_start
    return out


def _needs_design(scenario):
    """False when the pair is already within r_A + r_B (too late) or in no conflict: then
    no rule has a share to choose, and the pair design says which (without solving)."""
    ua, ub = scenario.uavs
    if scenario.dimension == 3:
        from models.space import judge_conflict
    else:
        from models.cone import judge_conflict
    try:
        c = judge_conflict(ua.position_m, ua.velocity_mps, ub.position_m, ub.velocity_mps,
                           ua.radius_m, ub.radius_m)
    except ValueError:  # already within the required separation
        return False
    return bool(c.in_conflict)


def comprehensive_index(result: DesignResult, weights):
    """The comprehensive index of a design result (issue 3, section 2).

    ``sum_i (w_peak * peak_i/limit_i + w_energy * energy_i + w_time * t_reach_i)`` over both
    UAVs; ``inf`` for a design that did not succeed.
    """
    if not result.success:
        return math.inf
    total = 0.0
    for u in result.uavs:
        if u.gains is None:  # no conflict: nobody manoeuvres
            continue
        total += weights["peak"] * u.peak_overload_g / u.max_overload_g
        total += weights["energy"] * (u.energy_g2s or 0.0)
        total += weights["time"] * (u.t_reach_s or 0.0)
    return float(total)


def _minimise(scenario, lo, hi, weights, program, tol):
    """Bounded scalar minimisation of the index over [lo, hi]: (share, index, evaluations)."""
    from scipy.optimize import minimize_scalar

    cache = {}

    def f(s):
        key = round(float(s), 9)
        if key not in cache:
            r = design_at(scenario, key, program)
            v = comprehensive_index(r, weights)
            cache[key] = v if math.isfinite(v) else PENALTY
        return cache[key]

    if hi - lo <= tol:
        s = 0.5 * (lo + hi)
        return s, f(s), len(cache)
    minimize_scalar(f, bounds=(lo, hi), method="bounded", options={"xatol": tol})  # fills cache
    best = min(cache.items(), key=lambda kv: (kv[1], kv[0]))
    for end in (lo, hi):  # the bounded method never evaluates the ends themselves
        if f(end) < best[1]:
            best = (end, f(end))
    return best[0], best[1], len(cache)


def choose_share(scenario, *, program=None):
    """The share that ``[allocation] rule`` asks for, checked against feasibility.

    Parameters
    ----------
    scenario : Scenario
        ``scenario.allocation.rule`` is ``"importance"`` or ``"optimal"``.
    program : GainProgram, optional

    Returns
    -------
    share : float or None
        None when no feasible share exists (or the importance share is infeasible).
    choice : RuleChoice
        Recorded in the result's ``allocation`` entry: ``rule``, ``chosen_share``, and for
        ``importance`` the weights and ``importance_share``; for ``optimal``
        ``index_weights``, ``index_value`` and ``feasible_intervals``; ``message`` always.
    """
    program = program or GainProgram.shared()
    rule = scenario.allocation.rule
    if rule == "share":
        s = scenario.allocation.share
        return s, RuleChoice(rule=rule, chosen_share=s, message="share as given")
    if rule == "importance":
        return _importance_share(scenario, program)
    if rule != "optimal":
        raise ValueError(f"`rule` must be 'share', 'importance' or 'optimal', got {rule!r}")
    return _optimal_share(scenario, program)


def _importance_share(scenario, program):
    """``rule = "importance"``: share = importance_B / (importance_A + importance_B), the
    more important UAV manoeuvring less; when that share is infeasible, None and the
    feasible intervals (:func:`choose_share`'s returns)."""
    ua, ub = scenario.uavs
    s = ub.importance / (ua.importance + ub.importance)
    info = dict(rule="importance", importance=(ua.importance, ub.importance),
                importance_share=s)
    r = design_at(scenario, s, program)
    if r.success:
        return s, RuleChoice(**info, chosen_share=s, message=(
            f"share {s:.4g} from importance {ua.importance:g} ({ua.name}) and "
            f"{ub.importance:g} ({ub.name}): the more important UAV manoeuvres less"))
    feas = feasibility(scenario, shares=share_grid(step=RULE_GRID_STEP), program=program)
    return None, RuleChoice(**info, chosen_share=None, feasible_intervals=feas.intervals,
                            message=(f"the importance share {s:.4g} ({ua.name} "
                                     f"{ua.importance:g}, {ub.name} {ub.importance:g}) is "
                                     f"infeasible: {r.message}; {feas.message}"))


def _optimal_share(scenario, program):
    """``rule = "optimal"``: the feasible share of least :func:`comprehensive_index`.

    The grid's best feasible share (step :data:`RULE_GRID_STEP`) brackets the minimum (the
    index need not be unimodal over a whole interval); a bounded scalar minimisation refines
    it inside its neighbours, clipped to its feasible interval, and the better of the two is
    taken. None when no share is feasible (:func:`choose_share`'s returns)."""
    weights = {k: scenario.allocation.weight(k) for k in ("peak", "energy", "time")}
    feas = feasibility(scenario, shares=share_grid(step=RULE_GRID_STEP), program=program)
    info = dict(rule="optimal", index_weights=weights, feasible_intervals=feas.intervals)
    if not feas.success:
        return None, RuleChoice(**info, chosen_share=None, index_value=None,
                                message=f"no feasible share to optimise over: {feas.message}")
    grid_index = []
    for r, s in zip(feas.results, feas.shares, strict=True):
        if r.success:
            grid_index.append((comprehensive_index(r, weights), s))
    best_v, best_s = min(grid_index)
    iv = next(iv for iv in feas.intervals if iv[0] - 1e-9 <= best_s <= iv[1] + 1e-9)
    lo = max(iv[0], best_s - RULE_GRID_STEP)
    hi = min(iv[1], best_s + RULE_GRID_STEP)
    s, v, n = _minimise(scenario, lo, hi, weights, program, TOL)
    if best_v <= v:
        s, v = best_s, best_v
    over = " and ".join(f"[{a:.4g}, {b:.4g}]" for a, b in feas.intervals)
    return float(s), RuleChoice(**info, chosen_share=float(s), index_value=float(v),
                                evaluations=feas.evaluations + n,
                                message=(f"share {s:.4g} minimises the index "
                                         f"{_index_text(weights)} = {v:.4g} over {over}"))


def _index_text(w):
    parts = []
    for key, text in (("peak", "peak/limit"), ("energy", "energy_g2s"), ("time", "t_reach_s")):
        if w[key] > 0:
            parts.append(text if w[key] == 1 else f"{w[key]:g}*{text}")
    return "sum(" + " + ".join(parts) + ")"
