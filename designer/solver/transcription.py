"""The transcription of one UAV's offset-law design into a CasADi NLP (problem -> NLP).

Single shooting with a hand-written RK4 in the range (rho = r/R from 1 down to the terminal
radius rho_T on a cosine-spaced grid); see :mod:`designer.solver` for the model. The NLP is
built once and every encounter enters through its parameters ``P`` (and the bounds), so no
solver is rebuilt per problem.
"""

from dataclasses import dataclass

import casadi as ca
import numpy as np

from models.law import OffsetGains, polar_rates

try:  # numpy ufuncs on CasADi symbols return CasADi expressions (models/ is written so)
    ca.GlobalOptions.setNumpyMode(-1)
except AttributeError:  # pragma: no cover - older CasADi has the legacy behaviour only
    pass

#: RK4 steps of the shooting grid.
STEPS = 60
#: Least closing rate, as a fraction of V: cos(theta - psi) >= this at every node.
CLOSING_GUARD = 0.05

# indices into x
I_N, I_B0, I_B1, I_C, I_T, I_P = range(6)
#: Equality constraints first (eqs. (5), (6) and the reach time), then the nodes' rows.
N_EQ = 3


@dataclass(frozen=True)
class Transcription:
    """The NLP ``{x: z, p: P, f, g}`` in scaled variables and its evaluation helpers.

    ``metrics(z, P)`` gives (signed overload at every node, energy int n^2 dt, t at rho_T);
    ``closing(z, P)`` the closing cos(theta - psi) at every node (its rows are the last
    ``n_nodes`` of g: :meth:`lean` drops them).
    ``square(z, P)`` gives what a Newton solve of the square problem (N and b1 fixed) needs,
    with eq. (5) and the reach time solved exactly for c and t_reach (c = psi0 - N theta0 - b0
    is linear in b0, and t_reach is the flight's own time at rho_T), so that one unknown is
    left, the scaled b0: the residual of eq. (6) (scaled as the NLP's row), its derivative in
    the scaled b0, the scaled c and t_reach that go with it, the signed overload at every node,
    the energy and the closing cos(theta - psi) at every node (the inequality the square
    solution must also satisfy). One forward direction instead of the three of the 3 x 3
    system: 47 us an evaluation against 73 us (measured, paper UAV A), the same root.
    """

    nlp: dict
    metrics: ca.Function
    closing: ca.Function
    square: ca.Function
    n_nodes: int

    def lean(self):
        """The NLP without the closing rows (the range decreasing at every node): they are
        almost never active, and IPOPT is ~18 % faster without them (measured on the paper's
        free UAV A: 8.6 ms against 10.6 ms, the same optimum to 1e-15); the program checks
        them after the solve and solves the whole NLP when one is violated."""
        return dict(self.nlp, g=self.nlp["g"][: N_EQ + self.n_nodes])


def _shoot(steps, k, theta0, rho_T, x):
    """RK4 flight of the virtual UAV in rho: (theta, t, n_nodes, closing_nodes, t_nodes)."""
    # range is the independent variable: rho from 1 down to rho_T on a cosine-spaced grid
    # (fine steps at the start, where the law turns hardest, and near the aim point,
    # where theta moves fastest). The virtual UAV closes all along, so no step can
    # overshoot the aim point, which a free-time grid does as soon as IPOPT moves t_reach.
    w = (1.0 - np.cos(np.pi * np.arange(steps + 1) / steps)) / 2.0
    rho_grid = [1.0 - (1.0 - rho_T) * wj for wj in w]
    # one RK4 step written once over its own symbols, then called at every step (CasADi
    # inlines an SX function called on SX): the same expression graph as unrolling it here
    # in Python, built several times faster (the command starts sooner)
    knots = ca.SX.sym("knots", 5)  # N, b0, b1, c, k = V/R
    gains = OffsetGains(*(knots[i] for i in range(4)))
    kk = knots[4]

    def slopes(rho, t, theta):  # d(theta, t)/d rho
        psi = gains.heading(theta, t)  # eq. (4)
        rho_dot, theta_dot = polar_rates(rho, theta, psi, kk)  # eqs. (2)-(3)
        rho_dot = ca.fmin(rho_dot, -CLOSING_GUARD * kk)
        return theta_dot / rho_dot, 1.0 / rho_dot

    def turn_rate(rho, t, theta):  # d psi/dt (rad/s)
        _, theta_dot = polar_rates(rho, theta, gains.heading(theta, t), kk)
        return gains.heading_rate(theta_dot, t)

    def closing(t, theta):  # cos(theta - psi): > 0 while the range decreases
        return np.cos(theta - gains.heading(theta, t))

    sym = ca.SX.sym("step", 5)  # rho at the step's start and end, its length, t, theta
    r0, r1, hj, t, theta = (sym[i] for i in range(5))
    k1 = slopes(r0, t, theta)
    k2 = slopes(r0 + hj / 2, t + hj / 2 * k1[1], theta + hj / 2 * k1[0])
    k3 = slopes(r0 + hj / 2, t + hj / 2 * k2[1], theta + hj / 2 * k2[0])
    k4 = slopes(r0 + hj, t + hj * k3[1], theta + hj * k3[0])
    theta = theta + hj / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
    t = t + hj / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
    step = ca.Function("shoot_step", [sym, knots],
                       [ca.vertcat(theta, t, turn_rate(r1, t, theta), closing(t, theta))])
    at = ca.SX.sym("node", 3)  # rho, t, theta at the first node
    node = ca.Function("shoot_node", [at, knots],
                       [ca.vertcat(turn_rate(at[0], at[1], at[2]), closing(at[1], at[2]))])
    params = ca.vertcat(x[I_N], x[I_B0], x[I_B1], x[I_C], k)

    first = node(ca.vertcat(rho_grid[0], 0.0, theta0), params)
    theta, t = theta0, 0.0
    rates, close_nodes, t_nodes = [first[0]], [first[1]], [t]
    for j in range(steps):
        hj = rho_grid[j + 1] - rho_grid[j]
        out = step(ca.vertcat(rho_grid[j], rho_grid[j + 1], hj, t, theta), params)
        theta, t = out[0], out[1]
        rates.append(out[2])
        close_nodes.append(out[3])
        t_nodes.append(t)
    return theta, t, ca.vertcat(*rates), ca.vertcat(*close_nodes), ca.vertcat(*t_nodes)


