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

from designer.calls import Evaluator, kernel, trusted
from models.law import OffsetLaw

try:  # numpy ufuncs on CasADi symbols return CasADi expressions (models/ is written so)
    ca.GlobalOptions.setNumpyMode(-1)
except AttributeError:  # pragma: no cover - older CasADi has the legacy behaviour only
    pass

#: Parameters of one UAV's law, in this order (models.law.OffsetLaw.params): gains,
#: relative speed, frame velocity, aim point at t = 0 (all scaled).
PARAMS = OffsetLaw.PARAMS


def law_rates(t, x, y, theta, prm):
    """(vx, vy, theta_dot) of a UAV under the law of the parameters ``prm`` at time t
    (:meth:`models.law.OffsetLaw.rates`, docs/law.md, section 4)."""
    return OffsetLaw.from_params(prm).rates(t, x, y, theta)


def path_rates(t, x, y, theta, prm):
    """:func:`law_rates` and the speed, the rates of (x, y, theta, path length): the speed
    is sqrt(vx^2 + vy^2 + w_n^2), with w_n = prm[len(PARAMS)] the speed along the normal of
    the plane flown in (0 in the plane; a 3D UAV's plane coordinates: designer.flight.space)."""
    vx, vy, theta_dot = law_rates(t, x, y, theta, prm)
    wn = prm[len(PARAMS)]
    return vx, vy, theta_dot, np.sqrt(vx * vx + vy * vy + wn * wn)


def rk4_step(t, h, state, prm, *, rates=law_rates):
    """One classical RK4 step of ``rates`` from t to t + h: ``state`` is (x, y, theta) for
    :func:`law_rates`, (x, y, theta, path length) for :func:`path_rates`."""
    return _rk4(t, h, state, prm, rates)[0]


def _rk4(t, h, state, prm, rates):
    """(the state after the step, k1: the rates at its start)."""
    s0 = tuple(state)

    def at(tt, k=None, w=0.0):
        st = s0 if k is None else tuple(a + w * b for a, b in zip(s0, k, strict=True))
        return rates(tt, st[0], st[1], st[2], prm)

    k1 = at(t)
    k2 = at(t + h / 2, k1, h / 2)
    k3 = at(t + h / 2, k2, h / 2)
    k4 = at(t + h, k3, h)
    return tuple(s + h / 6 * (a + 2 * b + 2 * c + d)
                 for s, a, b, c, d in zip(s0, k1, k2, k3, k4, strict=True)), k1


#: Interior points of each step (fractions of it) where a track also gives the rates (on the
#: step's cubic Hermite interpolant of the node states and rates): the extremes of the
#: overload and the speed fall between the nodes.
SUBSTEPS = (0.25, 0.5, 0.75)


def _hermite(s, h, y0, r0, y1, r1):
    """The cubic Hermite interpolant at the fraction s of a step of length h (values y, rates
    r at both ends): the same operations as :func:`with_substeps`."""
    h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
    h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
    return h00 * y0 + h10 * h * r0 + h01 * y1 + h11 * h * r1


_STEPS = {}
_FLIGHTS = {}


def _step_function(path=False):
    if path not in _STEPS:
        m = 4 if path else 3
        # state and (unchanged) parameters; a path flight's carry w_n too (path_rates)
        acc = ca.SX.sym("y", m + len(PARAMS) + (1 if path else 0))
        th = ca.SX.sym("th", 2)  # t, h of the step
        prm = acc[m:]
        nxt = rk4_step(th[0], th[1], [acc[i] for i in range(m)], prm,
                       rates=path_rates if path else law_rates)
        _STEPS[path] = ca.Function(f"rk4_step_{int(path)}", [acc, th], [ca.vertcat(*nxt, prm)])
    return _STEPS[path]


_TRACK_STEPS = {}


def _track_step(inner):
    """One RK4 step of :func:`law_rates` that also gives the rates: at the step's start (k1)
    and at its end node (at the grid's next time, as a flight evaluated at that node has
    them), and with ``inner`` at the :data:`SUBSTEPS` of the step, on its cubic Hermite
    interpolant: (state and parameters after the step, [k1, the interior rates in time
    order, the end rates]): the rates in the order of :func:`with_substeps`'s points."""
    if inner not in _TRACK_STEPS:
        acc = ca.SX.sym("y", 3 + len(PARAMS))
        th = ca.SX.sym("th", 3)  # t, h of the step, and the next node's time
        prm = acc[3:]
        s0 = [acc[i] for i in range(3)]
        nxt, k1 = _rk4(th[0], th[1], s0, prm, law_rates)
        k_end = law_rates(th[2], nxt[0], nxt[1], nxt[2], prm)
        out = [*k1]
        if inner:
            for s in SUBSTEPS:
                y_s = [_hermite(s, th[1], a, b, c, d)
                       for a, b, c, d in zip(s0, k1, nxt, k_end, strict=True)]
                out += law_rates(th[0] + s * th[1], y_s[0], y_s[1], y_s[2], prm)
        out += k_end
        _TRACK_STEPS[inner] = ca.Function(f"rk4_track_step_{int(inner)}", [acc, th],
                                          [ca.vertcat(*nxt, prm), ca.vertcat(*out)])
    return _TRACK_STEPS[inner]


def track_chunk_function(n, *, inner=False):
    """The n-step track (:func:`_track_step`) as one mapaccum, named
    ``rk4_track_{n}_{0 or 1}``: (state and parameters, (t, h, t + h) of each step) ->
    [the state and parameters after each step, the rates of each step]."""
    return _track_step(inner).mapaccum(f"rk4_track_{n}_{int(inner)}", n, 1)


#: A step's start and its interior points, as fractions of it (0 first: t + 0 * h is t).
_FRACTIONS = np.array([0.0, *SUBSTEPS])


