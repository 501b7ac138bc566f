"""Forward validation: both UAVs flown in the world frame as docs/law.md says.

This is independent of the NLP: each UAV is flown in the world frame under the law of
docs/law.md section 4 (its bearing to the moving aim point a state, the velocity held after
its t_reach), and the pass is measured on the two flown tracks.

Two flights (``fly(..., method=...)``):

- ``"rk4"`` (the default): a fixed-step RK4 (:mod:`designer.flight.rk4`) on cosine-spaced
  nodes between t0 and the t_reach, the step count multiplied from 64 (by 2, or by 4 when
  the last error says a doubling cannot do) until two flights agree to
  :data:`TARGET_ACCURACY` of r_A + r_B (Richardson: the finer is 2**4 - 1 or 4**4 - 1 times
  closer than their difference); the separation minimum located on each step's cubic (Hermite)
  interpolant by solving range-rate = 0, and after the last t_reach in closed form.
- ``"precise"``: scipy's DOP853 at rtol = atol = 1e-12 in the same scaled variables, events
  on the range rate; slow, for the tests and for ``--validate precise``.

Both fly in scaled variables (:meth:`~designer.flight.kinematics.FlownUav.scaled`: lengths
by the range, times by range / relative speed, in the frame of the pair's mean initial
velocity), so their accuracy is a fraction of the range whatever the scale. The tangency
error is claimed only when it is known to :data:`MAX_UNCERTAINTY` of r_A + r_B: where the
required separation is too small a fraction of the range for double precision (a millimetre
at 1e9 m), the validation fails and says so.
"""

import math
from dataclasses import dataclass

import numpy as np

from designer.flight import passes, rk4
from designer.flight.kinematics import overload, velocity
from models.law import G0, closest_approach_time, tangency_error

#: Tangency band of docs/results.md.
BAND = (-0.001, 0.005)
#: Tolerances of the phase-1 histories and phase 2 (dimensional, DOP853).
RTOL, ATOL = 1e-10, 1e-6
#: The precise flight's tolerances, in scaled variables (fractions of the range).
PRECISE_RTOL, PRECISE_ATOL = 1e-12, 1e-12
#: Most evenly spaced samples a flown segment gets in the precise flight (20 per second).
MAX_SAMPLES = 20000
#: The RK4 flight doubles its steps until its tangency error is known to this (a fraction of
#: r_A + r_B; the re-aiming window is 3.7e-3 wide).
TARGET_ACCURACY = 1e-5
#: ... and until the flown peak overloads are known to this fraction of themselves.
PEAK_ACCURACY = 1e-5
#: A pass is claimed only when the tangency error is known to this fraction of r_A + r_B.
MAX_UNCERTAINTY = 1e-4
#: Steps of the first RK4 flight (per segment), and the most a flight may take.
RK4_START, RK4_MAX = 64, 2**16
#: Steps of the screening flight (:func:`screen`): one flight, as fine as the validation's
#: second (measured: within 1.3e-7 of r_A + r_B of the validated pass on paper_free_gains,
#: 2.1e-6 at 64 steps; a round whose screened pass is far outside the re-aiming window only
#: steps the correction, with this error).
SCREEN_STEPS = 128
#: Rounding of a flight, in scaled lengths: ROUNDING_ULPS * eps * sqrt(steps) (measured: the
#: spread of the tangency error under perturbations of the last bit of the inputs, see
#: tests/test_property_scale.py).
ROUNDING_ULPS = 8.0

METHODS = ("rk4", "precise")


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
    #: How well the flight knows the tangency error (a fraction of r_A + r_B).
    tangency_uncertainty: float = 0.0
    #: Steps of the RK4 flight per segment (0 for the precise flight).
    steps: int = 0

    @property
    def resolved(self):
        """True when the flight knows the tangency error well enough to judge the pass."""
        return self.success and self.tangency_uncertainty <= MAX_UNCERTAINTY

    @classmethod
    def failed(cls, message, required_separation_m):
        """A flight that could not be made: every number NaN, nothing passed."""
        nan = float("nan")
        return cls(success=False, message=message, min_separation_m=nan,
                   required_separation_m=float(required_separation_m), tangency_error=nan,
                   time_of_closest_approach_s=nan, peak_overload_g=[nan, nan],
                   speed_range_mps=[[nan, nan], [nan, nan]], passed=False, overload_ok=False,
                   tangency_ok=False)


