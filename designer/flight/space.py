"""A 3D pair flown as docs/space.md writes the law: each UAV in its own manoeuvre plane.

For UAV i with plane basis (e1, e2), aim point P(tau) = P0 + W*tau and d = P - x::

    theta = atan2(d.e2, d.e1)     (a state, so it stays continuous)
    psi   = N*theta + c + b0*exp(-b1*tau)
    v     = W + V*(cos psi e1 + sin psi e2)        for tau <= t_reach, held afterwards

The overload is n = V |dpsi/dtau| / g0. Two flights (``fly(..., method=...)``):

- ``"rk4"`` (the default): the planar flight of each UAV in its own plane. With E = [e1 e2]
  (orthonormal) and q = E^T (x - x0 - W tau), dq/dtau = V (cos psi, sin psi) and the
  in-plane part of d is E^T (P0 - x0) - q: the law of :mod:`designer.flight.rk4` with frame
  velocity 0 and aim point E^T (P0 - x0), exactly (a component of P0 - x0 along the plane's
  normal is constant in the frame moving with W and never enters theta). So each UAV's
  track is x0 + W tau + E q(tau), q flown by the fixed-step RK4 of the planar validation
  (held straight after t_reach), and the pass is measured on the two 3D tracks as
  :mod:`designer.flight.validate` measures a planar one: steps multiplied from 64 until two
  flights agree to :data:`~designer.flight.validate.TARGET_ACCURACY` of r_A + r_B and the
  peaks to :data:`~designer.flight.validate.PEAK_ACCURACY` (Richardson), the closest
  approach on each step's cubic Hermite interpolant and in closed form after the last
  t_reach, a pass claimed only when the tangency error is known to
  :data:`~designer.flight.validate.MAX_UNCERTAINTY`.
- ``"precise"``: both UAVs integrated together with scipy's DOP853 in 3D (rtol 1e-12, atol
  1e-13 of the range), the closest approach located by events on the range rate and, after
  the last t_reach, in closed form; for the tests and ``validate="precise"``.

One UAV alone (:func:`fly_leg`: the state at the switch to phase 2, and a phase-2 leg, whose
law is this one with frame velocity 0 and the target as a fixed aim point) is flown the same
two ways: by default its plane coordinates by RK4 with the path length as a fourth state
(:func:`_leg_rk4`), else by DOP853 in its own dimension.
"""

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from designer.flight import passes, rk4
from designer.flight.kinematics import FlownUav
from designer.flight.validate import (
    BAND,
    SCREEN_STEPS,
    SUBSTEPS,
    PassFlight,
    Validation,
    _peak,
    fly_rk4,
    fused_flown,
    guarded,
    law_then_held,
    pass_rk4,
)
from designer.flight.validate import _verdict as _verdict_rk4
from models.law import (
    G0,
    OffsetGains,
    OffsetLaw,
    closest_approach_time,
    overload_g,
    tangency_error,
)

RTOL = 1e-12
SAMPLES = 4000
METHODS = ("rk4", "precise")
#: The RK4 flight needs an orthonormal plane basis (|E^T E - I| at most this); a basis that
#: is not (none the designer writes) is flown by the precise flight, exact for any basis.
ORTHONORMAL_TOL = 1e-12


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

    def law(self, *, columns=False):
        """The UAV's law (:class:`models.law.OffsetLaw` of its plane basis, world vectors;
        with ``columns`` the vectors as (dim, 1) columns, for arrays of states)."""
        return self._laws[columns]

    @cached_property
    def _laws(self):  # built once a UAV: the flights ask for it at every evaluation
        return {False: self._law(False), True: self._law(True)}

    def _law(self, columns):
        def vec(x):
            x = np.asarray(x, dtype=float)
            return x[:, None] if columns else x

        e1, e2 = self.plane_basis
        return OffsetLaw(gains=OffsetGains.of(self.gains), speed=self.relative_speed_mps,
                         frame_velocity=vec(self.frame_velocity_mps),
                         aim_point=vec(self.aim_point_m), t_reach=self.t_reach_s,
                         basis=(vec(e1), vec(e2)))

    def numbers(self):
        parts = [self.position_m, self.initial_velocity_mps]
        if self.gains is not None:
            parts += [self.aim_point_m, self.frame_velocity_mps,
                      OffsetGains.of(self.gains).values(),
                      np.ravel(self.plane_basis),
                      (self.relative_speed_mps, self.theta0_rad, self.t_reach_s)]
        return np.concatenate([np.ravel(np.asarray(p, dtype=float)) for p in parts])


