"""From a scenario to validated gains for both UAVs of a pair (the paper, end to end).

Steps (:func:`design`):

1. collision judgement (section 2) -- no conflict is a normal, successful answer;
2. the velocity change onto the chosen cone tangent and its split (section 3), aim points;
3. one IPOPT solve per UAV (:mod:`designer.gains.uav`, :mod:`designer.solver`);
4. the independent forward simulation of both UAVs (:mod:`designer.flight.validate`);
5. with ``refine_aim`` (default), re-aiming: the tangent used for the velocity change is widened
   by ``aim_correction_rad`` and the correction is found by a secant iteration on the *flown*
   tangency error, so the validated pass lands inside the band (target +0.15 %);
6. phase 2 back to the targets (:mod:`designer.gains.phase2`) once the pass is validated,
   and the pair checked over the whole flight, phase 2 included
   (:mod:`designer.gains.whole_flight`: a later switch when the return legs meet again, or
   a validation failure that says so).

The share comes from the scenario (``[allocation] share``) or the caller; the allocation
rules that choose it by sweeping designs live a layer up, in :mod:`designer.sweeps.rules`.
"""

import time

import numpy as np

from designer.flight.kinematics import FlownUav
from designer.flight.validate import fly, screen
from designer.gains.phase2 import add_phase2
from designer.gains.result import (
    AllocationRecord,
    DesignResult,
    SolverRecord,
    Status,
    UavRecord,
    WarmStart,
)
from designer.gains.uav import UavDesign, design_uav
from designer.gains.whole_flight import checked_phase2
from designer.inputs.scenario import Scenario
from designer.solver.program import GainProgram
from models.allocation import aim_geometry, velocity_change
from models.cone import judge_conflict

#: Tangency error the re-aiming aims for, and the window in which it stops.
REFINE_TARGET = 0.0015
REFINE_WINDOW = (0.0003, 0.004)
REFINE_MAX_ROUNDS = 8
#: A round whose screening flight (one RK4 flight, unverified) puts the pass further than
#: this outside the window only steps the correction: it is not validated (the answer is
#: always a validated round). The screening flight is within 1.3e-7 of r_A + r_B of the
#: validated one on the examples (measured; designer.flight.validate.SCREEN_STEPS); the
#: margin is twice the uncertainty a validated pass may have. A wrong screen costs a round,
#: never a claim: only validated rounds are answers.
SCREEN_MARGIN = 2e-4


def uav_record(uav, d: UavDesign | None = None, *, message="flies straight: no conflict"):
    """The result entry of one UAV (``d`` None: not designed, with ``message``)."""
    base = dict(name=uav.name, initial_position_m=uav.position_m,
                initial_velocity_mps=uav.velocity_mps, max_overload_g=uav.max_overload_g,
                radius_m=uav.radius_m)
    if d is None:
        return UavRecord(**base, message=message)
    g, s = d.geometry, d.solution
    ok = s.gains is not None
    return UavRecord(
        **base, designed=True, share=d.share, gains=s.gains, psi0_rad=g.psi0_rad,
        theta0_rad=g.theta0_rad, aim_point_m=g.aim_point_m,
        frame_velocity_mps=g.frame_velocity_mps, relative_speed_mps=g.relative_speed_mps,
        aim_distance_m=g.aim_distance_m, t_reach_s=s.t_reach_s if ok else None,
        peak_overload_g=s.peak_overload_g if ok else None,
        energy_g2s=s.energy_g2s if ok else None, solver=SolverRecord.of(s),
        needed_overload_g=d.needed_overload_g, message=d.explanation or None)


def _flown(d: UavDesign, uav):
    g, s = d.geometry, d.solution
    return FlownUav(position_m=uav.position_m, initial_velocity_mps=uav.velocity_mps,
                    max_overload_g=uav.max_overload_g, gains=s.gains, aim_point_m=g.aim_point_m,
                    frame_velocity_mps=g.frame_velocity_mps,
                    relative_speed_mps=g.relative_speed_mps, theta0_rad=g.theta0_rad,
                    t_reach_s=s.t_reach_s if s.t_reach_s is not None else 0.0)


