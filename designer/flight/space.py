"""A 3D pair flown as docs/space.md writes the law: each UAV in its own manoeuvre plane.

For UAV i with plane basis (e1, e2), aim point P(tau) = P0 + W*tau and d = P - x::

    theta = atan2(d.e2, d.e1)     (a state, so it stays continuous)
    psi   = N*theta + c + b0*exp(-b1*tau)
    v     = W + V*(cos psi e1 + sin psi e2)        for tau <= t_reach, held afterwards

Both UAVs are integrated together with scipy's DOP853 in scaled variables (lengths by the
range, times by range / relative speed, tolerances near the double-precision floor), the
closest approach located by events on the range rate and, after the last t_reach, in closed
form. The overload is n = V |dpsi/dtau| / g0.
"""

from dataclasses import dataclass

import numpy as np

from designer.flight.validate import BAND, Validation
from models.law import heading_rate, offset_heading, overload_g

RTOL = 1e-12
SAMPLES = 4000


@dataclass(frozen=True, kw_only=True)
class SpaceUav:
    """What a 3D flight needs of one UAV's design; ``gains`` None: flies straight."""

    position_m: np.ndarray
    initial_velocity_mps: np.ndarray
    max_overload_g: float
    gains: tuple | None = None  # (N, b0, b1, c)
    aim_point_m: np.ndarray | None = None
    frame_velocity_mps: np.ndarray | None = None
    relative_speed_mps: float = 0.0
    theta0_rad: float = 0.0
    t_reach_s: float = 0.0
    plane_basis: tuple | None = None  # (e1, e2)

    def numbers(self):
        parts = [self.position_m, self.initial_velocity_mps]
        if self.gains is not None:
            parts += [self.aim_point_m, self.frame_velocity_mps, self.gains,
                      np.ravel(self.plane_basis),
                      (self.relative_speed_mps, self.theta0_rad, self.t_reach_s)]
        return np.concatenate([np.ravel(np.asarray(p, dtype=float)) for p in parts])


def velocity(u: SpaceUav, tau, x, theta):
    """(v, theta_dot, psi_dot) of UAV u at time tau (scalars; x of shape (3,))."""
    if u.gains is None:
        return u.initial_velocity_mps, 0.0, 0.0
    N, b0, b1, c = u.gains
    e1, e2 = u.plane_basis
    t = min(tau, u.t_reach_s)
    psi = offset_heading(theta, t, N, b0, b1, c)
    v = u.frame_velocity_mps + u.relative_speed_mps * (np.cos(psi) * e1 + np.sin(psi) * e2)
    if tau > u.t_reach_s:
        return v, 0.0, 0.0
    d = u.aim_point_m + u.frame_velocity_mps * tau - x
    dd = u.frame_velocity_mps - v
    a, b = d @ e1, d @ e2
    theta_dot = (a * (dd @ e2) - b * (dd @ e1)) / max(a * a + b * b, 1e-300)
    return v, theta_dot, heading_rate(theta_dot, tau, N, b0, b1)


def law_many(u: SpaceUav, t, x, theta):
    """Velocities (dim, k), theta rates (k,) and overloads (k,) of UAV u (with gains) at
    times t (k,), positions x (dim, k) and sight angles theta (k,), vectorised: the law in
    general (docs/fleets.md), in any dimension."""
    N, b0, b1, c = u.gains
    e1, e2 = (np.asarray(e, dtype=float)[:, None] for e in u.plane_basis)
    W = np.asarray(u.frame_velocity_mps, dtype=float)[:, None]
    tt = np.minimum(t, u.t_reach_s)
    psi = offset_heading(theta, tt, N, b0, b1, c)
    v = W + u.relative_speed_mps * (np.cos(psi) * e1 + np.sin(psi) * e2)
    d = np.asarray(u.aim_point_m, dtype=float)[:, None] + W * t - x
    dd = W - v
    a, b = np.sum(d * e1, 0), np.sum(d * e2, 0)
    theta_dot = (a * np.sum(dd * e2, 0) - b * np.sum(dd * e1, 0)) / np.maximum(a * a + b * b,
                                                                               1e-300)
    theta_dot = np.where(t <= u.t_reach_s, theta_dot, 0.0)
    n_g = np.where(t <= u.t_reach_s,
                   overload_g(u.relative_speed_mps, heading_rate(theta_dot, t, N, b0, b1)), 0.0)
    return v, theta_dot, n_g


def _rhs(uavs):
    def f(t, y):
        out = np.empty(8)
        for i, u in enumerate(uavs):
            v, th_dot, _ = velocity(u, t, y[4 * i : 4 * i + 3], y[4 * i + 3])
            out[4 * i : 4 * i + 3] = v
            out[4 * i + 3] = th_dot
        return out

    return f