def fly_track(prm, state0, ts, *, inner=False):
    """The law's flight on the nodes ``ts`` (RK4, the same states as :func:`fly_law`) with the
    rates (vx, vy, theta_dot) at every node and, with ``inner``, at the :data:`SUBSTEPS` of
    every step: (states (3, k), times, rates (3, len(times))), the times those of the nodes
    or of :func:`with_substeps` (each node followed by its step's interior points)."""
    n = len(ts) - 1
    if n == 0:
        st = np.asarray(state0, dtype=float)[:, None]
        return st, ts, np.array(law_rates(ts, st[0], st[1], st[2], prm))
    th = np.empty((3, n))
    th[0] = ts[:-1]
    np.subtract(ts[1:], ts[:-1], out=th[1])
    th[2] = ts[1:]
    traj, rts = _tracks(n, inner)(np.concatenate([state0, prm]), th)
    states = np.empty((3, n + 1))
    states[:, 0] = state0
    states[:, 1:] = traj[:3]
    k = len(SUBSTEPS) + 1 if inner else 1
    rates = np.empty((3, k * n + 1))
    # each step's k points (its start, then its interior), 3 rates each: (k, 3, n) -> (3, n, k)
    rates[:, :-1].reshape(3, n, k)[...] = rts[:3 * k].reshape(k, 3, n).transpose(1, 2, 0)
    rates[:, -1] = rts[3 * k:, -1]
    if not inner:
        return states, ts, rates
    t_all = np.empty(k * n + 1)
    t_all[:-1].reshape(n, k)[...] = ts[:-1, None] + _FRACTIONS * th[1][:, None]
    t_all[-1] = ts[-1]
    return states, t_all, rates


def one_step(t, h, state, prm):
    """:func:`rk4_step` of :func:`law_rates` from t to t + h, evaluated by CasADi (the same
    step as one of a :func:`fly_law` flight; a fifth of the numpy step's cost): (3,) array."""
    return _chunk(1, False)(np.concatenate([state, prm]), (t, h))[0][:3]


def chunk_function(n, *, path=False):
    """The n-step flight as CasADi's mapaccum of the one-step function (named
    ``rk4_{n}_{0 or 1}``): what :func:`flight_function` evaluates, and what the compiled
    library holds for n = 2**k (:mod:`designer.compiled`)."""
    return _step_function(path).mapaccum(f"rk4_{n}_{int(path)}", n)


_CHUNKS = {}


def _chunk_kernel(prefix, n, flag, build):
    """The :func:`~designer.calls.kernel` of the n-step chunk ``build(n)`` (n = 2**k), cached:
    named ``{prefix}_{n}_{flag}``, or ``{prefix}_step_{flag}`` for one step (CasADi's
    mapaccum of one step is the step function itself)."""
    key = (prefix, n, flag)
    if key not in _CHUNKS:
        name = f"{prefix}_{n}_{int(flag)}" if n > 1 else f"{prefix}_step_{int(flag)}"
        _CHUNKS[key] = kernel(name, lambda: build(n))
    return _CHUNKS[key]


def _chunk(n, path):
    """The n-step flight (n = 2**k), compiled where the library has it."""
    return _chunk_kernel("rk4", n, path, lambda k: chunk_function(k, path=path))


def _run_chunks(chunk, acc, th, n):
    """The outputs of an n-step flight run as the 2**k-step chunks of n's binary digits, one
    after the other, each from the carry the one before ended on (``chunk(k)``: the k-step
    evaluator; ``acc``: the carry at the start; ``th``: the steps' columns): the chunks'
    outputs side by side, the first (the carries) as (len(acc), n)."""
    if 0 < n <= CHUNK_MOST and n & (n - 1) == 0:  # n = 2**k: one call
        res = chunk(n)(acc, th)
        return [res[0].reshape(len(acc), n), *(r.reshape(-1, n) for r in res[1:])]
    parts, j = [], 0
    for c in _binary(n):
        res = chunk(c)(acc, th[:, j:j + c])
        carry = res[0].reshape(len(acc), c)
        parts.append([carry, *(r.reshape(-1, c) for r in res[1:])])
        acc = carry[:, -1]
        j += c
    if len(parts) == 1:
        return parts[0]
    return [np.concatenate(cols, axis=1) for cols in zip(*parts, strict=True)]


#: An n-step flight is evaluated by the compiled library where the package has one of this model
#: (its 2**k-step flights, for the binary digits of n, one after the other: the same steps in the
#: same order; designer.compiled), else by CasADi's mapaccum of the one-step function (built in a
#: fraction of a millisecond); from its EXPAND_AFTER-th use in a process (long tables and sweeps) by
#: the same flight expanded into one SX function, which takes 3-22 ms to build for 64-256 steps and
#: is then ~40 % faster an evaluation (measured: 256 steps 137 -> 85 us, with the path length 173 ->
#: 96 us), so that it pays for itself after ~300 uses; expanding once a flight has been used that
#: often costs at most twice the best choice made knowing the future (the ski-rental rule). The same
#: operations in the same order: the same numbers bit for bit (tested). A pair design of the
#: examples, phase 2 included, uses each of its flights at most 4 times (measured). Flights of more
#: than EXPAND_MOST steps are never expanded: the build grows with the steps (76 ms for 1024).
EXPAND_AFTER = 300
EXPAND_MOST = 256
#: Largest flight of the compiled library: its flights are of 2**k steps, k in CHUNK_POWERS.
CHUNK_MOST = 1024
CHUNK_POWERS = range(CHUNK_MOST.bit_length())


class Flight:
    """One n-step flight function, called on numpy arrays through its buffer."""

    def __init__(self, n, path):
        self.n = n
        self.path = path
        self.expanded = False
        self.uses = 0
        # chunked: it runs as the compiled library's chunks (designer.calls.trusted); else
        # as one mapaccum in the virtual machine
        self.chunked = trusted()
        self._of = lambda c: _chunk(c, path)
        self.mapaccum = None if self.chunked else chunk_function(n, path=path)
        self._call = None if self.chunked else Evaluator(self.mapaccum)

    def __call__(self, acc, th):
        if self.chunked:
            return _run_chunks(self._of, acc, np.asarray(th, dtype=float), self.n)
        self.uses += 1
        if self.uses >= EXPAND_AFTER and not self.expanded and self.n <= EXPAND_MOST:
            self._call = Evaluator(self.mapaccum.expand())
            self.expanded = True
        # one step comes back as a flat column: always (len(acc), n), as the chunks give it
        return [r.reshape(len(acc), self.n) for r in self._call(acc, th)]


class _Tracks:
    """An n-step track (:func:`track_chunk_function`): the compiled library's 2**k-step
    chunks where it has them, else one mapaccum in the virtual machine."""

    def __init__(self, n, inner):
        self.n, self.inner = n, inner
        self._one = None
        self.chunked = trusted()
        self._of = lambda c: _track_chunk(c, inner)

    def __call__(self, acc, th):
        if self.chunked:
            return _run_chunks(self._of, acc, th, self.n)
        if self._one is None:
            self._one = Evaluator(track_chunk_function(self.n, inner=self.inner))
        a, r = self._one(acc, th)
        return a.reshape(len(acc), self.n), r.reshape(-1, self.n)


