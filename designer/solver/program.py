"""Solving one UAV's gain problem with IPOPT (the model: :mod:`designer.solver`).

One :class:`GainProgram` is built per process (``GainProgram.shared()``); every encounter
enters through the NLP's parameters and bounds, so no solver is rebuilt per problem. With N
or b1 free, the square problem at a starting (N, b1) is solved first and starts the free one
(continuation).
"""

import time
from dataclasses import replace

import casadi as ca
import numpy as np

from designer.inputs.scenario import OBJECTIVES
from designer.solver.problem import (
    CONVERGED,
    EVALUATION_ERROR,
    INFEASIBLE_TIME_BOUND,
    INVALID_NUMBER,
    GainProblem,
    GainSolution,
    bad_numbers,
    explain,
)
from designer.solver.transcription import I_B0, I_B1, I_C, I_N, I_P, I_T, N_EQ, STEPS, transcribe
from models.law import G0, OffsetGains, overload_g, paper_gains, rotate_offset

#: Regularising weight of the energy term under the minimax/min-time objectives.
REGULARISATION = 1e-4

#: Starting (N, b1) pairs of the continuation for free gains, tried in turn; then the low
#: corner of the bounds (first, when b1_lo * t_reach exceeds SLOW_B1_T).
CONTINUATION_STARTS = ((3.0, 0.3), (2.0, 0.05), (5.0, 1.0))
SLOW_B1_T = 50.0