class Refinement:
    """The secant iteration of the aim correction on the flown tangency error."""

    def __init__(self, conflict, correction):
        r_sum = conflict.required_separation_m
        self.slope = conflict.range_m * np.cos(conflict.cone_half_angle_rad) / r_sum
        self.correction = correction
        self.history = []  # (correction, error)

    def step(self, err):
        self.history.append((self.correction, err))
        h = self.history
        if len(h) >= 2 and abs(h[-1][1] - h[-2][1]) > 1e-9:
            (c0, e0), (c1, e1) = h[-2], h[-1]
            self.correction += (REFINE_TARGET - e1) * (c1 - c0) / (e1 - e0)
        else:  # first step: d(error)/d(correction) ~ range cos(alpha) / (r_A + r_B)
            self.correction += (REFINE_TARGET - err) / self.slope

    def screens(self, settings, round_index, method):
        """Whether this round is screened: only the first round of the paper's construction
        (no correction yet), whose pass is systematically ~0.1 % too close, and only with
        RK4 flights; later rounds, and a neighbour's correction, usually land in the window,
        where a screen would be a flight wasted."""
        return (settings.refine_aim and round_index == 0 and self.correction == 0.0
                and method == "rk4")

    def stepped_by_screen(self, quick):
        """A screened tangency error ``quick`` (None: the screen could not fly) far outside
        the window only steps the correction: True, and the round is not validated (it is
        never an answer); False: validate the round."""
        lo, hi = REFINE_WINDOW[0] - SCREEN_MARGIN, REFINE_WINDOW[1] + SCREEN_MARGIN
        if quick is None or lo <= quick <= hi:
            return False
        self.step(quick)
        return True


def _round(program, scenario, conflict, share, correction, starts, reaim=False):
    """One round: velocity change, aim points, both solves. (designs, side, tangent).
    With ``[allocation] guarantee = "alone"`` each UAV takes the whole change (share 1 each:
    A's aim as for share 1, B's as for share 0)."""
    ua, ub = scenario.uavs
    st = scenario.design
    dv, side, tangent = velocity_change(conflict, scenario.allocation.side,
                                        aim_correction_rad=correction)
    args = (ua.position_m, ua.velocity_mps, ub.position_m, ub.velocity_mps, conflict, dv)
    if scenario.allocation.guarantee == "alone":
        geoms = (aim_geometry(*args, 1.0, st.aim_distance_m)[0],
                 aim_geometry(*args, 0.0, st.aim_distance_m)[1])
        shares = (1.0, 1.0)
    else:
        geoms = aim_geometry(*args, share, st.aim_distance_m)
        shares = (share, 1.0 - share)
    designs = [design_uav(program, g, u, sh, st, start=s0, reaim=reaim)
               for g, u, sh, s0 in zip(geoms, (ua, ub), shares, starts, strict=True)]
    return designs, side, tangent


def _alone_validation(scenario, flown, val, required, method):
    """The guarantee "alone": each UAV flown by its gains against its partner flying
    straight (the validation flight); the pass judged on the tighter of the two, which the
    re-aiming puts in the band, the cooperative pass (both manoeuvring, wider by design) at
    or beyond the required separation. The cooperative flight's numbers are kept."""
    from dataclasses import replace

    from designer.flight.validate import BAND

    ua, ub = scenario.uavs
    straight = [FlownUav.straight(u.position_m, u.velocity_mps, u.max_overload_g)
                for u in (ua, ub)]
    solo = [fly([flown[0], straight[1]], required, method=method),
            fly([straight[0], flown[1]], required, method=method)]
    if not all(s.resolved for s in solo):
        return replace(val, passed=False, tangency_ok=False,
                       message="guarantee alone: a UAV's flight alone could not be judged"), solo
    err = min(s.tangency_error for s in solo)
    unc = max(s.tangency_uncertainty for s in solo)
    ok = (BAND[0] + unc <= err <= BAND[1] - unc
          and val.tangency_error >= BAND[0] + val.tangency_uncertainty)
    text = (f"guarantee alone: {ua.name} alone {100 * solo[0].tangency_error:+.3f}%, "
            f"{ub.name} alone {100 * solo[1].tangency_error:+.3f}% of the required "
            f"separation (partner straight), both manoeuvring "
            f"{100 * val.tangency_error:+.2f}%")
    passed = ok and val.overload_ok
    return replace(val, tangency_ok=ok, passed=passed,
                   message=text + ("; overloads within limits" if passed else
                                   "" if val.overload_ok else "; " + val.message)), solo


def warm_solutions(settings, warm, side_of):
    """The neighbour's solutions (primal and dual) that start this encounter's first round:
    only with N or b1 free (for N and b1 fixed the analytic first guess, the paper's b0 and c,
    is closer: measured on the 500-row benchmark grid, 9 against 16 IPOPT iterations a
    solve), and only when the neighbour turned to the side this encounter turns to
    (``side_of()``): the other tangent's solutions are no help. (None, None) otherwise."""
    free = (settings.N_range[0] < settings.N_range[1]
            or settings.b1_range[0] < settings.b1_range[1])
    if warm is None or not free or (warm.side is not None and warm.side != side_of()):
        return (None, None)
    return tuple(warm.solutions)