_TRACKS = {}


def _tracks(n, inner):
    if (n, inner) not in _TRACKS:
        _TRACKS[n, inner] = _Tracks(n, inner)
    return _TRACKS[n, inner]


def _track_chunk(n, inner):
    return _chunk_kernel("rk4_track", n, inner, lambda k: track_chunk_function(k, inner=inner))


def _binary(n):
    """n as chunks of 2**k steps, largest first (at most CHUNK_MOST each)."""
    if n < 1:
        raise ValueError(f"a flight needs at least one step, got {n}")
    big = min(CHUNK_MOST, 1 << (n.bit_length() - 1))
    return [big] * (n // big) + [1 << k for k in range(big.bit_length() - 2, -1, -1)
                                 if (n % big) >> k & 1]


def flight_function(n, *, path=False):
    """The n-step flight: (state and parameters, (t, h) of each step) -> [the state and
    parameters after each step] (built once per n and process; :data:`EXPAND_AFTER`). With
    ``path`` the state carries the path length flown as a fourth entry."""
    if (n, path) not in _FLIGHTS:
        _FLIGHTS[n, path] = Flight(n, path)
    return _FLIGHTS[n, path]


_COSINE = {}  # the grid's fractions of [t_a, t_b], by n


def cosine_grid(t_a, t_b, n):
    """n steps on [t_a, t_b], fine at both ends (the law turns hardest at the start, and
    the bearing moves fastest near the aim point at t_reach). Grids of n and 2n are nested."""
    w = _COSINE.get(n)
    if w is None:
        w = _COSINE[n] = (1.0 - np.cos(np.pi * np.arange(n + 1) / n)) / 2.0
    ts = t_a + (t_b - t_a) * w
    ts[0], ts[-1] = t_a, t_b
    return ts


def fly_law(prm, state0, ts):
    """States (3, len(ts)) of a UAV flown under the law on the nodes ``ts`` (RK4); with a
    fourth entry in ``state0``, the path length flown is integrated too (4, len(ts)), and
    ``prm`` may carry w_n after the law's parameters (:func:`path_rates`; 0 if left out)."""
    m = len(state0)
    if m == 4 and len(prm) == len(PARAMS):
        prm = np.append(prm, 0.0)  # in the plane: no speed along its normal
    n = len(ts) - 1
    out = np.empty((m, n + 1))
    out[:, 0] = state0
    if n == 0:
        return out
    th = np.vstack([ts[:-1], np.diff(ts)])
    res = flight_function(n, path=m == 4)(np.concatenate([state0, prm]), th)[0]
    out[:, 1:] = res[:m]
    return out


def with_substeps(tn, states, rates, substeps):
    """The nodes ``tn`` and, inside each step, the points at the fractions ``substeps`` of it,
    in time order: (times, states) with the states inside the steps on each step's cubic
    Hermite interpolant of the node states and their rates (``states``, ``rates``: (m, k))."""
    h = np.diff(tn)
    s_ = np.asarray(substeps)[:, None]
    h00, h10 = 2 * s_**3 - 3 * s_**2 + 1, s_**3 - 2 * s_**2 + s_
    h01, h11 = -2 * s_**3 + 3 * s_**2, s_**3 - s_**2
    inner = (h00 * states[:, None, :-1] + h10 * h * rates[:, None, :-1]
             + h01 * states[:, None, 1:] + h11 * h * rates[:, None, 1:])  # (m, sub, steps)
    t_all = np.concatenate([np.concatenate([tn[None, :-1], tn[:-1] + s_ * h]).T.ravel(), tn[-1:]])
    st_all = np.concatenate([states[:, None, :-1], inner], axis=1).transpose(0, 2, 1)
    st_all = np.concatenate([st_all.reshape(states.shape[0], -1), states[:, -1:]], axis=1)
    return t_all, st_all


def richardson(gap, ratio):
    """The error of the finer of two RK4 flights whose step counts differ by ``ratio`` (an
    integer, the grids nested), from the gap between them: gap / (ratio**4 - 1)."""
    return richardson_order(gap, ratio, 4)


def steps_factor(error, target):
    """By how much to multiply the steps (2 or 4) so that an RK4 flight whose error is
    ``error`` gets within half of ``target`` (error ~ steps**-4): one flight more instead of
    one per doubling."""
    return steps_factor_order(error, target, 4)


# ------------------------------------------------------------------ events (phase 2's end)
#: Secant iterations of :func:`event_function` (one after the other, a mapaccum): the
#: phase-2 flights of the examples need one, their last steps being short; a crossing in the
#: middle of a 64-step flight's step 4 to 6 (measured); a search not done within them is
#: finished by the caller.
EVENT_ITERATIONS = 8


def _event_g(t, state, rates, r_T, terminal):
    """The event function: the range less r_T (``terminal``), else d . v (the closing
    speed: positive while closing, it crosses to negative at the range minimum)."""
    r = np.sqrt(state[0] * state[0] + state[1] * state[1])
    return ca.if_else(terminal, r - r_T, -(state[0] * rates[0] + state[1] * rates[1]))


_EVENTS = {}


def _secant_iteration():
    """One iteration of the secant (Illinois) of :func:`event_function`, on its carry: the
    bracket (a, f(a), b, f(b)), the state at t0 + b, the side last replaced; then, carried
    unchanged, the step's start (state, parameters, t0), r_T, terminal and the tolerance.
    Once stopped (f(b) = 0 or the bracket within the tolerance) it leaves every number."""
    if "iteration" not in _EVENTS:
        c = ca.SX.sym("c", 8 + 3 + len(PARAMS) + 4)
        a, fa, b, fb = c[0], c[1], c[2], c[3]
        yb, side = [c[4], c[5], c[6]], c[7]
        y0 = [c[8], c[9], c[10]]
        prm = c[11:11 + len(PARAMS)]
        t0, r_T, terminal, tol = (c[11 + len(PARAMS) + i] for i in range(4))
        go = ca.logic_not(ca.logic_or(fb == 0.0, ca.fabs(b - a) <= tol))
        m = b - fb * (b - a) / (fb - fa)
        ym = rk4_step(t0, m, y0, prm)
        fm = _event_g(t0 + m, ym, law_rates(t0 + m, ym[0], ym[1], ym[2], prm), r_T, terminal)
        left = (fm > 0.0) == (fa > 0.0)  # the new point replaces a
        sel = ca.if_else
        a_n = sel(left, m, a)
        fa_n = sel(left, fm, sel(side == 1.0, fa / 2.0, fa))
        b_n = sel(left, b, m)
        fb_n = sel(left, sel(side == -1.0, fb / 2.0, fb), fm)
        yb_n = [sel(left, p, q) for p, q in zip(yb, ym, strict=True)]
        side_n = sel(left, -1.0, 1.0)
        out = [sel(go, n, o) for n, o in zip([a_n, fa_n, b_n, fb_n, *yb_n, side_n],
                                             [a, fa, b, fb, *yb, side], strict=True)]
        _EVENTS["iteration"] = ca.Function("rk4_secant_iteration", [c],
                                           [ca.vertcat(*out, c[8:])])
    return _EVENTS["iteration"]


