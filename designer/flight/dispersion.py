"""The Monte Carlo flight of a design under the errors of real flight (docs/dispersion.md).

Every run is flown n-body over the whole flight: each UAV flies straight until its (delayed)
start, then its phase-1 law (:class:`models.law.OffsetLaw`, evaluated on arrays of runs),
then holds its velocity, then (with a target) its phase-2 law back to the target, then holds
again. The runs are the array axis: every UAV of every run is one column, so one step of the
fixed-step RK4 advances all of them at once.

Errors (CONTRACT.md section 8): the law is fed the *measured* own position (true + a bias per
run + white noise redrawn every ``update_s`` and held between) and the *measured* line of
sight (the bearing from the measured position, plus its bias and held white noise); the
heading follows the command through a first-order lag whose rate is clipped at the UAV's
overload limit; the UAV flies (1 + eps) times its designed velocity; one wind per run is added
to every ground velocity. The law ends when the measured range to the aim point (in the law's
plane) is down to the terminal radius ``terminal_fraction * R`` or at t_reach, whichever first
("law_end": "range"); the velocity is then held. Events inside a step (start, law end,
switch to phase 2) split that step at the event, so that with every error zero a run is the
nominal flight, to the RK4's accuracy at the step (tests/test_dispersion_flight.py).

The separation of every pair is measured at every step end and, between two, at the closest
point of the step's straight-line motion from its start; after the last event the straight
tails are solved in closed form.
"""

from dataclasses import dataclass

import numpy as np

from models.law import G0, OffsetGains, OffsetLaw, sight_rate

#: The largest integration step (s): the step is the guidance update (default 0.01 s), or an
#: even part of it no longer than this.
MAX_STEP_S = 0.05
PRESTART, LAW1, HELD1, LAW2, HELD2 = range(5)
#: A law counted as ended on range when its end came this much before t_reach (s).
EARLY_S = 1e-3


@dataclass(frozen=True)
class Leg:
    """One law of one UAV, in world vectors of the scenario's dimension."""

    gains: tuple  # (N, b0, b1, c)
    speed: float  # V
    frame_velocity: np.ndarray  # w
    aim_point: np.ndarray  # a at the law's start
    basis: tuple  # (e1, e2)
    theta0: float
    psi0: float
    t_reach: float  # from the law's start
    end_radius: float  # terminal_fraction * R
    start: float = 0.0  # the law's start from t0 (phase 2: its switch time)


@dataclass(frozen=True)
class UavPlan:
    """What the Monte Carlo flight needs of one UAV of a result."""

    name: str
    position: np.ndarray
    velocity: np.ndarray
    max_overload_g: float
    radius: float
    law1: Leg | None = None
    law2: Leg | None = None
    target: np.ndarray | None = None
    cooperative: bool = True


def _dot(a, b):
    """a . b over the first axis (the dimension: 2 or 3 rows), row by row."""
    out = a[0] * b[0]
    for k in range(1, a.shape[0]):
        out += a[k] * b[k]
    return out


def _wrap(z):
    return (z + np.pi) % (2.0 * np.pi) - np.pi


