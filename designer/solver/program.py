"""Solving one UAV's gain problem: Newton when it is square, IPOPT otherwise.

One :class:`GainProgram` is built per process (``GainProgram.shared()``); every encounter
enters through the NLP's parameters and bounds, so no solver is rebuilt per problem.

With N and b1 fixed the problem is square: b0, c and t_reach are the root of the model's own
three equalities (eqs. (5), (6) and the reach time), found by Newton's method on the same
transcription: eq. (5) gives c from b0 and the flight gives t_reach, so Newton runs on b0
alone (residual of eq. (6) and its derivative are one CasADi function), and the peak
overload comes with the same evaluation. IPOPT (built lazily, on the first problem that
needs it) is called only when that root is not the answer: an overload limit or a t_reach
bound that the root violates (IPOPT then reports the infeasibility), a closing guard
violated, or Newton not converging. With N or b1 free, the square problem at a starting
(N, b1) is solved first and starts IPOPT (continuation).

IPOPT solves the lean NLP (:meth:`~designer.solver.transcription.Transcription.lean`: no
closing rows, ~18 % faster); a solution that violates one of them is solved again on the whole
NLP (its solvers built on that need), so the answer is the whole NLP's.
"""

import math
import time
from dataclasses import replace

import casadi as ca
import numpy as np

from designer.calls import kernel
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
from designer.solver.transcription import (
    CLOSING_GUARD,
    I_B0,
    I_B1,
    I_C,
    I_N,
    I_P,
    I_T,
    N_EQ,
    STEPS,
    transcribe,
)
from models.law import G0, OffsetGains, overload_g, paper_gains, rotate_offset

#: Regularising weight of the energy term under the minimax/min-time objectives.
REGULARISATION = 1e-4

#: Starting (N, b1) pairs of the continuation for free gains, tried in turn; then the low
#: corner of the bounds (first, when b1_lo * t_reach exceeds SLOW_B1_T).
CONTINUATION_STARTS = ((3.0, 0.3), (2.0, 0.05), (5.0, 1.0))
SLOW_B1_T = 50.0

#: Newton on the square problem: converged when the scaled residual of eq. (6) (eq. (5) and
#: the reach time hold by construction) is at most NEWTON_TOL (it is O(1) by the scaling:
#: 1e-13 is a few hundred roundings); at most NEWTON_MAX_ITER steps, each halved until the
#: residual falls.
NEWTON_TOL = 1e-13
NEWTON_MAX_ITER = 40
#: Flights of Newton's first guess that set its t_reach (IPOPT's takes 3): measured on the
#: examples and the paper's feasibility sweep (350 roots), 1.35 iterations a root with 1, 3
#: or 2 flights, 1.85 with none; never a failure.
NEWTON_T_ROUNDS = 1
#: The status of a converged solve, Newton's or IPOPT's (result files keep one vocabulary).
SOLVED = "Solve_Succeeded"


