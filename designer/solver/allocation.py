"""The joint allocation of a fleet: every manoeuvring UAV's new velocity at once (CasADi + IPOPT).

The paper splits one pair's change of relative velocity by a share; for n UAVs the new
velocities v'_i of all cooperative UAVs are chosen together::

    minimise    sum_i w_i |v'_i - v_i|^2                      (w_i: the UAV's importance)
    subject to  u_ij . d_ij <= cos(alpha_ij + delta_ij) |u_ij| |d_ij|   for every pair i < j
                |v'_i| = |v_i|                               (frame "ground": own speed kept)

with u_ij = v'_i - v'_j, d_ij = p_j - p_i and alpha_ij = asin((r_i + r_j)/|d_ij|): every pair's
new relative velocity lies on or outside its collision cone (widened by delta_ij, the
re-aiming correction), whether it was in conflict or not -- a plan must not create a conflict
where there was none. Non-cooperative UAVs keep their velocity. The pairs whose constraint
is active at the optimum are the binding ones.

For two UAVs, frame "pair" keeps the pair's relative speed instead, |v'_A - v'_B| = |v_AB|:
the optimum is then the paper's construction, v_AB turned at constant length onto the nearer
tangent and split by importance (share_A = w_B / (w_A + w_B)); a test shows it to 1e-9.

Timing (issue 21, item 4; docs/dispersion.md, "Fleets"): with a timing spread eps_i per UAV
(its declared speed error, plus wind / speed), UAV i may fly (1 + e_i) v'_i with
|e_i| <= eps_i. A pair's straight lines then meet with the relative velocity
u = (1 + e_i) v'_i - (1 + e_j) v'_j, whose direction (the cone is scale-free) sweeps, as the
ratio of the two speeds goes from (1 - eps_i)/(1 + eps_j) to (1 + eps_i)/(1 - eps_j), the arc
between its two extreme corners. A pair that passes wide only by timing (its lines cross,
its UAVs at the crossing at different times) is one whose arc crosses its cone. The robust
allocation asks every pair's relative velocity to stay outside its cone at both corners on
the side of its nominal optimum: in the plane the half-plane row q_ij . u <= 0 (q normal to
the cone's edge on that side), linear in the velocities and, holding at both corners, at
every ratio between (the arc is then on one side of the cone); in 3D, where there is no
side, the cone row at both corners and at :data:`TIMING_SAMPLES` ratios between. It is
solved from the nominal optimum (which fixes the sides), and its active rows bind.
"""

import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from models.allocation import velocity_change
from models.cone import judge_conflict
from models.space import judge_conflict as judge_space
from models.space import resolve

#: A constraint within this (scaled) of zero at the optimum is active: its pair binds.
ACTIVE_TOL = 1e-6
#: The feasibility fallback (when no start converges): random turns of the cooperative UAVs
#: (about the vertical in 3D, each keeping its speed) drawn in batches of this many, at most
#: :data:`FALLBACK_DRAWS` in all, from a fixed seed (the same fleet, the same answer); the
#: first :data:`FALLBACK_STARTS` points outside every cone start IPOPT again.
FALLBACK_BATCH = 2000
FALLBACK_DRAWS = 40000
FALLBACK_STARTS = 4
FALLBACK_SEED = 20221
#: The random search is skipped above this many cooperative UAVs (a random turn of each
#: of hundreds of UAVs is outside every cone with a vanishing probability): the feasibility
#: phase alone then tries (:meth:`Allocator.solve`).
FALLBACK_MOST_UAVS = 64
#: At most this many (draw, pair) cells in one batch of the fallback (~0.2 GB in all).
FALLBACK_CELLS = 8_000_000
#: A swarm's allocation (``warm``) with more constrained pairs than this solves on a working
#: set of them (:class:`Allocator`): the rows within :data:`WORKING_MARGIN` of their cone
#: (scaled: u . d - c |u| over the fleet's top speed) at t0 or at the start, grown by every
#: row an optimum brings within it, at most :data:`WORKING_ROUNDS` times a solve.
WORKING_SET_MIN_ROWS = 1000
WORKING_MARGIN = 0.05
WORKING_ROUNDS = 8
#: An importance below this fraction of the largest counts as this fraction: with
#: 1e-9 against 1 the least important UAV's cost is below IPOPT's tolerance, its turn is
#: left undetermined and it turns more than its conflicts need (issue 22).
MIN_WEIGHT_RATIO = 1e-4
#: 3D timing rows: the cone row at the two extreme speed ratios and this many between.
TIMING_SAMPLES = 3