def velocity(u: SpaceUav, tau, x, theta):
    """(v, theta_dot, psi_dot) of UAV u at time tau (scalars; x of shape (3,))."""
    if u.gains is None:
        return u.initial_velocity_mps, 0.0, 0.0
    law = u.law()
    v, theta_dot = law.rates_in_space(min(tau, u.t_reach_s), x, theta)
    if tau > u.t_reach_s:
        return v, 0.0, 0.0
    return v, theta_dot, law.heading_rate(theta_dot, tau)


def law_many(u: SpaceUav, t, x, theta):
    """Velocities (dim, k), theta rates (k,) and overloads (k,) of UAV u (with gains) at
    times t (k,), positions x (dim, k) and sight angles theta (k,), vectorised: the law in
    general (docs/fleets.md), in any dimension."""
    law = u.law(columns=True)
    v, theta_dot = law.rates_in_space(np.minimum(t, u.t_reach_s), x, theta)
    flying = t <= u.t_reach_s
    theta_dot = np.where(flying, theta_dot, 0.0)
    return v, theta_dot, np.where(flying, law.overload_g(theta_dot, t), 0.0)


def _rhs(uavs):
    def f(t, y):
        out = np.empty(8)
        for i, u in enumerate(uavs):
            v, th_dot, _ = velocity(u, t, y[4 * i : 4 * i + 3], y[4 * i + 3])
            out[4 * i : 4 * i + 3] = v
            out[4 * i + 3] = th_dot
        return out

    return f


def fly(uavs, required_separation_m, *, method="rk4", rtol=RTOL, samples=SAMPLES):
    """Fly both UAVs of a 3D pair and measure the pass.

    Parameters
    ----------
    uavs : sequence of two SpaceUav
    required_separation_m : float
        r_A + r_B.
    method : {"rk4", "precise"}
        Each UAV's plane flown by the adaptive fixed-step RK4 of the planar validation (the
        default), or both integrated in 3D by scipy's DOP853 at tight tolerances (module
        docstring).
    rtol, samples : float, int
        The precise flight's relative tolerance and its evenly spaced samples a segment for
        the peaks and speeds (the tests tighten them).

    Returns
    -------
    Validation
        As the planar validation's (:class:`designer.flight.validate.Validation`); the RK4
        flight's carries ``tangency_uncertainty`` and ``steps``.
    """
    if method not in METHODS:
        raise ValueError(f"`method` must be one of {METHODS}, got {method!r}")
    for name, u in zip("AB", uavs, strict=True):
        if not np.all(np.isfinite(u.numbers())) or u.t_reach_s < 0:
            return Validation.failed(f"the forward simulation cannot fly UAV {name}: its design "
                                     "has numbers that are not finite", required_separation_m)
    if method == "precise" or not all(_orthonormal(u) for u in uavs):
        return _fly_precise(uavs, required_separation_m, rtol, samples)
    sc = Scale(uavs)
    required = float(required_separation_m)
    r_s = required / sc.length
    flown, unc, failed = guarded(lambda: fly_rk4(sc, r_s, flight=SPACE),
                                 required)
    if failed is not None:
        return failed
    peaks = [p * sc.overload for p in flown.peaks]
    speeds = [[a * sc.speed, b * sc.speed] for a, b in flown.speeds]
    return _verdict_rk4(uavs, flown.separation * sc.length, flown.time * sc.time, peaks,
                        speeds, required, unc, flown.steps, sc.length)


