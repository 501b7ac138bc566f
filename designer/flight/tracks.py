"""Flown histories of one UAV (time on the last axis), for the figures and the report."""

from dataclasses import dataclass

import numpy as np

from designer.flight.kinematics import FlownUav, overload, velocity
from designer.flight.validate import ATOL, RTOL

#: Samples per second of the flown histories.
SAMPLES_PER_S = 20.0


@dataclass(kw_only=True)
class Track:
    """One UAV's flown history (time on the last axis).

    ``phase`` is 1 during the avoidance manoeuvre (0 <= t <= t_reach), 0 while it holds its
    velocity (t_reach < t < switch), 2 on the way back to the target under the law, 3 holding
    its velocity after the law's terminal radius, to the closest point to the target.
    ``sight_rad`` is the sight angle of the law flown at that time: phase 1, the virtual UAV's
    bearing to its aim point (docs/law.md); phase 2, the bearing to the target (3b); NaN while
    holding. ``psi_rad`` is the commanded direction: phase 1 the relative velocity's, phase 2
    the UAV's own heading.
    """

    name: str
    t_s: np.ndarray
    position_m: np.ndarray  # (2, k)
    velocity_mps: np.ndarray  # (2, k)
    sight_rad: np.ndarray
    psi_rad: np.ndarray
    overload_g: np.ndarray
    phase: np.ndarray
    path_m: np.ndarray  # path length flown since t0

    @property
    def heading_rad(self):
        """Direction of the UAV's own velocity, continuous (unwrapped)."""
        return np.unwrap(np.arctan2(self.velocity_mps[1], self.velocity_mps[0]))

    @property
    def speed_mps(self):
        return np.hypot(self.velocity_mps[0], self.velocity_mps[1])

    def at(self, t):
        """Position (m) at time t (linear interpolation of the dense samples)."""
        return np.array([np.interp(t, self.t_s, self.position_m[0]),
                         np.interp(t, self.t_s, self.position_m[1])])

    def extend(self, other):
        """This track followed by ``other`` (its first sample dropped when it repeats ours)."""
        k = 1 if other.t_s.size and self.t_s.size and other.t_s[0] <= self.t_s[-1] else 0
        cat = np.concatenate
        return Track(name=self.name, t_s=cat([self.t_s, other.t_s[k:]]),
                     position_m=cat([self.position_m, other.position_m[:, k:]], axis=1),
                     velocity_mps=cat([self.velocity_mps, other.velocity_mps[:, k:]], axis=1),
                     sight_rad=cat([self.sight_rad, other.sight_rad[k:]]),
                     psi_rad=cat([self.psi_rad, other.psi_rad[k:]]),
                     overload_g=cat([self.overload_g, other.overload_g[k:]]),
                     phase=cat([self.phase, other.phase[k:]]),
                     path_m=cat([self.path_m, other.path_m[k:]]))


def fly_phase1(u: FlownUav, t_end_s, *, name="", samples_per_s=SAMPLES_PER_S):
    """Fly one UAV under docs/law.md from t0 to ``t_end_s``.

    The UAVs of a pair do not see each other in the law, so each is flown on its own:
    state (x, y, theta, path length), theta_dot from the geometry of the line to the moving
    aim point (:mod:`designer.flight.kinematics`), the velocity held after t_reach.

    Returns
    -------
    Track
    """
    from scipy.integrate import solve_ivp  # 0.6 s of import: not at the command's start

    t_end_s = float(max(t_end_s, 0.0))

    def rhs(tau, y):
        v, theta_dot, _ = velocity(u, tau, y[0:2], y[2])
        return [v[0], v[1], theta_dot, float(np.hypot(v[0], v[1]))]

    t_reach = u.t_reach_s if u.gains is not None else 0.0
    stops = sorted({0.0, min(t_reach, t_end_s), t_end_s})
    y = np.r_[u.position_m, u.theta0_rad, 0.0]
    ts_all, ys_all = [np.array([0.0])], [y[:, None]]
    for t_a, t_b in zip(stops[:-1], stops[1:], strict=True):
        if t_b <= t_a:
            continue
        sol = solve_ivp(rhs, (t_a, t_b), y, method="DOP853", rtol=RTOL, atol=ATOL,
                        dense_output=True)
        if sol.status < 0:
            raise RuntimeError(f"the phase-1 flight of {name} failed: {sol.message}")
        n = max(int((t_b - t_a) * samples_per_s), 8)
        ts = np.unique(np.r_[np.linspace(t_a, t_b, n + 1), sol.t])[1:]
        ts_all.append(ts)
        ys_all.append(sol.sol(ts))
        y = sol.y[:, -1]
    t = np.concatenate(ts_all)
    ys = np.concatenate(ys_all, axis=1)
    vel = np.empty((2, t.size))
    psi = np.full(t.size, np.nan)
    sight = np.full(t.size, np.nan)
    n_g = np.zeros(t.size)
    phase = np.zeros(t.size, dtype=int)
    for k, tau in enumerate(t):
        v, _, ps = velocity(u, tau, ys[0:2, k], ys[2, k])
        vel[:, k] = v
        if u.gains is not None and tau <= u.t_reach_s:
            psi[k], sight[k], phase[k] = ps, ys[2, k], 1
            n_g[k] = overload(u, tau, ys[0:2, k], ys[2, k])
    return Track(name=name, t_s=t, position_m=ys[0:2], velocity_mps=vel, sight_rad=sight,
                 psi_rad=psi, overload_g=n_g, phase=phase, path_m=ys[3])




