"""Forward validation: both UAVs flown in the world frame as docs/law.md says.

This is independent of the NLP: scipy's ``solve_ivp`` (DOP853, tight tolerances) integrates
the world positions, the sight angles follow from the geometry
(:mod:`designer.flight.kinematics`), and the closest approach is located with events on the
range rate and, after the last t_reach, in closed form for the two straight lines.
"""

from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from designer.flight.kinematics import overload, velocity

#: Tangency band of docs/results.md.
BAND = (-0.001, 0.005)
RTOL, ATOL = 1e-10, 1e-6
#: Most evenly spaced samples a flown segment gets (20 per second up to this).
MAX_SAMPLES = 20000


@dataclass(kw_only=True)
class Validation:
    """Outcome of flying a design (docs/results.md, ``validation``)."""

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

    @classmethod
    def failed(cls, message, required_separation_m):
        """A flight that could not be made: every number NaN, nothing passed."""
        nan = float("nan")
        return cls(success=False, message=message, min_separation_m=nan,
                   required_separation_m=float(required_separation_m), tangency_error=nan,
                   time_of_closest_approach_s=nan, peak_overload_g=[nan, nan],
                   speed_range_mps=[[nan, nan], [nan, nan]], passed=False, overload_ok=False,
                   tangency_ok=False)


def _rhs(uavs):
    def f(t, y):
        out = np.empty(6)
        for i, u in enumerate(uavs):
            v, theta_dot, _ = velocity(u, t, y[3 * i : 3 * i + 2], y[3 * i + 2])
            out[3 * i : 3 * i + 2] = v
            out[3 * i + 2] = theta_dot
        return out

    return f


class _Pass:
    """What the flight has measured so far: closest approach, peaks, speed ranges."""

    def __init__(self, y0):
        self.best = (float(np.hypot(*(y0[0:2] - y0[3:5]))), 0.0)
        self.peaks = [0.0, 0.0]
        self.speeds = [[np.inf, -np.inf], [np.inf, -np.inf]]

    def separation(self, s, t):
        if s < self.best[0]:
            self.best = (float(s), float(t))

    def speed(self, i, sp):
        self.speeds[i] = [min(self.speeds[i][0], float(np.min(sp))),
                          max(self.speeds[i][1], float(np.max(sp)))]


def _segment(uavs, f, sep_rate, span, y, meter, samples_per_s):
    """Fly [t_a, t_b] from y; measure into ``meter``; return the end state or an error."""
    t_a, t_b = span
    try:
        sol = solve_ivp(f, (t_a, t_b), y, method="DOP853", rtol=RTOL, atol=ATOL,
                        events=sep_rate, dense_output=True)
    except (ValueError, FloatingPointError, OverflowError) as exc:
        return None, f"the forward simulation failed: {exc}"
    if sol.status < 0:
        return None, f"the forward simulation failed: {sol.message}"
    # samples for the peak overload and the speed range, besides the integrator's own
    # steps (which crowd where the law turns fast); capped for very slow encounters
    n_s = min(max(int((t_b - t_a) * samples_per_s), 8), MAX_SAMPLES)
    ts = np.unique(np.r_[np.linspace(t_a, t_b, n_s + 1), sol.t])
    ys = sol.sol(ts)
    for te, ye in zip(sol.t_events[0], sol.y_events[0], strict=True):
        meter.separation(np.hypot(*(ye[0:2] - ye[3:5])), te)
    meter.separation(np.hypot(*(sol.y[0:2, -1] - sol.y[3:5, -1])), t_b)
    for i, u in enumerate(uavs):
        y_i = ys[3 * i : 3 * i + 3]
        meter.peaks[i] = max(meter.peaks[i], float(np.max(overload(u, ts, y_i[:2], y_i[2]))))
        vv = velocity(u, ts, y_i[:2], y_i[2])[0]
        meter.speed(i, np.hypot(vv[0], vv[1]))
    return sol.y[:, -1], None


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
        if not np.all(np.isfinite(u.numbers())) or u.t_reach_s < 0:
            # solve_ivp would step forever on NaN: refuse to fly what cannot be flown
            return Validation.failed(f"the forward simulation cannot fly UAV {name}: its design "
                                     f"has numbers that are not finite (or a negative t_reach)",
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
    meter = _Pass(y)
    for span in zip(stops[:-1], stops[1:], strict=True):
        y, error = _segment(uavs, f, sep_rate, span, y, meter, samples_per_s)
        if error is not None:
            return Validation.failed(error, required_separation_m)
    # after the last t_reach both fly straight: closest approach in closed form
    d = y[0:2] - y[3:5]
    v_end = f(t_end + 1.0, y)
    w = v_end[0:2] - v_end[3:5]
    t_star = max(0.0, -(d @ w) / max(w @ w, 1e-300))
    meter.separation(np.hypot(*(d + w * t_star)), t_end + t_star)
    for i in range(2):
        meter.speed(i, np.hypot(*v_end[3 * i : 3 * i + 2]))
    return _verdict(uavs, meter, float(required_separation_m))


def _verdict(uavs, meter, required):
    min_sep, t_min = meter.best
    err = min_sep / required - 1.0
    tangency_ok = BAND[0] <= err <= BAND[1]
    overload_ok = all(p <= u.max_overload_g for p, u in zip(meter.peaks, uavs, strict=True))
    passed = tangency_ok and overload_ok
    if passed:
        msg = "tangent pass within the band, overloads within limits"
    else:
        parts = []
        if not tangency_ok:
            parts.append(f"min separation {min_sep:.1f} m is {100 * err:+.2f}% of the required "
                         f"{required:.1f} m (band {100 * BAND[0]:+.1f}% .. "
                         f"{100 * BAND[1]:+.1f}%)")
        for p, u, name in zip(meter.peaks, uavs, "AB", strict=True):
            if p > u.max_overload_g:
                parts.append(f"UAV {name} flies {p:.3f} g, above its limit {u.max_overload_g:g} g")
        msg = "; ".join(parts)
    return Validation(success=True, message=msg, min_separation_m=min_sep,
                      required_separation_m=required, tangency_error=float(err),
                      time_of_closest_approach_s=t_min,
                      peak_overload_g=[float(p) for p in meter.peaks],
                      speed_range_mps=meter.speeds, passed=passed, overload_ok=overload_ok,
                      tangency_ok=tangency_ok)