class Scale:
    """The scaled variables of a pair: origin, frame velocity, length and time units."""

    def __init__(self, uavs):
        p = [u.position_m for u in uavs]
        v = [u.initial_velocity_mps for u in uavs]
        self.origin = (p[0] + p[1]) / 2.0
        self.frame = (v[0] + v[1]) / 2.0
        self.length = float(np.hypot(*(p[1] - p[0]))) or 1.0
        speeds = [float(np.hypot(*(v[1] - v[0])))]
        speeds += [u.relative_speed_mps for u in uavs if u.gains is not None]
        self.speed = max(speeds)
        self.time = self.length / self.speed if self.speed > 0.0 else 1.0
        self.uavs = [u.scaled(self.origin, self.frame, self.length, self.time) for u in uavs]

    def velocity(self, v_scaled):
        """World velocities (2, k) of scaled ones."""
        return v_scaled * (self.length / self.time) + self.frame[:, None]

    @property
    def overload(self):
        """Overload (g) per scaled unit of V * |dpsi/dt|."""
        return self.length / (self.time**2 * G0)


@dataclass
class _Flown:
    """The pass as one flight measured it (scaled units)."""

    separation: float
    time: float
    peaks: list
    speeds: list  # per UAV: [min, max] of the scaled velocity's world speed
    steps: int = 0
    node_overloads: tuple = ()  # per UAV: at the nodes flown under the law


def fly(uavs, required_separation_m, *, samples_per_s=20.0, method="rk4"):
    """Fly both UAVs and measure the pass.

    Parameters
    ----------
    uavs : sequence of two FlownUav
    required_separation_m : float
        r_A + r_B.
    samples_per_s : float
        Samples a second for the peak overload of the precise flight.
    method : {"rk4", "precise"}
        The adaptive fixed-step RK4 (fast, the default) or scipy's DOP853 at tight
        tolerances (module docstring).

    Returns
    -------
    Validation
    """
    if method not in METHODS:
        raise ValueError(f"`method` must be one of {METHODS}, got {method!r}")
    for name, u in zip("AB", uavs, strict=True):
        if not u.finite() or u.t_reach_s < 0:
            # a flight would step forever on NaN: refuse to fly what cannot be flown
            return Validation.failed(f"the forward simulation cannot fly UAV {name}: its design "
                                     f"has numbers that are not finite (or a negative t_reach)",
                                     required_separation_m)
    sc = Scale(uavs)
    required = float(required_separation_m)
    r_s = required / sc.length
    flown, unc, failed = guarded(lambda: fly_rk4(sc, r_s) if method == "rk4"
                                 else _fly_precise(sc, samples_per_s, r_s), required)
    if failed is not None:
        return failed
    peaks = [p * sc.overload for p in flown.peaks]
    return _verdict(uavs, flown.separation * sc.length, flown.time * sc.time, peaks,
                    flown.speeds, required, unc, flown.steps, sc.length)


def guarded(flight, required):
    """``flight()`` -> (_Flown, uncertainty) with floating-point errors raised: (flown,
    uncertainty, None), or (None, None, a failed Validation saying why) when it raised or
    its separation is not finite."""
    try:
        with np.errstate(divide="raise", over="raise", invalid="raise", under="ignore"):
            flown, unc = flight()
    except (ValueError, FloatingPointError, OverflowError, ZeroDivisionError) as exc:
        return None, None, Validation.failed(f"the forward simulation failed: {exc}", required)
    except RuntimeError as exc:  # CasADi raises when an evaluation fails outright
        return None, None, Validation.failed(
            f"the forward simulation failed: {str(exc).splitlines()[0]}", required)
    if not np.isfinite(flown.separation):
        return None, None, Validation.failed("the forward simulation failed: the flown "
                                             "separation is not finite", required)
    return flown, unc, None