#: The flight to the switch doubles its steps (from rk4.SWITCH_PAIR; by 4 when the error says
#: so) until two flights agree to this fraction of the distance to the aim point in
#: position and path length, and to this in the bearing (radians: the velocity at the
#: switch is V times it); the finer is kept.
SWITCH_ACCURACY = 1e-11
#: The flight to the switch is eighth order (designer.flight.rk4.fly_rk8), its error
#: estimated as the gap between two flights / (ratio**8 - 1): 8 then 16 steps first (the
#: examples: 16 steps, 2e-12 at most; the free-gain example 64 steps, 1e-13; measured).
SWITCH_ORDER = 8
SWITCH_MOST = 2**12  # the most steps (the first two flights: designer.flight.rk4.SWITCH_PAIR)


def state_at(u: FlownUav, t_s):
    """Position (m), velocity (m/s) and path length flown (m) of UAV u at time ``t_s``.

    The law flown by the fixed-step eighth-order Runge-Kutta of :mod:`designer.flight.rk4`
    (:func:`~designer.flight.rk4.fly_rk8`) on cosine-spaced steps to min(t_s, t_reach),
    with the path length as a fourth state (steps multiplied until two flights agree to
    :data:`SWITCH_ACCURACY` of the aim distance; the finer is kept), then the held velocity
    in closed form. What :func:`fly_phase1` gives at its last sample, at a fraction of its
    cost (the start of phase 2 needs no history).
    """
    from designer.flight import rk4

    t_s = float(max(t_s, 0.0))
    p0 = np.asarray(u.position_m, dtype=float)
    if u.gains is None:
        v = np.asarray(u.initial_velocity_mps, dtype=float)
        return p0 + v * t_s, v.copy(), float(np.hypot(*v)) * t_s
    L = float(np.hypot(*(np.asarray(u.aim_point_m, dtype=float) - p0))) or 1.0
    T_u = L / u.relative_speed_mps if u.relative_speed_mps > 0.0 else 1.0
    su = u.scaled(p0, np.zeros(2), L, T_u)
    prm = su.law_params()
    t_law = min(t_s, u.t_reach_s) / T_u
    y0 = np.array([su.position_m[0], su.position_m[1], su.theta0_rad, 0.0])
    end, rates = y0, None
    if t_law > 0.0:
        # the first two flights (rk4.SWITCH_PAIR) and the second's rates in one call
        # (rk4.switch_function); then, while they do not agree, further flights
        first = rk4.fly_switch(prm, y0, t_law)
        n1, n2 = rk4.SWITCH_PAIR
        prev, end, n, q = first[0:4], first[4:8], n2, n2 // n1
        while True:
            gap = max(abs(a - b) for a, b in zip(end.tolist(), prev.tolist(), strict=True))
            err = rk4.richardson_order(gap, q, SWITCH_ORDER)
            if err <= SWITCH_ACCURACY or n >= SWITCH_MOST:
                break
            q = rk4.steps_factor_order(err, SWITCH_ACCURACY, SWITCH_ORDER)
            prev, n = end, q * n
            end = rk4.fly_rk8(prm, y0, rk4.cosine_grid(0.0, t_law, n))[:, -1]
        rates = first[8:11] if n == n2 else None
    vx, vy, _ = (rates if rates is not None
                 else rk4.law_rates(t_law, end[0], end[1], end[2], prm))
    v = np.array([vx, vy]) * (L / T_u)
    held = t_s - t_law * T_u
    pos = p0 + end[:2] * L + v * held
    return pos, v, float(end[3] * L + np.hypot(*v) * held)
