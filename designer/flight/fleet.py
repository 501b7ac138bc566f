"""A fleet flown together: every UAV by its own law (docs/law.md, fleets), every pair measured.

The UAVs do not see each other in the law, so each is flown on its own. By default
(``method="rk4"``) each UAV is a :class:`designer.flight.dense.DenseTrack` (its laws by the
compiled RK4 on nodes until the cubic Hermite interpolant agrees with a flight of twice the
steps to 1e-10 of the aim distance) and every pair's least separation is solved exactly on
those interpolants (:func:`designer.flight.dense.least_separations`), the straight flight
after the last law in closed form; each UAV's peak overload is its laws' by
:func:`designer.flight.space.fly_leg` (to 1e-8 of the peak). Tracks and pair answers are
kept for the next flight of the same UAVs (a swarm's rounds). ``method="precise"`` integrates
each UAV by scipy's DOP853 (tight tolerances scaled to the encounter, dense output) and
searches every pair on the dense outputs (a fine grid, each local minimum refined by a
bounded scalar minimisation of the interpolant): ~50 times slower, the cross-check
(tests/test_crosscheck_fleet_dense.py).
"""

from dataclasses import dataclass

import numpy as np

from designer.flight.dense import DenseTrack, least_separations
from designer.flight.space import SpaceUav, fly_leg, law_many
from designer.flight.validate import BAND
from models import law

RTOL = 1e-11
#: Grid points per flight for the pair search and the overload peaks.
SAMPLES = 4000


@dataclass(frozen=True, kw_only=True)
class PairPass:
    """One pair over the whole flight (``validation.pairs[]``)."""

    uavs: tuple  # (i, j)
    min_separation_m: float
    required_separation_m: float
    time_of_closest_approach_s: float

    @property
    def tangency_error(self):
        return law.tangency_error(self.min_separation_m, self.required_separation_m)


@dataclass(frozen=True, kw_only=True)
class FleetFlight:
    """Every pair's closest approach and every UAV's flown peak overload."""

    success: bool
    message: str
    pairs: tuple  # PairPass, in the order of the pairs (i < j)
    peak_overload_g: tuple


class _Track:
    """One UAV's dense flight: position(t) for 0 <= t <= t_reach, straight afterwards; with
    a phase-2 leg (``leg2`` = (switch time, its SpaceUav)), that leg from the switch on."""

    def __init__(self, u: SpaceUav, length_scale, leg2=None):
        self.u = u
        self.sol = None
        self.dim = len(u.position_m)
        k = self.dim
        self.leg2 = None
        if leg2 is not None:  # the phase-2 leg, in its own time from the switch
            self.t_switch = float(leg2[0])
            self.leg2 = _Track(leg2[1], length_scale)
        if u.gains is not None and u.t_reach_s > 0.0:
            from scipy.integrate import solve_ivp  # only when flying (0.6 s of import)

            atol = np.r_[[1e-12 * length_scale] * k, 1e-12]

            def rhs(t, y):
                v, theta_dot, _ = law_many(u, np.array([t]), y[:k, None], np.array([y[k]]))
                return np.r_[v[:, 0], theta_dot]

            self.sol = solve_ivp(rhs, (0.0, u.t_reach_s), np.r_[u.position_m, u.theta0_rad],
                                 method="DOP853", rtol=RTOL, atol=atol, dense_output=True)
            y1 = self.sol.y[:, -1]
            self.p1 = y1[:k]
            self.v1 = law_many(u, np.array([u.t_reach_s]), y1[:k, None], np.array([y1[k]]))[0][:, 0]
        else:
            self.p1 = np.asarray(u.position_m, float)
            self.v1 = np.asarray(u.initial_velocity_mps, float)
        self.t1 = u.t_reach_s if self.sol is not None else 0.0

    @property
    def ok(self):
        return self.sol is None or self.sol.status >= 0

    @property
    def end_s(self):
        """When the last law of this track ends (then it flies straight)."""
        return self.t1 if self.leg2 is None else self.t_switch + self.leg2.t1

    @property
    def final_velocity(self):
        return self.v1 if self.leg2 is None else self.leg2.v1

    def at(self, t):
        """Positions (dim, k) at times t (k,)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        out = self.p1[:, None] + self.v1[:, None] * (t - self.t1)
        if self.sol is not None:
            m = t <= self.t1
            if m.any():
                out[:, m] = self.sol.sol(t[m])[: self.dim]
        if self.leg2 is not None:
            m = t > self.t_switch
            if m.any():
                out[:, m] = self.leg2.at(t[m] - self.t_switch)
        return out

    def overload(self, ts):
        """Overload (g) at times ts (0 while it holds its velocity, and flying straight)."""
        out = np.zeros(ts.size)
        if self.sol is not None:
            m = ts <= self.t1
            if m.any():
                y = self.sol.sol(ts[m])
                out[m] = law_many(self.u, ts[m], y[: self.dim], y[self.dim])[2]
        if self.leg2 is not None:  # phase 2 starts at the switch, where its turn is hardest
            m = ts >= self.t_switch
            if m.any():
                out[m] = self.leg2.overload(ts[m] - self.t_switch)
        return out

    def peak(self, ts):
        return float(np.max(self.overload(ts), initial=0.0))


def _pair_min(a, b, pa, pb, ts, t_end):
    """(least separation, its time) of two tracks (``pa``, ``pb``: their positions at ``ts``):
    the grid's local minima refined, then the straight lines after t_end in closed form."""
    from scipy.optimize import minimize_scalar  # only when flying
    d = pa - pb
    s = np.linalg.norm(d, axis=0)
    best = (float(s[0]), 0.0)
    k = np.flatnonzero((s[1:-1] <= s[:-2]) & (s[1:-1] <= s[2:])) + 1
    for i in k[np.argsort(s[k])][:3]:  # the three deepest local minima
        res = minimize_scalar(lambda t: float(np.linalg.norm((a.at(t) - b.at(t))[:, 0])),
                              bounds=(ts[i - 1], ts[i + 1]), method="bounded",
                              options={"xatol": 1e-10 * max(t_end, 1e-9)})
        if res.fun < best[0]:
            best = (float(res.fun), float(res.x))
    if s[-1] < best[0]:
        best = (float(s[-1]), float(ts[-1]))
    # after the last t_reach both hold their velocities: the closest point in closed form
    d0 = d[:, -1]
    w = a.final_velocity - b.final_velocity
    t_star = law.closest_approach_time(d0, w)
    s_star = float(np.linalg.norm(d0 + w * t_star))
    if s_star < best[0]:
        best = (s_star, float(ts[-1] + t_star))
    return best


