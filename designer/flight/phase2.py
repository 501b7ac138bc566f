"""Phase 2 flown: back to the target under the heading law (docs/law.md, phase 2).

From the switch, with tau' = t - switch_time_s, the UAV holds its speed s and steers its own
heading::

    chi(tau') = N*theta_T(tau') + c + b0*exp(-b1*tau'),   v = s*(cos chi, sin chi)

theta_T is the bearing to the target (a state, continuous). The law is flown until the range
falls to the terminal radius, then the velocity is held to the closest point to the target.

Two flights (``fly_phase2(..., method=...)``): ``"rk4"`` (the default) is the phase-1
machinery of :mod:`designer.flight.rk4` -- the heading law is the phase-1 law with a frame
velocity of zero and the target as the aim point -- in variables scaled by the distance at the
switch, on cosine-spaced steps to the designed t_reach (extended when the terminal radius is
further), the steps multiplied by 2 (or 4, when the last error says so) until two flights
agree to :data:`RK4_ACCURACY`; the terminal
radius (or the range minimum) is located by a secant on the last step (compiled:
:func:`designer.flight.rk4.event_function`). The rates at the nodes and inside the steps (the
peak's) are the flight's own (:func:`designer.flight.rk4.fly_track`); a design, which keeps
no track, flies each leg in one compiled call (:func:`designer.flight.rk4.leg_function`: the
flight, its end and its peak, the same numbers). ``"precise"`` is
scipy's DOP853 with events (what the tests compare it with); it is also the fall-back of
a flight the RK4 cannot finish (no terminal radius within its extensions).
"""

import math
from dataclasses import dataclass

import numpy as np

from designer.flight import rk4
from designer.flight.tracks import SAMPLES_PER_S, Track
from designer.flight.validate import ATOL, RTOL, SUBSTEPS, _peak, peak_of_three
from models.law import G0, OffsetGains, OffsetLaw

#: Phase 2 is flown for at most this multiple of the straight time R/s from the switch.
TIME_FACTOR = 4.0
#: The RK4 flight doubles its steps (from RK4_FIRST) until two flights agree to this, in
#: scaled units (fractions of the distance at the switch, and of the time to fly it), on the
#: arrival time, the arrival position and the terminal radius times the final heading (the
#: miss at the target is r_T times the heading error); the finer flight is kept.
RK4_ACCURACY = 1e-11
RK4_FIRST, RK4_MOST = 64, 2**13
METHODS = ("rk4", "precise")
#: Iterations of the secant that locates phase 2's end when the compiled event
#: (rk4.EVENT_ITERATIONS) has not finished: it stops where the bracket is closed, as a loop
#: would (rk4.event_function).
SECANT_MOST = 60


@dataclass(kw_only=True)
class Phase2Flight:
    """Phase 2 flown from the switch (times are mission times, from t0)."""

    track: Track | None  # None when not wanted (fly_phase2(track=False))
    arrival_time_s: float  # the law ends: the range is down to the terminal radius
    closest_time_s: float  # the closest point to the target (of the held straight line)
    miss_at_target_m: float
    peak_overload_g: float
    terminal_radius_m: float
    message: str
    path_length_m: float  # flown since t0, at the closest point (the track's last path_m)


