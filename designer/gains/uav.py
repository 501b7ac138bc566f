"""One UAV's gains for its aim geometry: the solve, and the binding constraint when it fails."""

from dataclasses import dataclass, replace

from designer.solver.problem import (
    INFEASIBLE_TIME_BOUND,
    OVERLOAD_LIMIT,
    STRAIGHT_FLIGHT,
    GainProblem,
    GainSolution,
)
from models.law import OVERLOAD_MARGIN, OffsetGains, design_limit_g, least_reach_time, rotate_offset

#: Turns smaller than this (rad) are no turn: the UAV flies straight (share 0 or 1).
STRAIGHT_EPS_RAD = 1e-12


@dataclass(kw_only=True)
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

    @property
    def infeasible(self):
        """Failed on a limit of the problem (overload or time bound), not on the solver."""
        return (not self.solution.success
                and (self.solution.status in (OVERLOAD_LIMIT, INFEASIBLE_TIME_BOUND)
                     or self.needed_overload_g is not None))


def gain_problem(geom, max_overload_g, settings, *, limit=True, t_max=True, objective=None):
    """The :class:`GainProblem` of an aim geometry under the scenario's [design] settings."""
    return GainProblem(
        speed_mps=geom.relative_speed_mps,
        aim_distance_m=geom.aim_distance_m,
        theta0_rad=geom.theta0_rad,
        psi0_rad=geom.psi0_rad,
        max_overload_g=design_limit_g(max_overload_g),
        N_bounds=settings.N_range,
        b1_bounds=settings.b1_range,
        objective=objective or settings.objective,
        terminal_fraction=settings.terminal_fraction,
        t_reach_max_s=settings.t_reach_max_s if t_max else None,
        limit_overload=limit,
    )


def straight_solution(geom, settings):
    """Gains of a UAV that takes no share: psi = theta = theta0 throughout."""
    N = settings.N_range[0]
    t = least_reach_time(geom.aim_distance_m, geom.relative_speed_mps, settings.terminal_fraction)
    gains = OffsetGains(N=N, b0=0.0, b1=settings.b1_range[0],
                        c=rotate_offset(0.0, N, geom.theta0_rad))
    return GainSolution(True, STRAIGHT_FLIGHT, "no turn needed: flies straight", 0, 0.0,
                        gains=gains, t_reach_s=t, peak_overload_g=0.0, energy_g2s=0.0)


def needed_overload(program, prob):
    """The least peak overload (g) the problem needs, with the limit lifted; None when that
    solve fails or the limit does not bind."""
    probe = program.solve(replace(prob, limit_overload=False, objective="min_peak_overload"))
    if probe.success and probe.peak_overload_g > prob.max_overload_g:
        return probe.peak_overload_g
    return None


def needs_text(name, share, peak, max_overload_g):
    return (f"UAV {name} needs {peak:.3f} g for share {share:.4g}; its limit is "
            f"{max_overload_g:g} g (designs keep {100 * OVERLOAD_MARGIN:g}% under it)")


def _solve(program, prob, start, reaim=False):
    """Solve, from a neighbour's solution (or the last re-aiming round's, ``reaim``) when
    given; a warm start that fails is redone cold."""
    warm = start is not None and start.success and start.x is not None
    if not warm:
        return program.solve(prob)
    sol = program.solve(prob, x0=start.x, lam_x0=start.lam_x, lam_g0=start.lam_g, reaim=reaim)
    if not sol.success:
        cold = program.solve(prob)
        cold.iterations += sol.iterations
        cold.solve_time_s += sol.solve_time_s
        sol = cold
    return sol


def _why_failed(program, geom, uav, share, settings, sol):
    """(explanation, needed g) of a failed solve: the overload, or the t_reach bound."""
    needed = needed_overload(program, gain_problem(geom, uav.max_overload_g, settings,
                                                   limit=False))
    if needed is not None:
        return needs_text(uav.name, share, needed, uav.max_overload_g), needed
    if settings.t_reach_max_s is not None:
        if sol.status == INFEASIBLE_TIME_BOUND:
            return f"UAV {uav.name}: {sol.message}", None
        free = program.solve(gain_problem(geom, uav.max_overload_g, settings, t_max=False,
                                          objective="min_time"))
        if free.success and free.t_reach_s > settings.t_reach_max_s:
            return (f"UAV {uav.name} needs t_reach >= {free.t_reach_s:.2f} s within its "
                    f"{uav.max_overload_g:g} g limit; t_reach_max_s is "
                    f"{settings.t_reach_max_s:g} s"), None
    return f"UAV {uav.name}: {sol.message} (IPOPT status {sol.status})", None


def design_uav(program, geom, uav, share, settings, *, start=None, reaim=False):
    """Design one UAV's gains; explain the binding constraint when it cannot.

    ``start``: a :class:`GainSolution` of a nearby problem to warm-start IPOPT from (its
    primal values and multipliers); when that solve fails, it is solved afresh. ``reaim``:
    ``start`` is the last re-aiming round of the same encounter (a closer start).
    """
    if abs(geom.theta0_rad - geom.psi0_rad) < STRAIGHT_EPS_RAD:
        straight = straight_solution(geom, settings)
        # over a t_reach bound it falls through to the NLP, which reports the bound
        if settings.t_reach_max_s is None or straight.t_reach_s <= settings.t_reach_max_s:
            return UavDesign(name=uav.name, share=share, geometry=geom, solution=straight,
                             straight=True)
    minimax = settings.objective == "min_peak_overload"
    # min-peak: solve without the limit, then compare (the peak found *is* the g needed)
    prob = gain_problem(geom, uav.max_overload_g, settings, limit=not minimax)
    sol = _solve(program, prob, start, reaim)
    explanation, needed = "", None
    if sol.success and minimax and sol.peak_overload_g > design_limit_g(uav.max_overload_g):
        needed = sol.peak_overload_g
        explanation = needs_text(uav.name, share, needed, uav.max_overload_g)
        sol = replace(sol, success=False, status=OVERLOAD_LIMIT, message=explanation, gains=None)
    elif not sol.success:
        explanation, needed = _why_failed(program, geom, uav, share, settings, sol)
        sol = replace(sol, message=explanation, gains=None)
    return UavDesign(name=uav.name, share=share, geometry=geom, solution=sol,
                     explanation=explanation, needed_overload_g=needed)