def event_function(iterations=EVENT_ITERATIONS):
    """The crossing of an event inside one RK4 step of :func:`law_rates`, by the secant
    (Illinois) on the step's length, ``iterations`` of it (:func:`_secant_iteration`, one
    after the other; named ``rk4_event_{iterations}``): (state and parameters at the step's
    start, (t0, h, t1, r_T, terminal)) -> [done, the length h* found, the state at t0 + h*,
    its rates (vx, vy, theta_dot), then the rates at the :data:`SUBSTEPS` of the step
    [t0, t0 + h*] on its cubic Hermite interpolant]. ``t1`` is the next node's time (the
    stopping rule's scale), ``terminal`` 1 for the range down to r_T, 0 for the range
    minimum (:func:`_event_g`).

    The secant starts from the bracket [0, h] and stops, as :class:`designer.flight.phase2`'s
    did in Python, once g(b) = 0 or the bracket is 4 eps * max(t1, 1) wide; ``done`` is 0
    when it had not stopped within ``iterations``. Where it stopped, later iterations leave
    every number as it was (the same numbers as the Python loop)."""
    if iterations not in _EVENTS:
        acc = ca.MX.sym("y", 3 + len(PARAMS))
        ev = ca.MX.sym("ev", 5)
        t0, hb, t1, r_T, terminal = (ev[i] for i in range(5))
        prm = acc[3:]
        y0 = [acc[i] for i in range(3)]
        k1 = law_rates(t0, y0[0], y0[1], y0[2], prm)
        yb = rk4_step(t0, hb, y0, prm)
        fb = _event_g(t0 + hb, yb, law_rates(t0 + hb, yb[0], yb[1], yb[2], prm), r_T,
                      terminal)
        fa = _event_g(t0, y0, k1, r_T, terminal)
        tol = 4 * np.finfo(float).eps * ca.fmax(t1, 1.0)
        c = ca.vertcat(0.0, fa, hb, fb, *yb, 0.0, acc, t0, r_T, terminal, tol)
        if iterations:
            it = _secant_iteration()
            c = it.mapaccum(f"rk4_secant_{iterations}", iterations)(c)[:, iterations - 1]
        a, b, fb, yb = c[0], c[2], c[3], [c[4], c[5], c[6]]
        done = ca.logic_or(fb == 0.0, ca.fabs(b - a) <= tol)
        t_end = t0 + b
        r_end = law_rates(t_end, yb[0], yb[1], yb[2], prm)
        h = t_end - t0
        inner = []
        for s in SUBSTEPS:
            y_s = [_hermite(s, h, p, q, u, w) for p, q, u, w in zip(y0, k1, yb, r_end,
                                                                      strict=True)]
            inner += law_rates(t0 + s * h, y_s[0], y_s[1], y_s[2], prm)
        out = ca.vertcat(done, b, *yb, *r_end, *inner)
        _EVENTS[iterations] = ca.Function(f"rk4_event_{iterations}", [acc, ev], [out])
    return _EVENTS[iterations]


def locate_event(t0, t1, state, prm, r_T, terminal, *, iterations=EVENT_ITERATIONS):
    """The event (:func:`event_function`) inside the RK4 step from (t0, ``state``) to the
    node at t1: (done, h*, the state at t0 + h* (3,), its rates (3,), the rates at the
    step's :data:`SUBSTEPS` (3, len(SUBSTEPS))). Compiled where the library has it."""
    key = ("event", iterations)
    if key not in _CHUNKS:
        _CHUNKS[key] = kernel(f"rk4_event_{iterations}", lambda: event_function(iterations))
    acc = np.empty(3 + len(PARAMS))
    acc[:3] = state
    acc[3:] = prm
    out = _CHUNKS[key](acc, (t0, t1 - t0, t1, r_T, 1.0 if terminal else 0.0))[0]
    return (bool(out[0]), float(out[1]), out[2:5], out[5:8],
            out[8:].reshape(len(SUBSTEPS), 3).T)


# ------------------------------------------------------------- eighth order (the switch)
#: The eighth-order solution of Dormand and Prince's DOP853 (E. Hairer, S. P. Norsett and
#: G. Wanner, Solving Ordinary Differential Equations I, 2nd ed., 1993, section II.10; the
#: coefficients as scipy.integrate's DOP853 has them, to the last bit), 12 stages, flown here
#: with fixed steps: its nodes, its matrix by rows (the nonzero entries, (column, value)) and
#: its weights. A flight of n steps is ~n**-8 accurate (measured on the switch's flights of
#: the examples: from 8 to 16 steps the error falls 260-450 times, from 16 to 32 170-260
#: times where it is still above the rounding), where RK4's is n**-4: the state at the
#: switch to 1e-11 takes 16 steps where RK4 took 256.
DP8_C = (0.0, 0.05260015195876773, 0.0789002279381516, 0.1183503419072274, 0.2816496580927726,
         0.3333333333333333, 0.25, 0.3076923076923077, 0.6512820512820513, 0.6, 0.8571428571428571,
         1.0)