class _HeadingLaw:
    """The phase-2 law of one UAV (:class:`models.law.OffsetLaw` of its own heading: no
    frame velocity, the speed s, the target as the aim point): rates of (x, y, theta_T,
    path) and the events."""

    def __init__(self, gains, speed_mps, target_m, r_T):
        self.gains = OffsetGains.of(gains)
        self.s = float(speed_mps)
        self.target = np.asarray(target_m, dtype=float)
        self.r_T = r_T
        self.law = OffsetLaw(gains=self.gains, speed=self.s, frame_velocity=(0.0, 0.0),
                             aim_point=tuple(self.target))

    def scaled(self, L, T_u):
        """The flat parameters (rk4.PARAMS) of the law with lengths in L from the target and
        times in T_u (speed 1: T_u = L / s)."""
        return np.array(OffsetLaw(gains=self.gains.in_time(T_u), speed=1.0,
                                  frame_velocity=(0.0, 0.0), aim_point=(0.0, 0.0)).params(),
                        dtype=float)

    def state_rates(self, tau, y):
        vx, vy, theta_dot = self.law.rates(tau, y[0], y[1], y[2])
        return np.array([vx, vy]), theta_dot, self.law.heading(y[2], tau)

    def rhs(self, tau, y):
        v, theta_dot, _ = self.state_rates(tau, y)
        return [v[0], v[1], theta_dot, self.s]

    def overload(self, tau, theta_dot):
        return self.law.overload_g(theta_dot, tau)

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
    from scipy.integrate import solve_ivp  # 0.6 s of import: not at the command's start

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


class _Rk4Leg:
    """One RK4 phase-2 flight of n steps (scaled): its nodes and how it ended. With
    ``inner`` (a flight that may be kept) also the rates at the :data:`SUBSTEPS` of every
    step, as the flight gives them (:func:`designer.flight.rk4.fly_track`): the peak's."""

    def __init__(self, prm, y0, r_T, T, n, t_max, *, inner=False):
        self.prm, self.r_T = prm, r_T
        k = len(SUBSTEPS) + 1 if inner else 1  # the nodes' stride in t_all and rates
        st, t_all, rates = rk4.fly_track(prm, y0, rk4.cosine_grid(0.0, T, n), inner=inner)
        self.kind = None
        for _ in range(64):  # the terminal radius further than the designed t_reach: extend
            ts, vx, vy = t_all[::k], rates[0, ::k], rates[1, ::k]
            # nodes after the first where the range is down to r_T, or is rising (d . v < 0)
            r = np.hypot(st[0], st[1])
            closing = -(st[0] * vx + st[1] * vy)
            hit = np.flatnonzero((r[1:] <= r_T) | (closing[1:] < 0.0))
            if hit.size:
                j = int(hit[0]) + 1
                self.kind = "terminal" if r[j] <= r_T else "closest"
                break
            if ts[-1] >= t_max:
                return
            t_a = ts[-1]
            t_b = min(t_a + max(2.0 * (r[-1] - r_T), 1e-3), t_max)
            s2, t2, r2 = rk4.fly_track(prm, st[:, -1], rk4.cosine_grid(t_a, t_b, 16),
                                       inner=inner)
            st = np.concatenate([st, s2[:, 1:]], axis=1)
            t_all = np.concatenate([t_all, t2[1:]])
            rates = np.concatenate([rates, r2[:, 1:]], axis=1)
        else:
            return
        # the event inside step j-1 -> j: the secant on one RK4 step from node j - 1
        t0 = float(ts[j - 1])
        done, h, y_end, end, inside = rk4.locate_event(t0, float(ts[j]), st[:, j - 1], prm,
                                                       r_T, self.kind == "terminal")
        if not done:  # not within the compiled iterations: the same secant, to the end
            _, h, y_end, end, inside = rk4.locate_event(t0, float(ts[j]), st[:, j - 1], prm,
                                                        r_T, self.kind == "terminal",
                                                        iterations=SECANT_MOST)
        self.t_end = float(t0 + h)
        self.y_end = np.asarray(y_end, dtype=float)
        self.ts = np.empty(j + 1)
        self.ts[:j] = ts[:j]
        self.ts[j] = self.t_end
        self.states = np.empty((3, j + 1))
        self.states[:, :j] = st[:, :j]
        self.states[:, j] = self.y_end
        self.rates = np.empty((3, j + 1))  # the rates at the nodes
        self.rates[:, :j] = rates[:, :k * (j - 1) + 1:k]
        self.rates[:, j] = end
        self.end_rates = self.rates[:, j]
        self.chi_end = float(np.arctan2(end[1], end[0]))
        if inner:  # every node and inner point to node j - 1, the last step's, its end
            m = k * (j - 1) + 1
            self.t_pk = np.empty(m + k)
            self.t_pk[:m] = t_all[:m]
            self.t_pk[m:m + k - 1] = [t0 + s * (self.t_end - t0) for s in SUBSTEPS]
            self.t_pk[-1] = self.t_end
            self.r_pk = np.empty((3, m + k))
            self.r_pk[:, :m] = rates[:, :m]
            self.r_pk[:, m:m + k - 1] = inside
            self.r_pk[:, -1] = end

    def peak_rate(self):
        """The largest |heading rate| (scaled) on the nodes and inside the steps."""
        law = OffsetLaw.from_params(self.prm)
        return _peak(self.t_pk, np.abs(law.heading_rate(self.r_pk[2], self.t_pk)))

    def gap(self, other):
        """How far two flights' arrivals are apart (scaled): time, position and r_T times
        the heading (its difference wrapped to [-pi, pi])."""
        d = self.chi_end - other.chi_end
        dchi = math.atan2(math.sin(d), math.cos(d))
        a, b = self.y_end, other.y_end
        return max(abs(self.t_end - other.t_end), abs(float(a[0] - b[0])),
                   abs(float(a[1] - b[1])), self.r_T * abs(dchi))


