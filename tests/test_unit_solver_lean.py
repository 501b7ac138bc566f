"""The lean NLP (issue 11): IPOPT solves the gain problem without the closing rows, checks
them after, and solves the whole NLP when one is violated. Same optimum either way."""

from dataclasses import replace

import numpy as np
import pytest

from designer.solver.problem import GainProblem
from designer.solver.program import GainProgram

PAPER_A = GainProblem(speed_mps=989.95, aim_distance_m=27000.0, theta0_rad=0.0501,
                      psi0_rad=0.0, max_overload_g=6.0, N_bounds=(1.5, 10.0),
                      b1_bounds=(0.01, 5.0))


@pytest.fixture(scope="module")
def program():
    return GainProgram.shared()


def test_lean_and_whole_nlp_have_one_optimum(program):
    """Paper UAV A, N and b1 free: the optimum of the lean NLP is the whole NLP's (1e-9 of
    each variable: IPOPT's tol is 1e-10 on the scaled problem); the published free peak."""
    lean = program.solve_ipopt(PAPER_A)
    whole = program.solve_ipopt(PAPER_A, solver=program.full_solver(program.ipopt_solver))
    assert lean.success and whole.success
    assert (lean.solvers, whole.solvers) == (("gains",), ("gains_full",))
    np.testing.assert_allclose(lean.x, whole.x, rtol=1e-9, atol=1e-9)
    # multipliers: 3 equalities, an overload row per node, and the whole NLP's closing rows
    assert lean.lam_g.size == 3 + program.n_nodes
    assert whole.lam_g.size == 3 + 2 * program.n_nodes
    assert lean.peak_overload_g == pytest.approx(0.6643, abs=1e-4)


def test_violated_closing_row_solves_the_whole_nlp(program, monkeypatch):
    monkeypatch.setattr(program, "closes", lambda z, P: False)  # pretend one is violated
    sol = program.solve_ipopt(PAPER_A)
    assert sol.success
    assert sol.solvers == ("gains", "gains_full")
    assert sol.lam_g.size == 3 + 2 * program.n_nodes


def test_warm_start_takes_multipliers_of_either_nlp(program):
    """A neighbour's multipliers from the whole NLP (or the lean one) start the lean solver."""
    whole = program.solve_ipopt(PAPER_A, solver=program.full_solver(program.ipopt_solver))
    near = replace(PAPER_A, theta0_rad=0.0502)
    for start in (whole, program.solve_ipopt(PAPER_A)):
        sol = program.solve(near, x0=start.x, lam_x0=start.lam_x, lam_g0=start.lam_g)
        assert sol.success
        assert sol.solvers == ("gains_warm",)
        assert sol.lam_g.size == 3 + program.n_nodes


def test_reaiming_rounds_and_neighbours_start_different_solvers(program):
    """A re-aiming round (the same encounter, the aim moved) starts the small-barrier solver;
    a neighbour's solution the ordinary warm solver (a small barrier from a far start had
    made the free 500-row grid 8 times slower, measured)."""
    start = program.solve_ipopt(PAPER_A)
    near = replace(PAPER_A, theta0_rad=0.0503)
    a = program.solve(near, x0=start.x, lam_x0=start.lam_x, lam_g0=start.lam_g, reaim=True)
    b = program.solve(near, x0=start.x, lam_x0=start.lam_x, lam_g0=start.lam_g)
    assert (a.solvers, b.solvers) == (("gains_reaim",), ("gains_warm",))
    assert a.success and b.success
    np.testing.assert_allclose(a.x, b.x, rtol=1e-9, atol=1e-9)