DP8_A = (
    (),
    ((0, 0.05260015195876773),),
    ((0, 0.0197250569845379), (1, 0.0591751709536137)),
    ((0, 0.02958758547680685), (2, 0.08876275643042054)),
    ((0, 0.2413651341592667), (2, -0.8845494793282861), (3, 0.924834003261792)),
    ((0, 0.037037037037037035), (3, 0.17082860872947386), (4, 0.12546768756682242)),
    ((0, 0.037109375), (3, 0.17025221101954405), (4, 0.06021653898045596), (5, -0.017578125)),
    ((0, 0.03709200011850479), (3, 0.17038392571223998), (4, 0.10726203044637328),
     (5, -0.015319437748624402), (6, 0.008273789163814023)),
    ((0, 0.6241109587160757), (3, -3.3608926294469414), (4, -0.868219346841726),
     (5, 27.59209969944671), (6, 20.154067550477894), (7, -43.48988418106996)),
    ((0, 0.47766253643826434), (3, -2.4881146199716677), (4, -0.590290826836843),
     (5, 21.230051448181193), (6, 15.279233632882423), (7, -33.28821096898486),
     (8, -0.020331201708508627)),
    ((0, -0.9371424300859873), (3, 5.186372428844064), (4, 1.0914373489967295),
     (5, -8.149787010746927), (6, -18.52006565999696), (7, 22.739487099350505),
     (8, 2.4936055526796523), (9, -3.0467644718982196)),
    ((0, 2.273310147516538), (3, -10.53449546673725), (4, -2.0008720582248625),
     (5, -17.9589318631188), (6, 27.94888452941996), (7, -2.8589982771350235),
     (8, -8.87285693353063), (9, 12.360567175794303), (10, 0.6433927460157636)),
)
DP8_B = ((0, 0.054293734116568765), (5, 4.450312892752409), (6, 1.8915178993145003),
         (7, -5.801203960010585), (8, 0.3111643669578199), (9, -0.1521609496625161),
         (10, 0.20136540080403034), (11, 0.04471061572777259))


def _dot(row, ks, i):
    """sum of a * ks[j][i] over the (j, a) of ``row``, left to right."""
    (j, a), *rest = row
    out = a * ks[j][i]
    for j, a in rest:
        out = out + a * ks[j][i]
    return out


def rk8_step(t, h, state, prm, *, rates=path_rates):
    """One step of the eighth-order Runge-Kutta method of :data:`DP8_A` of ``rates``
    from t to t + h: ``state`` is (x, y, theta, path length) for :func:`path_rates`,
    (x, y, theta) for :func:`law_rates` (numpy or CasADi, as :func:`rk4_step`)."""
    s0 = tuple(state)
    ks = []
    for c, row in zip(DP8_C, DP8_A, strict=True):
        st = tuple(y + h * _dot(row, ks, i) for i, y in enumerate(s0)) if row else s0
        ks.append(rates(t + c * h, st[0], st[1], st[2], prm))
    return tuple(y + h * _dot(DP8_B, ks, i) for i, y in enumerate(s0))


_STEPS8 = {}


def rk8_chunk_function(n, *, path=True):
    """The n-step :func:`rk8_step` flight as a mapaccum (named ``rk8_{n}_{0 or 1}``), as
    :func:`chunk_function` for RK4: (state and parameters, (t, h) of each step) -> [the state
    and parameters after each step]; with ``path`` the state carries the path length and
    the parameters w_n (:func:`path_rates`)."""
    if path not in _STEPS8:
        m = 4 if path else 3
        acc = ca.SX.sym("y", m + len(PARAMS) + (1 if path else 0))
        th = ca.SX.sym("th", 2)
        prm = acc[m:]
        nxt = rk8_step(th[0], th[1], [acc[i] for i in range(m)], prm,
                       rates=path_rates if path else law_rates)
        _STEPS8[path] = ca.Function(f"rk8_step_{int(path)}", [acc, th], [ca.vertcat(*nxt, prm)])
    if (n, path) not in _STEPS8:
        _STEPS8[n, path] = _STEPS8[path].mapaccum(f"rk8_{n}_{int(path)}", n)
    return _STEPS8[n, path]


def _rk8_chunk(n, path):
    return _chunk_kernel("rk8", n, path, lambda k: rk8_chunk_function(k, path=path))


def fly_rk8(prm, state0, ts):
    """:func:`fly_law` by :func:`rk8_step`: the states (m, len(ts)) on the nodes ``ts``,
    with the path length as a fourth entry of ``state0`` (and w_n after the law's parameters
    in ``prm``; 0 if left out). Flown as the 2**k-step chunks of n's binary digits, one after
    the other (compiled where the library has them)."""
    m = len(state0)
    if m == 4 and len(prm) == len(PARAMS):
        prm = np.append(prm, 0.0)
    n = len(ts) - 1
    out = np.empty((m, n + 1))
    out[:, 0] = state0
    if n == 0:
        return out
    th = np.empty((2, n))
    th[0] = ts[:-1]
    np.subtract(ts[1:], ts[:-1], out=th[1])
    traj = _run_chunks(lambda c: _rk8_chunk(c, m == 4), np.concatenate([state0, prm]), th, n)
    out[:, 1:] = traj[0][:m]
    return out


def grid_nodes(t_a, t_b, n):
    """The nodes of :func:`cosine_grid` (t_a, t_b, n) as CasADi expressions: the same
    numbers (t_a + (t_b - t_a) times the same fractions, the ends exactly t_a and t_b)."""
    if n not in _COSINE:
        cosine_grid(0.0, 1.0, n)
    return ca.vertcat(t_a, t_a + (t_b - t_a) * ca.DM(_COSINE[n][1:-1]), t_b)


def grid_steps(ts):
    """The (t, h, t + h) rows (3, n) of the n steps between the nodes ``ts`` (n + 1)."""
    n = ts.numel() - 1
    t, t_next = ts[:n], ts[1:]
    return ca.horzcat(t, t_next - t, t_next).T


def _grid_th(T, n):
    """The (t, h, t + h) rows (3, n) of :func:`cosine_grid` (0, T, n), as CasADi
    expressions of T (:func:`grid_nodes`)."""
    return grid_steps(grid_nodes(0.0, T, n))


#: The flights to the switch flown in one call (:func:`switch_function`): their steps.
SWITCH_PAIR = (8, 16)


def switch_function(pair=SWITCH_PAIR):
    """The two :func:`rk8_step` flights with the path length (:func:`path_rates`) on the
    cosine grids of ``pair`` steps to T in one function (named ``rk8_switch_{n1}_{n2}``):
    (state (4) and parameters with w_n, T) -> [the first flight's end (4), the second's
    (4), the law's rates (vx, vy, theta_dot) there], the numbers of :func:`fly_rk8`."""
    acc0 = ca.MX.sym("y", 4 + len(PARAMS) + 1)
    T = ca.MX.sym("T")
    ends = []
    for n in pair:
        traj = rk8_chunk_function(n, path=True)(acc0, _grid_th(T, n)[:2, :])
        ends.append(traj[:4, n - 1])
    e, prm = ends[-1], acc0[4:4 + len(PARAMS)]
    rates = law_rates(T, e[0], e[1], e[2], prm)
    return ca.Function(f"rk8_switch_{pair[0]}_{pair[1]}", [acc0, T],
                       [ca.vertcat(*ends, *rates)])