class _FusedLeg:
    """One RK4 phase-2 flight of n steps in one compiled call (rk4.fly_leg): the flight,
    its end and (with ``peak``) the largest |heading rate| with its neighbours, the numbers
    :class:`_Rk4Leg` computes, without its arrays (what a design needs). ``ok`` False when
    the call cannot stand for it (no event on the nodes, the secant not done, numbers not
    finite): then _Rk4Leg flies it."""

    def __init__(self, prm, y0, r_T, T, n, *, peak=False, out=None):
        self.prm, self.r_T = prm, r_T
        if out is None:
            out = rk4.fly_leg(prm, y0, T, n, r_T, peak=peak)
        found, kind, done, h, x, y, theta, vx, vy, theta_dot, t0, _ = out[:len(rk4.LEG_OUT)]
        self.ok = found == 1.0 and done == 1.0 and math.isfinite(sum(out))
        if not self.ok:
            return
        self.kind = "terminal" if kind == 1.0 else "closest"
        self.t_end = t0 + h
        self.y_end = np.array([x, y, theta])
        self.end_rates = np.array([vx, vy, theta_dot])
        self.chi_end = math.atan2(vy, vx)
        self._scan = out[len(rk4.LEG_OUT):] if peak else None

    def peak_rate(self):
        """The largest |heading rate| (scaled), refined as designer.flight.validate._peak
        refines it (by the parabola through its neighbours, when it has both)."""
        bt, bn, pt, pn, has_prev, nt, nn, has_next, _ = self._scan
        if has_prev == 1.0 and has_next == 1.0:
            return peak_of_three(pt, bt, nt, pn, bn, nn)
        return bn

    gap = _Rk4Leg.gap

    @classmethod
    def pair(cls, prm, y0, r_T, T):
        """The first two legs (rk4.LEG_PAIR steps; the second with its peak) in one call."""
        first, second = rk4.fly_leg_pair(prm, y0, T, r_T)
        return [cls(prm, y0, r_T, T, rk4.LEG_PAIR[0], out=first),
                cls(prm, y0, r_T, T, rk4.LEG_PAIR[1], peak=True, out=second)]


def _flies_fused(n):
    """Whether an n-step leg after the first two flies in one call (rk4.LEG_SIZES, what the
    compiled library holds)."""
    return n in rk4.LEG_SIZES