def _refine(program, scenario, conflict, share, warm, timings, method="rk4"):
    """Rounds of solve + flight until the pass is in the window (or the rounds run out).

    Returns (allocation, designs, validation or None); validation None: a UAV failed.
    """
    ua, ub = scenario.uavs
    st = scenario.design
    ref = Refinement(conflict, 0.0 if warm is None else float(warm.aim_correction_rad))
    # the re-aiming rounds after the first start from the last round (primal and dual): that
    # problem differs only by the correction
    starts = warm_solutions(st, warm,
                            lambda: velocity_change(conflict, scenario.allocation.side)[1])
    best = None
    alone = scenario.allocation.guarantee == "alone"
    for k in range(REFINE_MAX_ROUNDS if st.refine_aim else 1):
        timings["rounds"] += 1
        # rounds after the first start from the last round (the same encounter re-aimed)
        designs, side, tangent = _round(program, scenario, conflict, share, ref.correction,
                                        starts, reaim=k > 0)
        timings["solves"] += [(d.solution.solve_time_s, d.solution.iterations) for d in designs]
        alloc = AllocationRecord(rule=scenario.allocation.rule,
                                 share=1.0 if alone else share, side=side,
                                 tangent_rad=tangent, aim_correction_rad=ref.correction,
                                 refine_rounds=timings["rounds"])
        if any(not d.solution.success for d in designs):
            return alloc, designs, None
        tv = time.perf_counter()
        flown = [_flown(designs[0], ua), _flown(designs[1], ub)]
        if not alone and ref.screens(st, k, method) and ref.stepped_by_screen(
                screen(flown, conflict.required_separation_m)):
            timings["validations"].append(time.perf_counter() - tv)
            starts = tuple(d.solution for d in designs)
            continue
        val = fly(flown, conflict.required_separation_m, method=method)
        err = val.tangency_error
        if alone and val.resolved:  # the tighter UAV alone is re-aimed into the band
            val, solo = _alone_validation(scenario, flown, val,
                                          conflict.required_separation_m, method)
            err = min(s.tangency_error for s in solo)
        timings["validations"].append(time.perf_counter() - tv)
        cand = (alloc, designs, val)
        if not val.resolved:  # no flight, or one that cannot see the pass: re-aiming is blind
            return cand
        if not st.refine_aim or REFINE_WINDOW[0] <= err <= REFINE_WINDOW[1]:
            return cand
        if best is None or abs(err - REFINE_TARGET) < abs(best[3] - REFINE_TARGET):
            best = (*cand, err)
        ref.step(err)
        starts = tuple(d.solution for d in designs)
    return best if best is None else best[:3]


def _judged(scenario, share, timings, t_start):
    """(conflict, None) to design on, or (None, result) when there is nothing to design."""
    ua, ub = scenario.uavs
    args = (ua.position_m, ua.velocity_mps, ub.position_m, ub.velocity_mps, ua.radius_m,
            ub.radius_m)
    alloc = AllocationRecord(rule=scenario.allocation.rule, share=share,
                             side=scenario.allocation.side)
    try:
        conflict = judge_conflict(*args)
    except ValueError as exc:
        late = judge_conflict(*args, inside_ok=True)
        uavs = tuple(uav_record(u, message=f"not designed: {exc}") for u in (ua, ub))
        return None, _result(scenario, Status.TOO_LATE, str(exc), timings, t_start,
                             conflict=late, allocation=alloc, uavs=uavs)
    if conflict.in_conflict:
        return conflict, None
    val = fly([FlownUav.straight(u.position_m, u.velocity_mps, u.max_overload_g)
               for u in (ua, ub)], conflict.required_separation_m)
    why = ("relative speed is zero" if conflict.relative_speed_mps <= 1e-9 else
           f"the straight-line miss {conflict.unavoided_miss_m:.1f} m is not below "
           f"r_A + r_B = {conflict.required_separation_m:g} m")
    return None, _result(scenario, Status.NO_CONFLICT, f"no conflict: {why}; nothing to do",
                         timings, t_start, conflict=conflict, allocation=alloc,
                         uavs=tuple(uav_record(u) for u in (ua, ub)), validation=val)