def fly(uavs, required_separation_m):
    """Fly both UAVs of a 3D pair and measure the pass.

    Returns
    -------
    Validation
        As the planar validation's (:class:`designer.flight.validate.Validation`).
    """
    from scipy.integrate import solve_ivp  # only when flying (0.6 s of import)

    for name, u in zip("AB", uavs, strict=True):
        if not np.all(np.isfinite(u.numbers())) or u.t_reach_s < 0:
            return Validation.failed(f"the forward simulation cannot fly UAV {name}: its design "
                                     "has numbers that are not finite", required_separation_m)
    f = _rhs(uavs)
    y = np.concatenate([np.r_[u.position_m, u.theta0_rad] for u in uavs])
    length = float(np.linalg.norm(uavs[1].position_m - uavs[0].position_m)) or 1.0
    atol = np.tile([1e-13 * length] * 3 + [1e-13], 2)
    stops = sorted({0.0, *(u.t_reach_s for u in uavs if u.gains is not None)})

    def sep_rate(t, yy):
        dv = f(t, yy)
        return (yy[0:3] - yy[4:7]) @ (dv[0:3] - dv[4:7])

    sep_rate.direction = 1.0  # the range rate crossing - to +: a minimum of separation
    best = (float(np.linalg.norm(y[0:3] - y[4:7])), 0.0)
    peaks, speeds = [0.0, 0.0], [[np.inf, -np.inf], [np.inf, -np.inf]]
    for t_a, t_b in zip(stops[:-1], stops[1:], strict=True):
        sol = solve_ivp(f, (t_a, t_b), y, method="DOP853", rtol=RTOL, atol=atol,
                        events=sep_rate, dense_output=True)
        if sol.status < 0:
            return Validation.failed(f"the forward simulation failed: {sol.message}",
                                     required_separation_m)
        for te, ye in zip(sol.t_events[0], sol.y_events[0], strict=True):
            s = float(np.linalg.norm(ye[0:3] - ye[4:7]))
            best = min(best, (s, float(te)))
        ts = np.unique(np.r_[np.linspace(t_a, t_b, SAMPLES + 1), sol.t])
        ys = sol.sol(ts)
        for i, u in enumerate(uavs):
            if u.gains is None:
                v, n_g = np.repeat(u.initial_velocity_mps[:, None], ts.size, 1), 0.0
            else:
                v, _, n_g = law_many(u, ts, ys[4 * i : 4 * i + 3], ys[4 * i + 3])
            peaks[i] = max(peaks[i], float(np.max(n_g)))
            sp = np.linalg.norm(v, axis=0)
            speeds[i] = [min(speeds[i][0], float(sp.min())), max(speeds[i][1], float(sp.max()))]
        y = sol.y[:, -1]
        best = min(best, (float(np.linalg.norm(y[0:3] - y[4:7])), float(t_b)))
    t_end = stops[-1]
    v_end = f(t_end + 1.0, y)
    d, w = y[0:3] - y[4:7], v_end[0:3] - v_end[4:7]
    t_star = max(0.0, -float(d @ w) / max(float(w @ w), 1e-300))
    best = min(best, (float(np.linalg.norm(d + w * t_star)), t_end + t_star))
    for i in range(2):
        sp = float(np.linalg.norm(v_end[4 * i : 4 * i + 3]))
        speeds[i] = [min(speeds[i][0], sp), max(speeds[i][1], sp)]
    return _verdict(uavs, best, peaks, speeds, float(required_separation_m))


def _verdict(uavs, best, peaks, speeds, required):
    min_sep, t_min = best
    err = min_sep / required - 1.0
    tangency_ok = BAND[0] <= err <= BAND[1]
    overload_ok = all(p <= u.max_overload_g for p, u in zip(peaks, uavs, strict=True))
    parts = []
    if not tangency_ok:
        parts.append(f"min separation {min_sep:.1f} m is {100 * err:+.2f}% of the required "
                     f"{required:.1f} m (band {100 * BAND[0]:+.1f}% .. {100 * BAND[1]:+.1f}%)")
    for p, u, name in zip(peaks, uavs, "AB", strict=True):
        if p > u.max_overload_g:
            parts.append(f"UAV {name} flies {p:.3f} g, above its limit {u.max_overload_g:g} g")
    msg = "; ".join(parts) or "tangent pass within the band, overloads within limits"
    return Validation(success=True, message=msg, min_separation_m=min_sep,
                      required_separation_m=required, tangency_error=float(err),
                      time_of_closest_approach_s=t_min, peak_overload_g=peaks,
                      speed_range_mps=speeds, passed=tangency_ok and overload_ok,
                      overload_ok=overload_ok, tangency_ok=tangency_ok)