def screen(uavs, required_separation_m):
    """The tangency error of one RK4 flight of :data:`SCREEN_STEPS` steps, unverified (no
    second flight, no error estimate): what the re-aiming needs of a round whose pass is far
    outside its window (it only steps the correction); None when it cannot be flown. A
    validation is never made of it: :func:`fly` is.
    """
    if any(not u.finite() or u.t_reach_s < 0 for u in uavs):
        return None
    sc = Scale(uavs)
    try:
        with np.errstate(divide="raise", over="raise", invalid="raise", under="ignore"):
            flown = pass_rk4(sc, SCREEN_STEPS, inner=False)
    except (ValueError, FloatingPointError, OverflowError, ZeroDivisionError, RuntimeError):
        return None
    err = flown.separation * sc.length / float(required_separation_m) - 1.0
    return float(err) if np.isfinite(err) else None


def _stops(su):
    """Segment ends in scaled time: t0 and each t_reach of a UAV under the law."""
    return sorted({0.0, *(u.t_reach_s for u in su if u.gains is not None)})


def fly_rk4(sc, r_s, *, flight=None):
    """Multiply the steps (by 2 or 4, as the error predicts) until two flights agree; (the
    finer _Flown, uncertainty). ``flight``: how the pass is flown (:class:`PassFlight`;
    :data:`PLANAR` by default, :mod:`designer.flight.space` has its own, mapped to 3D)."""
    n_prev = RK4_START // 2
    n = RK4_START
    # only compared: never the answer
    prev = pass_rk4(sc, n_prev, inner=False, flight=flight)
    while True:
        cur = pass_rk4(sc, n, flight=flight)
        k = n // n_prev  # the grids are nested: every k-th node of the finer is the coarser's
        n_seg = max(len(_stops(sc.uavs)) - 1, 1)
        rounding = ROUNDING_ULPS * np.finfo(float).eps * math.sqrt(n * n_seg) / r_s
        truncation = rk4.richardson(abs(cur.separation - prev.separation), k) / r_s
        # the overload histories at the coarse flight's nodes
        # (relative to the larger peak: a UAV that flies straight has none of its own)
        top = max(max(cur.peaks), 1e-300)
        gaps = [rk4.richardson(float(np.max(np.abs(f[::k] - c), initial=0.0)), k) / top
                for f, c in zip(cur.node_overloads, prev.node_overloads, strict=True)]
        peaks = math.nan if any(map(math.isnan, gaps)) else max(gaps)  # NaN: never converged
        if ((truncation <= TARGET_ACCURACY and peaks <= PEAK_ACCURACY) or n >= RK4_MAX
                or rounding > TARGET_ACCURACY):
            return cur, truncation + rounding
        q = max(rk4.steps_factor(truncation, TARGET_ACCURACY),
                rk4.steps_factor(peaks, PEAK_ACCURACY))
        prev, n_prev, n = cur, n, min(q * n, RK4_MAX)


#: Interior points of each step where the overload and the speed are also evaluated (on the
#: step's cubic Hermite interpolant of the state): their extremes fall between the nodes.
SUBSTEPS = rk4.SUBSTEPS


def track(sc, i, grids, ts, inner=True):
    """UAV i on the nodes ts: scaled positions and velocities (2, k); and on the nodes and
    the interior points of each step (``inner``; else on the nodes alone): times, overloads
    (scaled V |dpsi/dt|) and world speeds (None without ``inner`` for a UAV under the law);
    and the overloads at the nodes."""
    u = sc.uavs[i]
    if u.gains is None:
        pos = u.position_m[:, None] + u.initial_velocity_mps[:, None] * ts
        vel = np.repeat(u.initial_velocity_mps[:, None], ts.size, axis=1)
        sp = float(np.hypot(*sc.velocity(vel[:, :1])[:, 0]))
        return pos, vel, ts, np.zeros(ts.size), np.full(ts.size, sp), np.zeros(0)
    prm = u.law_params()
    state = np.array([u.position_m[0], u.position_m[1], u.theta0_rad])
    _, t_all, rates, pos, vel = law_then_held(prm, state, grids, ts, u.t_reach_s, inner=inner)
    n_s = u.relative_speed_mps * np.abs(u.law().heading_rate(rates[2], t_all))
    if not inner:  # the nodes alone: what a coarser flight is compared on (no speeds)
        return pos, vel, t_all, n_s, None, n_s
    speed = np.hypot(*sc.velocity(rates[:2]))
    return pos, vel, t_all, n_s, speed, n_s[::len(SUBSTEPS) + 1]


