"""Square problems (N and b1 fixed) are solved by Newton on the model's own residual
(issue 11): the same gains as IPOPT on the same NLP, and IPOPT only where it is needed."""

from dataclasses import replace

import numpy as np
import pytest

from designer.solver.problem import GainProblem
from designer.solver.program import GainProgram

# UAV A's problem of the paper's Table 1 (N = 4, b1 = 0.4)
PAPER_A = GainProblem(speed_mps=989.95, aim_distance_m=27000.0, theta0_rad=0.0501,
                      psi0_rad=0.0, max_overload_g=6.0, N_bounds=(4.0, 4.0),
                      b1_bounds=(0.4, 0.4), limit_overload=False)

CASES = [PAPER_A,
         replace(PAPER_A, theta0_rad=3.1917, psi0_rad=np.pi),  # B of Table 1
         replace(PAPER_A, N_bounds=(2.5, 2.5), b1_bounds=(0.05, 0.05), theta0_rad=0.3),
         replace(PAPER_A, speed_mps=3.0, aim_distance_m=50.0, theta0_rad=-0.2, psi0_rad=0.4),
         replace(PAPER_A, N_bounds=(6.0, 6.0), b1_bounds=(2.0, 2.0), theta0_rad=0.01)]


@pytest.mark.parametrize("prob", CASES)
def test_newton_root_is_the_ipopt_solution(program, prob):
    root, ok = program.newton(prob)
    ipopt = program.solve_ipopt(prob)  # the NLP as IPOPT solves it (tol 1e-10)
    assert ok and ipopt.success and root.method == "newton"
    for key in ("N", "b0", "b1", "c"):
        a, b = getattr(root.gains, key), getattr(ipopt.gains, key)
        # measured: 1e-15 .. 5e-14 rad; IPOPT's own tolerance leaves up to ~1e-12
        assert a == pytest.approx(b, rel=1e-11, abs=1e-12), key
    assert root.t_reach_s == pytest.approx(ipopt.t_reach_s, rel=1e-12)
    assert root.peak_overload_g == pytest.approx(ipopt.peak_overload_g, rel=1e-9)
    # and the shared entry point takes Newton's answer
    sol = program.solve(prob)
    assert sol.success and sol.method == "newton" and sol.gains == root.gains


def test_binding_limit_goes_to_ipopt(program):
    # with the limit as a bound (min energy), a root above it is no answer: IPOPT says so
    sol = program.solve(replace(PAPER_A, limit_overload=True, max_overload_g=1.0,
                                objective="min_energy"))
    assert not sol.success and sol.status == "Infeasible_Problem_Detected"
    assert sol.method == "ipopt"


def test_square_solves_build_no_ipopt():
    fresh = GainProgram()
    assert fresh.solve(PAPER_A).success
    assert fresh.ipopt_solvers_built == ()  # built lazily, on the first problem that needs it