@dataclass(frozen=True, kw_only=True)
class SpaceHistory:
    """Both UAVs of a 3D pair on one time grid (time on the last axis)."""

    t_s: np.ndarray
    position_m: np.ndarray  # (2, 3, k)
    sight_rad: np.ndarray  # (2, k): theta in the UAV's plane (NaN after t_reach)
    psi_rad: np.ndarray  # (2, k)
    overload_g: np.ndarray  # (2, k)


def fly_history(uavs, t_end_s, *, samples=1500):
    """Fly a 3D pair to ``t_end_s`` for the figures."""
    from scipy.integrate import solve_ivp  # only when flying (0.6 s of import)

    f = _rhs(uavs)
    y0 = np.concatenate([np.r_[u.position_m, u.theta0_rad] for u in uavs])
    length = float(np.linalg.norm(uavs[1].position_m - uavs[0].position_m)) or 1.0
    ts = np.linspace(0.0, t_end_s, samples + 1)
    stops = sorted({0.0, t_end_s, *(min(u.t_reach_s, t_end_s) for u in uavs
                                    if u.gains is not None)})
    ys = np.empty((8, ts.size))
    y = y0
    for t_a, t_b in zip(stops[:-1], stops[1:], strict=True):
        if t_b <= t_a:
            continue
        sol = solve_ivp(f, (t_a, t_b), y, method="DOP853", rtol=1e-10,
                        atol=np.tile([1e-10 * length] * 3 + [1e-10], 2), dense_output=True)
        m = (ts >= t_a) & (ts <= t_b)
        ys[:, m] = sol.sol(ts[m])
        y = sol.y[:, -1]
    sight = np.full((2, ts.size), np.nan)
    psi = np.full((2, ts.size), np.nan)
    n_g = np.zeros((2, ts.size))
    for i, u in enumerate(uavs):
        if u.gains is None:
            continue
        N, b0, b1, c = u.gains
        for k, t in enumerate(ts):
            if t > u.t_reach_s:
                continue
            th = ys[4 * i + 3, k]
            _, _, psi_dot = velocity(u, t, ys[4 * i : 4 * i + 3, k], th)
            sight[i, k], psi[i, k] = th, offset_heading(th, t, N, b0, b1, c)
            n_g[i, k] = overload_g(u.relative_speed_mps, psi_dot)
    return SpaceHistory(t_s=ts, position_m=np.stack([ys[0:3], ys[4:7]]), sight_rad=sight,
                        psi_rad=psi, overload_g=n_g)


def fly_leg(u: SpaceUav, t_end_s, *, target_m=None, samples=2000):
    """Fly one UAV alone from its start to ``t_end_s``: (position, velocity, path length,
    peak overload) at the end. (The law of each UAV depends on its own entry alone.) Any
    dimension: 2 in the plane, 3 in space."""
    from scipy.integrate import solve_ivp  # only when flying (0.6 s of import)

    k = len(u.position_m)

    def rhs(t, y):
        v, th_dot, _ = velocity(u, t, y[0:k], y[k])
        return [*v, th_dot, float(np.linalg.norm(v))]

    y0 = np.r_[u.position_m, u.theta0_rad, 0.0]
    if t_end_s <= 0.0:
        return np.asarray(u.position_m, float), velocity(u, 0.0, y0[0:k], y0[k])[0], 0.0, 0.0
    scale = float(np.linalg.norm(u.aim_point_m - u.position_m)) if u.gains is not None else 1.0
    stops = sorted({0.0, t_end_s, *([min(u.t_reach_s, t_end_s)] if u.gains else [])})
    y, peak = y0, 0.0
    for t_a, t_b in zip(stops[:-1], stops[1:], strict=True):
        if t_b <= t_a:
            continue
        sol = solve_ivp(rhs, (t_a, t_b), y, method="DOP853", rtol=RTOL,
                        atol=[1e-13 * scale] * k + [1e-13, 1e-13 * scale], dense_output=True)
        if u.gains is not None and t_a < u.t_reach_s:
            ts = np.unique(np.r_[np.linspace(t_a, t_b, samples + 1), sol.t])
            ys = sol.sol(ts)
            peak = max(peak, float(np.max(law_many(u, ts, ys[0:k], ys[k])[2])))
        y = sol.y[:, -1]
    return y[0:k], velocity(u, t_end_s + (1e-9 if t_end_s >= u.t_reach_s else 0.0), y[0:k],
                            y[k])[0], float(y[k + 1]), peak