def law_then_held(prm, state, grids, ts, t_reach, *, inner=False):
    """A UAV under the law (:func:`designer.flight.rk4.fly_track`, parameters ``prm``, from
    ``state``) over the segments of ``grids`` that end by ``t_reach``, then its velocity
    held: (states (3, k) of the nodes flown under the law, the last at t_reach; the times of
    those nodes, and with ``inner`` of the interior points of their steps too; the rates
    (3, ...) there; positions and velocities (2, len(ts)) on every node)."""
    # every segment the UAV flies under the law, in one call: the steps run in sequence
    # either way (the same flight as segment by segment, one CasADi call fewer)
    k_seg = sum(1 for g in grids if g[0] < t_reach)
    k = sum(g.size - 1 for g in grids[:k_seg]) + 1
    law, t_all, rates = rk4.fly_track(prm, state, ts[:k], inner=inner)
    at_nodes = rates[:, ::len(SUBSTEPS) + 1] if inner else rates
    hold = rates[:2, -1]
    held = ts[k:] - ts[k - 1]
    pos = np.empty((2, ts.size))
    vel = np.empty((2, ts.size))
    pos[:, :k] = law[:2]
    pos[:, k:] = law[:2, -1:] + hold[:, None] * held
    vel[:, :k] = at_nodes[:2]
    vel[:, k:] = hold[:, None]
    return law, t_all, rates, pos, vel


@dataclass(frozen=True)
class PassFlight:
    """How a pair's RK4 pass is flown: ``in_one_call(sc, n, inner)`` both UAVs and the
    measures in one CasADi call (:mod:`designer.flight.passes`; None where it cannot: a UAV
    flying straight, no t_reach, the range rate turning in more than one step), else
    ``track(sc, i, grids, ts, inner)`` each UAV, measured in numpy (:func:`pass_rk4`)."""

    track: object
    in_one_call: object


def pass_rk4(sc, n, *, inner=True, flight=None, one_call=True):
    """The pass of an RK4 flight of n steps per segment (scaled), flown as ``flight`` says
    (:class:`PassFlight`, :data:`PLANAR` by default): in one call where n is one of
    :data:`designer.flight.passes.PASS_STEPS` and the call can fly it (and ``one_call``),
    else as two tracks measured in numpy (the same numbers to rounding: tests). Without
    ``inner`` a flight only compared with a finer one: its separation and node overloads
    (the same either way), no peaks or speeds (None). Positions of any dimension."""
    flight = flight or PLANAR
    if one_call and n in passes.PASS_STEPS:
        flown = flight.in_one_call(sc, n, inner)
        if flown is not None:
            return flown
    stops = _stops(sc.uavs)
    grids = [rk4.cosine_grid(a, b, n) for a, b in zip(stops[:-1], stops[1:], strict=True)]
    ts = np.concatenate([np.array([0.0])] + [g[1:] for g in grids])
    tracks = [flight.track(sc, i, grids, ts, inner) for i in range(2)]
    r = tracks[0][0] - tracks[1][0]
    r_dot = tracks[0][1] - tracks[1][1]
    sep, t_min = closest(ts, r, r_dot)
    peaks = speeds = None  # a flight only compared with a finer one needs neither
    if inner:
        peaks = [_peak(tr[2], tr[3]) for tr in tracks]
        speeds = [[-_peak(tr[2], -tr[4]), _peak(tr[2], tr[4])] for tr in tracks]
    return _Flown(separation=sep, time=t_min, peaks=peaks, speeds=speeds, steps=n,
                  node_overloads=tuple(tr[5] for tr in tracks))


