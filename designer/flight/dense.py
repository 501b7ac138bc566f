"""A UAV's whole flight as a dense track, and a pair's least separation over any interval.

Each law the UAV flies (phase 1 to its t_reach, phase 2 from its switch to its arrival) is
flown by the RK4 of :mod:`designer.flight.rk4` in its plane's scaled coordinates
(:class:`designer.flight.space.PlaneFrame`) on a cosine grid, with the law's rates at every
node (:func:`designer.flight.rk4.fly_track`); the steps are doubled (or quadrupled) until the
coarser flight's cubic Hermite interpolant agrees with the finer flight at every node of the
finer to :data:`ACCURACY` of the distance to the aim point, and the bearing to it in
radians (its error, so bounded, is that of
the positions between the nodes as well as on them), and the finer is kept. Between its laws
the UAV holds its velocity (straight lines, exact). A track is thus a piecewise cubic of
time, C1 at its breakpoints.

A pair's separation on an interval (:func:`least_separation`) is then searched exactly on
those interpolants: on the union of both tracks' nodes and breakpoints the relative position
of the pair is one cubic between consecutive points, whose least norm is solved where the
range rate turns from - to + (:func:`designer.flight.validate.closest`), and the straight
flight after the last point in closed form. For many pairs (a fleet,
:func:`least_separations`), the pairs of two UAVs that never manoeuvre are solved at once in
closed form. A whole flight costs a
few compiled flights of a few hundred steps (about a millisecond), where integrating it by
DOP853 to the same accuracy costs ~0.1 s and the import of SciPy's integrators 0.6 s.
"""

import numpy as np

from designer.flight import rk4
from designer.flight.space import SpaceUav, fly_leg, plane_frame
from designer.flight.validate import _cubic_min, _tail, closest
from models.law import closest_approach_time

#: The interpolants agree with the finer flight to this fraction of the distance to the aim
#: point (the switch's state is flown to 1e-11, designer.flight.tracks.SWITCH_ACCURACY).
ACCURACY = 1e-10
#: The first flight's steps and the most a law may take.
FIRST, MOST = 128, 2**14


class _Law:
    """One law of a UAV flown on nodes: times (s, from the law's start), world positions and
    velocities at the nodes; ``ok`` False when :data:`MOST` steps do not converge."""

    def __init__(self, u: SpaceUav):
        fr = plane_frame(u)
        self.ok = fr is not None and u.t_reach_s > 0.0
        if not self.ok:
            return
        t_law = float(u.t_reach_s) / fr.T_u
        prm = fr.prm[:len(rk4.PARAMS)]
        y0 = np.array([0.0, 0.0, float(u.theta0_rad)])
        n, prev = FIRST, None
        while True:
            ts = rk4.cosine_grid(0.0, t_law, n)
            st, _, rates = rk4.fly_track(prm, y0, ts)
            if prev is not None:
                gap = _gap(prev, ts, st, rates)
                err = gap / 15.0  # the finer's, of an order-4 error (grids nested by 2)
                if err <= ACCURACY:
                    break
                if n >= MOST:
                    self.ok = False
                    return
            prev = (ts, st, rates)
            n *= 2
        self.t = ts * fr.T_u
        self.p, self.v = fr.world(self.t, st[:2], rates[:2])

    def at(self, t):
        """Positions and velocities (dim, k) at times t (k,) inside the law (its cubic
        Hermite interpolant on the nodes)."""
        return hermite(self.t, self.p, self.v, t)


def _gap(coarse, ts, st, rates):
    """The largest gap, over the finer flight's nodes, between its states (x, y, theta) and
    the coarser flight's cubic Hermite interpolant (the grids are nested: the finer's even
    nodes are the coarser's). The bearing is in it because the velocity held after the law
    is the law's at its end, where the bearing turns fastest."""
    tc, sc, rc = coarse
    pos, _ = hermite(tc, sc, rc, ts[1::2], np.arange(tc.size - 1))
    odd = np.max(np.abs(pos - st[:, 1::2]))
    even = np.max(np.abs(sc - st[:, ::2]))
    return float(max(odd, even))