class _Columns:
    """The per-column (UAV x run) parameters and state of a campaign."""

    def __init__(self, plans, errors, runs, rng, dim, wind_mps, comply=None):
        U, R = len(plans), runs
        self.U, self.R, self.M, self.D = U, R, U * R, dim
        M = self.M

        def rep(vals):  # per UAV -> per column (UAV-major)
            return np.repeat(np.asarray(vals, dtype=float), R, axis=-1)

        e = errors
        # the draws, in a fixed order (standard variates scaled: common random numbers)
        u_delay = rng.random((U, R))
        u_speed = rng.random((U, R))
        z_bias = rng.standard_normal((dim, U, R))
        z_los = rng.standard_normal((U, R))
        u_comply = rng.random((U, R))
        wind_dir = rng.random(R) * 2.0 * np.pi
        self.rng = rng

        col = lambda k: np.array([getattr(x, k) for x in e])[:, None]  # noqa: E731
        self.delay = (u_delay * col("start_delay_s")).reshape(M)
        self.eps = ((2.0 * u_speed - 1.0) * col("speed_error")).reshape(M)
        self.bias = (z_bias * col("position_bias_sigma_m")[None]).reshape(dim, M)
        self.los_bias = (z_los * np.radians(col("los_bias_sigma_deg"))).reshape(M)
        self.pos_sigma = rep([[x.position_sigma_m] for x in e]).reshape(M)
        self.los_sigma = np.radians(rep([[x.los_sigma_deg] for x in e]).reshape(M))
        self.lag = rep([[x.lag_s] for x in e]).reshape(M)
        noncomp = u_comply < col("noncompliance")
        if comply is not None:  # who complies, given (the non-compliance study)
            noncomp = ~np.asarray(comply, dtype=bool)
        coop = np.repeat(np.array([p.cooperative for p in plans]), R)
        self.comply = ~noncomp.reshape(M) | ~coop  # an intruder flies straight anyway
        self.wind = np.zeros((dim, M))
        if wind_mps > 0.0:
            w = np.zeros((dim, R))
            w[0], w[1] = wind_mps * np.cos(wind_dir), wind_mps * np.sin(wind_dir)
            self.wind = np.tile(w, (1, U))
        self.white = np.zeros((dim, M))
        self.white_los = np.zeros(M)
        self.n_max = rep([[p.max_overload_g] for p in plans]).reshape(M)

        self.x = np.repeat(np.stack([p.position for p in plans], 1)[:, :, None],
                           R, axis=2).reshape(dim, M).copy()
        v0 = np.repeat(np.stack([p.velocity for p in plans], 1)[:, :, None], R, axis=2)
        self.v_hold = v0.reshape(dim, M).copy()
        self.psi = np.zeros(M)
        self.theta_ref = np.zeros(M)
        self.mode = np.full(M, HELD1)
        # the two legs' parameters per column (phase 2 where there is none: phase 1's)
        self.legs = [self._leg_arrays(plans, k) for k in (1, 2)]
        has1 = rep([[p.law1 is not None] for p in plans]).reshape(M) > 0
        has2 = rep([[p.law2 is not None] for p in plans]).reshape(M) > 0
        inf = np.full(M, np.inf)
        fly1 = has1 & self.comply
        fly2 = has2 & self.comply
        self.has1, self.has2 = fly1, fly2
        self.t01 = np.where(fly1, self.delay, inf)
        self.t12 = np.where(fly1, self.delay + self.legs[0]["t_reach"], inf)
        self.t23 = np.where(fly2, self.delay + self.legs[1]["start"], inf)
        self.t34 = np.where(fly2, self.t23 + self.legs[1]["t_reach"], inf)
        self.mode[fly1] = PRESTART
        self.active = {k: v.copy() for k, v in self.legs[0].items()}
        self.t_law0 = self.delay.copy()
        self.peak = np.zeros((2, M))
        self.range_end = np.zeros(M, dtype=bool)  # law 1 ended on range
        self.target = None
        tg = [p.target if p.target is not None else np.full(dim, np.nan) for p in plans]
        if any(p.target is not None for p in plans):
            self.target = np.repeat(np.stack(tg, 1)[:, :, None], R, axis=2).reshape(dim, M)
        self.miss = np.full(M, np.inf)

    def _leg_arrays(self, plans, k):
        R, dim = self.R, self.D
        out = {n: [] for n in ("N", "b0", "b1", "c", "V", "theta0", "psi0", "t_reach",
                               "end_radius", "start", "w", "a", "e1", "e2")}
        for p in plans:
            leg = (p.law1 if k == 1 else p.law2) or p.law1 or p.law2
            if leg is None:  # flies straight all along: any finite numbers
                z = np.zeros(dim)
                e1, e2 = np.eye(dim)[0], np.eye(dim)[1]
                vals = dict(N=0, b0=0, b1=0, c=0, V=1, theta0=0, psi0=0, t_reach=0,
                            end_radius=0, start=0, w=z, a=z + 1.0, e1=e1, e2=e2)
            else:
                vals = dict(zip(("N", "b0", "b1", "c"), leg.gains, strict=True))
                vals.update(V=leg.speed, theta0=leg.theta0, psi0=leg.psi0,
                            t_reach=leg.t_reach, end_radius=leg.end_radius, start=leg.start,
                            w=leg.frame_velocity, a=leg.aim_point, e1=leg.basis[0],
                            e2=leg.basis[1])
            for n, v in vals.items():
                out[n].append(v)
        res = {}
        for n, v in out.items():
            a = np.asarray(v, dtype=float)
            if a.ndim == 1:
                res[n] = np.repeat(a, R)
            else:  # (U, dim) -> (dim, M)
                res[n] = np.repeat(a.T[:, :, None], R, axis=2).reshape(dim, -1)
        return res

    def next_event(self):
        m = self.mode
        return np.select([m == PRESTART, m == LAW1, m == HELD1, m == LAW2],
                         [self.t01, self.t12, self.t23, self.t34], np.inf)