#: How :func:`fly_fleet` flies (module docstring).
METHODS = ("rk4", "precise")


def _peak(u, leg2):
    """A UAV's peak overload over its laws (phase 1, and phase 2 from its switch)."""
    peak = fly_leg(u, u.t_reach_s)[3] if u.gains is not None and u.t_reach_s > 0.0 else 0.0
    if leg2 is not None and leg2[1].t_reach_s > 0.0:
        peak = max(peak, fly_leg(leg2[1], leg2[1].t_reach_s)[3])
    return float(peak)


#: The dense tracks (with their peaks) and pair answers of recent fleet flights, keyed by
#: every number that defines them (:func:`_key`): a swarm's re-aiming rounds re-plan a few
#: UAVs, and the flights of the others and the answers of pairs of two unchanged UAVs are
#: those found before, bit for bit (the same numbers, the same computation). Emptied when
#: either holds more than :data:`CACHE_MOST` entries.
_TRACKS, _PAIRS = {}, {}
CACHE_MOST = 500_000


def _key(u, leg2):
    """Every number that defines a UAV's dense track (and its peak)."""
    parts = [u.numbers()]
    if leg2 is not None:
        parts += [np.array([float(leg2[0])]), leg2[1].numbers()]
    return np.concatenate(parts).tobytes()


def _fly_dense(uavs, radii, legs2, todo):
    """:func:`fly_fleet` by dense tracks (None when one of them cannot be flown so)."""
    if len(_TRACKS) > CACHE_MOST or len(_PAIRS) > CACHE_MOST:
        _TRACKS.clear()
        _PAIRS.clear()
    keys = [_key(u, leg) for u, leg in zip(uavs, legs2, strict=True)]
    for k, u, leg in zip(keys, uavs, legs2, strict=True):
        if k not in _TRACKS:
            tr = DenseTrack(u, leg)
            _TRACKS[k] = (tr, _peak(u, leg) if tr.ok else None)
    tracks = [_TRACKS[k][0] for k in keys]
    if not all(tr.ok for tr in tracks):
        return None
    new = [(i, j) for i, j in todo if (keys[i], keys[j]) not in _PAIRS]
    for (i, j), ans in zip(new, least_separations(tracks, new), strict=True):
        _PAIRS[keys[i], keys[j]] = ans
    out = []
    for i, j in todo:
        s, t = _PAIRS[keys[i], keys[j]]
        out.append(PairPass(uavs=(i, j), min_separation_m=s,
                            required_separation_m=float(radii[i] + radii[j]),
                            time_of_closest_approach_s=t))
    peaks = tuple(_TRACKS[k][1] for k in keys)
    return FleetFlight(success=True, message="flown", pairs=tuple(out), peak_overload_g=peaks)