def transcribe(steps=STEPS):
    """Build the NLP of :mod:`designer.solver` with ``steps`` RK4 steps.

    Decision variables z = x / S (S, the problem's typical sizes, is a parameter, so that
    every variable and constraint is O(1) whatever the turn, range and speed), with
    ``x = [N, b0, b1, c, t_reach, p]``; parameters ``P = [V/R, theta0, psi0, rho_T, V/g0,
    w_peak, w_energy, w_time, S]``.
    """
    z = ca.SX.sym("z", 6)
    S = ca.SX.sym("S", 6)
    x = z * S
    N, b0, b1, c, T, p = (x[i] for i in range(6))
    P0 = ca.SX.sym("P", 8)
    P = ca.vertcat(P0, S)
    k, theta0, psi0, rho_T, v_over_g, w_peak, w_energy, w_time = (P0[i] for i in range(8))
    theta, t, rates, close_nodes, t_nodes = _shoot(steps, k, theta0, rho_T, x)
    n_nodes = v_over_g * rates  # signed overload n(t) at the nodes (g)
    sq = n_nodes**2
    dt = t_nodes[1:] - t_nodes[:-1]
    energy = ca.sum1(dt * (sq[1:] + sq[:-1]) / 2)  # trapezoid of int n^2 dt
    g = ca.vertcat(
        # eq. (5)/(9): the law starts on the current heading
        (N * theta0 + c + b0 - psi0) / S[I_C],
        # eq. (6)/(10): and ends on theta0, the direction of the allocated relative velocity
        (OffsetGains(N, b0, b1, c).heading(theta, T) - theta0) / S[I_C],
        (t - T) / S[I_T],  # t_reach: when the virtual UAV reaches the terminal radius
        (n_nodes**2 - p**2) / S[I_P] ** 2,  # |n_k| <= p (peak overload) at every node
        close_nodes - CLOSING_GUARD,  # the range decreases all along
    )
    f = w_peak * p / S[I_P] + w_energy * energy / (S[I_P] ** 2 * S[I_T]) + w_time * T / S[I_T]
    # the two functions Newton calls (thousands of times in a table) with their common
    # subexpressions evaluated once (casadi.cse: the same operations on the same numbers,
    # ~20 % fewer of them: 17345 -> 14224 and 8422 -> 6569 instructions)
    square = ca.Function(f"square_{steps}", [z, P], ca.cse(_reduced(steps, z, S, P0)))
    return Transcription(nlp={"x": z, "p": P, "f": f, "g": g},
                         metrics=ca.Function(f"metrics_{steps}", [z, P],
                                             ca.cse([n_nodes, energy, t])),
                         closing=ca.Function("closing", [z, P], [close_nodes]),
                         square=square, n_nodes=steps + 1)


def _reduced(steps, z, S, P0):
    """The square problem in the scaled b0 alone (:class:`Transcription`, ``square``)."""
    k, theta0, psi0, rho_T, v_over_g = (P0[i] for i in range(5))
    N, b0, b1 = z[I_N] * S[I_N], z[I_B0] * S[I_B0], z[I_B1] * S[I_B1]
    c = psi0 - N * theta0 - b0  # eq. (5), exactly
    x = ca.vertcat(N, b0, b1, c, 0.0, 0.0)  # t_reach and p do not enter the flight
    theta, t, rates, close_nodes, t_nodes = _shoot(steps, k, theta0, rho_T, x)
    n_nodes = v_over_g * rates
    sq = n_nodes**2
    energy = ca.sum1((t_nodes[1:] - t_nodes[:-1]) * (sq[1:] + sq[:-1]) / 2)
    r = (OffsetGains(N, b0, b1, c).heading(theta, t) - theta0) / S[I_C]  # eq. (6), t_reach = t
    return [r, ca.jacobian(r, z[I_B0]), c / S[I_C], t / S[I_T], n_nodes, energy, close_nodes]


def kernel_functions():
    """The functions of this module the designer compiles (looked up by their names,
    :func:`designer.calls.kernel`): the square problem's Newton residual and the first
    guess's flight, of :data:`STEPS` steps."""
    tr = transcribe(STEPS)
    return [tr.square, tr.metrics]
