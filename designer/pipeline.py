"""From a scenario to validated gains for both UAVs (the paper, end to end).

Steps (``design``):

1. collision judgement (section 2) -- no conflict is a normal, successful answer;
2. the velocity change onto the chosen cone tangent and its split (section 3), aim points;
3. one IPOPT solve per UAV (:mod:`designer.nlp`);
4. the independent forward simulation of both UAVs (:mod:`designer.validate`);
5. with ``refine_aim`` (default), re-aiming: the tangent used for the velocity change is widened
   by ``aim_correction_rad`` and the correction is found by a secant iteration on the *flown*
   tangency error, so the validated pass lands inside the band (target +0.15 %).
"""

from dataclasses import dataclass, replace
import time

import numpy as np

from designer.nlp import GainProblem, GainProgram, GainSolution
from designer.scenario import Scenario
from designer.validate import BAND, FlownUav, Validation, fly
from models.allocation import aim_geometry, velocity_change
from models.cone import judge_conflict
from models.law import OffsetGains

SCHEMA = "designer.design/1"
#: Tangency error the re-aiming aims for, and the window in which it stops.
REFINE_TARGET = 0.0015
REFINE_WINDOW = (0.0003, 0.004)
REFINE_MAX_ROUNDS = 8
#: The NLP keeps the peak this fraction under the limit, so the flown peak stays under it.
OVERLOAD_MARGIN = 1e-3
#: Turns smaller than this (rad) are no turn: the UAV flies straight (share 0 or 1).
STRAIGHT_EPS_RAD = 1e-12


@dataclass
class UavDesign:
    """One UAV's design: its aim geometry and what the solver found."""

    name: str
    share: float
    geometry: object
    solution: GainSolution
    straight: bool = False
    explanation: str = ""
    #: When the overload limit binds: the least peak (g) this UAV would need for its share.
    needed_overload_g: float | None = None


@dataclass(frozen=True)
class WarmStart:
    """A start for :func:`design` taken from a neighbouring design (tables, sweeps).

    ``solutions`` holds each UAV's :class:`GainSolution` (primal values and multipliers; a
    straight-flying UAV's is ignored); ``aim_correction_rad`` is where re-aiming ended.
    """

    aim_correction_rad: float
    solutions: tuple
    #: The tangent the neighbour passed on; solutions of the other tangent are not used.
    side: str | None = None


@dataclass
class DesignResult:
    """The outcome of :func:`design`; ``as_dict()`` is the JSON of CONTRACT.md section 4."""

    success: bool
    status: str
    message: str
    data: dict
    timings: dict
    #: Where a designed result ended (aim correction, solutions): ``design(..., warm=)`` of
    #: a neighbouring encounter starts from it.
    warm: "WarmStart | None" = None

    @property
    def exit_code(self):
        return 0 if self.success else 1

    def as_dict(self):
        return self.data


def _problem(geom, uav, settings, *, limit=True, t_max=True, objective=None):
    return GainProblem(
        speed_mps=geom.relative_speed_mps,
        aim_distance_m=geom.aim_distance_m,
        theta0_rad=geom.theta0_rad,
        psi0_rad=geom.psi0_rad,
        max_overload_g=uav.max_overload_g * (1.0 - OVERLOAD_MARGIN),
        N_bounds=settings.N_range,
        b1_bounds=settings.b1_range,
        objective=objective or settings.objective,
        terminal_fraction=settings.terminal_fraction,
        t_reach_max_s=settings.t_reach_max_s if t_max else None,
        limit_overload=limit,
    )


def _straight(geom, settings):
    """Gains of a UAV that takes no share: psi = theta = theta0 throughout."""
    N = settings.N_range[0]
    b1 = settings.b1_range[0]
    t = geom.aim_distance_m * (1.0 - settings.terminal_fraction) / geom.relative_speed_mps
    gains = OffsetGains(N=N, b0=0.0, b1=b1, c=(1.0 - N) * geom.theta0_rad)
    sol = GainSolution(True, "Straight_Flight", "no turn needed: flies straight", 0, 0.0,
                       gains=gains, t_reach_s=t, peak_overload_g=0.0, energy_g2s=0.0)
    return sol


