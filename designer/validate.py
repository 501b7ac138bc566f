"""Forward validation: both UAVs flown in the world frame as CONTRACT.md section 3 says.

This is independent of the NLP: scipy's ``solve_ivp`` (DOP853, tight tolerances) integrates
the world positions, the sight angles follow from the geometry (theta_dot = (d x d_dot)/|d|^2
of the line from the UAV to its moving aim point, which keeps theta continuous), and the
closest approach is located with events on the range rate and, after the last t_reach,
in closed form for the two straight lines.
"""

from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from models.law import G0, heading_rate, offset_heading

#: Tangency band of CONTRACT.md section 4.
BAND = (-0.001, 0.005)
RTOL, ATOL = 1e-10, 1e-6
#: Most evenly spaced samples a flown segment gets (20 per second up to this).
MAX_SAMPLES = 20000


@dataclass(frozen=True)
class FlownUav:
    """What the validation needs of one UAV's design (the result file's own numbers)."""

    position_m: np.ndarray
    aim_point_m: np.ndarray
    frame_velocity_mps: np.ndarray
    relative_speed_mps: float
    theta0_rad: float
    gains: tuple  # (N, b0, b1, c); None: flies straight at its initial velocity
    t_reach_s: float
    max_overload_g: float
    initial_velocity_mps: np.ndarray


@dataclass
class Validation:
    """Outcome of flying a design (CONTRACT.md section 4, ``validation``)."""

    success: bool
    message: str
    min_separation_m: float
    required_separation_m: float
    tangency_error: float
    time_of_closest_approach_s: float
    peak_overload_g: list
    speed_range_mps: list
    passed: bool
    overload_ok: bool
    tangency_ok: bool

    def as_dict(self):
        return {
            "min_separation_m": self.min_separation_m,
            "required_separation_m": self.required_separation_m,
            "tangency_error": self.tangency_error,
            "time_of_closest_approach_s": self.time_of_closest_approach_s,
            "peak_overload_g": list(self.peak_overload_g),
            "speed_range_mps": [list(s) for s in self.speed_range_mps],
            "passed": self.passed,
            "message": self.message,
        }


def _velocity(u: FlownUav, tau, pos, theta):
    """Velocity (m/s, shape (2, ...)), theta_dot (rad/s) and psi of UAV u at time(s) tau.

    ``tau``, ``theta`` scalars or arrays of one shape, ``pos`` of shape (2, ...). After
    t_reach the velocity is held at its value there and theta is frozen (theta_dot = 0).
    """
    if u.gains is None:
        v = np.multiply.outer(u.initial_velocity_mps, np.ones_like(tau))
        return v, np.zeros_like(tau), None
    N, b0, b1, c = u.gains
    after = np.asarray(tau) > u.t_reach_s
    psi = offset_heading(theta, np.minimum(tau, u.t_reach_s), N, b0, b1, c)
    w = np.reshape(u.frame_velocity_mps, (2,) + (1,) * np.ndim(tau))
    v = w + u.relative_speed_mps * np.array([np.cos(psi), np.sin(psi)])
    a = np.reshape(u.aim_point_m, w.shape)
    d = a + w * tau - pos
    d_dot = w - v
    theta_dot = (d[0] * d_dot[1] - d[1] * d_dot[0]) / np.maximum(d[0] ** 2 + d[1] ** 2, 1.0)
    return v, np.where(after, 0.0, theta_dot), psi


def _rhs(uavs):
    def f(t, y):
        out = np.empty(6)
        for i, u in enumerate(uavs):
            v, theta_dot, _ = _velocity(u, t, y[3 * i : 3 * i + 2], y[3 * i + 2])
            out[3 * i : 3 * i + 2] = v
            out[3 * i + 2] = theta_dot
        return out

    return f


def _overload(u: FlownUav, t, y_i):
    """Overload (g) of UAV u along a flown segment (time on the last axis of y_i); 0 after
    t_reach, where the velocity is held."""
    if u.gains is None:
        return np.zeros_like(t)
    N, b0, b1, _ = u.gains
    _, theta_dot, _ = _velocity(u, t, y_i[:2], y_i[2])
    n = u.relative_speed_mps * np.abs(heading_rate(theta_dot, t, N, b0, b1)) / G0
    return np.where(t <= u.t_reach_s, n, 0.0)


