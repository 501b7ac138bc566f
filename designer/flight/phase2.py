"""Phase 2 flown: back to the target under the heading law (docs/law.md, phase 2).

From the switch, with tau' = t - switch_time_s, the UAV holds its speed s and steers its own
heading::

    chi(tau') = N*theta_T(tau') + c + b0*exp(-b1*tau'),   v = s*(cos chi, sin chi)

theta_T is the bearing to the target (a state, continuous). The law is flown until the range
falls to the terminal radius, then the velocity is held to the closest point to the target.
"""

from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from designer.flight.tracks import SAMPLES_PER_S, Track
from designer.flight.validate import ATOL, RTOL
from models.law import heading_rate, offset_heading, overload_g

#: Phase 2 is flown for at most this multiple of the straight time R/s from the switch.
TIME_FACTOR = 4.0


@dataclass(kw_only=True)
class Phase2Flight:
    """Phase 2 flown from the switch (times are mission times, from t0)."""

    track: Track
    arrival_time_s: float  # the law ends: the range is down to the terminal radius
    closest_time_s: float  # the closest point to the target (of the held straight line)
    miss_at_target_m: float
    peak_overload_g: float
    terminal_radius_m: float
    message: str


class _HeadingLaw:
    """The phase-2 law of one UAV: rates of (x, y, theta_T, path) and the events."""

    def __init__(self, gains, speed_mps, target_m, r_T):
        g = gains if isinstance(gains, dict) else gains.as_dict()
        self.N, self.b0, self.b1, self.c = (float(g[k]) for k in ("N", "b0", "b1", "c"))
        self.s = float(speed_mps)
        self.target = np.asarray(target_m, dtype=float)
        self.r_T = r_T

    def state_rates(self, tau, y):
        chi = offset_heading(y[2], tau, self.N, self.b0, self.b1, self.c)
        v = self.s * np.array([np.cos(chi), np.sin(chi)])
        d = self.target - y[0:2]
        theta_dot = (d[0] * (-v[1]) - d[1] * (-v[0])) / max(d @ d, 1e-12)
        return v, theta_dot, chi

    def rhs(self, tau, y):
        v, theta_dot, _ = self.state_rates(tau, y)
        return [v[0], v[1], theta_dot, self.s]

    def overload(self, tau, theta_dot):
        return overload_g(self.s, heading_rate(theta_dot, tau, self.N, self.b0, self.b1))

    def range_to(self, y):
        return float(np.hypot(*(self.target - y[0:2])))

    def events(self):
        """closest (d . v crosses to -), approach (5 r_T) and terminal (r_T), all terminal."""
        def closest(tau, y):  # d . v: + while closing, crosses to - at the range minimum
            v, _, _ = self.state_rates(tau, y)
            return float((self.target - y[0:2]) @ v)

        def approach(tau, y):
            return self.range_to(y) - 5.0 * self.r_T

        def terminal(tau, y):
            return self.range_to(y) - self.r_T

        for ev in (closest, approach, terminal):
            ev.terminal, ev.direction = True, -1.0
        return closest, approach, terminal


def _legs(law, y0, t_max, name):
    """Integrate in two legs: steps up to 8 r_T long to within 5 r_T, then steps shorter
    than r_T / 2, so that no step jumps over the terminal radius (and the target); a step of
    the first leg that crossed the 5 r_T circle and left it again (a chord <= 8 r_T) stays
    3 r_T away, and its range minimum is caught by ``closest``."""
    closest, approach, terminal = law.events()
    legs, t_a, y_a = [], 0.0, y0
    for limit, stop in ((8.0 * law.r_T / law.s, approach), (0.5 * law.r_T / law.s, terminal)):
        sol = solve_ivp(law.rhs, (t_a, t_max), y_a, method="DOP853", rtol=RTOL, atol=ATOL,
                        events=(closest, stop), dense_output=True, max_step=limit)
        if sol.status < 0:
            raise RuntimeError(f"the phase-2 flight of {name} failed: {sol.message}")
        legs.append(sol)
        t_a, y_a = float(sol.t[-1]), sol.y[:, -1]
        if not (sol.status == 1 and stop is approach and sol.t_events[1].size):
            break  # the range minimum, the terminal radius, or out of time
    return legs