def screen(uavs, required_separation_m):
    """The tangency error of one RK4 flight of :data:`~designer.flight.validate.SCREEN_STEPS`
    steps a segment, unverified (no second flight, no error estimate), as the planar
    :func:`designer.flight.validate.screen`: what the re-aiming needs of a round whose pass
    is far outside its window (it only steps the correction); None when it cannot be flown
    so. A validation is never made of it: :func:`fly` is."""
    if any(not np.all(np.isfinite(u.numbers())) or u.t_reach_s < 0 or not _orthonormal(u)
           for u in uavs):
        return None
    sc = Scale(uavs)
    try:
        with np.errstate(divide="raise", over="raise", invalid="raise", under="ignore"):
            flown = pass_rk4(sc, SCREEN_STEPS, inner=False, flight=SPACE)
    except (ValueError, FloatingPointError, OverflowError, ZeroDivisionError, RuntimeError):
        return None
    err = flown.separation * sc.length / float(required_separation_m) - 1.0
    return float(err) if np.isfinite(err) else None


def _orthonormal(u: SpaceUav):
    if u.gains is None:
        return True
    E = np.column_stack([np.asarray(e, dtype=float) for e in u.plane_basis])
    return (E.shape == (len(u.position_m), 2)
            and bool(np.max(np.abs(E.T @ E - np.eye(2))) <= ORTHONORMAL_TOL))


# ------------------------------------------------------------------------------- rk4
@dataclass(frozen=True)
class _Plane:
    """One UAV in scaled variables: its start X0 and velocity (3,) in the pair's frame, and
    that frame's velocity (``world``: a scaled velocity plus it is the world velocity); with
    gains, the frame velocity W (3,) in the pair's frame, the basis E (3, 2) and the planar
    UAV (:class:`~designer.flight.kinematics.FlownUav`) flown in its plane coordinates q."""

    start: np.ndarray
    velocity: np.ndarray
    world: np.ndarray
    frame: np.ndarray | None = None
    basis: np.ndarray | None = None
    planar: FlownUav | None = None

    @property
    def gains(self):
        return None if self.planar is None else self.planar.gains

    @property
    def t_reach_s(self):
        return 0.0 if self.planar is None else self.planar.t_reach_s


class Scale:
    """Scaled variables of a 3D pair, as the planar validation's
    (:class:`designer.flight.validate.Scale`): lengths by the range from the pair's midpoint,
    times by range / (the largest relative speed), velocities in the frame of the pair's mean
    initial velocity."""

    def __init__(self, uavs):
        p = [np.asarray(u.position_m, dtype=float) for u in uavs]
        v = [np.asarray(u.initial_velocity_mps, dtype=float) for u in uavs]
        self.origin = (p[0] + p[1]) / 2.0
        self.frame = (v[0] + v[1]) / 2.0
        self.length = float(np.linalg.norm(p[1] - p[0])) or 1.0
        speed = max([float(np.linalg.norm(v[1] - v[0]))]
                    + [u.relative_speed_mps for u in uavs if u.gains is not None])
        self.time = self.length / speed if speed > 0.0 else 1.0
        self.speed = self.length / self.time  # a scaled velocity of 1, in m/s
        self.uavs = [self._plane(u, p_i, v_i) for u, p_i, v_i in zip(uavs, p, v, strict=True)]

    def _plane(self, u, p_i, v_i):
        start = (p_i - self.origin) / self.length
        vel = (v_i - self.frame) / self.speed
        world = self.frame / self.speed
        if u.gains is None:
            return _Plane(start=start, velocity=vel, world=world)
        E = np.column_stack([np.asarray(e, dtype=float) for e in u.plane_basis])
        W = np.asarray(u.frame_velocity_mps, dtype=float)
        # the planar UAV in its plane coordinates q = E^T (x - x0 - W tau): it starts at 0,
        # its frame is at rest, its aim point is E^T (P0 - x0)
        planar = FlownUav(position_m=np.zeros(2), initial_velocity_mps=E.T @ (v_i - W),
                          max_overload_g=u.max_overload_g,
                          gains=OffsetGains.of(u.gains).values(),
                          aim_point_m=E.T @ (np.asarray(u.aim_point_m, dtype=float) - p_i),
                          frame_velocity_mps=np.zeros(2),
                          relative_speed_mps=u.relative_speed_mps, theta0_rad=u.theta0_rad,
                          t_reach_s=u.t_reach_s)
        return _Plane(start=start, velocity=vel, world=world, frame=(W - self.frame) / self.speed,
                      basis=E,
                      planar=planar.scaled(np.zeros(2), np.zeros(2), self.length, self.time))

    @property
    def overload(self):
        """Overload (g) per scaled unit of V * |dpsi/dt|."""
        return self.length / (self.time**2 * G0)