def fly_switch(prm, state0, T, *, pair=SWITCH_PAIR):
    """:func:`switch_function` (compiled where the library has it): an array of the first
    flight's end (4), the second's (4) and the rates at the second's end (3)."""
    key = ("switch", pair)
    if key not in _CHUNKS:
        _CHUNKS[key] = kernel(f"rk8_switch_{pair[0]}_{pair[1]}", lambda: switch_function(pair))
    acc = np.empty(4 + len(PARAMS) + 1)
    acc[:4] = state0
    acc[4:4 + len(prm)] = prm
    acc[4 + len(prm):] = 0.0  # in the plane: no speed along its normal
    return _CHUNKS[key](acc, (T,))[0]


def richardson_order(gap, ratio, order):
    """The error of the finer of two flights of a method of ``order`` whose step counts
    differ by ``ratio`` (the grids nested), from their gap: gap / (ratio**order - 1)."""
    return gap / (ratio**order - 1.0)


def steps_factor_order(error, target, order):
    """By how much to multiply the steps (2 or 4) so that a flight of a method of ``order``
    whose error is ``error`` (~ steps**-order) gets within half of ``target``."""
    need = (2.0 * error / target) ** (1.0 / order) if target > 0.0 else np.inf
    return 4 if need > 2.0 else 2


# ------------------------------------------------- phase 2's leg in one call (flight + end)
#: Entries of the carry of :func:`leg_function` after the state and the parameters: r_T;
#: found, kind (1 terminal, 0 closest), t0, t1 and the state at t0 of the step with the
#: first event; then, with the peak, the scan of |heading rate| (best, the samples before
#: and after it, the last sample, whether the best waits for its next, and a checksum).
_LEG_HIT = ("r_T", "found", "kind", "t0", "t1", "x0", "y0", "theta0")
_LEG_SCAN = ("bt", "bn", "pt", "pn", "has_prev", "nt", "nn", "has_next", "lt", "ln",
             "has_last", "waits", "sum")
#: What :func:`fly_leg` returns, in order (one vector).
LEG_OUT = ("found", "kind", "done", "h", "x", "y", "theta", "vx", "vy", "theta_dot", "t0",
           "t1")
LEG_PEAK_OUT = ("bt", "bn", "pt", "pn", "has_prev", "nt", "nn", "has_next", "sum")


def range_terms(r, w):
    """|r|^2 and r . w (half the rate of |r|^2) of the separation r and its rate w (their
    components in axis order: numpy rows (dim, k), or CasADi symbols), summed in that order:
    what a pass measures at each node, in numpy and in one call (designer.flight.passes)."""
    sq, g = r[0] * r[0], r[0] * w[0]
    for i in range(1, len(r)):
        sq = sq + r[i] * r[i]
        g = g + r[i] * w[i]
    return sq, g


def _where(cond, a, b):
    """a where ``cond``, else b: ``casadi.if_else`` on symbols, a branch on floats."""
    if isinstance(cond, (ca.SX, ca.MX)):
        return ca.if_else(cond, a, b)
    return a if cond else b


def _both(a, b):
    """a and b: ``casadi.logic_and`` on symbols, ``and`` on floats."""
    if isinstance(a, (ca.SX, ca.MX)) or isinstance(b, (ca.SX, ca.MX)):
        return ca.logic_and(a, b)
    return bool(a) and bool(b)


def peak_of_three(t0, t1, t2, y0, y1, y2, *, neighbours=True):
    """y1, the largest of three samples (at t0 < t1 < t2), or the top of the parabola
    through them when that is higher and between t0 and t2; y1 without ``neighbours`` (the
    largest sample at an end of its scan). Floats, or CasADi symbols (the passes' and phase
    2's scans refine their peaks with these same lines)."""
    den = (t0 - t1) * (t0 - t2) * (t1 - t2)
    ok = _both(neighbours, den != 0.0)
    safe = _where(ok, den, 1.0)
    A = (t2 * (y1 - y0) + t1 * (y0 - y2) + t0 * (y2 - y1)) / safe
    B = (t2 ** 2 * (y0 - y1) + t1 ** 2 * (y2 - y0) + t0 ** 2 * (y1 - y2)) / safe
    ok = _both(ok, A < 0.0)
    tv = -B / (2 * _where(ok, A, -1.0))
    ok = _both(ok, _both(t0 <= tv, tv <= t2))
    if ok is False:  # floats: no top to compare (and none computed: it may overflow)
        return y1
    top = y1 + A * (tv - t1) ** 2 + (2 * A * t1 + B) * (tv - t1)
    return _where(_both(ok, top > y1), top, y1)


def peak(ts, n):
    """Largest of the samples n at the times ts (arrays), refined by :func:`peak_of_three`
    through its neighbours."""
    k = int(np.argmax(n))
    if 0 < k < n.size - 1:
        return peak_of_three(*ts[k - 1:k + 2].tolist(), *n[k - 1:k + 2].tolist())
    return float(n[k])


def _scan_push(v, t_s, n_s, active):
    """The sample (t_s, n_s) into the scan ``v`` (a dict of :data:`_LEG_SCAN`) when
    ``active``: the first largest sample, with its neighbours (what
    :func:`designer.flight.validate._peak` refines), as np.argmax picks it."""
    sel = ca.if_else
    nxt = ca.logic_and(active, v["waits"])
    v["nt"], v["nn"] = sel(nxt, t_s, v["nt"]), sel(nxt, n_s, v["nn"])
    v["has_next"], v["waits"] = sel(nxt, 1.0, v["has_next"]), sel(nxt, 0.0, v["waits"])
    better = ca.logic_and(active, n_s > v["bn"])
    v["pt"], v["pn"] = sel(better, v["lt"], v["pt"]), sel(better, v["ln"], v["pn"])
    v["has_prev"] = sel(better, v["has_last"], v["has_prev"])
    v["bt"], v["bn"] = sel(better, t_s, v["bt"]), sel(better, n_s, v["bn"])
    v["has_next"], v["waits"] = sel(better, 0.0, v["has_next"]), sel(better, 1.0, v["waits"])
    v["lt"], v["ln"] = sel(active, t_s, v["lt"]), sel(active, n_s, v["ln"])
    v["has_last"] = sel(active, 1.0, v["has_last"])
    v["sum"] = sel(active, v["sum"] + n_s, v["sum"])