def _pass_fused(sc, n, inner):
    """:func:`pass_rk4` of two planar UAVs under the law in one call
    (:func:`designer.flight.passes.fly_pass`: the same flight and measures); None when a UAV
    flies straight (or has no t_reach), or when the range rate turns from - to + in more
    than one step (the caller's numpy path solves each step's cubic)."""
    if not all(u.gains is not None and u.t_reach_s > 0.0 and u.position_m.size == 2
               for u in sc.uavs):
        return None
    out, nodes = passes.fly_pass(sc.uavs, sc.length / sc.time, sc.frame, n, inner=inner)
    return fused_flown(out, nodes, [u.t_reach_s for u in sc.uavs], n, inner)


#: A planar pair's pass: :func:`track` each UAV, :func:`_pass_fused` both in one call.
PLANAR = PassFlight(track=track, in_one_call=_pass_fused)


def fused_flown(out, nodes, t_reach, n, inner):
    """The :class:`_Flown` of a pass flown in one call (:mod:`designer.flight.passes`: its
    outputs ``out`` and node overloads ``nodes``; the UAVs' scaled ``t_reach``), or None
    when the range rate turns from - to + in more than one step."""
    # every sample the scans took is in their sums: a NaN anywhere shows (the scans skip
    # it), as an overload at a node does
    if not (all(map(math.isfinite, out.values())) and np.isfinite(nodes).all()):
        raise FloatingPointError("the flown numbers are not finite")
    if out["turns"] > 1.0:
        return None
    axes = "xyz" if "r0z" in out else "xy"
    best = (math.sqrt(out["sq"]), out["t_sq"])
    if out["turns"] == 1.0:  # a minimum inside that step: on its cubic interpolant
        s, t = _cubic_min(out["t0"], out["t1"], [out[f"r0{a}"] for a in axes],
                          [out[f"r1{a}"] for a in axes], [out[f"v0{a}"] for a in axes],
                          [out[f"v1{a}"] for a in axes])
        if s < best[0]:
            best = (s, t)
    sep, t_min = _tail(best, max(t_reach), [out[f"r{a}"] for a in axes],
                       [out[f"v{a}"] for a in axes])
    peaks = speeds = None
    if inner:
        peaks = [out["peak_a"], out["peak_b"]]
        speeds = [[out["slow_a"], out["fast_a"]], [out["slow_b"], out["fast_b"]]]
    # each UAV's overloads on the nodes it flies under the law, as track has them: the
    # segments that end by its t_reach (counted by index, as law_then_held counts them)
    ends = sorted(set(t_reach))
    lengths = [n * (ends.index(t) + 1) + 1 for t in t_reach]
    return _Flown(separation=sep, time=t_min, peaks=peaks, speeds=speeds, steps=n,
                  node_overloads=(nodes[0, :lengths[0]], nodes[1, :lengths[1]]))


def closest(ts, r, r_dot):
    """Least |r| (and when) over the nodes, each step's cubic interpolant where the range
    rate turns from - to +, and the straight tail after the last node (closed form); r and
    r_dot of shape (dim, k), any dimension."""
    sq, g = rk4.range_terms(r, r_dot)  # |r|^2 and d(|r|^2 / 2)/dt
    k = int(np.argmin(sq))
    best = (math.sqrt(sq[k]), float(ts[k]))
    for j in np.flatnonzero((g[:-1] < 0.0) & (g[1:] >= 0.0)):
        s, t = _cubic_min(ts[j], ts[j + 1], r[:, j], r[:, j + 1], r_dot[:, j], r_dot[:, j + 1])
        if s < best[0]:
            best = (s, t)
    # after the last t_reach both fly straight
    return _tail(best, float(ts[-1]), r[:, -1].tolist(), r_dot[:, -1].tolist())