def _result(scenario, status, message, timings, t_start, **parts):
    timings["total_s"] = time.perf_counter() - t_start
    return DesignResult(name=scenario.name, settings=scenario.design, status=status,
                        message=message, timings=timings, **parts)


def design(scenario: Scenario, *, program=None, share=None, phase2=True, warm=None,
           validate="rk4"):
    """Design and validate the gains of both UAVs for a given share.

    Parameters
    ----------
    scenario : Scenario
    program : GainProgram, optional
        Defaults to the process-wide program (built once).
    share : float, optional
        Overrides ``scenario.allocation.share`` (used by sweeps and the allocation rules).
    phase2 : bool, optional
        Design phase 2 (back to the target) for UAVs with ``target_m``; sweeps that only
        need the avoidance pass False.
    warm : WarmStart, optional
        Start from a neighbouring design (``DesignResult.warm``): its aim correction and its
        solutions with multipliers. The answer is again a validated design inside the band,
        not necessarily bit-identical to a cold one.
    validate : {"rk4", "precise"}
        The validation flight: the adaptive RK4 (default) or scipy's DOP853 at tolerances
        near double precision (slower; what the tests compare the RK4 with).

    Returns
    -------
    DesignResult
        Never raises for an infeasible or failed design: ``success`` is False and
        ``message`` says why.
    """
    t_start = time.perf_counter()
    program = program or GainProgram.shared()
    timings = {"solves": [], "validations": [], "rounds": 0}
    share = scenario.allocation.share if share is None else float(share)
    conflict, done = _judged(scenario, share, timings, t_start)
    if done is not None:
        return done
    if validate not in ("rk4", "precise"):
        raise ValueError(f"`validate` must be 'rk4' or 'precise', got {validate!r}")
    alloc, designs, val = _refine(program, scenario, conflict, share, warm, timings,
                                  method=validate)
    uavs = tuple(uav_record(u, d) for u, d in zip(scenario.uavs, designs, strict=True))
    parts = dict(conflict=conflict, allocation=alloc, uavs=uavs, validation=val)
    if val is None:
        failed = [d for d in designs if not d.solution.success]
        status = Status.INFEASIBLE if any(d.infeasible for d in failed) else Status.SOLVER_FAILED
        return _result(scenario, status, "; ".join(d.explanation for d in failed), timings,
                       t_start, **parts)
    if not val.passed:
        return _result(scenario, Status.VALIDATION_FAILED, f"validation failed: {val.message}",
                       timings, t_start, **parts)
    result = _result(scenario, Status.DESIGNED, "designed and validated", timings, t_start,
                     **parts)
    if phase2 and any(u.target_m is not None for u in scenario.uavs):
        # phase 2, and the pair checked over the whole flight (a later switch when its
        # return legs bring it together again; issue 22)
        base = result
        fixed = getattr(scenario.phase2, "fixed", False)  # [phase2] switch_time_s
        result = checked_phase2(base, [u.radius_m for u in scenario.uavs],
                                lambda delay: add_phase2(base, scenario, program=program,
                                                         delay=delay),
                                fixed=fixed)
        result.timings["total_s"] = time.perf_counter() - t_start
    result.warm = WarmStart(alloc.aim_correction_rad, tuple(d.solution for d in designs),
                            side=alloc.side)
    if scenario.allocation.guarantee == "alone":
        result = _with_guarantee(result, scenario, program, phase2, validate)
    return result


def _with_guarantee(result, scenario, program, phase2, validate):
    """The guarantee "alone": each UAV's separation alone (``alone``, by the independent
    dense flights of :mod:`designer.gains.alone`) and the cost against the cooperative
    design of the same scenario (``guarantee``: peak overload, time to the aim point, and
    with targets the phase-2 path and arrival)."""
    from dataclasses import replace

    from designer.gains.alone import alone, guarantee_cost

    coop = design(replace(scenario, allocation=replace(scenario.allocation,
                                                       guarantee="cooperative")),
                  program=program, phase2=phase2, validate=validate)
    solo = alone(result)
    out = replace(result, alone=solo, guarantee={
        "guarantee": "alone", "shares": {u.name: 1.0 for u in result.uavs},
        "alone_separation_ratio": {a.uav: a.separation_ratio for a in solo or ()},
        "cooperative_separation_ratio": (None if result.validation is None else
                                         1.0 + result.validation.tangency_error),
        "cost": guarantee_cost(result, coop) if coop.success else None,
        "cooperative_design": coop.message})
    out.warm = result.warm
    return out