def track(sc, i, grids, ts, inner=True):
    """UAV i (a :class:`_Plane`) on the nodes ts: scaled 3D positions and velocities (3, k);
    and on the nodes and the interior points of each step (``inner``; else on the nodes
    alone): times, overloads (scaled V |dpsi/dt|) and world speeds (scaled; None without
    ``inner`` for a UAV under the law); and the overloads at the nodes.
    (:func:`designer.flight.validate.track`, mapped to 3D: x0 + W t + E q.)"""
    u = sc.uavs[i]
    if u.gains is None:
        pos = u.start[:, None] + u.velocity[:, None] * ts
        vel = np.repeat(u.velocity[:, None], ts.size, axis=1)
        sp = float(np.linalg.norm(u.velocity + u.world))
        return pos, vel, ts, np.zeros(ts.size), np.full(ts.size, sp), np.zeros(0)
    pl = u.planar
    prm = pl.law_params()
    state = np.array([0.0, 0.0, pl.theta0_rad])
    _, t_all, rates, q, q_dot = law_then_held(prm, state, grids, ts, pl.t_reach_s,
                                              inner=inner)
    W = u.frame[:, None]
    e0, e1 = u.basis[:, 0:1], u.basis[:, 1:2]
    # E q written out (e0 q0 + e1 q1) and the speed as sqrt of its squares: the operations
    # of the pass in one call (designer.flight.passes), so that both give the same bits
    # (a matrix product and np.linalg.norm may round otherwise)
    pos = u.start[:, None] + W * ts + (e0 * q[0] + e1 * q[1])
    vel = W + (e0 * q_dot[0] + e1 * q_dot[1])
    n_s = pl.relative_speed_mps * np.abs(pl.law().heading_rate(rates[2], t_all))
    if not inner:  # the nodes alone: what a coarser flight is compared on (no speeds)
        return pos, vel, t_all, n_s, None, n_s
    w = (W + u.world[:, None]) + (e0 * rates[0] + e1 * rates[1])
    speed = np.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
    return pos, vel, t_all, n_s, speed, n_s[::len(SUBSTEPS) + 1]


def _pass_fused(sc, n, inner):
    """The pass of both UAVs in one call (:func:`designer.flight.passes.fly_pass_space`:
    the flight of :func:`track` and the measures of the planar pass, each UAV in its own
    plane), or None (the two tracks then) when a UAV flies straight or has no t_reach, or
    when the range rate turns from - to + in more than one step."""
    if not all(p.planar is not None and p.planar.t_reach_s > 0.0 for p in sc.uavs):
        return None
    out, nodes = passes.fly_pass_space(sc.uavs, n, inner=inner)
    return fused_flown(out, nodes, [p.planar.t_reach_s for p in sc.uavs], n, inner)



# --------------------------------------------------------------------------- precise
#: A 3D pair's pass: :func:`track` each UAV in 3D, :func:`_pass_fused` both in one call.
SPACE = PassFlight(track=track, in_one_call=_pass_fused)