def design_uav(program, geom, uav, share, settings, *, start=None):
    """Design one UAV's gains; explain the binding constraint when it cannot.

    ``start``: a :class:`GainSolution` of a nearby problem to warm-start IPOPT from (its
    primal values and multipliers); when that solve fails, it is solved afresh.
    """
    if abs(geom.theta0_rad - geom.psi0_rad) < STRAIGHT_EPS_RAD:
        if settings.t_reach_max_s is not None and _straight(geom, settings).t_reach_s > settings.t_reach_max_s:
            pass  # falls through to the NLP, which reports the time bound
        else:
            return UavDesign(uav.name, share, geom, _straight(geom, settings), straight=True)
    minimax = settings.objective == "min_peak_overload"
    # min-peak: solve without the limit, then compare (the peak found *is* the g needed)
    prob = _problem(geom, uav, settings, limit=not minimax)
    warm = start is not None and start.success and start.x is not None
    if warm:
        sol = program.solve(prob, x0=start.x, lam_x0=start.lam_x, lam_g0=start.lam_g)
    else:
        sol = program.solve(prob)
    if not sol.success and warm:  # a warm start that fails: start afresh
        cold = program.solve(prob)
        cold.iterations += sol.iterations
        cold.solve_time_s += sol.solve_time_s
        sol = cold
    explanation = ""
    needed = None
    if sol.success and minimax and sol.peak_overload_g > uav.max_overload_g * (1 - OVERLOAD_MARGIN):
        needed = sol.peak_overload_g
        explanation = _needs(uav, share, needed)
        sol = replace(sol, success=False, status="Overload_Limit", message=explanation, gains=None)
    elif not sol.success:
        # find which constraint binds: the overload, or the t_reach bound
        probe = program.solve(_problem(geom, uav, settings, limit=False, objective="min_peak_overload"))
        if probe.success and probe.peak_overload_g > uav.max_overload_g * (1 - OVERLOAD_MARGIN):
            needed = probe.peak_overload_g
            explanation = _needs(uav, share, needed)
        elif settings.t_reach_max_s is not None:
            free = program.solve(_problem(geom, uav, settings, limit=True, t_max=False,
                                          objective="min_time"))
            if sol.status == "Infeasible_Time_Bound":
                explanation = f"UAV {uav.name}: {sol.message}"
            elif free.success and free.t_reach_s > settings.t_reach_max_s:
                explanation = (f"UAV {uav.name} needs t_reach >= {free.t_reach_s:.2f} s within its "
                               f"{uav.max_overload_g:g} g limit; t_reach_max_s is "
                               f"{settings.t_reach_max_s:g} s")
        if not explanation:
            explanation = f"UAV {uav.name}: {sol.message} (IPOPT status {sol.status})"
        sol = replace(sol, message=explanation, gains=None)
    return UavDesign(uav.name, share, geom, sol, explanation=explanation, needed_overload_g=needed)


def _needs(uav, share, peak):
    return (f"UAV {uav.name} needs {peak:.3f} g for share {share:.4g}; its limit is "
            f"{uav.max_overload_g:g} g (designs keep {100 * OVERLOAD_MARGIN:g}% under it)")


def _flown(d: UavDesign, uav):
    g = d.geometry
    s = d.solution
    gains = None if s.gains is None else (s.gains.N, s.gains.b0, s.gains.b1, s.gains.c)
    return FlownUav(uav.position_m, g.aim_point_m, g.frame_velocity_mps, g.relative_speed_mps,
                    g.theta0_rad, gains, s.t_reach_s if s.t_reach_s is not None else 0.0,
                    uav.max_overload_g, uav.velocity_mps)


def _straight_flight(uav):
    return FlownUav(uav.position_m, uav.position_m, uav.velocity_mps, 0.0, 0.0, None, 0.0,
                    uav.max_overload_g, uav.velocity_mps)