def fly(uavs, required_separation_m, *, samples_per_s=20.0):
    """Fly both UAVs and measure the pass.

    Parameters
    ----------
    uavs : sequence of two FlownUav
    required_separation_m : float
        r_A + r_B.

    Returns
    -------
    Validation
    """
    for name, u in zip("AB", uavs, strict=True):
        numbers = np.r_[u.position_m, u.aim_point_m, u.frame_velocity_mps, u.relative_speed_mps,
                        u.theta0_rad, u.t_reach_s, u.initial_velocity_mps,
                        u.gains if u.gains is not None else ()]
        if not np.all(np.isfinite(numbers)) or u.t_reach_s < 0:
            # solve_ivp would step forever on NaN: refuse to fly what cannot be flown
            return _failed(f"the forward simulation cannot fly UAV {name}: its design has "
                           f"numbers that are not finite (or a negative t_reach)",
                           required_separation_m)
    f = _rhs(uavs)
    y = np.concatenate([np.r_[u.position_m, u.theta0_rad] for u in uavs])
    stops = sorted({0.0, *(u.t_reach_s for u in uavs if u.gains is not None)})
    t_end = stops[-1]

    def sep_rate(t, yy):
        d = yy[0:2] - yy[3:5]
        dv = f(t, yy)
        return d @ (dv[0:2] - dv[3:5])

    sep_rate.direction = 1.0  # range rate crossing - to +: a local minimum of separation
    best = (np.hypot(*(y[0:2] - y[3:5])), 0.0)
    peaks = [0.0, 0.0]
    speeds = [[np.inf, -np.inf], [np.inf, -np.inf]]
    for t_a, t_b in zip(stops[:-1], stops[1:], strict=True):
        try:
            sol = solve_ivp(f, (t_a, t_b), y, method="DOP853", rtol=RTOL, atol=ATOL,
                            events=sep_rate, dense_output=True)
        except (ValueError, FloatingPointError, OverflowError) as exc:
            return _failed(f"the forward simulation failed: {exc}", required_separation_m)
        if sol.status < 0:
            return _failed(f"the forward simulation failed: {sol.message}", required_separation_m)
        # samples for the peak overload and the speed range, besides the integrator's own
        # steps (which crowd where the law turns fast); capped for very slow encounters
        n_s = min(max(int((t_b - t_a) * samples_per_s), 8), MAX_SAMPLES)
        ts = np.unique(np.r_[np.linspace(t_a, t_b, n_s + 1), sol.t])
        ys = sol.sol(ts)
        for te, ye in zip(sol.t_events[0], sol.y_events[0], strict=True):
            s = np.hypot(*(ye[0:2] - ye[3:5]))
            if s < best[0]:
                best = (s, te)
        s_end = np.hypot(*(sol.y[0:2, -1] - sol.y[3:5, -1]))
        if s_end < best[0]:
            best = (s_end, t_b)
        for i, u in enumerate(uavs):
            n = _overload(u, ts, ys[3 * i : 3 * i + 3])
            peaks[i] = max(peaks[i], float(np.max(n)))
            vv = _velocity(u, ts, ys[3 * i : 3 * i + 2], ys[3 * i + 2])[0]
            sp = np.hypot(vv[0], vv[1])
            speeds[i] = [min(speeds[i][0], float(sp.min())), max(speeds[i][1], float(sp.max()))]
        y = sol.y[:, -1]
    # after the last t_reach both fly straight: closest approach in closed form
    d = y[0:2] - y[3:5]
    w = f(t_end + 1.0, y)
    w = w[0:2] - w[3:5]
    t_star = max(0.0, -(d @ w) / max(w @ w, 1e-300))
    s = float(np.hypot(*(d + w * t_star)))
    if s < best[0]:
        best = (s, t_end + t_star)
    for i, u in enumerate(uavs):
        v = f(t_end + 1.0, y)[3 * i : 3 * i + 2]
        sp = float(np.hypot(*v))
        speeds[i] = [min(speeds[i][0], sp), max(speeds[i][1], sp)]
    min_sep, t_min = float(best[0]), float(best[1])
    err = min_sep / required_separation_m - 1.0
    tangency_ok = BAND[0] <= err <= BAND[1]
    overload_ok = all(p <= u.max_overload_g for p, u in zip(peaks, uavs, strict=True))
    passed = tangency_ok and overload_ok
    if passed:
        msg = "tangent pass within the band, overloads within limits"
    else:
        parts = []
        if not tangency_ok:
            parts.append(f"min separation {min_sep:.1f} m is {100 * err:+.2f}% of the required "
                         f"{required_separation_m:.1f} m (band {100 * BAND[0]:+.1f}% .. {100 * BAND[1]:+.1f}%)")
        for p, u, name in zip(peaks, uavs, "AB", strict=True):
            if p > u.max_overload_g:
                parts.append(f"UAV {name} flies {p:.3f} g, above its limit {u.max_overload_g:g} g")
        msg = "; ".join(parts)
    return Validation(True, msg, min_sep, float(required_separation_m), float(err), t_min,
                      [float(p) for p in peaks], speeds, passed, overload_ok, tangency_ok)


def _failed(message, required):
    nan = float("nan")
    return Validation(False, message, nan, float(required), nan, nan, [nan, nan],
                      [[nan, nan], [nan, nan]], False, False, False)