def _fly_rk4(law, y0, t_reach_s, t_max, samples_per_s):
    """The RK4 phase 2 (module docstring); None when it cannot finish (then DOP853 flies it).

    Returns (ts, states (4, k), velocities, chi, overloads, end kind, peak, end) in world
    units, times from the switch (``ts`` None with ``samples_per_s`` None: no track); end
    kind "terminal" or "closest"; end: (time, state (4,), velocity (2,), chi; chi None
    without a track) at the end of the law. One flight (:func:`_converged`) whatever the
    samples: a track is sampled from the kept flight's nodes, its numbers are the flight's.
    """
    L = max(float(np.hypot(*(law.target - y0[0:2]))), 1e-300)
    T_u = L / law.s
    prm = law.scaled(L, T_u)
    ys0 = np.array([(y0[0] - law.target[0]) / L, (y0[1] - law.target[1]) / L, y0[2]])
    r_T, tm = law.r_T / L, t_max / T_u
    T = min(t_reach_s / T_u if t_reach_s else (1.0 - r_T), tm)
    if not T > 0.0:
        return None
    leg, n = _converged(prm, ys0, r_T, T, tm)
    if leg is None:
        return None
    to_g = law.s / T_u / G0
    peak = to_g * leg.peak_rate()
    t_end, y_end = leg.t_end, leg.y_end
    end = (t_end * T_u, np.array([y_end[0] * L + law.target[0], y_end[1] * L + law.target[1],
                                  y_end[2], y0[3] + t_end * L]),
           leg.end_rates[:2] * law.s, None)
    if samples_per_s is None:  # no track: its last heading is not wanted
        return None, None, None, None, None, leg.kind, peak, end
    scaled = OffsetLaw.from_params(prm)
    end = (*end[:3], float(scaled.heading(y_end[2], t_end)))
    if not isinstance(leg, _Rk4Leg):  # the kept flight's nodes, for the samples
        leg = _Rk4Leg(prm, ys0, r_T, T, n, tm, inner=True)
    ts, ys, vx, vy, th_dot = _samples(leg, prm, T_u, samples_per_s)
    n_g = to_g * np.abs(scaled.heading_rate(th_dot, ts))
    peak = max(peak, float(np.max(n_g)))
    states = np.vstack([ys[0:2] * L + law.target[:, None], ys[2], y0[3] + ts * L])
    vel = np.vstack([vx, vy]) * law.s
    return ts * T_u, states, vel, scaled.heading(ys[2], ts), n_g, leg.kind, peak, end


def _converged(prm, ys0, r_T, T, tm):
    """The one phase-2 flight (scaled): legs of 64, 256, then 2 or 4 times more steps (to at
    most RK4_MOST) until two agree to RK4_ACCURACY; each leg in one compiled call where the
    library has it (the first two together), else :class:`_Rk4Leg`. (the kept leg, its
    steps), or (None, n) when it cannot finish."""
    n, q, prev = RK4_FIRST, 4, None
    first = _FusedLeg.pair(prm, ys0, r_T, T) if (n, 4 * n) == rk4.LEG_PAIR else []
    while True:  # the first flight is only compared: its inner rates are not wanted
        leg = None
        if first:
            leg = first.pop(0)
        elif _flies_fused(n):
            leg = _FusedLeg(prm, ys0, r_T, T, n, peak=prev is not None)
        if leg is not None and not leg.ok:
            leg = None
        if leg is None:
            leg = _Rk4Leg(prm, ys0, r_T, T, n, tm, inner=prev is not None)
        if leg.kind is None:
            return None, n
        if prev is not None and prev.kind == leg.kind:
            err = rk4.richardson(leg.gap(prev), q)
            if err <= RK4_ACCURACY:
                return leg, n
            q = rk4.steps_factor(err, RK4_ACCURACY)
        if n >= RK4_MOST:
            return None, n
        prev, n = leg, q * n