def fly_fleet(uavs, radii, *, legs2=None, pairs=None, method="rk4"):
    """Fly every UAV and measure every pair (or the ``pairs`` given) over the whole flight.

    Parameters
    ----------
    uavs : sequence of SpaceUav
        Each UAV's law in its own plane (``plane_basis``; in the plane: x-y).
    radii : sequence of float
        Safety radii; a pair must keep r_i + r_j.
    legs2 : sequence, optional
        Per UAV: None, or (switch time, the SpaceUav of its phase 2 from the switch).
    pairs : sequence of (i, j), optional
        The pairs measured (default every pair i < j, in order): a swarm's design passes its
        reachable pairs (:mod:`designer.flight.screening`); the others cannot come within
        reach during its horizon, whatever they fly.
    method : {"rk4", "precise"}
        Dense RK4 tracks (the default; DOP853 should one not converge) or DOP853 (module
        docstring).

    Returns
    -------
    FleetFlight
        ``pairs`` in the order measured.
    """
    if method not in METHODS:
        raise ValueError(f"`method` must be one of {METHODS}, got {method!r}")
    for k, u in enumerate(uavs):
        if not np.all(np.isfinite(u.numbers())) or u.t_reach_s < 0:
            return FleetFlight(success=False, message=f"the forward simulation cannot fly UAV "
                               f"#{k + 1}: its design has numbers that are not finite",
                               pairs=(), peak_overload_g=())
    n = len(uavs)
    legs2 = legs2 or [None] * n
    todo = [(i, j) for i in range(n) for j in range(i + 1, n)] if pairs is None else pairs
    if method == "rk4":
        out = _fly_dense(uavs, radii, legs2, todo)
        if out is not None:
            return out
    span = np.ptp(np.array([np.asarray(u.position_m, float) for u in uavs]), axis=0)
    length = float(max(np.max(span), min(radii)))
    tracks = [_Track(u, length, leg) for u, leg in zip(uavs, legs2, strict=True)]
    if not all(tr.ok and (tr.leg2 is None or tr.leg2.ok) for tr in tracks):
        return FleetFlight(success=False, message="the forward simulation failed",
                           pairs=(), peak_overload_g=())
    t_end = max([tr.end_s for tr in tracks] + [0.0])
    knots = [tr.t1 for tr in tracks] + [tr.t_switch for tr in tracks if tr.leg2 is not None]
    samples = SAMPLES * (2 if any(leg is not None for leg in legs2) else 1)
    ts = np.unique(np.r_[np.linspace(0.0, t_end, samples + 1), knots]) if t_end > 0 \
        else np.array([0.0, 0.0])
    at = [tr.at(ts) for tr in tracks]
    out = []
    for i, j in todo:
        s, t = _pair_min(tracks[i], tracks[j], at[i], at[j], ts, t_end)
        out.append(PairPass(uavs=(i, j), min_separation_m=s,
                            required_separation_m=float(radii[i] + radii[j]),
                            time_of_closest_approach_s=t))
    pairs = out
    peaks = tuple(tr.peak(ts) for tr in tracks)
    return FleetFlight(success=True, message="flown", pairs=tuple(pairs), peak_overload_g=peaks)


def verdict(flight, binding, manoeuvring, limits, *, names=None):
    """(passed, reasons) of a fleet flight (docs/results.md, fleets).

    Every pair at least at its required separation (less 0.1 %), every binding pair within
    the band, every manoeuvring UAV in a binding pair, every peak within its limit. The
    reasons name UAVs by ``names`` (the scenario's), by number when not given.
    """
    def uav(i):
        return f"UAV {names[i]}" if names is not None else f"UAV #{i + 1}"

    def pair(k):
        return f"({names[k[0]]}, {names[k[1]]})" if names is not None else str(k)

    reasons = []
    bind = set(binding)
    for pp in flight.pairs:
        e = pp.tangency_error
        if e < BAND[0]:
            reasons.append(f"pair {pair(pp.uavs)} at {100 * e:+.3f}% of its required "
                           "separation")
        elif pp.uavs in bind and e > BAND[1]:
            reasons.append(f"binding pair {pair(pp.uavs)} passes {100 * e:+.3f}% wide")
    for i in manoeuvring:
        if not any(i in b for b in bind):
            reasons.append(f"{uav(i)} manoeuvres but is in no binding pair")
    for i, (p, lim) in enumerate(zip(flight.peak_overload_g, limits, strict=True)):
        if p > lim:
            reasons.append(f"{uav(i)} flies {p:.3f} g, above its limit {lim:g} g")
    return not reasons, reasons


@dataclass(frozen=True, kw_only=True)
class FleetHistory:
    """A fleet flown for the figures: time on the last axis."""

    t_s: np.ndarray  # (k,)
    position_m: np.ndarray  # (n, 2, k)
    overload_g: np.ndarray  # (n, k)


def fly_history(uavs, radii, *, t_end_s=None, samples=2000, legs2=None):
    """Every UAV's position and overload on a common time grid to ``t_end_s`` (default: the
    last t_reach plus a quarter, at least 1 s); ``legs2`` as for :func:`fly_fleet`."""
    span = np.ptp(np.array([np.asarray(u.position_m, float) for u in uavs]), axis=0)
    length = float(max(np.max(span), min(radii)))
    t_reach = max([u.t_reach_s for u in uavs if u.gains is not None] + [0.0])
    t_end = t_end_s if t_end_s is not None else max(1.25 * t_reach, 1.0)
    legs2 = legs2 or [None] * len(uavs)
    tracks = [_Track(u, length, leg) for u, leg in zip(uavs, legs2, strict=True)]
    if t_end_s is None:
        t_end = max([t_end] + [1.05 * tr.end_s for tr in tracks])
    ts = np.linspace(0.0, t_end, samples + 1)
    pos = np.array([tr.at(ts) for tr in tracks])
    n_g = np.array([tr.overload(ts) for tr in tracks])
    return FleetHistory(t_s=ts, position_m=pos, overload_g=n_g)
