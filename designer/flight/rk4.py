"""Fixed-step RK4 flight of one UAV under the law, in the world frame (docs/law.md, section 4).

State ``(x, y, theta)``: the UAV's position and its bearing to the moving aim point, carried
as a state so that it stays continuous; ``theta_dot = (d x d_dot) / |d|^2`` with ``d`` the
line from the UAV to its aim point. The right-hand side (:func:`law_rates`) and the step
(:func:`rk4_step`) are written once with arithmetic and numpy ufuncs: they evaluate on numpy
arrays (vectorised over any trailing axis: nodes, flights) and, unchanged, on CasADi
symbols, from which :func:`flight_function` builds the n-step flight as one CasADi
``mapaccum`` (built on first use for each n, then reused by the process): a 128-step flight
costs about a tenth of a millisecond, against ~0.06 ms for every numpy call of the same step.

Everything here is in scaled variables (:meth:`designer.flight.kinematics.FlownUav.scaled`):
lengths divided by the encounter's range, times by range / relative speed, velocities in a
frame moving with the pair's mean initial velocity. Numbers are then O(1) whatever the scale
of the encounter, and the accuracy of a flight is a fraction of the range.
"""

import casadi as ca
import numpy as np

from models.law import offset_heading

try:  # numpy ufuncs on CasADi symbols return CasADi expressions (models/ is written so)
    ca.GlobalOptions.setNumpyMode(-1)
except AttributeError:  # pragma: no cover - older CasADi has the legacy behaviour only
    pass

#: Parameters of one UAV's law, in this order: gains, relative speed, frame velocity, aim
#: point at t = 0 (all scaled).
PARAMS = ("N", "b0", "b1", "c", "V", "wx", "wy", "ax", "ay")


def law_rates(t, x, y, theta, prm):
    """(vx, vy, theta_dot) of a UAV under the law at time t (docs/law.md, section 4).

    ``v = w + V (cos psi, sin psi)``, ``psi = N theta + c + b0 exp(-b1 t)`` (eq. (4)); the
    line to the aim point is ``d = a + w t - x`` and its rate ``w - v``.
    """
    N, b0, b1, c, V, wx, wy, ax, ay = (prm[i] for i in range(len(PARAMS)))
    psi = offset_heading(theta, t, N, b0, b1, c)
    cx, cy = V * np.cos(psi), V * np.sin(psi)
    dx, dy = ax + wx * t - x, ay + wy * t - y
    # d_dot = w - v = -(cx, cy)
    return wx + cx, wy + cy, (dy * cx - dx * cy) / (dx * dx + dy * dy)


def rk4_step(t, h, x, y, theta, prm):
    """One classical RK4 step of :func:`law_rates` from t to t + h."""
    k1 = law_rates(t, x, y, theta, prm)
    k2 = law_rates(t + h / 2, x + h / 2 * k1[0], y + h / 2 * k1[1], theta + h / 2 * k1[2], prm)
    k3 = law_rates(t + h / 2, x + h / 2 * k2[0], y + h / 2 * k2[1], theta + h / 2 * k2[2], prm)
    k4 = law_rates(t + h, x + h * k3[0], y + h * k3[1], theta + h * k3[2], prm)
    return tuple(s + h / 6 * (a + 2 * b + 2 * c + d)
                 for s, a, b, c, d in zip((x, y, theta), k1, k2, k3, k4, strict=True))


_STEP = None
_FLIGHTS = {}


def _step_function():
    global _STEP
    if _STEP is None:
        acc = ca.SX.sym("y", 3 + len(PARAMS))  # state and (unchanged) parameters
        th = ca.SX.sym("th", 2)  # t, h of the step
        prm = acc[3:]
        nxt = rk4_step(th[0], th[1], acc[0], acc[1], acc[2], prm)
        _STEP = ca.Function("rk4_step", [acc, th], [ca.vertcat(*nxt, prm)])
    return _STEP


def flight_function(n):
    """The CasADi function of an n-step flight: (state and parameters, (t, h) of each step)
    -> the state and parameters after each step (built once per n and process)."""
    if n not in _FLIGHTS:
        _FLIGHTS[n] = _step_function().mapaccum(f"rk4_{n}", n)
    return _FLIGHTS[n]


def cosine_grid(t_a, t_b, n):
    """n steps on [t_a, t_b], fine at both ends (the law turns hardest at the start, and
    the bearing moves fastest near the aim point at t_reach). Grids of n and 2n are nested."""
    w = (1.0 - np.cos(np.pi * np.arange(n + 1) / n)) / 2.0
    ts = t_a + (t_b - t_a) * w
    ts[0], ts[-1] = t_a, t_b
    return ts


def fly_law(prm, state0, ts):
    """States (3, len(ts)) of a UAV flown under the law on the nodes ``ts`` (RK4)."""
    n = len(ts) - 1
    out = np.empty((3, n + 1))
    out[:, 0] = state0
    if n == 0:
        return out
    th = np.vstack([ts[:-1], np.diff(ts)])
    res = flight_function(n)(np.r_[state0, prm], th)
    out[:, 1:] = np.asarray(res)[:3]
    return out