def _samples(leg, prm, T_u, samples_per_s):
    """(ts, states (3, k), vx, vy, theta_dot) of the flight ``leg`` (scaled): samples as the
    precise flight has them (cosine grid at ``samples_per_s`` and the nodes), states on each
    step's cubic Hermite interpolant, the last the end node's own; 0: the nodes alone."""
    tn, sn, rates = leg.ts, leg.states, leg.rates
    t_end = leg.t_end
    if not samples_per_s > 0.0:
        return tn, sn, *rates
    k = max(int(t_end * T_u * samples_per_s), 8)
    w = np.linspace(0.0, 1.0, k + 1)
    ts = np.unique(np.r_[t_end * (1.0 - np.cos(np.pi * w)) / 2.0, tn])
    ts = ts[ts <= t_end]
    ts[-1] = t_end
    ys = _hermite(tn, sn, rates, ts)
    ys[:, -1] = sn[:, -1]
    vx, vy, th_dot = (np.asarray(a, dtype=float)
                      for a in rk4.law_rates(ts, ys[0], ys[1], ys[2], prm))
    vx[-1], vy[-1], th_dot[-1] = rates[:, -1]
    return ts, ys, vx, vy, th_dot


def _hermite(tn, sn, rates, ts):
    """States at times ts on the cubic Hermite interpolant of the nodes (tn, sn, rates)."""
    j = np.clip(np.searchsorted(tn, ts, side="right") - 1, 0, tn.size - 2)
    h = tn[j + 1] - tn[j]
    s_ = (ts - tn[j]) / h
    h00, h10 = 2 * s_**3 - 3 * s_**2 + 1, s_**3 - 2 * s_**2 + s_
    h01, h11 = -2 * s_**3 + 3 * s_**2, s_**3 - s_**2
    return (h00 * sn[:, j] + h10 * h * rates[:, j] + h01 * sn[:, j + 1]
            + h11 * h * rates[:, j + 1])