def design(scenario: Scenario, *, program=None, share=None, phase2=True, warm=None):
    """Design and validate the gains of both UAVs.

    Parameters
    ----------
    scenario : Scenario
    program : GainProgram, optional
        Defaults to the process-wide program (built once).
    share : float, optional
        Overrides ``scenario.allocation.share`` (used by sweeps).
    phase2 : bool, optional
        Design phase 2 (back to the target) for UAVs with ``target_m``; sweeps that only
        need the avoidance pass False.
    warm : WarmStart, optional
        Start from a neighbouring design (``DesignResult.warm``): its aim correction and its
        solutions with multipliers. The answer is again a validated design inside the band,
        not necessarily bit-identical to a cold one.

    Returns
    -------
    DesignResult
        Never raises for an infeasible or failed design: ``success`` is False and
        ``message`` says why.
    """
    t_start = time.perf_counter()
    program = program or GainProgram.shared()
    timings = {"solves": [], "validations": [], "rounds": 0}
    ua, ub = scenario.uavs
    st = scenario.design
    rule_info = None
    if share is None and scenario.allocation.rule != "share":
        # the split is chosen by a rule (issue 3): importance weights or the optimal index
        from designer.feasibility import choose_share

        share, rule_info = choose_share(scenario, program=program)
        if share is None:
            base = _base_dict(scenario, scenario.allocation.share)
            base["allocation"].update(rule_info)
            base["allocation"]["share"] = None
            return _finish(base, False, "infeasible", rule_info.get("message", "no feasible share"),
                           timings, t_start)
    share = scenario.allocation.share if share is None else float(share)
    r_sum = ua.radius_m + ub.radius_m
    base = _base_dict(scenario, share)
    try:
        conflict = judge_conflict(ua.position_m, ua.velocity_mps, ub.position_m, ub.velocity_mps,
                                  ua.radius_m, ub.radius_m)
    except ValueError as exc:
        late = judge_conflict(ua.position_m, ua.velocity_mps, ub.position_m, ub.velocity_mps,
                              ua.radius_m, ub.radius_m, inside_ok=True)
        base["conflict"] = _conflict_dict(late)
        base["uavs"] = [_uav_dict(u, None, message=f"not designed: {exc}") for u in (ua, ub)]
        return _finish(base, False, "too_late", str(exc), timings, t_start)
    base["conflict"] = _conflict_dict(conflict)
    if not conflict.in_conflict:
        val = fly([_straight_flight(ua), _straight_flight(ub)], r_sum)
        base["uavs"] = [_uav_dict(u, None) for u in (ua, ub)]
        base["validation"] = val.as_dict()
        why = ("relative speed is zero" if conflict.relative_speed_mps <= 1e-9 else
               f"the straight-line miss {conflict.unavoided_miss_m:.1f} m is not below "
               f"r_A + r_B = {r_sum:g} m")
        return _finish(base, True, "no_conflict", f"no conflict: {why}; nothing to do", timings, t_start)

    slope = conflict.range_m * np.cos(conflict.cone_half_angle_rad) / r_sum  # d(error)/d(correction)
    history = []  # (correction, error)
    correction = 0.0 if warm is None else float(warm.aim_correction_rad)
    # a neighbour's solutions start only free-gain problems: for N and b1 fixed the analytic
    # first guess (the paper's b0, c) is closer (measured on the 500-row benchmark grid: 9
    # against 16 IPOPT iterations a solve). The re-aiming rounds below start from the last
    # round (primal and dual) in both cases: that problem differs only by the correction.
    free = st.N_range[0] < st.N_range[1] or st.b1_range[0] < st.b1_range[1]
    starts = tuple(warm.solutions) if warm is not None and free else (None, None)
    best = None
    for _round in range(REFINE_MAX_ROUNDS if st.refine_aim else 1):
        timings["rounds"] += 1
        dv, side, tangent = velocity_change(conflict, scenario.allocation.side,
                                            aim_correction_rad=correction)
        geoms = aim_geometry(ua.position_m, ua.velocity_mps, ub.position_m, ub.velocity_mps,
                             conflict, dv, share, st.aim_distance_m)
        if _round == 0 and warm is not None and warm.side not in (None, side):
            starts = (None, None)  # the neighbour turned the other way: no help here
        designs = []
        for k, (g, u, sh) in enumerate(zip(geoms, (ua, ub), (share, 1.0 - share), strict=True)):
            d = design_uav(program, g, u, sh, st, start=starts[k])
            timings["solves"].append((d.solution.solve_time_s, d.solution.iterations))
            designs.append(d)
        alloc = {"rule": scenario.allocation.rule, "share": share, "side": side,
                 "tangent_rad": tangent, "aim_correction_rad": correction,
                 "refine_rounds": timings["rounds"]}
        failed = [d for d in designs if not d.solution.success]
        if failed:
            base["allocation"] = alloc
            base["uavs"] = [_uav_dict(u, d) for u, d in zip((ua, ub), designs, strict=True)]
            base["validation"] = None
            status = "infeasible" if any(
                d.solution.status in ("Overload_Limit", "Infeasible_Time_Bound") or "needs" in d.explanation
                for d in failed) else "solver_failed"
            return _finish(base, False, status, "; ".join(d.explanation for d in failed), timings,
                           t_start)
        tv = time.perf_counter()
        val = fly([_flown(designs[0], ua), _flown(designs[1], ub)], r_sum)
        timings["validations"].append(time.perf_counter() - tv)
        if not val.success:
            best = (alloc, designs, val)
            break
        err = val.tangency_error
        cand = (alloc, designs, val)
        if best is None or abs(err - REFINE_TARGET) < abs(best[2].tangency_error - REFINE_TARGET):
            best = cand
        if not st.refine_aim or REFINE_WINDOW[0] <= err <= REFINE_WINDOW[1]:
            best = cand
            break
        history.append((correction, err))
        if len(history) >= 2 and abs(history[-1][1] - history[-2][1]) > 1e-9:
            (c0, e0), (c1, e1) = history[-2], history[-1]
            step = (REFINE_TARGET - e1) * (c1 - c0) / (e1 - e0)
        else:
            step = (REFINE_TARGET - err) / slope
        correction += step
        starts = tuple(d.solution for d in designs)

    alloc, designs, val = best
    if rule_info:
        alloc.update(rule_info)
    base["allocation"] = alloc
    base["uavs"] = [_uav_dict(u, d) for u, d in zip((ua, ub), designs, strict=True)]
    base["validation"] = val.as_dict()
    if val.passed:
        if phase2 and any(u.target_m is not None for u in scenario.uavs):
            # phase 2, back to the target (issue 5; CONTRACT.md section 3b)
            try:
                from designer.phase2 import add_phase2
            except ImportError:  # pragma: no cover - phase 2 not built yet
                add_phase2 = None
            if add_phase2 is not None:
                add_phase2(base, scenario, program=program)
        done = _finish(base, True, "designed", "designed and validated", timings, t_start)
        done.warm = WarmStart(alloc["aim_correction_rad"], tuple(d.solution for d in designs),
                              side=alloc["side"])
        return done
    return _finish(base, False, "validation_failed", f"validation failed: {val.message}", timings,
                   t_start)