def step_from_rates(t, h, t_next, s0, k1, prm):
    """The RK4 step of :func:`law_rates` from t to t + h from the state ``s0`` and its rates
    ``k1`` (carried from the step before: the same numbers it would compute), with the
    rates at its end node (at ``t_next``): (state after the step, its rates)."""
    def at(tt, k, w):
        st = tuple(a + w * b for a, b in zip(s0, k, strict=True))
        return law_rates(tt, st[0], st[1], st[2], prm)

    k2 = at(t + h / 2, k1, h / 2)
    k3 = at(t + h / 2, k2, h / 2)
    k4 = at(t + h, k3, h)
    nxt = tuple(y + h / 6 * (a + 2 * b + 2 * c + d)
                for y, a, b, c, d in zip(s0, k1, k2, k3, k4, strict=True))
    return nxt, law_rates(t_next, nxt[0], nxt[1], nxt[2], prm)


def _turn_rate(theta_dot, t, prm):
    """|d psi / dt| of the law of ``prm`` (models.law.OffsetGains.heading_rate)."""
    return np.abs(OffsetLaw.from_params(prm).heading_rate(theta_dot, t))


_LEG_STEPS = {}


def _leg_step(peak):
    """One step of :func:`leg_function` from a node whose rates (k1) and |heading rate|
    come in the carry: the RK4 step (k2 to k4 as :func:`_rk4` has them) and its end's rates
    and |heading rate| (carried to the next step: the same numbers :func:`_track_step`
    computes twice, at a step's end and at the next one's start); the first node after the
    first where the range is down to r_T or is rising (d . v < 0) recorded with its step;
    with ``peak`` the step's samples (its start node and, on its cubic Hermite interpolant,
    its :data:`SUBSTEPS`) scanned while no event was met (the event's own step is scanned
    after it is located). Common subexpressions evaluated once (casadi.cse: the same
    numbers)."""
    if peak not in _LEG_STEPS:
        m = 7 + len(PARAMS) + len(_LEG_HIT) + (len(_LEG_SCAN) if peak else 0)
        acc = ca.SX.sym("y", m)
        th = ca.SX.sym("th", 3)
        t, h, t_next = th[0], th[1], th[2]
        s0 = [acc[i] for i in range(3)]
        k1 = tuple(acc[3 + i] for i in range(3))
        n0 = acc[6]
        prm = acc[7:7 + len(PARAMS)]
        hit = dict(zip(_LEG_HIT, (acc[7 + len(PARAMS) + i] for i in range(len(_LEG_HIT))),
                       strict=True))

        nxt, k_end = step_from_rates(t, h, t_next, s0, k1, prm)
        n_end = _turn_rate(k_end[2], t_next, prm)
        r = np.sqrt(nxt[0] * nxt[0] + nxt[1] * nxt[1])
        terminal = r <= hit["r_T"]
        event = ca.logic_or(terminal, -(nxt[0] * k_end[0] + nxt[1] * k_end[1]) < 0.0)
        new = ca.logic_and(ca.logic_not(hit["found"]), event)
        sel = ca.if_else
        out = dict(hit)
        out["kind"] = sel(new, terminal, hit["kind"])
        out["t0"], out["t1"] = sel(new, t, hit["t0"]), sel(new, t_next, hit["t1"])
        for key, a in zip(("x0", "y0", "theta0"), s0, strict=True):
            out[key] = sel(new, a, hit[key])
        out["found"] = ca.logic_or(hit["found"], event)
        carry = [*nxt, *k_end, n_end, prm, *(out[k] for k in _LEG_HIT)]
        if peak:
            base = 7 + len(PARAMS) + len(_LEG_HIT)
            v = {k: acc[base + i] for i, k in enumerate(_LEG_SCAN)}
            before = ca.logic_not(hit["found"])
            _scan_push(v, t, n0, before)
            whole = ca.logic_and(before, ca.logic_not(event))  # its step not the event's
            for s in SUBSTEPS:
                y_s = [_hermite(s, h, a, b, c, d) for a, b, c, d in zip(s0, k1, nxt, k_end,
                                                                          strict=True)]
                t_s = t + s * h
                _scan_push(v, t_s, _turn_rate(law_rates(t_s, y_s[0], y_s[1], y_s[2], prm)[2],
                                              t_s, prm), whole)
            carry += [v[k] for k in _LEG_SCAN]
        _LEG_STEPS[peak] = ca.Function(f"rk4_leg_step_{int(peak)}", [acc, th],
                                       [ca.cse(ca.vertcat(*carry))])
    return _LEG_STEPS[peak]


#: Steps of the inner chunk of :func:`_fold`.
FOLD_CHUNK = 16