def fly_phase2(position_m, speed_mps, gains, theta0_rad, target_m, switch_time_s, *,
               terminal_fraction=0.01, path0_m=0.0, name="", samples_per_s=SAMPLES_PER_S,
               t_reach_s=None, method="rk4", track=True):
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
    samples_per_s : float
        Samples a second of the track (the figures); 0: the RK4 flight's own nodes only
        (what a design records is the same: arrival, miss, peak and path).
    t_reach_s : float, optional
        The designed time from the switch to the terminal radius (where the RK4 flight's
        steps are laid out; without it, the least time (R - r_T)/s).
    method : {"rk4", "precise"}
        The adaptive RK4 (the default) or DOP853 with events (module docstring).
    track : bool
        False: no track (``track`` None; what a design records, the numbers alone: the
        same numbers as with a track, whatever its samples).

    Returns
    -------
    Phase2Flight
    """
    if method not in METHODS:
        raise ValueError(f"`method` must be one of {METHODS}, got {method!r}")
    p0 = np.asarray(position_m, dtype=float)
    R0 = float(np.hypot(*(np.asarray(target_m, dtype=float) - p0)))
    law = _HeadingLaw(gains, speed_mps, target_m, terminal_fraction * R0)
    t_max = TIME_FACTOR * max(R0, 1.0) / law.s
    y0 = np.array([p0[0], p0[1], theta0_rad, path0_m], dtype=float)
    flown = None
    if method == "rk4":
        with np.errstate(divide="raise", over="raise", invalid="raise", under="ignore"):
            try:
                flown = _fly_rk4(law, y0, t_reach_s, t_max, samples_per_s if track else None)
            except (FloatingPointError, ZeroDivisionError, RuntimeError):
                flown = None
    if flown is not None:
        return _result(law, flown, switch_time_s, name)
    return _fly_precise(law, y0, t_max, switch_time_s, name, samples_per_s if track else None)


def _fly_precise(law, y0, t_max, switch_time_s, name, samples_per_s):
    """Phase 2 by DOP853 with events (module docstring): the Phase2Flight, its track with
    ``samples_per_s`` (None: no track, the numbers of a track of no samples)."""
    track = samples_per_s is not None
    legs = _legs(law, y0, t_max, name)
    # without a track the numbers of a track of no samples (the solver's nodes and 8 more)
    ts, ys, vel, chi, n_g = _sampled(law, legs, samples_per_s if track else 0.0)
    tr = Track(name=name, t_s=ts + switch_time_s, position_m=ys[0:2], velocity_mps=vel,
               sight_rad=ys[2], psi_rad=chi, overload_g=n_g,
               phase=np.full(ts.size, 2, dtype=int), path_m=ys[3])
    last = legs[-1]
    t_end, y_end = float(last.t[-1]), last.y[:, -1]
    d = law.target - y_end[0:2]
    v_end = vel[:, -1]
    if last.status == 1 and last.t_events[1].size:
        why = f"law flown to the terminal radius {law.r_T:.1f} m, then the velocity held"
        t_star, miss = _closest(law, y_end, v_end)
        tr = _held(law, tr, t_end, y_end, v_end, chi[-1], t_star, switch_time_s, name)
    elif last.status == 1:
        why = "closest approach to the target before the terminal radius"
        t_star, miss = 0.0, float(np.hypot(*d))
    else:
        why = f"did not reach the target within {t_max:.1f} s"
        t_star, miss = 0.0, float(np.hypot(*d))
    return Phase2Flight(track=tr if track else None, arrival_time_s=t_end + switch_time_s,
                        closest_time_s=t_end + t_star + switch_time_s, miss_at_target_m=miss,
                        peak_overload_g=float(np.max(n_g)), terminal_radius_m=law.r_T,
                        message=why, path_length_m=float(tr.path_m[-1]))


def _closest(law, y_end, v_end):
    """After the terminal radius the velocity is held: (the time from there to the straight
    line's closest point to the target, the miss there), in closed form."""
    dx, dy = float(law.target[0] - y_end[0]), float(law.target[1] - y_end[1])
    vx, vy = float(v_end[0]), float(v_end[1])
    t_star = max(0.0, (dx * vx + dy * vy) / (law.s * law.s))
    return t_star, math.hypot(dx - vx * t_star, dy - vy * t_star)


def _held(law, track, t_end, y_end, v_end, chi_end, t_star, switch_time_s, name):
    """The track with the held straight line to its closest point to the target appended
    (phase code 3)."""
    if t_star > 0.0:
        th = np.linspace(0.0, t_star, 5)[1:]
        track = track.extend(Track(
            name=name, t_s=t_end + th + switch_time_s,
            position_m=y_end[0:2, None] + v_end[:, None] * th,
            velocity_mps=np.repeat(v_end[:, None], th.size, axis=1),
            sight_rad=np.full(th.size, np.nan), psi_rad=np.full(th.size, chi_end),
            overload_g=np.zeros(th.size), phase=np.full(th.size, 3, dtype=int),
            path_m=y_end[3] + law.s * th))
    return track


def _result(law, flown, switch_time_s, name):
    """The Phase2Flight of an RK4 flight (the same ends as the precise one's), its numbers
    from the flight's end (the same with any samples, or without a track)."""
    ts, ys, vel, chi, n_g, kind, peak, (t_end, y_end, v_end, chi_end) = flown
    track = None
    if ts is not None:
        track = Track(name=name, t_s=ts + switch_time_s, position_m=ys[0:2], velocity_mps=vel,
                      sight_rad=ys[2], psi_rad=chi, overload_g=n_g,
                      phase=np.full(ts.size, 2, dtype=int), path_m=ys[3])
    if kind == "terminal":
        why = f"law flown to the terminal radius {law.r_T:.1f} m, then the velocity held"
        t_star, miss = _closest(law, y_end, v_end)
        if track is not None:
            track = _held(law, track, t_end, y_end, v_end, chi_end, t_star, switch_time_s,
                          name)
    else:
        why = "closest approach to the target before the terminal radius"
        t_star, miss = 0.0, float(np.hypot(*(law.target - y_end[0:2])))
    return Phase2Flight(track=track, arrival_time_s=t_end + switch_time_s,
                        closest_time_s=t_end + t_star + switch_time_s, miss_at_target_m=miss,
                        peak_overload_g=float(peak), terminal_radius_m=law.r_T, message=why,
                        path_length_m=float(y_end[3] + law.s * t_star))