def hermite(tn, pn, vn, t, j=None):
    """Positions and velocities at times t (k,) of the piecewise cubic Hermite interpolant of
    positions ``pn`` and velocities ``vn`` (dim, m) at the nodes ``tn`` (m,), t in
    [tn[0], tn[-1]] (``j``: the step of each t, when known)."""
    t = np.asarray(t, dtype=float)
    if j is None:
        j = np.clip(np.searchsorted(tn, t, side="right") - 1, 0, tn.size - 2)
    h = tn[j + 1] - tn[j]
    s = (t - tn[j]) / h
    s2, s3 = s * s, s * s * s
    h00, h10, h01, h11 = 2 * s3 - 3 * s2 + 1, s3 - 2 * s2 + s, -2 * s3 + 3 * s2, s3 - s2
    d00, d10, d01, d11 = (6 * s2 - 6 * s) / h, 3 * s2 - 4 * s + 1, (6 * s - 6 * s2) / h, \
        3 * s2 - 2 * s
    p0, p1, v0, v1 = pn[:, j], pn[:, j + 1], vn[:, j], vn[:, j + 1]
    pos = h00 * p0 + h10 * h * v0 + h01 * p1 + h11 * h * v1
    vel = d00 * p0 + d10 * v0 + d01 * p1 + d11 * v1
    return pos, vel