def _fly_precise(uavs, required_separation_m, rtol=RTOL, samples=SAMPLES):
    """Both UAVs in 3D by DOP853 (rtol 1e-12 unless told), events on the range rate."""
    from scipy.integrate import solve_ivp  # only when flying (0.6 s of import)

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
        sol = solve_ivp(f, (t_a, t_b), y, method="DOP853", rtol=rtol, atol=atol,
                        events=sep_rate, dense_output=True)
        if sol.status < 0:
            return Validation.failed(f"the forward simulation failed: {sol.message}",
                                     required_separation_m)
        for te, ye in zip(sol.t_events[0], sol.y_events[0], strict=True):
            s = float(np.linalg.norm(ye[0:3] - ye[4:7]))
            best = min(best, (s, float(te)))
        ts = np.unique(np.r_[np.linspace(t_a, t_b, samples + 1), sol.t])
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
    t_star = closest_approach_time(d, w)
    best = min(best, (float(np.linalg.norm(d + w * t_star)), t_end + t_star))
    for i in range(2):
        sp = float(np.linalg.norm(v_end[4 * i : 4 * i + 3]))
        speeds[i] = [min(speeds[i][0], sp), max(speeds[i][1], sp)]
    return _verdict(uavs, best, peaks, speeds, float(required_separation_m))


def _verdict(uavs, best, peaks, speeds, required):
    min_sep, t_min = best
    err = tangency_error(min_sep, required)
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
        law = u.law()
        for k, t in enumerate(ts):
            if t > u.t_reach_s:
                continue
            th = ys[4 * i + 3, k]
            _, _, psi_dot = velocity(u, t, ys[4 * i : 4 * i + 3, k], th)
            sight[i, k], psi[i, k] = th, law.heading(th, t)
            n_g[i, k] = overload_g(u.relative_speed_mps, psi_dot)
    return SpaceHistory(t_s=ts, position_m=np.stack([ys[0:3], ys[4:7]]), sight_rad=sight,
                        psi_rad=psi, overload_g=n_g)


def fly_leg(u: SpaceUav, t_end_s, *, target_m=None, method="rk4", rtol=RTOL, samples=2000,
            peak=True):
    """Fly one UAV alone from its start to ``t_end_s``: (position, velocity, path length,
    peak overload) at the end. (The law of each UAV depends on its own entry alone.) Any
    dimension: 2 in the plane, 3 in space.

    ``method``: ``"rk4"`` (the default) flies the UAV's plane coordinates by the planar RK4
    (:func:`_leg_rk4`: the law to min(t_end_s, t_reach), the held velocity in closed form);
    ``"precise"`` integrates it in its own dimension by DOP853 (``rtol``, and ``samples``
    evenly spaced samples a segment for the peak; the tests tighten them), which also flies
    what the RK4 cannot (a basis that is not orthonormal, a flight that fails). ``peak``
    False: the RK4 flight skips the peak (0.0; the start of phase 2 needs none).
    ``target_m`` is not used (the aim point is the UAV's own).
    """
    if method not in METHODS:
        raise ValueError(f"`method` must be one of {METHODS}, got {method!r}")
    if method == "rk4" and _orthonormal(u) and np.all(np.isfinite(u.numbers())):
        try:
            with np.errstate(divide="raise", over="raise", invalid="raise", under="ignore"):
                out = _leg_rk4(u, float(t_end_s), peak)
        except (ValueError, FloatingPointError, OverflowError, ZeroDivisionError, RuntimeError):
            out = None
        if out is not None:
            return out
    return leg_precise(u, t_end_s, rtol, samples)


#: The RK4 leg doubles its steps (64, then 256, then by 2 or 4 as the error predicts, to at
#: most LEG_MOST) until two flights' ends agree to this, in scaled units: fractions of the
#: distance to the aim point in position and path length, radians in the bearing (what the
#: planar state at the switch, designer.flight.tracks.SWITCH_ACCURACY, and the planar
#: phase 2, designer.flight.phase2.RK4_ACCURACY, ask); and the overloads at the coarser
#: flight's nodes to LEG_PEAK_ACCURACY of the peak (when the peak is wanted).
LEG_ACCURACY = 1e-11
LEG_PEAK_ACCURACY = 1e-8
LEG_FIRST, LEG_MOST = 64, 2**14


