"""The CasADi model of one UAV's offset-law design, solved with IPOPT.

One :class:`GainProgram` is built per process (``GainProgram.shared()``); every encounter
enters through the NLP's parameters and bounds, so no solver is rebuilt per problem.

The model (single shooting, hand-written RK4 with the range as the independent variable, on a
cosine-spaced grid from R down to the terminal radius):

- decision variables ``x = [N, b0, b1, c, t_reach, p]``, ``p`` the peak overload (g);
- states: sight angle ``theta`` and time ``t`` of the virtual UAV against its normalised range
  ``rho = r / R`` to the aim point, eqs. (2)-(3) under the law (4)/(8), from ``(theta0, 0)``
  at ``rho = 1``;
- ``t_reach`` is when the virtual UAV reaches the terminal radius ``rho_T * R``
  (theta is singular at r = 0; ``rho_T`` defaults to 0.01): ``t(rho_T) = t_reach``;
- equality constraints eq. (5)/(9) at t0 and eq. (6)/(10) at t_reach;
- ``cos(theta - psi) >= 0.05`` at every node: the virtual UAV closes on its aim point;
- ``|n_k| <= p`` at every grid node, ``p <= max_overload_g`` through the bound on ``p``;
- ``t_reach >= (1 - rho_T) R / V`` (the section-4 bound, with the terminal radius), and
  ``t_reach <= t_reach_max_s`` when given;
- objective ``w_peak*p + w_energy*int(n^2 dt) + w_time*t_reach``.

The model is solved in the frame rotated by -theta0 (theta0 = 0 there): the law is
rotation-covariant, ``c = c_rot - (N - 1)*theta0``, and without the rotation ``c`` and ``N``
are strongly coupled whenever theta0 is large (B's theta0 is near pi), which costs IPOPT
several times the iterations. ``GainSolution.x`` (used for warm starts) is in that frame.
"""

from dataclasses import dataclass, field, replace
import time

import casadi as ca
import numpy as np

from models.law import G0, OffsetGains, heading_rate, offset_heading, paper_gains, polar_rates

try:  # numpy ufuncs on CasADi symbols return CasADi expressions (models/ is written so)
    ca.GlobalOptions.setNumpyMode(-1)
except AttributeError:  # pragma: no cover - older CasADi has the legacy behaviour only
    pass

#: RK4 steps of the shooting grid.
STEPS = 60
#: Least closing rate, as a fraction of V: cos(theta - psi) >= this at every node.
CLOSING_GUARD = 0.05
#: Regularising weight of the energy term under the minimax/min-time objectives.
REGULARISATION = 1e-4

#: Starting (N, b1) pairs of the continuation for free gains, tried in turn; then the low
#: corner of the bounds (first, when b1_lo * t_reach exceeds SLOW_B1_T).
CONTINUATION_STARTS = ((3.0, 0.3), (2.0, 0.05), (5.0, 1.0))
SLOW_B1_T = 50.0

OBJECTIVES = ("min_peak_overload", "min_energy", "min_time")