def _rates(c, t, x, psi, idx):
    """Ground velocity (dim, k), heading rate, overload, measured range less the end radius,
    geometric bearing, and the air velocity of the columns ``idx`` (a slice or indices)."""
    act = c.active
    mode = c.mode[idx]
    lawing = (mode == LAW1) | (mode == LAW2)
    eps = c.eps[idx]
    tau = t - c.t_law0[idx]
    gains = OffsetGains(act["N"][idx], act["b0"][idx], act["b1"][idx], act["c"][idx])
    V = act["V"][idx]
    e1, e2 = act["e1"][:, idx], act["e2"][:, idx]
    w = act["w"][:, idx]
    law = OffsetLaw(gains=gains, speed=V, frame_velocity=w, aim_point=act["a"][:, idx],
                    basis=(e1, e2))
    xm = x + c.bias[:, idx] + c.white[:, idx]
    d = law.aim_point + w * tau - xm
    d1, d2 = _dot(d, e1), _dot(d, e2)
    ref = c.theta_ref[idx]
    geo = ref + _wrap(np.arctan2(d2, d1) - ref)
    theta = geo + c.los_bias[idx] + c.white_los[idx]
    cmd = law.heading(theta, tau)
    lag = c.lag[idx]
    lagged = lag > 0.0
    rate = c.n_max[idx] * G0 / ((1.0 + eps) * V)  # the true overload held to the limit
    psi_l = np.clip((cmd - psi) / np.where(lagged, lag, 1.0), -rate, rate)
    heading = np.where(lagged, psi, cmd)
    v_air = law.velocity(heading)
    v_air = np.where(lawing, v_air, c.v_hold[:, idx])
    v = (1.0 + eps) * v_air + c.wind[:, idx]
    dd = w - v
    theta_dot = sight_rate(d1, d2, _dot(dd, e1), _dot(dd, e2))
    psi_dot = np.where(lagged, psi_l, law.heading_rate(theta_dot, tau))
    psi_dot = np.where(lawing, psi_dot, 0.0)
    n = (1.0 + eps) * V * np.abs(psi_dot) / G0
    g = np.where(lawing, np.hypot(d1, d2) - act["end_radius"][idx], np.inf)
    return v, psi_dot, n, g, geo, v_air


def _gap(c, t, x):
    """The measured range to the aim point less the end radius (inf: not flying a law)."""
    act = c.active
    lawing = (c.mode == LAW1) | (c.mode == LAW2)
    d = act["a"] + act["w"] * (t - c.t_law0) - (x + c.bias + c.white)
    d1, d2 = _dot(d, act["e1"]), _dot(d, act["e2"])
    return np.where(lawing, np.hypot(d1, d2) - act["end_radius"], np.inf)


def _rk4(c, t, x, psi, h, idx, k1=None):
    if k1 is None:
        k1 = _rates(c, t, x, psi, idx)[:2]
    v1, p1 = k1
    v2, p2 = _rates(c, t + h / 2, x + h / 2 * v1, psi + h / 2 * p1, idx)[:2]
    v3, p3 = _rates(c, t + h / 2, x + h / 2 * v2, psi + h / 2 * p2, idx)[:2]
    v4, p4 = _rates(c, t + h, x + h * v3, psi + h * p3, idx)[:2]
    return (x + h / 6 * (v1 + 2 * v2 + 2 * v3 + v4),
            psi + h / 6 * (p1 + 2 * p2 + 2 * p3 + p4))


def _switch(c, idx, t_event, x, psi):
    """Apply the events of the columns ``idx`` at times ``t_event`` (state x, psi there)."""
    v, _, n, _, _, v_air = _rates(c, t_event, x, psi, idx)
    mode = c.mode[idx]
    ph = np.where(mode == LAW2, 1, 0)
    lawing = (mode == LAW1) | (mode == LAW2)
    c.peak[ph[lawing], idx[lawing]] = np.maximum(c.peak[ph[lawing], idx[lawing]], n[lawing])
    new_mode = mode + 1
    ending = lawing
    c.v_hold[:, idx[ending]] = v_air[:, ending]
    if np.any(mode == LAW1):
        early = (mode == LAW1) & (t_event < c.t12[idx] - EARLY_S)
        c.range_end[idx[early]] = True
    # starts of a law
    for start_mode, k in ((PRESTART, 0), (HELD1, 1)):
        sel = mode == start_mode
        if not np.any(sel):
            continue
        j = idx[sel]
        leg = c.legs[k]
        for key in leg:
            if leg[key].ndim == 1:
                c.active[key][j] = leg[key][j]
            else:
                c.active[key][:, j] = leg[key][:, j]
        c.t_law0[j] = t_event[sel]
        c.theta_ref[j] = leg["theta0"][j]
        if k == 0:
            psi[sel] = leg["psi0"][j]
        else:  # the heading flown at the switch, in the leg's plane, near its design psi0
            va = c.v_hold[:, j]
            ang = np.arctan2(np.sum(va * leg["e2"][:, j], axis=0),
                             np.sum(va * leg["e1"][:, j], axis=0))
            psi[sel] = leg["psi0"][j] + _wrap(ang - leg["psi0"][j])
    c.mode[idx] = new_mode
    started = (new_mode == LAW1) | (new_mode == LAW2)
    if np.any(started):  # the new law's overload at its start (phase 2 peaks there)
        j = idx[started]
        n0 = _rates(c, t_event[started], x[:, started], psi[started], j)[2]
        ph0 = np.where(new_mode[started] == LAW2, 1, 0)
        c.peak[ph0, j] = np.maximum(c.peak[ph0, j], n0)
    return psi