class GainProgram:
    """The NLP of one UAV's gains; build once, solve many.

    :meth:`solve` is the designer's entry (Newton or IPOPT, continuation for free gains);
    :meth:`newton` and :meth:`solve_ipopt` are its two solvers, each on its own.

    Parameters
    ----------
    steps : int
        RK4 steps on [0, t_reach].
    ipopt_options : dict, optional
        IPOPT options over the defaults (``tol`` 1e-10, ``max_iter`` 300, ...).

    Attributes
    ----------
    steps : int
    n_nodes : int
        Nodes of the transcription (``steps + 1``): the NLP has ``N_EQ`` equalities, an
        overload row per node, and (the whole NLP) a closing row per node.
    """

    _shared = None

    def __init__(self, *, steps=STEPS, ipopt_options=None):
        self.steps = steps
        self._tr = None  # the transcription, built on first need (:meth:`transcription`)
        # on numpy, through their buffers; from the compiled library when it has them (a
        # library of this model: without building the transcription at all)
        self._metrics = kernel(f"metrics_{steps}", lambda: self.transcription.metrics)
        self._square = kernel(f"square_{steps}", lambda: self.transcription.square)
        self.n_nodes = steps + 1
        self._ipopt = {
            "print_level": 0,
            "sb": "yes",
            "max_iter": 300,
            "tol": 1e-10,
            "acceptable_tol": 1e-7,
            **(ipopt_options or {}),
        }
        self._options = {}  # IPOPT options of each solver built, by name
        self._ipopt_solver = None  # built on the first problem Newton does not answer
        self._warm_solver = None  # built on the first warm start (tables, sweeps)
        self._reaim_solver = None  # built on the first re-aiming round of a free problem
        self._near_solver = None  # built on the first free problem
        self._full = {}  # the whole NLP's solvers, by the lean solver's name (built on need)

    @property
    def transcription(self):
        """The NLP and its functions (:func:`transcribe`), built on first need: IPOPT's
        solves, and the kernels when no compiled library of this model has them."""
        if self._tr is None:
            self._tr = transcribe(self.steps)
        return self._tr

    @property
    def kernels(self):
        """The program's two hot functions by name, "metrics" (overload at the nodes, energy,
        reach time) and "square" (Newton's residual); each has ``kind``: "compiled" from the
        library, or "vm": CasADi's virtual machine."""
        return {"metrics": self._metrics, "square": self._square}

    @property
    def transcription_built(self):
        """Whether the transcription has been built: IPOPT's solves need it, and so do the
        kernels when the compiled library has none of this model (a design on compiled
        kernels that Newton answers builds none)."""
        return self._tr is not None

    @property
    def ipopt_solvers_built(self):
        """The names of the IPOPT solvers built so far, in order (each is built on first
        need: a square problem that Newton answers builds none)."""
        return tuple(self._options)

    @property
    def _nlp(self):  # what IPOPT solves: the closing rows are checked after
        return self.transcription.lean()

    @property
    def _nlp_full(self):  # ... and this solved when one is violated
        return self.transcription.nlp

    @property
    def _closing(self):
        return self.transcription.closing

    def _nlpsol(self, name, ipopt, *, full=False):
        nlp = self._nlp_full if full else self._nlp
        solver = ca.nlpsol(name, "ipopt", nlp, {"print_time": False, "ipopt": ipopt})
        self._options[name] = ipopt
        return solver

    def full_solver(self, solver):
        """The whole NLP (closing rows included) with the options of ``solver``."""
        name = solver.name()
        if name.endswith("_full"):
            return solver
        if name not in self._full:
            self._full[name] = self._nlpsol(f"{name}_full", self._options[name], full=True)
        return self._full[name]

    @property
    def ipopt_solver(self):
        """The IPOPT solver of the lean NLP with the default options, named "gains" (built on
        first use: square problems need none)."""
        if self._ipopt_solver is None:
            self._ipopt_solver = self._nlpsol("gains", self._ipopt)
        return self._ipopt_solver

    @property
    def warm_solver(self):
        """The same NLP with IPOPT started from given primal *and* dual values (a
        neighbouring encounter's: tables, sweeps).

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

    @property
    def reaim_solver(self):
        """The warm solver for the next re-aiming round of the same encounter (the problem
        moved only by the aim correction): the barrier starts small (mu_init 1e-8, pushes
        1e-10). Measured on the paper's free UAV A re-aimed by 2.4e-4 rad: 3 iterations
        (4.3 ms) against 7 (8.3 ms) with :attr:`warm_solver`, the same optimum to 2e-13. Not
        for a neighbour's start: on the free 500-row grid's rows that made 200 ms a row
        against 25 ms (measured), the barrier too small for a start that far."""
        if self._reaim_solver is None:
            self._reaim_solver = self._nlpsol("gains_reaim", {
                **self._ipopt,
                "warm_start_init_point": "yes",
                "warm_start_bound_push": 1e-10,
                "warm_start_slack_bound_push": 1e-10,
                "warm_start_mult_bound_push": 1e-10,
                "mu_init": 1e-8,
            })
        return self._reaim_solver

    @property
    def near_solver(self):
        """IPOPT for a start next to the solution (primal only): a small barrier parameter
        and bound pushes, so that a start on a bound (b1 at its least) stays near it.

        Measured on the paper's UAV A with N and b1 free: 10 iterations from the square
        solution at (N, b1) = (3, b1_lo), against 70 from (3, 0.3) with the defaults."""
        if self._near_solver is None:
            self._near_solver = self._nlpsol("gains_near", {
                **self._ipopt, "mu_init": 1e-5, "bound_push": 1e-6, "bound_frac": 1e-6})
        return self._near_solver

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

    def first_guess(self, prob: GainProblem, *, peak=True, t_rounds=3, scales=None):
        """Analytic start: mid-range N and b1 (or the fixed ones), the paper's b0 and c.

        ``t_rounds`` flights of the start set its t_reach; ``peak`` its peak (IPOPT's start
        needs one; Newton's square problem does not, and takes one round: its own iterations
        move t_reach with b0 and c). ``scales``: the problem's (P, S), when known."""
        N = _pick(prob.N_bounds, 3.0)
        b1 = _pick(prob.b1_bounds, 0.3)
        P, S = scales or self._params_scales(prob)
        t_min = prob.t_min_s

        def start(T):
            g = paper_gains(0.0, prob.psi0_rad - prob.theta0_rad, N, b1, T)
            return np.array([N, g.b0, b1, g.c, T, 0.0])

        T = t_min
        for _ in range(t_rounds):  # t_reach of the first guess: when its flight reaches rho_T
            T = float(self._metrics(start(T) / S, P)[2][0])
        x0 = start(T)
        if not peak:
            return x0
        n_nodes = self._metrics(x0 / S, P)[0]
        x0[I_P] = 1.05 * float(np.max(np.abs(n_nodes))) + 1e-3 * S[I_P]
        return x0

    def _scales(self, prob):
        turn = max(abs(prob.psi0_rad - prob.theta0_rad), 1e-6)
        t_min = prob.t_min_s
        p = overload_g(prob.speed_mps, turn / t_min)  # a uniform turn over t_min
        return np.array([1.0, turn, 1.0, turn, t_min, p])

    def _params(self, prob):
        return self._params_scales(prob)[0]

    def _params_scales(self, prob):
        """(P, S): the NLP's parameters and the problem's typical sizes."""
        w = self._weights(prob.objective)
        k = prob.speed_mps / prob.aim_distance_m
        S = self._scales(prob)
        return [k, 0.0, prob.psi0_rad - prob.theta0_rad, prob.terminal_fraction,
                prob.speed_mps / G0, *w, *S], S

    def solve(self, prob: GainProblem, *, x0=None, lam_x0=None, lam_g0=None, reaim=False):
        """Solve one UAV's problem, with continuation when N or b1 is free.

        ``reaim``: the start (with multipliers) is the last re-aiming round of the same
        encounter (:attr:`reaim_solver`), not a neighbour's (:attr:`warm_solver`).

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
        if not prob.free:
            return self._solve_square(prob, x0=x0, lam_x0=lam_x0, lam_g0=lam_g0)
        if x0 is not None:
            return self.solve_ipopt(prob, x0=x0, lam_x0=lam_x0, lam_g0=lam_g0, reaim=reaim)
        iters, elapsed, last = 0, 0.0, None
        # first: from the square solution at the least b1 (where the min-peak optimum of
        # these problems lies: the slowest decay spreads the turn), with the near solver
        near = replace(prob, N_bounds=(_pick(prob.N_bounds, 3.0),) * 2,
                       b1_bounds=(prob.b1_bounds[0],) * 2)
        stage = self._solve_square(near)
        iters, elapsed = stage.iterations, stage.solve_time_s
        if stage.success:
            last = self.solve_ipopt(prob, x0=stage.x, solver=self.near_solver)
            iters, elapsed = iters + last.iterations, elapsed + last.solve_time_s
            if last.success:
                last.iterations, last.solve_time_s = iters, elapsed
                return last
        starts = CONTINUATION_STARTS + ((prob.N_bounds[0], prob.b1_bounds[0]),)
        if prob.b1_bounds[0] * prob.t_min_s > SLOW_B1_T:
            # a slow encounter: the optimum sits at the low corner of (N, b1), and a start
            # far from it (b1 * t_reach ~ 1e5) makes IPOPT crawl; start there first
            starts = starts[-1:] + starts[:-1]
        for N0, b10 in starts:
            fixed = replace(prob, N_bounds=(_pick(prob.N_bounds, N0),) * 2,
                            b1_bounds=(_pick(prob.b1_bounds, b10),) * 2)
            stage = self._solve_square(fixed)
            iters, elapsed = iters + stage.iterations, elapsed + stage.solve_time_s
            start = stage.x if stage.success else self.first_guess(fixed)
            last = self.solve_ipopt(prob, x0=start)
            iters, elapsed = iters + last.iterations, elapsed + last.solve_time_s
            if last.success:
                break
        last.iterations, last.solve_time_s = iters, elapsed
        return last

    def _solve_square(self, prob: GainProblem, *, x0=None, lam_x0=None, lam_g0=None):
        """N and b1 fixed: Newton on eqs. (5), (6) and the reach time, IPOPT when needed.

        The root is the whole answer when it satisfies every inequality of the NLP (closing
        guard, t_reach bound, overload limit): the NLP's feasible set is then that one point,
        whatever the objective. Otherwise IPOPT solves the NLP (and reports the
        infeasibility); so does a Newton iteration that does not converge.
        """
        t0 = time.perf_counter()
        root = self.newton(prob, x0=x0)
        if root is not None:
            sol, ok = root
            sol.solve_time_s = time.perf_counter() - t0
            if ok:
                return sol
        else:
            sol = None
        out = self.solve_ipopt(prob, x0=x0, lam_x0=lam_x0, lam_g0=lam_g0)
        if sol is not None:
            out.iterations += sol.iterations
        out.solve_time_s = time.perf_counter() - t0
        return out

    def newton(self, prob: GainProblem, *, x0=None):
        """Newton's method on the square problem (N and b1 fixed at their bounds).

        Parameters
        ----------
        prob : GainProblem
            Square: N and b1 are taken at their lower bounds.
        x0 : array, optional
            A start (the unscaled variables); default :meth:`first_guess`.

        Returns
        -------
        (GainSolution, bool) or None
            None when Newton did not converge (or met numbers that are not finite); else the
            solution at the root and whether it is the NLP's answer (every inequality holds).
        """
        N = float(prob.N_bounds[0])
        b1 = float(prob.b1_bounds[0])
        P, S = self._params_scales(prob)
        if x0 is None:
            x0 = self.first_guess(prob, peak=False, t_rounds=NEWTON_T_ROUNDS, scales=(P, S))
        z = np.asarray(x0, dtype=float) / S
        z[I_N], z[I_B1] = N / S[I_N], b1 / S[I_B1]
        if not math.isfinite(z[I_B0]):
            return None
        try:
            root = self._newton_iterations(z, P)
        except RuntimeError:
            return None
        if root is None:
            return None
        return self._root_solution(prob, *root, S)

    def _newton_iterations(self, z, P):
        """Newton's iterations on the scaled b0 alone (c and t_reach follow from it:
        ``transcription.square``), each step halved until the residual of eq. (6) falls.

        Returns (z, the square function's outputs at z, iterations) at the root, or None when
        it does not converge (:data:`NEWTON_TOL`, :data:`NEWTON_MAX_ITER`)."""
        out = self._square(z, P)
        norm = abs(float(out[0][0]))
        it = 0
        while not norm <= NEWTON_TOL:
            if it >= NEWTON_MAX_ITER or not math.isfinite(norm):
                return None
            it += 1
            slope = float(out[1][0])
            if not (math.isfinite(slope) and slope != 0.0):
                return None
            step = -float(out[0][0]) / slope
            lam = 1.0
            while lam >= 1e-6:  # halve the step until the residual falls
                z_try = z.copy()
                z_try[I_B0] += lam * step
                out_try = self._square(z_try, P)
                n_try = abs(float(out_try[0][0]))
                if n_try < norm:
                    break
                lam *= 0.5
            else:  # no step lowers the residual: a root to rounding, or a failure
                if norm <= 1e3 * NEWTON_TOL:
                    break
                return None
            z, out, norm = z_try, out_try, n_try
        return z, out, it

    def _root_solution(self, prob, z, out, it, S):
        """(GainSolution, whether it is the NLP's answer) at Newton's root ``z`` (scaled;
        ``out`` the square function's outputs there), or None when its numbers are not
        finite. It is the answer when every inequality of the NLP holds: the closing guard
        at every node, the t_reach bounds, the overload limit."""
        N = float(prob.N_bounds[0])
        b1 = float(prob.b1_bounds[0])
        z = z.copy()
        z[I_C], z[I_T] = out[2][0], out[3][0]
        xs = z * S
        n_nodes, close = out[4], out[6]
        peak = float(np.abs(n_nodes).max())  # NaN if any is (and inf): finite iff all are
        if not (math.isfinite(peak) and all(map(math.isfinite, xs.tolist()))):
            return None
        xs[I_P] = peak
        t_max = np.inf if prob.t_reach_max_s is None else float(prob.t_reach_max_s)
        # the least closing cosine (NaN if any is: then not ok, as an element-wise test)
        ok = (float(close.min()) >= CLOSING_GUARD and prob.t_min_s * (1 - 1e-12) <= xs[I_T]
              <= t_max and (not prob.limit_overload or peak <= prob.max_overload_g))
        sol = GainSolution(
            True, SOLVED, "converged", it, 0.0,
            gains=OffsetGains(N=N, b0=xs[I_B0], b1=b1,
                              c=rotate_offset(xs[I_C], N, prob.theta0_rad)),
            t_reach_s=float(xs[I_T]), peak_overload_g=peak, energy_g2s=float(out[5][0]), x=xs,
            method="newton")
        return sol, ok

    def solve_ipopt(self, prob: GainProblem, *, x0=None, lam_x0=None, lam_g0=None,
                    solver=None, reaim=False):
        """One bare IPOPT solve of ``prob`` (no Newton, no continuation); never raises for a
        failed solve.

        IPOPT solves the lean NLP; a solution that violates a closing row it left out
        (:meth:`closes`) is solved again on the whole NLP from the same start.

        Parameters
        ----------
        prob : GainProblem
        x0 : array, optional
            The start (unscaled variables, clipped to the bounds); default
            :meth:`first_guess`.
        lam_x0, lam_g0 : array, optional
            Multipliers of a start, of either NLP: a neighbour's solution (:attr:`warm_solver`)
            or, with ``reaim``, the last re-aiming round's (:attr:`reaim_solver`).
        solver : casadi.Function, optional
            The IPOPT solver to call without multipliers (default :attr:`ipopt_solver`; e.g.
            ``full_solver(ipopt_solver)`` for the whole NLP, :attr:`near_solver`).

        Returns
        -------
        GainSolution
            ``success`` is True only when IPOPT converged (``Solve_Succeeded`` or
            ``Solved_To_Acceptable_Level``); otherwise ``gains`` is None. ``solvers`` names
            the IPOPT solvers called, in order.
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
        args = dict(x0=x0, p=P, lbx=lbx, ubx=ubx)
        solver = solver or self.ipopt_solver
        if lam_x0 is not None and lam_g0 is not None:
            args.update(lam_x0=lam_x0, lam_g0=lam_g0)
            solver = self.reaim_solver if reaim else self.warm_solver
        t0 = time.perf_counter()
        (sol, ok, status, iters), called = self._lean_then_whole(solver, args, P)
        elapsed = time.perf_counter() - t0
        if sol is None:
            return GainSolution(False, EVALUATION_ERROR,
                                f"the model could not be evaluated ({status})", 0, elapsed,
                                solvers=called)
        result = self._solution(prob, sol, S, P, ok, status, iters, elapsed)
        result.solvers = called
        return result

    def _lean_then_whole(self, solver, args, P):
        """:meth:`_ipopt_call` of ``solver``, and of its whole NLP from the same start when
        the solution violates a closing row the lean NLP left out (:meth:`closes`); returns
        the last call's (solution, converged, status, iterations of both) and the names of
        the solvers called."""
        out = self._ipopt_call(solver, args)
        called = (solver.name(),)
        if out[0] is not None and out[1] and not self.closes(out[0]["x"], P):
            first = out
            full = self.full_solver(solver)
            out = self._ipopt_call(full, args)
            out = out[:3] + (out[3] + first[3],)
            called += (full.name(),)
        return out, called

    def _ipopt_call(self, solver, args):
        """(solution or None, converged, status, iterations) of one IPOPT call; the
        constraint bounds (and the multipliers of a warm start) fitted to its rows."""
        n_g = solver.size1_in("lbg")
        rows = n_g - N_EQ - self.n_nodes  # closing rows: 0 for the lean NLP
        args = dict(args, lbg=np.r_[np.zeros(N_EQ), -np.inf * np.ones(self.n_nodes),
                                    np.zeros(rows)],
                    ubg=np.r_[np.zeros(N_EQ + self.n_nodes), np.inf * np.ones(rows)])
        if "lam_g0" in args:  # a neighbour's multipliers from the other NLP: the closing
            lam = np.ravel(np.asarray(args["lam_g0"], dtype=float))[:n_g]  # rows' are 0
            args["lam_g0"] = np.r_[lam, np.zeros(n_g - lam.size)]
        try:
            sol = solver(**args)
        except RuntimeError as exc:  # CasADi raises when an evaluation fails outright
            return None, False, str(exc).splitlines()[0], 0
        stats = solver.stats()
        status = stats.get("return_status", "unknown")
        iters = int(stats.get("iter_count", -1))
        ok = bool(stats.get("success", False)) and status in CONVERGED
        return sol, ok, status, iters

    def closes(self, z, P):
        """Whether the NLP's variables ``z`` (scaled, as IPOPT returns them) with its
        parameters ``P`` keep the range decreasing at every node: cos(theta - psi) >= the
        guard, to IPOPT's feasibility tolerance of the other rows (the closing rows, which
        the lean NLP leaves out: :meth:`solve_ipopt` solves the whole NLP when False)."""
        close = np.asarray(self._closing(z, P)).ravel()
        return bool(np.all(close >= CLOSING_GUARD - 1e-8))

    def _solution(self, prob, sol, S, P, ok, status, iters, elapsed):
        """The GainSolution of an IPOPT return (gains back in the world frame)."""
        zs = np.asarray(sol["x"]).ravel()
        xs = zs * S
        if ok and not np.all(np.isfinite(xs)):
            ok, status = False, INVALID_NUMBER
        if not ok:
            return GainSolution(False, status, explain(status), iters, elapsed)
        n_nodes, energy, _ = self._metrics(zs, P)
        return GainSolution(
            True, status, "converged", iters, elapsed,
            # the model is solved in the frame rotated by -theta0: back to the world's
            gains=OffsetGains(N=xs[I_N], b0=xs[I_B0], b1=xs[I_B1],
                              c=rotate_offset(xs[I_C], xs[I_N], prob.theta0_rad)),
            t_reach_s=float(xs[I_T]),
            peak_overload_g=float(np.max(np.abs(n_nodes))),
            energy_g2s=float(energy[0]),
            x=xs,
            lam_x=np.asarray(sol["lam_x"]).ravel(),  # multipliers of the scaled problem
            lam_g=np.asarray(sol["lam_g"]).ravel(),
        )

def _pick(bounds, preferred):
    lo, hi = bounds
    return float(min(max(preferred, lo), hi))