def _tail(best, t_last, d, w):
    """``best`` (least |r|, when) or the least |d + w t| over t >= 0 after ``t_last`` (the
    straight flight after the last node: closed form), whichever is less."""
    ww = math.fsum(x * x for x in w)
    t_star = max(0.0, -math.fsum(a * b for a, b in zip(d, w, strict=True)) / ww) if ww > 0.0 \
        else 0.0
    s = math.sqrt(math.fsum((a + b * t_star) ** 2 for a, b in zip(d, w, strict=True)))
    if s < best[0]:
        best = (s, t_last + t_star)
    return best


def _cubic_min(t0, t1, r0, r1, v0, v1):
    """Least |r| on [t0, t1] of the cubic Hermite interpolant of r (values and rates), any
    dimension: the endpoints and every real root in [0, 1] of the quintic d|r|^2/ds (its
    coefficients summed in floats, the roots by numpy's companion matrix)."""
    h = t1 - t0
    sq = [0.0] * 7  # |r(s)|^2, ascending powers of s in [0, 1]
    for i in range(len(r0)):
        a, b = float(r0[i]), h * float(v0[i])
        e, w = float(r1[i]), h * float(v1[i])
        p = (a, b, 3.0 * (e - a) - (2.0 * b + w), 2.0 * (a - e) + (b + w))
        for j, pj in enumerate(p):
            for k, pk in enumerate(p):
                sq[j + k] += pj * pk
    roots = np.roots([m * sq[m] for m in range(6, 0, -1)])  # d|r|^2/ds, highest power first
    cands = [0.0, 1.0] + [float(z.real) for z in roots
                          if abs(z.imag) <= 1e-9 and 0.0 <= z.real <= 1.0]

    def value(s):
        acc = 0.0
        for c in reversed(sq):
            acc = acc * s + c
        return acc

    vals = [value(s) for s in cands]
    j = min(range(len(vals)), key=vals.__getitem__)
    return math.sqrt(max(vals[j], 0.0)), float(t0 + h * cands[j])


_peak = rk4.peak
peak_of_three = rk4.peak_of_three


# ----------------------------------------------------------------------------- precise
def _rhs(uavs):
    def f(t, y):
        out = np.empty(6)
        for i, u in enumerate(uavs):
            v, theta_dot, _ = velocity(u, t, y[3 * i : 3 * i + 2], y[3 * i + 2])
            out[3 * i : 3 * i + 2] = v
            out[3 * i + 2] = theta_dot
        return out

    return f


