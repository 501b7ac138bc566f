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
    lean = program._solve_once(PAPER_A)
    whole = program._solve_once(PAPER_A, solver=program.full_solver(program._solver))
    assert lean.success and whole.success
    np.testing.assert_allclose(lean.x, whole.x, rtol=1e-9, atol=1e-9)
    assert lean.lam_g.size == 3 + program._n_nodes
    assert whole.lam_g.size == 3 + 2 * program._n_nodes
    assert lean.peak_overload_g == pytest.approx(0.6643, abs=1e-4)


def test_violated_closing_row_solves_the_whole_nlp(program, monkeypatch):
    calls = []
    real = program._ipopt_call

    def spy(solver, args):
        calls.append(solver.name())
        return real(solver, args)

    monkeypatch.setattr(program, "_ipopt_call", spy)
    monkeypatch.setattr(program, "_closes", lambda sol, P: False)  # pretend one is violated
    sol = program._solve_once(PAPER_A)
    assert sol.success
    assert calls == ["gains", "gains_full"]
    assert sol.lam_g.size == 3 + 2 * program._n_nodes


def test_warm_start_takes_multipliers_of_either_nlp(program):
    """A neighbour's multipliers from the whole NLP (or the lean one) start the lean solver."""
    whole = program._solve_once(PAPER_A, solver=program.full_solver(program._solver))
    near = replace(PAPER_A, theta0_rad=0.0502)
    for start in (whole, program._solve_once(PAPER_A)):
        sol = program.solve(near, x0=start.x, lam_x0=start.lam_x, lam_g0=start.lam_g)
        assert sol.success
        assert sol.lam_g.size == 3 + program._n_nodes


def test_reaiming_rounds_and_neighbours_start_different_solvers(program, monkeypatch):
    """A re-aiming round (the same encounter, the aim moved) starts the small-barrier solver;
    a neighbour's solution the ordinary warm solver (a small barrier from a far start had
    made the free 500-row grid 8 times slower, measured)."""
    start = program._solve_once(PAPER_A)
    near = replace(PAPER_A, theta0_rad=0.0503)
    calls = []
    real = program._ipopt_call

    def spy(solver, args):
        calls.append(solver.name())
        return real(solver, args)

    monkeypatch.setattr(program, "_ipopt_call", spy)
    a = program.solve(near, x0=start.x, lam_x0=start.lam_x, lam_g0=start.lam_g, reaim=True)
    b = program.solve(near, x0=start.x, lam_x0=start.lam_x, lam_g0=start.lam_g)
    assert calls == ["gains_reaim", "gains_warm"]
    assert a.success and b.success
    np.testing.assert_allclose(a.x, b.x, rtol=1e-9, atol=1e-9)