@dataclass(frozen=True)
class PlaneFrame:
    """A 3D (or planar) UAV's law as the planar law of :mod:`designer.flight.rk4` in scaled
    plane coordinates (:func:`_leg_rk4`): with E = [e1 e2], the frame velocity W = E w + W_n,
    the UAV at x = x0 + W_n tau + E q L, q the planar state flown from (0, 0, theta0) with
    the scaled parameters ``prm`` (rk4.PARAMS, then |W_n| / V), times in units of T_u = L / V
    and velocities of V."""

    p0: np.ndarray
    E: np.ndarray
    W_n: np.ndarray
    L: float
    V: float
    T_u: float
    prm: np.ndarray

    def world(self, t_s, q, q_dot):
        """World positions and velocities (dim, k) at times ``t_s`` (s) of the scaled plane
        states ``q`` and their rates ``q_dot`` (2, k)."""
        t_s = np.asarray(t_s, dtype=float)
        pos = self.p0[:, None] + self.W_n[:, None] * t_s + self.E @ (np.asarray(q) * self.L)
        vel = self.W_n[:, None] + self.E @ (np.asarray(q_dot) * self.V)
        return pos, vel


def plane_frame(u: SpaceUav):
    """The :class:`PlaneFrame` of a UAV under its law, or None where it has none (no
    distance to its aim point in the plane, or no relative speed)."""
    p0 = np.asarray(u.position_m, dtype=float)
    E = np.column_stack([np.asarray(e, dtype=float) for e in u.plane_basis])
    W = np.asarray(u.frame_velocity_mps, dtype=float)
    w = E.T @ W
    W_n = W - E @ w
    aim = E.T @ (np.asarray(u.aim_point_m, dtype=float) - p0)
    L = float(np.hypot(*aim))
    V = float(u.relative_speed_mps)
    if not (L > 0.0 and V > 0.0):
        return None
    T_u = L / V
    prm = np.array([*OffsetGains.of(u.gains).in_time(T_u).values(), 1.0, *(w / V), *(aim / L),
                    float(np.linalg.norm(W_n)) / V])
    return PlaneFrame(p0=p0, E=E, W_n=W_n, L=L, V=V, T_u=T_u, prm=prm)


def _leg_rk4(u: SpaceUav, t_end_s, want_peak=True):
    """One UAV by the planar RK4 in its plane (module docstring, ``"rk4"``), with the path
    length as a fourth state; None when it cannot be flown so (then DOP853 flies it).

    With E = [e1 e2], the frame velocity W = E w + W_n (w = E^T W in the plane, W_n along
    its normal) and q = E^T (x - x0 - W_n tau): q is the planar law with frame velocity w
    and aim point E^T (P0 - x0) (moving with w), x = x0 + W_n tau + E q, and the world speed
    is sqrt(|dq/dtau|^2 + |W_n|^2), the rate of the path state. Scaled by L = |E^T (P0 - x0)|
    and L / V.
    """
    p0 = np.asarray(u.position_m, dtype=float)
    v0 = np.asarray(u.initial_velocity_mps, dtype=float)
    if u.gains is None:
        return p0 + v0 * max(t_end_s, 0.0), v0.copy(), float(np.linalg.norm(v0)) * max(
            t_end_s, 0.0), 0.0
    if t_end_s <= 0.0:
        return p0.copy(), velocity(u, 0.0, p0, u.theta0_rad)[0], 0.0, 0.0
    fr = plane_frame(u)
    if fr is None:
        return None
    E, W_n, L, V, T_u, prm = fr.E, fr.W_n, fr.L, fr.V, fr.T_u, fr.prm
    t_law = min(t_end_s, u.t_reach_s) / T_u
    end, peak = np.array([0.0, 0.0, float(u.theta0_rad), 0.0]), 0.0
    if t_law > 0.0:
        flown = _leg_law(prm, end, t_law, want_peak)
        if flown is None:  # not converged: the caller flies it by DOP853
            return None
        end, peak = flown[0], overload_g(V, 1.0 / T_u) * flown[1]
    vx, vy, _ = rk4.law_rates(t_law, end[0], end[1], end[2], prm)
    v = W_n + E @ (np.array([vx, vy]) * V)
    held = t_end_s - t_law * T_u
    pos = p0 + W_n * (t_law * T_u) + E @ (end[:2] * L) + v * held
    return pos, v, float(end[3] * L + np.linalg.norm(v) * held), float(peak)