def _fly_precise(sc, samples_per_s, r_s):
    """DOP853 at tight tolerances in scaled variables, events on the range rate."""
    from scipy.integrate import solve_ivp  # 0.6 s of import: only when asked for

    su = sc.uavs
    f = _rhs(su)
    y = np.concatenate([np.r_[u.position_m, u.theta0_rad] for u in su])
    stops = _stops(su)

    def sep_rate(t, yy):
        d = yy[0:2] - yy[3:5]
        dv = f(t, yy)
        return d @ (dv[0:2] - dv[3:5])

    sep_rate.direction = 1.0  # range rate crossing - to +: a local minimum of separation
    best = (float(np.hypot(*(y[0:2] - y[3:5]))), 0.0)
    peaks = [0.0, 0.0]
    speeds = [[np.inf, -np.inf], [np.inf, -np.inf]]
    steps = 0
    # tolerances in scaled lengths: at most a millionth of r_A + r_B where double precision
    # allows (DOP853 takes no rtol under 100 eps)
    tol = max(100 * np.finfo(float).eps, min(PRECISE_RTOL, 1e-6 * r_s))
    atol = min(PRECISE_ATOL, tol)
    for t_a, t_b in zip(stops[:-1], stops[1:], strict=True):
        sol = solve_ivp(f, (t_a, t_b), y, method="DOP853", rtol=tol, atol=atol,
                        events=sep_rate, dense_output=True)
        if sol.status < 0:
            raise ValueError(sol.message)
        steps += sol.t.size
        n_s = min(max(int((t_b - t_a) * sc.time * samples_per_s), 8), MAX_SAMPLES)
        ts = np.unique(np.r_[np.linspace(t_a, t_b, n_s + 1), sol.t])
        ys = sol.sol(ts)
        for te, ye in zip(sol.t_events[0], sol.y_events[0], strict=True):
            best = min(best, (float(np.hypot(*(ye[0:2] - ye[3:5]))), float(te)))
        best = min(best, (float(np.hypot(*(sol.y[0:2, -1] - sol.y[3:5, -1]))), float(t_b)))
        for i, u in enumerate(su):
            y_i = ys[3 * i : 3 * i + 3]
            # overload() divides by g0 already: back to scaled V |dpsi/dt|
            peaks[i] = max(peaks[i], G0 * float(np.max(overload(u, ts, y_i[:2], y_i[2]))))
            sp = np.hypot(*sc.velocity(velocity(u, ts, y_i[:2], y_i[2])[0]))
            speeds[i] = [min(speeds[i][0], float(np.min(sp))), max(speeds[i][1],
                                                                   float(np.max(sp)))]
        y = sol.y[:, -1]
    t_end = stops[-1]
    d = y[0:2] - y[3:5]
    v_end = f(t_end + 1.0, y)
    w = v_end[0:2] - v_end[3:5]
    t_star = closest_approach_time(d, w)
    best = min(best, (float(np.hypot(*(d + w * t_star))), t_end + t_star))
    for i in range(2):
        sp = float(np.hypot(*sc.velocity(v_end[3 * i : 3 * i + 2, None])[:, 0]))
        speeds[i] = [min(speeds[i][0], sp), max(speeds[i][1], sp)]
    # peaks: the overload of a scaled UAV is in scaled units (converted by the caller)
    flown = _Flown(separation=best[0], time=best[1], peaks=peaks, speeds=speeds)
    # its truncation is of the order of its tolerance; and its rounding
    rounding = ROUNDING_ULPS * np.finfo(float).eps * math.sqrt(max(steps, 1))
    return flown, (tol + rounding) / r_s


def _verdict(uavs, min_sep, t_min, peaks, speeds, required, unc, steps, range_m):
    err = tangency_error(min_sep, required)
    resolved = bool(unc <= MAX_UNCERTAINTY)
    # claimed only when the whole uncertainty interval lies in the band
    tangency_ok = bool(resolved and BAND[0] + unc <= err <= BAND[1] - unc)
    overload_ok = bool(all(p <= u.max_overload_g for p, u in zip(peaks, uavs, strict=True)))
    passed = tangency_ok and overload_ok
    if passed:
        msg = "tangent pass within the band, overloads within limits"
    else:
        parts = []
        if not resolved:
            parts.append(f"the flight cannot resolve the pass: the required separation "
                         f"{required:.6g} m is {required / range_m:.2g} of the range "
                         f"{range_m:.6g} m, and double precision leaves the tangency error "
                         f"uncertain by {100 * unc:.2g}% (at most {100 * MAX_UNCERTAINTY:g}% "
                         f"is needed to claim a pass)")
        elif not tangency_ok:
            parts.append(f"min separation {min_sep:.6g} m is {100 * err:+.2f}% of the required "
                         f"{required:.6g} m (band {100 * BAND[0]:+.1f}% .. "
                         f"{100 * BAND[1]:+.1f}%)")
        for p, u, name in zip(peaks, uavs, "AB", strict=True):
            if p > u.max_overload_g:
                parts.append(f"UAV {name} flies {p:.3f} g, above its limit {u.max_overload_g:g} g")
        msg = "; ".join(parts)
    return Validation(success=True, message=msg, min_separation_m=float(min_sep),
                      required_separation_m=required, tangency_error=float(err),
                      time_of_closest_approach_s=float(t_min),
                      peak_overload_g=[float(p) for p in peaks],
                      speed_range_mps=[[float(a), float(b)] for a, b in speeds], passed=passed,
                      overload_ok=overload_ok, tangency_ok=tangency_ok,
                      tangency_uncertainty=float(unc), steps=int(steps))
