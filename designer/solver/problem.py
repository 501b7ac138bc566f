"""One UAV's gain problem and what a solve of it found (SciPy's vocabulary)."""

import math
from dataclasses import dataclass, field

import numpy as np

from models.law import OffsetGains, least_reach_time

#: Statuses of our own, besides IPOPT's return statuses (``Solve_Succeeded``, ...).
STRAIGHT_FLIGHT = "Straight_Flight"
OVERLOAD_LIMIT = "Overload_Limit"
INFEASIBLE_TIME_BOUND = "Infeasible_Time_Bound"
EVALUATION_ERROR = "Evaluation_Error"
INVALID_NUMBER = "Invalid_Number_Detected"
#: IPOPT statuses that count as converged.
CONVERGED = ("Solve_Succeeded", "Solved_To_Acceptable_Level")


@dataclass(frozen=True)
class GainProblem:
    """One UAV's design problem, in the units of the model (SI, rad)."""

    speed_mps: float  # V, relative speed kept by the law
    aim_distance_m: float  # R
    theta0_rad: float
    psi0_rad: float
    max_overload_g: float
    N_bounds: tuple
    b1_bounds: tuple
    objective: str = "min_peak_overload"
    terminal_fraction: float = 0.01
    t_reach_max_s: float | None = None
    limit_overload: bool = True  # False: p unbounded (used to find the g a design needs)

    @property
    def t_min_s(self):
        """The least reach time (1 - rho_T) R / V, a bound on t_reach."""
        return least_reach_time(self.aim_distance_m, self.speed_mps, self.terminal_fraction)

    @property
    def free(self):
        """True when N or b1 is a decision variable (else the problem is square)."""
        return self.N_bounds[0] < self.N_bounds[1] or self.b1_bounds[0] < self.b1_bounds[1]


@dataclass
class GainSolution:
    """What one IPOPT solve found (SciPy's vocabulary: success, status, message)."""

    success: bool
    status: str
    message: str
    iterations: int
    solve_time_s: float
    gains: OffsetGains | None = None
    t_reach_s: float | None = None
    peak_overload_g: float | None = None
    energy_g2s: float | None = None
    x: np.ndarray | None = field(default=None, repr=False)
    lam_x: np.ndarray | None = field(default=None, repr=False)
    lam_g: np.ndarray | None = field(default=None, repr=False)
    #: Which solver found it: "newton" (square problems) or "ipopt".
    method: str = "ipopt"
    #: The IPOPT solvers of the last bare solve, by name, in the order called ("gains", then
    #: "gains_full" when a closing row was violated; "gains_warm", "gains_reaim", ...).
    solvers: tuple = ()




#: One message per IPOPT status that is not a success (SciPy's habit: one table).
MESSAGES = {
    "Infeasible_Problem_Detected": "IPOPT found the constraints infeasible",
    "Maximum_Iterations_Exceeded": "IPOPT stopped at its iteration limit without converging",
    "Restoration_Failed": "IPOPT's restoration phase failed (no feasible point found nearby)",
    INVALID_NUMBER: "the model evaluated to NaN or infinity during the solve",
    "Error_In_Step_Computation": "IPOPT could not compute a step (singular or ill-posed model)",
    "Search_Direction_Becomes_Too_Small": "IPOPT's steps became too small to make progress",
    "Maximum_CpuTime_Exceeded": "IPOPT ran out of its time budget",
}


def explain(status):
    """The sentence of an IPOPT status that is not a success."""
    return MESSAGES.get(status, f"IPOPT did not converge ({status})")


def bad_numbers(prob):
    """A failed GainSolution when the problem's numbers cannot be solved for, else None."""
    values = (prob.speed_mps, prob.aim_distance_m, prob.theta0_rad, prob.psi0_rad)
    if all(map(math.isfinite, values)) and prob.speed_mps > 0 and prob.aim_distance_m > 0:
        return None
    return GainSolution(False, INVALID_NUMBER,
                        f"the problem's numbers cannot be solved for (relative speed "
                        f"{prob.speed_mps!r} m/s, aim distance {prob.aim_distance_m!r} m, theta0 "
                        f"{prob.theta0_rad!r} rad, psi0 {prob.psi0_rad!r} rad)", 0, 0.0)