class DenseTrack:
    """One UAV's whole flight: its phase-1 law to t_reach (flown only where it is asked for:
    from ``t_from`` on), its velocity held, and with ``leg2`` = (switch time, the SpaceUav of
    its phase 2 from the switch) that law to its arrival, then held again."""

    def __init__(self, u: SpaceUav, leg2=None, *, t_from=0.0):
        self.dim = len(u.position_m)
        self.law = None
        self.leg2 = None
        self.ok = True
        p0 = np.asarray(u.position_m, dtype=float)
        v0 = np.asarray(u.initial_velocity_mps, dtype=float)
        if leg2 is not None:
            self.t_switch = float(leg2[0])
            self.leg2 = _Law(leg2[1])
            self.ok = self.leg2.ok
            if self.ok:
                self.p2, self.v2 = self.leg2.p[:, -1], self.leg2.v[:, -1]
                self.t2 = self.t_switch + float(self.leg2.t[-1])
        if u.gains is None or not u.t_reach_s > 0.0:
            self.t1, self.p1, self.v1 = 0.0, p0, v0
        elif t_from < u.t_reach_s:
            self.law = _Law(u)
            self.ok = self.ok and self.law.ok
            self.t1 = float(u.t_reach_s)
            if self.law.ok:
                self.p1, self.v1 = self.law.p[:, -1], self.law.v[:, -1]
        else:  # only the straight flight after t_reach is asked for
            self.t1 = float(u.t_reach_s)
            if leg2 is not None:  # back from the switch, where phase 2 starts
                v = np.asarray(leg2[1].initial_velocity_mps, dtype=float)
                self.p1 = np.asarray(leg2[1].position_m, float) - v * (self.t_switch - self.t1)
                self.v1 = v
            else:
                self.p1, self.v1 = fly_leg(u, self.t1, peak=False)[:2]

    @property
    def end_s(self):
        """When its last law ends (then it flies straight)."""
        return self.t1 if self.leg2 is None else self.t2

    @property
    def straight(self):
        """It flies one straight line throughout (no law flown)."""
        return self.law is None and self.leg2 is None

    @property
    def final_velocity(self):
        return self.v1 if self.leg2 is None else self.v2

    def breaks(self, t_a, t_b):
        """Its nodes and breakpoints in [t_a, t_b]."""
        parts = [np.array([self.t1])]
        if self.law is not None:
            parts.append(self.law.t)
        if self.leg2 is not None:
            parts += [self.t_switch + self.leg2.t, np.array([self.t_switch])]
        t = np.concatenate(parts)
        return t[(t >= t_a) & (t <= t_b)]

    def at(self, t):
        """Positions and velocities (dim, k) at times t (k,)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        pos = self.p1[:, None] + self.v1[:, None] * (t - self.t1)
        vel = np.repeat(self.v1[:, None], t.size, axis=1)
        if self.law is not None:
            m = t < self.t1
            if m.any():
                pos[:, m], vel[:, m] = self.law.at(t[m])
        if self.leg2 is not None:
            m = t > self.t_switch
            if m.any():
                tau = t[m] - self.t_switch
                p, v = self.leg2.at(np.minimum(tau, self.leg2.t[-1]))
                after = tau > self.leg2.t[-1]  # held after its arrival
                p[:, after] = self.p2[:, None] + self.v2[:, None] * (tau[after] - self.leg2.t[-1])
                v[:, after] = self.v2[:, None]
                pos[:, m], vel[:, m] = p, v
        return pos, vel


def least_separation(a, b, t_from, t_to=None):
    """(least separation, its time) of two :class:`DenseTrack` over t >= ``t_from``: on their
    interpolants to the later of their ends ``t_to`` (exact there: the relative position is
    one cubic between consecutive nodes of either), then in closed form as both fly
    straight."""
    t_to = max(a.end_s, b.end_s, t_from) if t_to is None else max(t_to, t_from)
    ts = np.unique(np.r_[t_from, t_to, a.breaks(t_from, t_to), b.breaks(t_from, t_to)])
    if ts.size < 2:
        ts = np.array([t_from, t_from + 1.0])
    pa, va = a.at(ts)
    pb, vb = b.at(ts)
    s, t = closest(ts, pa - pb, va - vb)
    return float(s), float(t)


def least_separations(tracks, pairs, t_from=0.0):
    """(least separation, its time) over t >= ``t_from`` of every pair (i, j) of ``pairs``
    of :class:`DenseTrack` ``tracks``, as :func:`least_separation` gives each. The pairs of
    two UAVs that fly straight throughout (most of a swarm's) are solved at once in closed
    form; the pairs of a manoeuvring UAV with straight-flying ones on its interpolant, once
    for all of them (:func:`_with_straight`); the rest pair by pair."""
    pairs = [(int(i), int(j)) for i, j in pairs]
    straight = np.array([tr.straight for tr in tracks], dtype=bool)
    out = [None] * len(pairs)
    p0 = np.stack([tr.p1 - tr.v1 * (tr.t1 - t_from) for tr in tracks])  # straight: at t_from
    v = np.stack([tr.v1 for tr in tracks])
    both = [k for k, (i, j) in enumerate(pairs) if straight[i] and straight[j]]
    if both:
        ij = np.array([pairs[k] for k in both])
        d, w = p0[ij[:, 0]] - p0[ij[:, 1]], v[ij[:, 0]] - v[ij[:, 1]]
        t = closest_approach_time(d, w)
        sep = np.linalg.norm(d + w * t[:, None], axis=1)
        for k, s_k, t_k in zip(both, sep, t, strict=True):
            out[k] = (float(s_k), float(t_from + t_k))
    one = {}  # manoeuvring UAV -> [(pair index, its straight partner)]
    for k, (i, j) in enumerate(pairs):
        if straight[i] != straight[j]:
            m, o = (j, i) if straight[i] else (i, j)
            one.setdefault(m, []).append((k, o))
        elif not straight[i]:
            out[k] = least_separation(tracks[i], tracks[j], t_from)
    for m, group in one.items():
        ks, partners = zip(*group, strict=True)
        for k, ans in zip(ks, _with_straight(tracks[m], p0[list(partners)],
                                             v[list(partners)], t_from), strict=True):
            out[k] = ans
    return out


def _with_straight(a, p0, v, t_from):
    """:func:`least_separation` of track ``a`` with each of the straight-flying UAVs at
    ``p0`` (at t_from) with velocities ``v`` (k, dim): on the nodes and breakpoints of ``a``
    (a straight partner adds none), the relative position one cubic between consecutive
    ones, solved as :func:`designer.flight.validate.closest` does, for all at once."""
    t_to = max(a.end_s, t_from)
    ts = np.unique(np.r_[t_from, t_to, a.breaks(t_from, t_to)])
    if ts.size < 2:
        ts = np.array([t_from, t_from + 1.0])
    pa, va = a.at(ts)  # (dim, K)
    r = pa[None] - (p0[:, :, None] + v[:, :, None] * (ts - t_from))  # (k, dim, K)
    w = va[None] - v[:, :, None]
    sq = np.einsum("pdk,pdk->pk", r, r)
    g = np.einsum("pdk,pdk->pk", r, w)
    out = []
    for q in range(len(p0)):
        k = int(np.argmin(sq[q]))
        best = (float(np.sqrt(sq[q, k])), float(ts[k]))
        for j in np.flatnonzero((g[q, :-1] < 0.0) & (g[q, 1:] >= 0.0)):
            s, t = _cubic_min(ts[j], ts[j + 1], r[q, :, j], r[q, :, j + 1], w[q, :, j],
                              w[q, :, j + 1])
            if s < best[0]:
                best = (s, t)
        best = _tail(best, float(ts[-1]), r[q, :, -1].tolist(), w[q, :, -1].tolist())
        out.append((float(best[0]), float(best[1])))
    return out