# ---------------------------------------------------------------- result dictionary
def _vec(v):
    return [float(x) for x in v]


def _base_dict(scenario, share):
    from designer import __version__

    st = scenario.design
    return {
        "schema": SCHEMA,
        "name": scenario.name,
        "tool": {"name": "designer", "version": __version__},
        "design": {
            "objective": st.objective,
            "N": st.N, "b1": st.b1,
            "N_bounds": list(st.N_bounds), "b1_bounds": list(st.b1_bounds),
            "t_reach_max_s": st.t_reach_max_s, "refine_aim": st.refine_aim,
            "terminal_fraction": st.terminal_fraction, "aim_distance_m": st.aim_distance_m,
        },
        "conflict": None,
        "allocation": {"rule": scenario.allocation.rule, "share": share,
                       "side": scenario.allocation.side},
        "uavs": [],
        "validation": None,
    }


def _conflict_dict(c):
    return {
        "in_conflict": c.in_conflict,
        "range_m": c.range_m,
        "line_of_sight_rad": c.line_of_sight_rad,
        "cone_half_angle_rad": c.cone_half_angle_rad,
        "relative_speed_mps": c.relative_speed_mps,
        "relative_heading_rad": c.relative_heading_rad,
        "time_to_closest_approach_s": c.time_to_closest_approach_s,
        "unavoided_miss_m": c.unavoided_miss_m,
        "time_to_contact_s": c.time_to_contact_s,
        "required_separation_m": c.required_separation_m,
    }


def _uav_dict(uav, d: UavDesign | None, *, message="flies straight: no conflict"):
    out = {
        "name": uav.name,
        "initial_position_m": _vec(uav.position_m),
        "initial_velocity_mps": _vec(uav.velocity_mps),
        "max_overload_g": uav.max_overload_g,
        "radius_m": uav.radius_m,
    }
    if d is None:
        out.update({"gains": None, "share": None, "solver": None, "message": message})
        return out
    g, s = d.geometry, d.solution
    out.update({
        "share": d.share,
        "gains": None if s.gains is None else {k: float(v) for k, v in s.gains.as_dict().items()},
        "psi0_rad": g.psi0_rad,
        "theta0_rad": g.theta0_rad,
        "aim_point_m": _vec(g.aim_point_m),
        "frame_velocity_mps": _vec(g.frame_velocity_mps),
        "relative_speed_mps": g.relative_speed_mps,
        "aim_distance_m": g.aim_distance_m,
        "t_reach_s": s.t_reach_s if s.gains is not None else None,
        "peak_overload_g": s.peak_overload_g if s.gains is not None else None,
        "energy_g2s": s.energy_g2s if s.gains is not None else None,
        "solver": {"success": s.success, "status": s.status, "iterations": s.iterations,
                   "solve_time_s": s.solve_time_s, "message": s.message},
    })
    if d.needed_overload_g is not None:
        out["needed_overload_g"] = d.needed_overload_g
    if d.explanation:
        out["message"] = d.explanation
    return out


def _finish(data, success, status, message, timings, t_start):
    data["success"] = success
    data["status"] = status
    data["message"] = message
    timings["total_s"] = time.perf_counter() - t_start
    return DesignResult(success, status, message, data, timings)