@dataclass
class Campaign:
    """What a chunk of runs gives (arrays over runs)."""

    min_sep: np.ndarray  # (P, R) least separation of each pair (m)
    t_min: np.ndarray  # (P, R) its time
    peak: np.ndarray  # (U, R) flown peak overload over the whole flight (g)
    peak1: np.ndarray  # (U, R) phase 1's
    peak2: np.ndarray  # (U, R) phase 2's
    miss: np.ndarray  # (U, R) closest distance to the target (nan: no target)
    range_end: np.ndarray  # (U, R) law 1 ended on range before t_reach
    comply: np.ndarray  # (U, R)
    paths: np.ndarray | None  # (samples, dim, U, kept runs)
    path_t: np.ndarray | None


def fly_runs(plans, errors, runs, rng, *, wind_mps=0.0, update_s=0.01, keep_paths=0,
             path_every_s=0.5, max_step_s=MAX_STEP_S, comply=None):
    """Fly ``runs`` runs of the UAVs ``plans`` (UavPlan each) under ``errors`` (one
    :class:`~designer.inputs.uncertainty.Errors` per UAV), drawing from ``rng``; ``comply``
    ((U, runs) booleans) says who flies its gains instead of drawing non-compliance.

    Returns a :class:`Campaign`."""
    plans = list(plans)
    U, dim = len(plans), len(plans[0].position)
    c = _Columns(plans, errors, runs, rng, dim, wind_mps, comply)
    M, R = c.M, runs
    sub = max(1, int(np.ceil(update_s / max_step_s - 1e-9)))
    dt = update_s / sub
    pairs = [(i, j) for i in range(U) for j in range(i + 1, U)]
    ii = np.array([p[0] for p in pairs], dtype=int)
    jj = np.array([p[1] for p in pairs], dtype=int)
    noisy = bool(np.any(c.pos_sigma > 0) or np.any(c.los_sigma > 0))
    x, psi = c.x, c.psi
    t = 0.0
    finite = np.concatenate([a[np.isfinite(a)] for a in (c.t01, c.t12, c.t23, c.t34)])
    t_max = 1.5 * (float(finite.max()) if finite.size else 0.0) + 10.0
    best = np.full((len(pairs), R), np.inf)
    t_best = np.zeros((len(pairs), R))
    every = max(1, int(round(path_every_s / dt)))
    kept, kept_t = [], []
    allidx = np.arange(M)
    step = 0

    def sep_update(x_, v_, t_, h=None):
        h = dt if h is None else h
        X = x_.reshape(dim, U, R)
        Vv = v_.reshape(dim, U, R)
        r = X[:, ii] - X[:, jj]
        u = Vv[:, ii] - Vv[:, jj]
        dist = np.sqrt(_dot(r, r))
        uu = _dot(u, u)
        ts = np.clip(-_dot(r, u) / np.maximum(uu, 1e-300), 0.0, h)
        rn = r + u * ts
        near = np.sqrt(_dot(rn, rn))
        cand = np.minimum(dist, near)
        tc = np.where(near < dist, t_ + ts, t_)
        better = cand < best
        best[better] = cand[better]
        t_best[better] = tc[better]
        if c.target is not None:
            rt = x_ - c.target
            vv = _dot(v_, v_)
            tt = np.clip(-_dot(rt, v_) / np.maximum(vv, 1e-300), 0.0, h)
            rm = rt + v_ * tt
            m = np.sqrt(_dot(rm, rm))
            np.fmin(c.miss, m, out=c.miss)

    while True:
        if noisy and step % sub == 0:
            c.white = c.rng.standard_normal((dim, M)) * c.pos_sigma
            c.white_los = c.rng.standard_normal(M) * c.los_sigma
        te = c.next_event()
        # events due at the step's start (a delay of 0, or one left over) fire now
        now = np.flatnonzero(te <= t + 1e-12)
        while now.size:
            psi[now] = _switch(c, now, np.full(now.size, t), x[:, now], psi[now])
            te = c.next_event()
            now = np.flatnonzero(te <= t + 1e-12)
        done = np.all((c.mode == HELD2) | ((c.mode == HELD1) & ~np.isfinite(c.t23)))
        if done or t > t_max:
            break
        v1, p1, n1, g1, geo, _ = _rates(c, t, x, psi, slice(None))
        sel = (c.mode == LAW1) | (c.mode == LAW2)
        ph = (c.mode == LAW2).astype(int)
        c.peak[ph[sel], allidx[sel]] = np.maximum(c.peak[ph[sel], allidx[sel]], n1[sel])
        c.theta_ref = np.where(sel, geo, c.theta_ref)
        if not np.any(sel):  # every UAV straight: coast (whole steps) to the next event
            k = int(np.floor((np.min(te) - t) / dt + 1e-9)) if np.isfinite(np.min(te)) else 0
            if k > 1:
                sep_update(x, v1, t, k * dt)
                if keep_paths:
                    kept.append(x.reshape(dim, U, R)[:, :, :keep_paths].copy())
                    kept_t.append(t)
                x = x + v1 * (k * dt)
                t += k * dt
                step += k
                continue
        sep_update(x, v1, t)
        if keep_paths and step % every == 0:
            kept.append(x.reshape(dim, U, R)[:, :, :keep_paths].copy())
            kept_t.append(t)
        xn, pn = _rk4(c, t, x, psi, dt, slice(None), k1=(v1, p1))
        # events inside the step: on the clock, or the law's end on range
        s = np.where(te < t + dt, (te - t) / dt, np.inf)
        g_new = _gap(c, t + dt, xn)
        hit = np.isfinite(g1) & (g_new <= 0.0)
        with np.errstate(invalid="ignore"):
            gap = np.where(hit, g1 - g_new, 1.0)
        s_r = np.where(hit & (g1 > 0), np.where(hit, g1, 0.0) / np.where(gap > 0, gap, 1.0),
                       0.0)
        s = np.where(hit, np.minimum(s, s_r), s)
        ev = np.flatnonzero(s <= 1.0)
        if ev.size:
            h1 = np.clip(s[ev], 0.0, 1.0) * dt
            x0e, p0e = x[:, ev], psi[ev]
            xa, pa = _rk4(c, t, x0e, p0e, h1, ev)
            pa = _switch(c, ev, t + h1, xa, pa)
            xb, pb = _rk4(c, t + h1, xa, pa, dt - h1, ev)
            xn[:, ev], pn[ev] = xb, pb
        x, psi = xn, pn
        t += dt
        step += 1
    v_end = (1.0 + c.eps) * c.v_hold + c.wind
    sep_update(x, v_end, t)
    # straight tails in closed form
    X, Vv = x.reshape(dim, U, R), v_end.reshape(dim, U, R)
    r, u = X[:, ii] - X[:, jj], Vv[:, ii] - Vv[:, jj]
    ts = np.maximum(0.0, -np.sum(r * u, axis=0) / np.maximum(np.sum(u * u, axis=0), 1e-300))
    tail = np.sqrt(np.sum((r + u * ts) ** 2, axis=0))
    better = tail < best
    best[better] = tail[better]
    t_best[better] = t + ts[better]
    miss = np.full((U, R), np.nan)
    if c.target is not None:
        rt = x - c.target
        tt = np.maximum(0.0, -np.sum(rt * v_end, axis=0)
                        / np.maximum(np.sum(v_end * v_end, axis=0), 1e-300))
        m = np.sqrt(np.sum((rt + v_end * tt) ** 2, axis=0))
        miss = np.fmin(c.miss, m).reshape(U, R)
        has_t = np.array([p.target is not None for p in plans])
        miss[~has_t] = np.nan
    if keep_paths:
        kept.append(x.reshape(dim, U, R)[:, :, :keep_paths].copy())
        kept_t.append(t)
    peak = c.peak.reshape(2, U, R)
    return Campaign(min_sep=best, t_min=t_best, peak=peak.max(axis=0), peak1=peak[0],
                    peak2=peak[1], miss=miss, range_end=c.range_end.reshape(U, R),
                    comply=c.comply.reshape(U, R),
                    paths=np.array(kept) if keep_paths else None,
                    path_t=np.array(kept_t) if keep_paths else None)