# indices into x
I_N, I_B0, I_B1, I_C, I_T, I_P = range(6)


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
        # IPOPT works on z = x / S (S: typical sizes of this problem, a parameter), so every
        # variable and constraint is O(1) whatever the turn, range and speed
        z = ca.SX.sym("z", 6)
        S = ca.SX.sym("S", 6)
        x = z * S
        N, b0, b1, c, T, p = (x[i] for i in range(6))
        # parameters: k = V/R (1/s), theta0, psi0, rho_T, V/g0 (g s), weights
        P0 = ca.SX.sym("P", 8)
        P = ca.vertcat(P0, S)
        k, theta0, psi0, rho_T, v_over_g, w_peak, w_energy, w_time = (P0[i] for i in range(8))

        # range is the independent variable: rho from 1 down to rho_T on a cosine-spaced grid
        # (fine steps at the start, where the law turns hardest, and near the aim point,
        # where theta moves fastest). The virtual UAV closes all along, so no step can
        # overshoot the aim point, which a free-time grid does as soon as IPOPT moves t_reach.
        w = (1.0 - np.cos(np.pi * np.arange(steps + 1) / steps)) / 2.0
        rho_grid = [1.0 - (1.0 - rho_T) * wj for wj in w]

        def slopes(rho, t, theta):  # d(theta, t)/d rho and the closing rate
            psi = offset_heading(theta, t, N, b0, b1, c)  # eq. (4)
            rho_dot, theta_dot = polar_rates(rho, theta, psi, k)  # eqs. (2)-(3)
            rho_dot = ca.fmin(rho_dot, -CLOSING_GUARD * k)
            return theta_dot / rho_dot, 1.0 / rho_dot

        def overload(rho, t, theta):
            psi = offset_heading(theta, t, N, b0, b1, c)
            _, theta_dot = polar_rates(rho, theta, psi, k)
            return v_over_g * heading_rate(theta_dot, t, N, b0, b1)  # signed n(t), g

        def closing(rho, t, theta):  # cos(theta - psi): > 0 while the range decreases
            return np.cos(theta - offset_heading(theta, t, N, b0, b1, c))

        theta, t = theta0, 0.0
        n_nodes = [overload(rho_grid[0], t, theta)]
        close_nodes = [closing(rho_grid[0], t, theta)]
        t_nodes = [t]
        for j in range(steps):
            r0, hj = rho_grid[j], rho_grid[j + 1] - rho_grid[j]
            k1 = slopes(r0, t, theta)
            k2 = slopes(r0 + hj / 2, t + hj / 2 * k1[1], theta + hj / 2 * k1[0])
            k3 = slopes(r0 + hj / 2, t + hj / 2 * k2[1], theta + hj / 2 * k2[0])
            k4 = slopes(r0 + hj, t + hj * k3[1], theta + hj * k3[0])
            theta = theta + hj / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
            t = t + hj / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
            n_nodes.append(overload(rho_grid[j + 1], t, theta))
            close_nodes.append(closing(rho_grid[j + 1], t, theta))
            t_nodes.append(t)
        n_nodes = ca.vertcat(*n_nodes)
        t_nodes = ca.vertcat(*t_nodes)
        sq = n_nodes**2
        dt = t_nodes[1:] - t_nodes[:-1]
        energy = ca.sum1(dt * (sq[1:] + sq[:-1]) / 2)  # trapezoid of int n^2 dt

        g = ca.vertcat(
            # eq. (5)/(9): the law starts on the current heading
            (N * theta0 + c + b0 - psi0) / S[I_C],
            # eq. (6)/(10): and ends on theta0, the direction of the allocated relative velocity
            (offset_heading(theta, T, N, b0, b1, c) - theta0) / S[I_C],
            (t - T) / S[I_T],  # t_reach: when the virtual UAV reaches the terminal radius
            (n_nodes**2 - p**2) / S[I_P] ** 2,  # |n_k| <= p (peak overload) at every node
            ca.vertcat(*close_nodes) - CLOSING_GUARD,  # the range decreases all along
        )
        f = w_peak * p / S[I_P] + w_energy * energy / (S[I_P] ** 2 * S[I_T]) + w_time * T / S[I_T]
        self._n_g = g.shape[0]
        self._n_eq = 3
        self._n_nodes = steps + 1
        self._nlp = {"x": z, "p": P, "f": f, "g": g}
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
        self._metrics = ca.Function("metrics", [z, P], [n_nodes, energy, t])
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
        t_min = (1.0 - prob.terminal_fraction) * prob.aim_distance_m / prob.speed_mps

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
        t_min = (1.0 - prob.terminal_fraction) * prob.aim_distance_m / prob.speed_mps
        p = prob.speed_mps * turn / (G0 * t_min)  # overload of a uniform turn over t_min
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
        bad = _bad_numbers(prob)
        if bad is not None:
            return bad
        if x0 is not None or not prob.free:
            return self._solve_once(prob, x0=x0, lam_x0=lam_x0, lam_g0=lam_g0)
        iters, elapsed, last = 0, 0.0, None
        starts = CONTINUATION_STARTS + ((prob.N_bounds[0], prob.b1_bounds[0]),)
        t_min = (1.0 - prob.terminal_fraction) * prob.aim_distance_m / prob.speed_mps
        if prob.b1_bounds[0] * t_min > SLOW_B1_T:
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
        bad = _bad_numbers(prob)
        if bad is not None:
            return bad
        P = self._params(prob)
        k = P[0]
        t_min = (1.0 - prob.terminal_fraction) / k
        t_max = np.inf if prob.t_reach_max_s is None else float(prob.t_reach_max_s)
        p_max = prob.max_overload_g if prob.limit_overload else np.inf
        if t_min > t_max:  # the bounds themselves are inconsistent: nothing for IPOPT to do
            return GainSolution(False, "Infeasible_Time_Bound",
                                f"t_reach_max_s = {t_max:g} s is below the least time to reach "
                                f"the aim point, (R - r_T)/V = {t_min:.2f} s", 0, 0.0)
        lbx = [prob.N_bounds[0], -np.inf, prob.b1_bounds[0], -np.inf, t_min, 0.0]
        ubx = [prob.N_bounds[1], np.inf, prob.b1_bounds[1], np.inf, t_max, p_max]
        if x0 is None:
            x0 = self.first_guess(prob)
        x0 = np.clip(np.asarray(x0, dtype=float), lbx, ubx)
        S = self._scales(prob)
        lbx, ubx, x0 = np.asarray(lbx) / S, np.asarray(ubx) / S, x0 / S
        lbg = np.r_[np.zeros(self._n_eq), -np.inf * np.ones(self._n_nodes), np.zeros(self._n_nodes)]
        ubg = np.r_[np.zeros(self._n_eq + self._n_nodes), np.inf * np.ones(self._n_nodes)]
        args = dict(x0=x0, p=P, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        solver = self._solver
        if lam_x0 is not None and lam_g0 is not None:
            args.update(lam_x0=lam_x0, lam_g0=lam_g0)
            solver = self.warm_solver
        t0 = time.perf_counter()
        try:
            sol = solver(**args)
        except RuntimeError as exc:  # CasADi raises when an evaluation fails outright
            return GainSolution(False, "Evaluation_Error",
                                f"the model could not be evaluated ({str(exc).splitlines()[0]})",
                                0, time.perf_counter() - t0)
        elapsed = time.perf_counter() - t0
        stats = solver.stats()
        status = stats.get("return_status", "unknown")
        iters = int(stats.get("iter_count", -1))
        ok = bool(stats.get("success", False)) and status in (
            "Solve_Succeeded",
            "Solved_To_Acceptable_Level",
        )
        zs = np.asarray(sol["x"]).ravel()
        xs = zs * S
        if ok and not np.all(np.isfinite(xs)):
            ok, status = False, "Invalid_Number_Detected"
        if not ok:
            return GainSolution(False, status, _explain(status), iters, elapsed)
        n_nodes, energy, _ = self._metrics(zs, P)
        n_nodes = np.asarray(n_nodes).ravel()
        return GainSolution(
            True,
            status,
            "converged",
            iters,
            elapsed,
            gains=OffsetGains(N=xs[I_N], b0=xs[I_B0], b1=xs[I_B1],
                              c=xs[I_C] - (xs[I_N] - 1.0) * prob.theta0_rad),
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


_EXPLAIN = {
    "Infeasible_Problem_Detected": "IPOPT found the constraints infeasible",
    "Maximum_Iterations_Exceeded": "IPOPT stopped at its iteration limit without converging",
    "Restoration_Failed": "IPOPT's restoration phase failed (no feasible point found nearby)",
    "Invalid_Number_Detected": "the model evaluated to NaN or infinity during the solve",
    "Error_In_Step_Computation": "IPOPT could not compute a step (singular or ill-posed model)",
    "Search_Direction_Becomes_Too_Small": "IPOPT's steps became too small to make progress",
    "Maximum_CpuTime_Exceeded": "IPOPT ran out of its time budget",
}


def _bad_numbers(prob):
    """A failed GainSolution when the problem's numbers cannot be solved for, else None."""
    values = (prob.speed_mps, prob.aim_distance_m, prob.theta0_rad, prob.psi0_rad)
    if all(np.isfinite(values)) and prob.speed_mps > 0 and prob.aim_distance_m > 0:
        return None
    return GainSolution(False, "Invalid_Number_Detected",
                        f"the problem's numbers cannot be solved for (relative speed "
                        f"{prob.speed_mps!r} m/s, aim distance {prob.aim_distance_m!r} m, theta0 "
                        f"{prob.theta0_rad!r} rad, psi0 {prob.psi0_rad!r} rad)", 0, 0.0)


def _explain(status):
    return _EXPLAIN.get(status, f"IPOPT did not converge ({status})")