def _sampled(law, legs, samples_per_s):
    """(ts, states, velocities, chi, overloads) on a grid finer at the start and the end."""
    t_end = float(legs[-1].t[-1])
    n = max(int(t_end * samples_per_s), 8)
    w = np.linspace(0.0, 1.0, n + 1)
    ts = np.unique(np.r_[t_end * (1.0 - np.cos(np.pi * w)) / 2.0,
                         np.concatenate([leg.t for leg in legs])])
    ys = np.empty((4, ts.size))
    for leg in legs:
        m = (ts >= leg.t[0]) & (ts <= leg.t[-1])
        ys[:, m] = leg.sol(ts[m])
    vel = np.empty((2, ts.size))
    chi = np.empty(ts.size)
    n_g = np.empty(ts.size)
    for k, tau in enumerate(ts):
        v, theta_dot, ch = law.state_rates(tau, ys[:, k])
        vel[:, k], chi[k] = v, ch
        n_g[k] = law.overload(tau, theta_dot)
    return ts, ys, vel, chi, n_g


def fly_phase2(position_m, speed_mps, gains, theta0_rad, target_m, switch_time_s, *,
               terminal_fraction=0.01, path0_m=0.0, name="", samples_per_s=SAMPLES_PER_S):
    """Fly phase 2 (docs/law.md, phase 2) from the switch to the closest point to the target.

    The law is flown until the range falls to the terminal radius ``terminal_fraction * R``
    (R the distance at the switch), the radius the gains were designed to reach (the law is
    singular at the target: below a few metres theta_dot, hence the overload, grows without
    bound). That instant is ``arrival_time_s``. Afterwards the velocity is held, as after
    t_reach in phase 1, and the miss is the closest distance of that straight line to the
    target. Should the range reach its minimum before the terminal radius, that minimum is the
    arrival and the miss.

    Parameters
    ----------
    position_m : array (2,)
        Position at the switch.
    speed_mps : float
        Speed held, s.
    gains : dict or OffsetGains
        N, b0, b1, c.
    theta0_rad : float
        Bearing to the target at the switch (on the branch of the heading, section 2).
    target_m : array (2,)
    switch_time_s : float

    Returns
    -------
    Phase2Flight
    """
    p0 = np.asarray(position_m, dtype=float)
    R0 = float(np.hypot(*(np.asarray(target_m, dtype=float) - p0)))
    law = _HeadingLaw(gains, speed_mps, target_m, terminal_fraction * R0)
    t_max = TIME_FACTOR * max(R0, 1.0) / law.s
    legs = _legs(law, np.r_[p0, theta0_rad, path0_m], t_max, name)
    ts, ys, vel, chi, n_g = _sampled(law, legs, samples_per_s)
    track = Track(name=name, t_s=ts + switch_time_s, position_m=ys[0:2], velocity_mps=vel,
                  sight_rad=ys[2], psi_rad=chi, overload_g=n_g,
                  phase=np.full(ts.size, 2, dtype=int), path_m=ys[3])
    last = legs[-1]
    t_end, y_end = float(last.t[-1]), last.y[:, -1]
    d = law.target - y_end[0:2]
    v_end = vel[:, -1]
    if last.status == 1 and last.t_events[1].size:
        why = f"law flown to the terminal radius {law.r_T:.1f} m, then the velocity held"
        t_star = max(0.0, float(d @ v_end) / (law.s * law.s))
        miss = float(np.hypot(*(d - v_end * t_star)))
        if t_star > 0.0:  # the held straight line to its closest point (phase code 3)
            th = np.linspace(0.0, t_star, 5)[1:]
            track = track.extend(Track(
                name=name, t_s=t_end + th + switch_time_s,
                position_m=y_end[0:2, None] + v_end[:, None] * th,
                velocity_mps=np.repeat(v_end[:, None], th.size, axis=1),
                sight_rad=np.full(th.size, np.nan), psi_rad=np.full(th.size, chi[-1]),
                overload_g=np.zeros(th.size), phase=np.full(th.size, 3, dtype=int),
                path_m=y_end[3] + law.s * th))
    elif last.status == 1:
        why = "closest approach to the target before the terminal radius"
        t_star, miss = 0.0, float(np.hypot(*d))
    else:
        why = f"did not reach the target within {t_max:.1f} s"
        t_star, miss = 0.0, float(np.hypot(*d))
    return Phase2Flight(track=track, arrival_time_s=t_end + switch_time_s,
                        closest_time_s=t_end + t_star + switch_time_s, miss_at_target_m=miss,
                        peak_overload_g=float(np.max(n_g)), terminal_radius_m=law.r_T,
                        message=why)