@dataclass(frozen=True, kw_only=True)
class FleetAllocation:
    """What the allocation found: new velocities, binding pairs, IPOPT's word."""

    success: bool
    status: str
    message: str
    velocities_mps: np.ndarray  # (n, 2)
    binding: tuple  # pairs (i, j), i < j, whose cone constraint is active
    iterations: int
    solve_time_s: float


def pairs_of(n):
    """Every pair (i, j) with i < j, in order."""
    return [(i, j) for i in range(n) for j in range(i + 1, n)]


def _start(p, v, r, w, cooperative, pairs=None):
    """A start on the right side of every cone: each conflict's pair allocation (the nearer
    tangent, split by importance) summed over the conflicts (of ``pairs``, default every
    pair), back on the speed circle."""
    n = len(p)
    dv = np.zeros_like(v)
    for i, j in pairs_of(n) if pairs is None else pairs:
        if not (cooperative[i] or cooperative[j]):
            continue
        c = _judge(p[i], v[i], p[j], v[j], r[i], r[j])
        if not c.in_conflict:
            continue
        change = (velocity_change(c, "auto")[0] if len(p[i]) == 2
                  else resolve(c, "minimal")[0])
        wi = w[i] if cooperative[i] else np.inf
        wj = w[j] if cooperative[j] else np.inf
        share_i = 1.0 if not cooperative[j] else (0.0 if not cooperative[i] else wj / (wi + wj))
        dv[i] += share_i * change
        dv[j] -= (1.0 - share_i) * change
    return v + dv


def _turned(p, v, r, cooperative, sign, pairs=None):
    """A start where every cooperative UAV in a conflict turns the same way (sign +1: left,
    -1: right) by the widest cone half-angle of its conflicts: a roundabout."""
    n = len(p)
    angle = np.zeros(n)
    for i, j in pairs_of(n) if pairs is None else pairs:
        c = _judge(p[i], v[i], p[j], v[j], r[i], r[j])
        if c.in_conflict:
            angle[i] = max(angle[i], c.cone_half_angle_rad)
            angle[j] = max(angle[j], c.cone_half_angle_rad)
    out = v.copy()
    for i in np.flatnonzero(cooperative):
        a = sign * angle[i]
        rot = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
        out[i][:2] = rot @ v[i][:2]  # in 3D: about the vertical
    return out