def _leg_law(prm, y0, t_law, want_peak):
    """The planar RK4 law of the scaled parameters ``prm`` (with w_n) from ``y0`` (x, y,
    theta, path) to ``t_law``, its steps refined until :data:`LEG_ACCURACY` (and the peak's
    :data:`LEG_PEAK_ACCURACY` with ``want_peak``): (the state at t_law, the peak of
    |dpsi/dt| on the nodes and inside the steps, 0.0 without ``want_peak``), or None when
    :data:`LEG_MOST` steps do not converge."""
    law = OffsetLaw.from_params(prm)
    n, q, prev = LEG_FIRST, 4, None
    while True:
        ts = rk4.cosine_grid(0.0, t_law, n)
        st = rk4.fly_law(prm, y0, ts)
        end = st[:, -1]
        rates = nodes = None
        if want_peak:
            rates = np.array(rk4.law_rates(ts, st[0], st[1], st[2], prm))
            nodes = np.abs(law.heading_rate(rates[2], ts))
        if prev is not None:
            err = rk4.richardson(float(np.max(np.abs(end - prev[0]))), q)
            err_pk = 0.0
            if want_peak:
                err_pk = rk4.richardson(float(np.max(np.abs(nodes[::q] - prev[1]))), q) / max(
                    float(np.max(nodes)), 1e-300)
            if err <= LEG_ACCURACY and err_pk <= LEG_PEAK_ACCURACY:
                break
            if n >= LEG_MOST:
                return None
            q = max(rk4.steps_factor(err, LEG_ACCURACY),
                    rk4.steps_factor(err_pk, LEG_PEAK_ACCURACY))
            q = min(q, LEG_MOST // n)
        prev, n = (end, nodes), q * n
    if not want_peak:
        return end, 0.0
    # on the nodes and inside each step (its cubic Hermite interpolant)
    t_all, s_all = rk4.with_substeps(ts, st[:3], rates, SUBSTEPS)
    _, _, th_all = rk4.law_rates(t_all, s_all[0], s_all[1], s_all[2], prm)
    n_all = np.abs(law.heading_rate(th_all, t_all))
    return end, max(_peak(t_all, n_all), float(np.max(nodes)))


def leg_precise(u: SpaceUav, t_end_s, rtol=RTOL, samples=2000):
    """:func:`fly_leg` by DOP853 (rtol 1e-12 unless told) in the UAV's own dimension."""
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
        sol = solve_ivp(rhs, (t_a, t_b), y, method="DOP853", rtol=rtol,
                        atol=[1e-13 * scale] * k + [1e-13, 1e-13 * scale], dense_output=True)
        if u.gains is not None and t_a < u.t_reach_s:
            ts = np.unique(np.r_[np.linspace(t_a, t_b, samples + 1), sol.t])
            ys = sol.sol(ts)
            peak = max(peak, float(np.max(law_many(u, ts, ys[0:k], ys[k])[2])))
        y = sol.y[:, -1]
    return y[0:k], velocity(u, t_end_s + (1e-9 if t_end_s >= u.t_reach_s else 0.0), y[0:k],
                            y[k])[0], float(y[k + 1]), peak