class GainProgram:
    """The NLP of one UAV's gains; build once, solve many.

    Parameters
    ----------
    steps : int
        RK4 steps on [0, t_reach].
    """

    _shared = None

    def __init__(self, *, steps=STEPS, ipopt_options=None):
        t0 = time.perf_counter()
        self.steps = steps
        tr = transcribe(steps)
        self._nlp = tr.nlp
        self._metrics = tr.metrics
        self._n_nodes = tr.n_nodes
        self._ipopt = {
            "print_level": 0,
            "sb": "yes",
            "max_iter": 300,
            "tol": 1e-10,
            "acceptable_tol": 1e-7,
            **(ipopt_options or {}),
        }
        self._solver = self._nlpsol("gains", self._ipopt)
        self._warm_solver = None  # built on the first warm start (tables, sweeps)
        self.build_time_s = time.perf_counter() - t0

    def _nlpsol(self, name, ipopt):
        return ca.nlpsol(name, "ipopt", self._nlp, {"print_time": False, "ipopt": ipopt})

    @property
    def warm_solver(self):
        """The same NLP with IPOPT started from given primal *and* dual values.

        Without ``warm_start_init_point`` IPOPT ignores the multipliers it is passed; with it,
        the bound pushes are made small so that a start next to the solution stays there.
        """
        if self._warm_solver is None:
            self._warm_solver = self._nlpsol("gains_warm", {
                **self._ipopt,
                "warm_start_init_point": "yes",
                "warm_start_bound_push": 1e-6,
                "warm_start_slack_bound_push": 1e-6,
                "warm_start_mult_bound_push": 1e-6,
                "mu_init": 1e-4,
            })
        return self._warm_solver

    @classmethod
    def shared(cls):
        """The process-wide program (built on first use)."""
        if cls._shared is None:
            cls._shared = cls()
        return cls._shared

    # ------------------------------------------------------------------
    def _weights(self, objective):
        if objective == "min_peak_overload":
            return 1.0, REGULARISATION, 0.0
        if objective == "min_energy":
            return 0.0, 1.0, 0.0
        if objective == "min_time":
            return 0.0, REGULARISATION, 1.0
        raise ValueError(f"`objective` must be one of {OBJECTIVES}, got {objective!r}")

    def first_guess(self, prob: GainProblem):
        """Analytic start: mid-range N and b1 (or the fixed ones), the paper's b0 and c."""
        N = _pick(prob.N_bounds, 3.0)
        b1 = _pick(prob.b1_bounds, 0.3)
        P = self._params(prob)
        t_min = prob.t_min_s

        def start(T):
            g = paper_gains(0.0, prob.psi0_rad - prob.theta0_rad, N, b1, T)
            return np.array([N, g.b0, b1, g.c, T, 0.0])

        S = self._scales(prob)
        T = t_min
        for _ in range(3):  # t_reach of the first guess: when its flight reaches rho_T
            T = float(self._metrics(start(T) / S, P)[2])
        x0 = start(T)
        n_nodes, _, _ = self._metrics(x0 / S, P)
        x0[I_P] = 1.05 * float(np.max(np.abs(np.asarray(n_nodes)))) + 1e-3 * S[I_P]
        return x0

    def _scales(self, prob):
        turn = max(abs(prob.psi0_rad - prob.theta0_rad), 1e-6)
        t_min = prob.t_min_s
        p = overload_g(prob.speed_mps, turn / t_min)  # a uniform turn over t_min
        return np.array([1.0, turn, 1.0, turn, t_min, p])

    def _params(self, prob):
        w = self._weights(prob.objective)
        k = prob.speed_mps / prob.aim_distance_m
        return [k, 0.0, prob.psi0_rad - prob.theta0_rad, prob.terminal_fraction,
                prob.speed_mps / G0, *w, *self._scales(prob)]

    def solve(self, prob: GainProblem, *, x0=None, lam_x0=None, lam_g0=None):
        """Solve one UAV's problem, with continuation when N or b1 is free.

        With N and b1 both fixed the problem is square (b0, c, t_reach from eqs. (5), (6)
        and the terminal radius) and is solved directly. With N or b1 free and no ``x0``, the
        square problem at a starting (N, b1) is solved first and its solution starts the free
        problem; if that fails, further starting pairs are tried. Iterations and times add up.

        Returns
        -------
        GainSolution
            ``success`` is True only when IPOPT converged; otherwise ``gains`` is None.
        """
        bad = bad_numbers(prob)
        if bad is not None:
            return bad
        if x0 is not None or not prob.free:
            return self._solve_once(prob, x0=x0, lam_x0=lam_x0, lam_g0=lam_g0)
        iters, elapsed, last = 0, 0.0, None
        starts = CONTINUATION_STARTS + ((prob.N_bounds[0], prob.b1_bounds[0]),)
        if prob.b1_bounds[0] * prob.t_min_s > SLOW_B1_T:
            # a slow encounter: the optimum sits at the low corner of (N, b1), and a start
            # far from it (b1 * t_reach ~ 1e5) makes IPOPT crawl; start there first
            starts = starts[-1:] + starts[:-1]
        for N0, b10 in starts:
            fixed = replace(prob, N_bounds=(_pick(prob.N_bounds, N0),) * 2,
                            b1_bounds=(_pick(prob.b1_bounds, b10),) * 2)
            stage = self._solve_once(fixed)
            iters, elapsed = iters + stage.iterations, elapsed + stage.solve_time_s
            start = stage.x if stage.success else self.first_guess(fixed)
            last = self._solve_once(prob, x0=start)
            iters, elapsed = iters + last.iterations, elapsed + last.solve_time_s
            if last.success:
                break
        last.iterations, last.solve_time_s = iters, elapsed
        return last

    def _solve_once(self, prob: GainProblem, *, x0=None, lam_x0=None, lam_g0=None):
        """One IPOPT solve; never raises for a failed solve.

        Returns
        -------
        GainSolution
            ``success`` is True only when IPOPT converged (``Solve_Succeeded`` or
            ``Solved_To_Acceptable_Level``); otherwise ``gains`` is None.
        """
        bad = bad_numbers(prob)
        if bad is not None:
            return bad
        P = self._params(prob)
        t_min = (1.0 - prob.terminal_fraction) / P[0]  # = prob.t_min_s, as the model has it
        t_max = np.inf if prob.t_reach_max_s is None else float(prob.t_reach_max_s)
        p_max = prob.max_overload_g if prob.limit_overload else np.inf
        if t_min > t_max:  # the bounds themselves are inconsistent: nothing for IPOPT to do
            return GainSolution(False, INFEASIBLE_TIME_BOUND,
                                f"t_reach_max_s = {t_max:g} s is below the least time to reach "
                                f"the aim point, (R - r_T)/V = {t_min:.2f} s", 0, 0.0)
        lbx = [prob.N_bounds[0], -np.inf, prob.b1_bounds[0], -np.inf, t_min, 0.0]
        ubx = [prob.N_bounds[1], np.inf, prob.b1_bounds[1], np.inf, t_max, p_max]
        if x0 is None:
            x0 = self.first_guess(prob)
        x0 = np.clip(np.asarray(x0, dtype=float), lbx, ubx)
        S = self._scales(prob)
        lbx, ubx, x0 = np.asarray(lbx) / S, np.asarray(ubx) / S, x0 / S
        lbg = np.r_[np.zeros(N_EQ), -np.inf * np.ones(self._n_nodes), np.zeros(self._n_nodes)]
        ubg = np.r_[np.zeros(N_EQ + self._n_nodes), np.inf * np.ones(self._n_nodes)]
        args = dict(x0=x0, p=P, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        solver = self._solver
        if lam_x0 is not None and lam_g0 is not None:
            args.update(lam_x0=lam_x0, lam_g0=lam_g0)
            solver = self.warm_solver
        t0 = time.perf_counter()
        try:
            sol = solver(**args)
        except RuntimeError as exc:  # CasADi raises when an evaluation fails outright
            return GainSolution(False, EVALUATION_ERROR,
                                f"the model could not be evaluated ({str(exc).splitlines()[0]})",
                                0, time.perf_counter() - t0)
        elapsed = time.perf_counter() - t0
        stats = solver.stats()
        status = stats.get("return_status", "unknown")
        iters = int(stats.get("iter_count", -1))
        ok = bool(stats.get("success", False)) and status in CONVERGED
        return self._solution(prob, sol, S, P, ok, status, iters, elapsed)

    def _solution(self, prob, sol, S, P, ok, status, iters, elapsed):
        """The GainSolution of an IPOPT return (gains back in the world frame)."""
        zs = np.asarray(sol["x"]).ravel()
        xs = zs * S
        if ok and not np.all(np.isfinite(xs)):
            ok, status = False, INVALID_NUMBER
        if not ok:
            return GainSolution(False, status, explain(status), iters, elapsed)
        n_nodes, energy, _ = self._metrics(zs, P)
        n_nodes = np.asarray(n_nodes).ravel()
        return GainSolution(
            True, status, "converged", iters, elapsed,
            # the model is solved in the frame rotated by -theta0: back to the world's
            gains=OffsetGains(N=xs[I_N], b0=xs[I_B0], b1=xs[I_B1],
                              c=rotate_offset(xs[I_C], xs[I_N], prob.theta0_rad)),
            t_reach_s=float(xs[I_T]),
            peak_overload_g=float(np.max(np.abs(n_nodes))),
            energy_g2s=float(energy),
            x=xs,
            lam_x=np.asarray(sol["lam_x"]).ravel(),  # multipliers of the scaled problem
            lam_g=np.asarray(sol["lam_g"]).ravel(),
        )

def _pick(bounds, preferred):
    lo, hi = bounds
    return float(min(max(preferred, lo), hi))