def _fold(step, n, name):
    """The carry after n steps of ``step`` (a mapaccum's last column), as chunks of
    :data:`FOLD_CHUNK` steps folded in turn: the same steps in the same order, without the
    whole n-step trajectory in the work memory (16 columns at a time, not n: the function's
    memory stays in the cache)."""
    k = FOLD_CHUNK
    if n <= k or n % k:
        return _Last(step.mapaccum(name, n), n)
    acc = ca.MX.sym("acc", step.size1_in(0))
    th = ca.MX.sym("th", step.size1_in(1), k)
    inner = ca.Function(f"{name}_chunk", [acc, th], [step.mapaccum(f"{name}_{k}", k)(acc, th)
                                                       [:, k - 1]])
    return _Last(inner.mapaccum(name, n // k), n // k)


class _Last:
    """A mapaccum called for its last column only."""

    def __init__(self, f, n):
        self.f, self.n = f, n

    def __call__(self, acc, th):
        return self.f(acc, th)[:, self.n - 1]


_LEG_FUNCS = {}


def leg_function(n, *, peak=False):
    """Phase 2's n-step RK4 leg in one function (named ``rk4_leg_{n}_{0 or 1}``): the flight
    of :func:`fly_track` on the nodes, its first event after the first node (the range down
    to r_T, else its minimum) located by :func:`event_function` on that step, and with
    ``peak`` the largest |heading rate| on the nodes and inside the steps up to the event
    (and inside the event's own step, and at the event), with its two neighbouring samples:
    what designer.flight.phase2 computed in numpy from the flight's rates, in one call.

    (state, parameters, r_T; T, the grid's end: :func:`cosine_grid` (0, T, n)) ->
    [:data:`LEG_OUT` (and :data:`LEG_PEAK_OUT` with ``peak``)]. ``found`` 0: no event on
    the nodes (the caller extends the flight); ``done`` 0: the secant did not finish within
    its iterations."""
    if (n, peak) in _LEG_FUNCS:
        return _LEG_FUNCS[n, peak]
    acc0 = ca.MX.sym("y", 3 + len(PARAMS) + 1)
    T = ca.MX.sym("T")
    th = _grid_th(T, n)
    init = [0.0] * (len(_LEG_HIT) - 1 + (len(_LEG_SCAN) if peak else 0))
    if peak:
        init[len(_LEG_HIT) - 1 + _LEG_SCAN.index("bn")] = -1.0  # below any |rate|
    y0, prm0, t0 = acc0[:3], acc0[3:3 + len(PARAMS)], th[0, 0]
    k1 = law_rates(t0, y0[0], y0[1], y0[2], prm0)  # the first node's rates
    last = _fold(_leg_step(peak), n, f"rk4_leg_scan_{n}_{int(peak)}")(
        ca.vertcat(y0, *k1, _turn_rate(k1[2], t0, prm0), acc0[3:], *init), th)
    base = 7 + len(PARAMS)
    hit = {k: last[base + i] for i, k in enumerate(_LEG_HIT)}
    prm = last[7:base]
    ev = event_function()(ca.vertcat(hit["x0"], hit["y0"], hit["theta0"], prm),
                          ca.vertcat(hit["t0"], hit["t1"] - hit["t0"], hit["t1"], hit["r_T"],
                                     hit["kind"]))
    done, b = ev[0], ev[1]
    out = [hit["found"], hit["kind"], done, b, ev[2], ev[3], ev[4], ev[5], ev[6], ev[7],
           hit["t0"], hit["t1"]]
    if peak:
        v = {k: last[base + len(_LEG_HIT) + i] for i, k in enumerate(_LEG_SCAN)}
        t0 = hit["t0"]
        t_end = t0 + b
        found = hit["found"] > 0.5
        for i, s in enumerate(SUBSTEPS):
            t_s = t0 + s * (t_end - t0)
            _scan_push(v, t_s, _turn_rate(ev[8 + 3 * i + 2], t_s, prm), found)
        _scan_push(v, t_end, _turn_rate(ev[7], t_end, prm), found)
        out += [v[k] for k in LEG_PEAK_OUT]
    _LEG_FUNCS[n, peak] = ca.Function(f"rk4_leg_{n}_{int(peak)}", [acc0, T],
                                      [ca.vertcat(*out)])
    return _LEG_FUNCS[n, peak]


def fly_leg(prm, state0, T, n, r_T, *, peak=False):
    """:func:`leg_function` on :func:`cosine_grid` (0, T, n) (compiled where the library
    has it): the list of :data:`LEG_OUT` (and :data:`LEG_PEAK_OUT`), floats."""
    key = ("leg", n, peak)
    if key not in _CHUNKS:
        _CHUNKS[key] = kernel(f"rk4_leg_{n}_{int(peak)}", lambda: leg_function(n, peak=peak))
    acc = np.empty(3 + len(PARAMS) + 1)
    acc[:3] = state0
    acc[3:-1] = prm
    acc[-1] = r_T
    return _CHUNKS[key](acc, (T,))[0].tolist()


#: Phase 2's first two legs, flown in one call (:func:`leg_pair_function`): their steps.
LEG_PAIR = (64, 256)
#: The legs after them, each in one call (:func:`leg_function`, with the peak): a flight
#: that needs more steps than 256 multiplies them by 2 or 4 (designer.flight.phase2); what
#: the compiled library holds, and what phase 2 flies so (others by designer.flight.phase2's
#: leg in numpy).
LEG_SIZES = (512, 1024)


def leg_pair_function(pair=LEG_PAIR):
    """The legs of :func:`leg_function` of ``pair`` steps, the first without the peak, the
    second with it, in one function (named ``rk4_legs_{n1}_{n2}``): (state, parameters,
    r_T; T) -> [the first's :data:`LEG_OUT`, the second's :data:`LEG_OUT` and
    :data:`LEG_PEAK_OUT`]."""
    acc0 = ca.MX.sym("y", 3 + len(PARAMS) + 1)
    T = ca.MX.sym("T")
    outs = [leg_function(n, peak=i == 1)(acc0, T) for i, n in enumerate(pair)]
    return ca.Function(f"rk4_legs_{pair[0]}_{pair[1]}", [acc0, T], [ca.vertcat(*outs)])


def fly_leg_pair(prm, state0, T, r_T, *, pair=LEG_PAIR):
    """:func:`leg_pair_function` (compiled where the library has it): the two lists of
    :func:`fly_leg`."""
    key = ("legs", pair)
    if key not in _CHUNKS:
        _CHUNKS[key] = kernel(f"rk4_legs_{pair[0]}_{pair[1]}", lambda: leg_pair_function(pair))
    acc = np.empty(3 + len(PARAMS) + 1)
    acc[:3] = state0
    acc[3:-1] = prm
    acc[-1] = r_T
    out = _CHUNKS[key](acc, (T,))[0].tolist()
    return out[:len(LEG_OUT)], out[len(LEG_OUT):]


def kernel_functions():
    """The functions of this module the designer compiles (looked up by their names,
    :func:`designer.calls.kernel`): the flights and tracks of 2**k steps (k in
    :data:`CHUNK_POWERS`), phase 2's event, the eighth-order flights to the switch and the
    switch's pair, and phase 2's legs."""
    out = []
    for path in (False, True):
        out += [chunk_function(2**k, path=path) for k in CHUNK_POWERS]
    for inner in (False, True):
        out += [track_chunk_function(2**k, inner=inner) for k in CHUNK_POWERS]
    out.append(event_function())  # phase 2's end (designer.flight.phase2)
    # the eighth-order flights to the switch (designer.flight.tracks.state_at)
    out += [rk8_chunk_function(2**k, path=True) for k in CHUNK_POWERS]
    out.append(switch_function())  # its first two flights in one call
    # phase 2's legs in one call each: the first two together, then the finer ones
    out.append(leg_pair_function())
    out += [leg_function(n, peak=True) for n in LEG_SIZES]
    return out