def _outside_every_cone(p, v, rows, cos_a, coop, *, rng):
    """Points (new velocity arrays) that keep each UAV's speed and put every constrained
    pair's relative velocity on or outside its (widened) cone, found by random turns of the
    cooperative UAVs about the vertical axis: the feasibility fallback (module notes)."""
    n, dim = v.shape
    i_idx = np.array([i for i, _ in rows])
    j_idx = np.array([j for _, j in rows])
    d = p[j_idx] - p[i_idx]
    d = d / np.linalg.norm(d, axis=1)[:, None]
    cos_a = np.asarray(cos_a)
    found = []
    # a batch's arrays hold batch * rows relative velocities: capped for a swarm's memory
    batch = min(FALLBACK_BATCH, max(16, FALLBACK_CELLS // max(len(rows), 1)))
    for _ in range(FALLBACK_DRAWS // batch):
        # turns up to a random fraction of a half turn: small turns first in probability
        a = (rng.uniform(-np.pi, np.pi, (batch, n))
             * rng.uniform(0.0, 1.0, (batch, 1)) * coop)
        c, s_ = np.cos(a), np.sin(a)
        w = np.repeat(v[None], batch, axis=0)
        w[..., 0] = c * v[:, 0] - s_ * v[:, 1]
        w[..., 1] = s_ * v[:, 0] + c * v[:, 1]
        u = w[:, i_idx] - w[:, j_idx]
        ok = np.all(np.einsum("bkd,kd->bk", u, d) <= cos_a * np.linalg.norm(u, axis=2)
                    - 1e-9 * np.linalg.norm(u, axis=2), axis=1)
        for b in np.flatnonzero(ok)[: FALLBACK_STARTS - len(found)]:
            found.append(w[b])
        if len(found) >= FALLBACK_STARTS:
            break
    return found


def _judge(p_a, v_a, p_b, v_b, r_a, r_b):
    """The pair's cone judgement, in the plane or in space."""
    judge = judge_conflict if len(p_a) == 2 else judge_space
    return judge(p_a, v_a, p_b, v_b, r_a, r_b)


def cone_row(u, d, c):
    """A pair's cone row, <= 0 when its relative velocity ``u`` is on or outside its cone:
    u . d - c |u| (d the unit line of sight, c = cos(alpha + delta)); CasADi symbols or
    numbers. The NLP's rows and the working set's check (:class:`Allocator`) are this."""
    return ca.dot(u, d) - c * ca.sqrt(ca.sumsqr(u) + 1e-12)


def _row_function():
    """:func:`cone_row` as a CasADi Function of (u, d, c) in the plane or in 3D (cached)."""
    return {dim: ca.Function(f"cone_row_{dim}", [ui, di, ci], [cone_row(ui, di, ci)])
            for dim in (2, 3)
            for ui, di, ci in [(ca.SX.sym("u", dim), ca.SX.sym("d", dim), ca.SX.sym("c"))]}


_ROWS = {}


def cone_rows(u, d, c):
    """Every row's :func:`cone_row` at once: u, d of shape (m, dim), c (m,) -> (m,)."""
    m, dim = u.shape
    if not _ROWS:
        _ROWS.update(_row_function())
    if m == 0:
        return np.zeros(0)
    return np.asarray(_ROWS[dim].map(m)(u.T, d.T, np.asarray(c, float)[None, :])).ravel()


def _transcribe(p, v, w, coop, frame, idx, scale, rows, resolution="minimal"):
    """The NLP in velocities scaled by ``scale``, with the cones' cosines as parameters:
    (x, c, f, [cone rows..., speed rows...]). A cone row is <= 0, a speed row = 0."""
    n, dim = v.shape
    x = ca.SX.sym("x", dim * len(idx))
    c = ca.SX.sym("c", len(rows))  # cos(alpha_ij + delta_ij) of every constrained pair
    vel = [ca.DM(v[i] / scale) for i in range(n)]
    for k, i in enumerate(idx):
        vel[i] = x[dim * k : dim * (k + 1)]
    f = sum(w[i] * ca.sumsqr(vel[i] - v[i] / scale) for i in idx)
    g = []
    for k, (i, j) in enumerate(rows):
        d = p[j] - p[i]
        u = vel[i] - vel[j]
        # the cone: the angle between u and the line of sight is at least alpha (+ delta)
        g.append(cone_row(u, ca.DM(d / np.linalg.norm(d)), c[k]))
    if frame == "ground":  # each UAV keeps its own speed
        g += [ca.sumsqr(vel[i]) - float(v[i] @ v[i]) / scale**2 for i in idx]
    else:  # the pair keeps its relative speed (the paper's frame)
        g.append(ca.sumsqr(vel[0] - vel[1]) - float((v[0] - v[1]) @ (v[0] - v[1])) / scale**2)
    if resolution == "horizontal":  # 3D: each keeps its vertical speed (only headings turn)
        g += [vel[i][2] - float(v[i][2]) / scale for i in idx]
    elif resolution == "vertical":  # 3D: each stays in the vertical plane of its velocity
        for i in idx:
            n_h = np.array([-v[i][1], v[i][0], 0.0])
            n_h = n_h / max(np.linalg.norm(n_h), 1e-300)
            g.append(ca.dot(vel[i], ca.DM(n_h)))
    return x, c, f, g


def _timing_rows(p, vel, rows, eps, sides=None):
    """The timing rows of every constrained pair (module notes, "Timing"): in the plane two
    half-plane rows a pair (parameters q, 2 a row, the edge normal on the nominal side);
    in 3D the cone rows at the sampled speed ratios (parameter c, the cone's cosine as the
    nominal rows). Returns (rows, parameter symbol, number of rows a pair)."""
    dim = len(p[0])
    out = []
    if dim == 2:
        q = ca.SX.sym("q", 2 * len(rows))
        for k, (i, j) in enumerate(rows):
            qk = q[2 * k : 2 * k + 2]
            for a, b in ((1.0 + eps[i], 1.0 - eps[j]), (1.0 - eps[i], 1.0 + eps[j])):
                out.append(ca.dot(qk, a * vel[i] - b * vel[j]))
        return out, q, 2
    c = ca.SX.sym("ct", len(rows))
    fr = np.linspace(0.0, 1.0, TIMING_SAMPLES + 2)
    for k, (i, j) in enumerate(rows):
        d = p[j] - p[i]
        dn = ca.DM(d / np.linalg.norm(d))
        lo, hi = (1.0 - eps[i]) / (1.0 + eps[j]), (1.0 + eps[i]) / (1.0 - eps[j])
        for f in fr:
            lam = lo + f * (hi - lo)
            u = lam * vel[i] - vel[j]
            out.append(cone_row(u, dn, c[k]))
    return out, c, len(fr)


class Allocator:
    """The joint allocation of one fleet, built once and solved for any widening (the
    re-aiming rounds of a fleet design change only the cones' widenings, parameters of the
    NLP, so the solver and the three starts are made once).

    Parameters
    ----------
    p, v : array_like, shape (n, 2) or (n, 3)
        Positions (m) and velocities (m/s) at t0 (in the plane, or in 3D with z up).
    r : array_like, shape (n,)
        Safety radii (m); a pair must keep r_i + r_j.
    weights : array_like, shape (n,), optional
        Importance of each UAV (default 1): the more important turns less.
    cooperative : array_like of bool, shape (n,), optional
        False: keeps its velocity (default: all cooperate).
    frame : {"ground", "pair"}
        What each UAV keeps: its own speed, or (two UAVs only) the pair's relative speed.
    resolution : {"minimal", "horizontal", "vertical"}
        3D only (contract section 6): "horizontal" keeps each UAV's vertical speed (so every
        relative velocity keeps its vertical component), "vertical" keeps each UAV in the
        vertical plane of its velocity; "minimal" constrains nothing more.
    pairs : sequence of (i, j), optional
        The pairs constrained (default every pair): a swarm passes its reachable pairs
        (:mod:`designer.flight.screening`), so the NLP has one cone row per pair that can
        meet -- its Jacobian 2*dim entries a row, its memory linear in those pairs.
    warm : bool
        A swarm's solves (default False: every solve from the three starts, the best
        optimum kept, as a small fleet's design always has): the first from each
        conflict's own split alone, each later one from the previous optimum alone (the
        re-aiming rounds change the widenings a little); the other starts only when that
        fails. (Measured on 256 random UAVs, 6954 rows: 5.6, 5.2 and 14.1 s a start.)
        With more than :data:`WORKING_SET_MIN_ROWS` rows a swarm's NLP holds a working set
        of them (:meth:`every_row` gives it up): the rows near their cone (within
        :data:`WORKING_MARGIN`) at t0 or at the
        first start; after each solve every row is evaluated at the optimum
        (:func:`cone_rows`, the NLP's own row), those it brings near their cone join, and
        the NLP is solved again from there until none does. The optimum then satisfies
        every row, and the rows left out are inactive (at least the margin off their cone):
        it is the optimum of the NLP with every row, at the cost of an NLP of a few hundred
        rows (256 random UAVs: 6954 reachable pairs, 45 binding, ~350 in the working set).
    timing : array_like, shape (n,), optional
        Each UAV's timing spread eps_i (a fraction of its speed; module notes, "Timing"):
        every constrained pair is then kept outside its cone over the speed ratios the
        spreads allow, not only at the nominal one. Default None (or all zero): nominal.
    """

    def __init__(self, p, v, r, *, weights=None, cooperative=None, frame="ground",
                 resolution="minimal", pairs=None, warm=False, timing=None):
        p, v = np.asarray(p, dtype=float), np.asarray(v, dtype=float)
        r = np.asarray(r, dtype=float)
        n = len(p)
        w = np.ones(n) if weights is None else np.asarray(weights, dtype=float)
        w = np.maximum(w, MIN_WEIGHT_RATIO * np.max(w))  # see MIN_WEIGHT_RATIO
        coop = np.ones(n, bool) if cooperative is None else np.asarray(cooperative, bool)
        if frame == "pair" and n != 2:
            raise ValueError(f"`frame` 'pair' is for two UAVs, got {n}")
        if frame not in ("ground", "pair"):
            raise ValueError(f"`frame` must be 'ground' or 'pair', got {frame!r}")
        self.v, self.p, self.coop = v, p, coop
        self.scale = float(max(np.max(np.linalg.norm(v, axis=1)), 1e-12))
        self.idx = np.flatnonzero(coop)
        self.rows = [(i, j) for i, j in (pairs_of(n) if pairs is None else pairs)
                     if coop[i] or coop[j]]
        self.warm, self.last = warm, None
        self.alpha = [float(np.arcsin(min((r[i] + r[j]) / np.linalg.norm(p[j] - p[i]), 1.0)))
                      for i, j in self.rows]
        self.solver = None
        if len(self.idx) == 0 or not self.rows:
            return
        if resolution != "minimal" and v.shape[1] != 3:
            raise ValueError(f"`resolution` {resolution!r} is for 3D fleets")
        # the problem is not convex (each cone is a non-convex set): three starts -- each
        # conflict's own split, everybody keeping left, everybody keeping right
        self.starts = [s[self.idx].ravel() / self.scale
                       for s in (_start(p, v, r, w, coop, pairs),
                                 _turned(p, v, r, coop, 1.0, pairs),
                                 _turned(p, v, r, coop, -1.0, pairs))]
        self._model = (w, frame, resolution)
        ij = np.array(self.rows)
        d = p[ij[:, 1]] - p[ij[:, 0]]
        self._ij, self._d = ij, d / np.linalg.norm(d, axis=1)[:, None]
        timed = timing is not None and np.any(np.asarray(timing, dtype=float) > 0.0)
        self.working = warm and len(self.rows) > WORKING_SET_MIN_ROWS and not timed
        work = np.arange(len(self.rows))
        if self.working:
            c0 = np.cos(self.alpha)
            near = (self.all_rows(v[self.idx].ravel() / self.scale, c0) > -WORKING_MARGIN) \
                | (self.all_rows(self.starts[0], c0) > -WORKING_MARGIN)
            work = np.flatnonzero(near)
        x, c, f, g = self._build(work)
        self.timing = None
        if timed:  # every row in the NLP (no working set)
            eps = np.asarray(timing, dtype=float)
            if frame != "ground":
                raise ValueError("`timing` needs frame 'ground'")
            dim = v.shape[1]
            vel = [ca.DM(v[i] / self.scale) for i in range(n)]
            for k, i in enumerate(self.idx):
                vel[i] = x[dim * k : dim * (k + 1)]
            rows_t, q, per = _timing_rows(p, vel, self.rows, eps)
            m = len(self.rows)
            gt = g[:m] + rows_t + g[m:]
            self.timing = {"eps": eps, "per": per, "lbg": [-np.inf] * (m + len(rows_t))
                           + [0.0] * (len(g) - m), "ubg": [0.0] * len(gt)}
            self.timing["solver"] = ca.nlpsol(
                "fleet_timing", "ipopt",
                {"x": x, "p": ca.vertcat(c, q), "f": f, "g": ca.vertcat(*gt)},
                {"print_time": False, "ipopt": {"print_level": 0, "sb": "yes", "tol": 1e-12,
                                                "max_iter": 1000,
                                                "bound_relax_factor": 0.0}})

    def every_row(self):
        """Solve on every row from now on (no working set): a design's fallback when the
        working set's optimum is one its UAVs cannot fly (another local optimum)."""
        if self.working:
            self.working = False
            self._build(np.arange(len(self.rows)))

    def all_rows(self, x, cos_a):
        """Every constrained pair's cone row (:func:`cone_row`, scaled) at the scaled
        velocities ``x`` of the cooperative UAVs, the cosines ``cos_a`` of all rows."""
        vel = self.v / self.scale
        vel[self.idx] = np.asarray(x, dtype=float).reshape(len(self.idx), self.v.shape[1])
        return cone_rows(vel[self._ij[:, 0]] - vel[self._ij[:, 1]], self._d, cos_a)

    def _build(self, work):
        """The NLP (and its IPOPT solver) on the rows ``work`` (indices of :attr:`rows`)."""
        self.work = np.asarray(work, dtype=int)
        w, frame, resolution = self._model
        x, c, f, g = _transcribe(self.p, self.v, w, self.coop, frame, self.idx, self.scale,
                                 [self.rows[k] for k in self.work], resolution)
        self._nlp = (x, c, g)  # kept for the feasibility phase (built when needed)
        self._feasibility = None
        m = len(self.work)
        self.lbg = [-np.inf] * m + [0.0] * (len(g) - m)
        self.ubg = [0.0] * len(g)
        self.solver = ca.nlpsol("fleet", "ipopt", {"x": x, "p": c, "f": f, "g": ca.vertcat(*g)},
                                {"print_time": False,
                                 "ipopt": {"print_level": 0, "sb": "yes", "tol": 1e-12,
                                           "max_iter": 500, "bound_relax_factor": 0.0}})
        return x, c, f, g

    def _feasible(self, cos_a):
        """(points with every cone row satisfied, the least total violation met): the
        feasibility NLP -- minimise the sum of the slacks s_k >= 0 of the cone rows
        g_k <= s_k, every other row kept -- solved from each start."""
        x, c, g = self._nlp
        m = len(self.work)
        if self._feasibility is None:
            sl = ca.SX.sym("s", m)
            gg = ca.vertcat(ca.vertcat(*g[:m]) - sl, *g[m:])
            self._feasibility = ca.nlpsol(
                "fleet_feasibility", "ipopt",
                {"x": ca.vertcat(x, sl), "p": c, "f": ca.sum1(sl), "g": gg},
                {"print_time": False, "ipopt": {"print_level": 0, "sb": "yes", "tol": 1e-12,
                                                "max_iter": 1000}})
            self._cone_rows = ca.Function("cones", [x, c], [ca.vertcat(*g[:m])])
        nx = int(x.numel())
        lbx = [-np.inf] * nx + [0.0] * m
        found, least = [], np.inf
        for x0 in self.starts:
            s0 = np.maximum(np.asarray(self._cone_rows(x0, cos_a)).ravel(), 0.0)
            sol = self._feasibility(x0=np.r_[x0, s0], p=cos_a, lbx=lbx, lbg=self.lbg,
                                    ubg=self.ubg)
            xf = np.asarray(sol["x"]).ravel()[:nx]
            viol = float(np.sum(np.maximum(np.asarray(self._cone_rows(xf, cos_a)).ravel(),
                                           0.0)))
            least = min(least, viol)
            if viol <= ACTIVE_TOL * 1e-3:
                found.append(xf)
        return found, least

    def timing_parameters(self, new, cos_a, widening):
        """The timing rows' parameters for the nominal optimum ``new`` (module notes): in
        the plane each pair's edge normal on the side of its nominal relative velocity, in
        3D the cones' cosines."""
        if self.v.shape[1] == 3:
            return list(cos_a)
        q = []
        for k, (i, j) in enumerate(self.rows):
            d = self.p[j] - self.p[i]
            d = d / np.linalg.norm(d)
            u = new[i] - new[j]
            s = 1.0 if d[0] * u[1] - d[1] * u[0] >= 0.0 else -1.0
            a = s * min(self.alpha[k] + widening.get((i, j), 0.0), np.pi / 2)
            e = (np.cos(a) * d[0] - np.sin(a) * d[1], np.sin(a) * d[0] + np.cos(a) * d[1])
            q += [s * e[1], -s * e[0]]  # q . u <= 0  <=>  u on the side s of the edge e
        return q

    def _solve_timing(self, x_nom, new, cos_a, widening, lbx, ubx):
        """The timing-robust allocation (module notes, "Timing") from the nominal optimum
        ``x_nom``, then from the other starts: (ok, status, sol, binding, note)."""
        t = self.timing
        par = list(cos_a) + self.timing_parameters(new, cos_a, widening)
        best = None
        for x0 in [x_nom, *self.starts]:
            sol = t["solver"](x0=x0, p=par, lbg=t["lbg"], ubg=t["ubg"], lbx=lbx, ubx=ubx)
            stats = t["solver"].stats()
            status = stats.get("return_status", "unknown")
            ok = bool(stats.get("success")) and status in ("Solve_Succeeded",
                                                            "Solved_To_Acceptable_Level")
            if ok and (best is None or float(sol["f"]) < best[2] * (1.0 - 1e-9)):
                best = (status, sol, float(sol["f"]))
            if ok and x0 is x_nom:
                break  # the nominal optimum's sides hold: the first answer
        if best is None:
            return (False, status, sol, (), "; the timing-robust allocation (every pair "
                    "outside its cone over the declared speed spread) did not converge "
                    f"({status})")
        status, sol, _ = best
        m, per = len(self.rows), t["per"]
        g = np.asarray(sol["g"]).ravel()
        rows_t = g[m : m + per * m].reshape(m, per)
        binding = tuple(k for n_, k in enumerate(self.rows)
                        if g[n_] > -ACTIVE_TOL or np.max(rows_t[n_]) > -ACTIVE_TOL)
        return True, status, sol, binding, "; timing-robust"

    def solve(self, widening=None, *, frozen=()):
        """The new velocities for the widenings ``widening`` ((i, j) -> delta_ij, rad).

        ``frozen``: UAVs held at the previous solve's velocities (a warm swarm's later
        rounds re-plan only the UAVs near a pair still out of its band; bounds, so IPOPT
        returns them unchanged to the bit).

        Returns
        -------
        FleetAllocation
            Never raises for an infeasible problem: ``success`` is False with IPOPT's status.
        """
        if self.solver is None:
            return FleetAllocation(success=True, status="Nothing_To_Allocate", message="no "
                                   "cooperative UAV in any pair", velocities_mps=self.v.copy(),
                                   binding=(), iterations=0, solve_time_s=0.0)
        widening = widening or {}
        cos_a = np.array([float(np.cos(min(a + widening.get(k, 0.0), np.pi / 2)))
                          for a, k in zip(self.alpha, self.rows, strict=True)])
        t0 = time.perf_counter()
        iters, grown = 0, 0
        for _ in range(WORKING_ROUNDS if self.working else 1):
            ok, status, sol, n_it, fallback, bounds = self._solve_work(cos_a, frozen)
            iters += n_it
            if not (self.working and ok):
                break
            x = np.asarray(sol["x"]).ravel()
            near = self.all_rows(x, cos_a) > -WORKING_MARGIN
            near[self.work] = False
            if not near.any():
                break
            grown += int(near.sum())  # rows the optimum brought near: solved again with them
            self._build(np.union1d(self.work, np.flatnonzero(near)))
            self.last = x
        if self.working and ok:
            worst = float(np.max(self.all_rows(np.asarray(sol["x"]).ravel(), cos_a)))
            if worst > ACTIVE_TOL:  # the rounds ran out with a row left out violated
                ok, status = False, "Working_Set_Not_Settled"
            fallback += (f"; working set of {len(self.work)} of {len(self.rows)} rows"
                         + (f" ({grown} joined)" if grown else ""))
        new = self.v.copy()
        new[self.idx] = (np.asarray(sol["x"]).ravel() * self.scale).reshape(-1, self.v.shape[1])
        gv = np.asarray(sol["g"]).ravel()[: len(self.work)]
        binding = tuple(self.rows[k] for k, gk in zip(self.work, gv, strict=True)
                        if gk > -ACTIVE_TOL)
        if ok and self.timing is not None:  # the timing rows, from the nominal optimum
            ok, status, sol, binding, note = self._solve_timing(
                np.asarray(sol["x"]).ravel(), new, list(cos_a), widening, *bounds)
            fallback += note
            new = self.v.copy()
            new[self.idx] = (np.asarray(sol["x"]).ravel()
                             * self.scale).reshape(-1, self.v.shape[1])
        if ok:
            self.last = np.asarray(sol["x"]).ravel()
        return FleetAllocation(success=ok and bool(np.all(np.isfinite(new))), status=status,
                               message=("converged" if ok
                                        else f"IPOPT did not converge ({status})") + fallback,
                               velocities_mps=new, binding=binding, iterations=iters,
                               solve_time_s=time.perf_counter() - t0)

    def _solve_work(self, cos_all, frozen):
        """One solve of the NLP on the working set: (ok, status, solution, iterations, what
        the fallbacks did, the variables' bounds (lbx, ubx))."""
        dim = self.v.shape[1]
        cos_a = [float(c) for c in cos_all[self.work]]
        lbx, ubx = np.full(dim * len(self.idx), -np.inf), np.full(dim * len(self.idx), np.inf)
        lbg, ubg = self.lbg, self.ubg
        if len(frozen) and self.last is not None:
            pos = {int(i): k for k, i in enumerate(self.idx)}
            lbg, ubg = np.array(lbg, float), np.array(ubg, float)
            m, per = len(self.work), len(self.idx)
            for i in frozen:
                if int(i) in pos:
                    k = pos[int(i)]
                    sl = slice(dim * k, dim * (k + 1))
                    lbx[sl] = ubx[sl] = self.last[sl]
                    # its own rows (speed; 3D resolution) hold with it fixed: freed, so
                    # that IPOPT does not see them as constraints on nothing
                    for row in range(m + k, len(lbg), per):
                        lbg[row], ubg[row] = -np.inf, np.inf
        # the best optimum of the starts that converge (the first on a tie: deterministic)
        best, iters = None, 0

        def run(starts):
            nonlocal best, iters
            for x0 in starts:
                sol = self.solver(x0=x0, p=cos_a, lbg=lbg, ubg=ubg, lbx=lbx, ubx=ubx)
                stats = self.solver.stats()
                iters += int(stats.get("iter_count", 0))
                status = stats.get("return_status", "unknown")
                ok = bool(stats.get("success")) and status in ("Solve_Succeeded",
                                                                "Solved_To_Acceptable_Level")
                cost = float(sol["f"])
                if best is None or (ok and (not best[0] or cost < best[1] * (1.0 - 1e-9))):
                    best = (ok, cost, status, sol)

        if self.warm:  # a swarm: the previous round's optimum, else each conflict's split
            run([self.last] if self.last is not None else self.starts[:1])
            if not best[0]:
                run(self.starts[1:] if self.last is None else self.starts)
        else:
            run(self.starts)
        fallback = ""
        if not best[0]:
            # IPOPT's "infeasible" from three starts is a local verdict (the cones make the
            # problem non-convex): restart it from points shown outside every cone before
            # calling the fleet infeasible (issue 22: 14 of 300 random fleets were)
            points = ([] if len(self.idx) > FALLBACK_MOST_UAVS else
                      _outside_every_cone(self.p, self.v, self.rows, cos_all, self.coop,
                                          rng=np.random.default_rng(FALLBACK_SEED)))
            run([w[self.idx].ravel() / self.scale for w in points])
            fallback = (f"; restarted from {len(points)} feasible points of a random search"
                        if points else "; no point outside every cone found by a random "
                        f"search of {FALLBACK_DRAWS} turns" if len(self.idx) <=
                        FALLBACK_MOST_UAVS else "")
        if not best[0]:
            # the feasibility phase: least total violation of the cones from each start; a
            # point where it is zero is feasible, and IPOPT restarts from it
            feasible, least = self._feasible(cos_a)
            run(feasible)
            fallback += (f"; restarted from {len(feasible)} points of the feasibility phase"
                         if feasible else "; the feasibility phase found no allocation "
                         f"outside every cone (least total violation {least:.3g})")
        ok, _, status, sol = best
        return ok, status, sol, iters, fallback, (lbx, ubx)


def allocate(p, v, r, *, weights=None, cooperative=None, widening=None, frame="ground",
             resolution="minimal", pairs=None):
    """Choose every cooperative UAV's new velocity once (see the module's notes and
    :class:`Allocator`, which a design re-solving for other widenings keeps)."""
    return Allocator(p, v, r, weights=weights, cooperative=cooperative, frame=frame,
                     resolution=resolution, pairs=pairs).solve(widening)
