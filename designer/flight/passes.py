"""A pair's RK4 pass in one call: both UAVs flown and the pass measured in CasADi.

:func:`designer.flight.validate.pass_rk4` flies a pair as two tracks (each UAV under the
law to its t_reach, then its velocity held) and measures the pass on them in numpy: the
least separation over the nodes, the steps where the range rate turns from - to + (a
minimum inside the step, found on its cubic interpolant), the peak overloads and the
speeds on the nodes and at the :data:`~designer.flight.rk4.SUBSTEPS` of each step (refined
by a parabola through the largest and its neighbours), and the overloads at the nodes. A
pair design makes three such flights, and numpy's per-call cost on arrays of a few hundred
entries was most of their time.

:func:`pass_function` does the same in one CasADi function, with the same operations:

- both UAVs step together on the nodes of the pass (:func:`designer.flight.rk4.cosine_grid`
  of each segment between the t_reach, built inside the function), each by the RK4 step of
  :func:`~designer.flight.rk4.fly_track` while the step starts before its t_reach, and held
  after (its state frozen at t_reach, its velocity the law's there: the position at a later
  node is the one at t_reach plus that velocity times the time since, as
  :func:`designer.flight.validate.law_then_held` has it);
- the rates at a node are the previous step's end rates (the same numbers a step would
  compute again at its start);
- the least separation over the nodes (the first, as ``np.argmin`` picks it), the first step
  where d|r|^2/dt turns from - to + (with the number of such steps: the caller solves the
  cubic of that step, and takes the numpy path when there are more), and r and its rate at
  the last node (the straight tail after it is closed form, for the caller);
- with ``inner`` the peak overload and the least and largest world speed of each UAV over
  its points under the law (the nodes and the substeps, in time order), each the first
  largest sample refined by the parabola of :func:`designer.flight.validate._peak`;
- the overload at every node of each UAV (0 after its t_reach), what the validation's
  Richardson test compares.

A 3D pair (:mod:`designer.flight.space`) is flown the same way, each UAV by the planar law
in its own plane coordinates q and mapped to x0 + W t + E q for the pass (``dim`` 3,
:func:`fly_pass_space`), as :func:`designer.flight.space.track` maps it.

Everything is in the scaled variables of :class:`designer.flight.validate.Scale` (in 3D
:class:`designer.flight.space.Scale`). The function is compiled into the library for the
step counts of :data:`PASS_KERNELS` (per segment), one or two segments, planar and 3D
(:mod:`designer.compiled`); elsewhere it runs in CasADi's virtual machine, built on first
use. The numbers agree with the two-track computation to rounding: the separations bit for
bit on the examples (planar and 3D), the node overloads to 2e-15, the peaks and speeds to
4e-14 of themselves on perturbed designs (tests/test_unit_passes.py).
"""

import casadi as ca
import numpy as np

from designer.calls import kernel
from designer.flight.rk4 import (
    _LEG_SCAN,
    PARAMS,
    SUBSTEPS,
    _hermite,
    _scan_push,
    _turn_rate,
    grid_nodes,
    grid_steps,
    law_rates,
    peak_of_three,
    range_terms,
    step_from_rates,
)

#: Steps per segment of the passes flown in one call (a pair's validation starts at 64 with a
#: 32-step flight to compare, its screen flies 128; a refined flight 128 or 256); others are
#: measured on the two tracks (designer.flight.validate).
PASS_STEPS = (32, 64, 128, 256)
#: The (steps, inner) the library holds, for one and two segments: the flights only
#: compared (32) and the screen (128) without the peaks, the validated flights with them (a
#: flight compared after the first is the previous validated one). Any other of PASS_STEPS
#: runs in the virtual machine.
PASS_KERNELS = ((32, False), (128, False), (64, True), (128, True), (256, True))
#: Steps of a chunk of :func:`pass_function`'s loop: the chunk's carries stay in the cache.
CHUNK = 16

#: A UAV's entries of the carry: its state, the rates at the current node (the held
#: velocity after t_reach), the overload there, the law's parameters and its t_reach.
_UAV = ("x", "y", "theta", "vx", "vy", "theta_dot", "n", *PARAMS, "t_reach")
#: ... and in 3D, where each UAV flies the planar law in its own plane
#: (designer.flight.space: the position x0 + W t + E q of the plane coordinates q): its start
#: x0, the frame velocity W, the basis E = (e0, e1), and the velocity g of the pair's frame
#: (a scaled velocity plus g is the world's).
_PLANE = ("sx", "sy", "sz", "Wx", "Wy", "Wz", "e0x", "e0y", "e0z", "e1x", "e1y", "e1z", "gx",
          "gy", "gz")
_AXES = "xyz"


def _vec(name, dim):
    return tuple(f"{name}{a}" for a in _AXES[:dim])


def _pair(dim):
    """The pair's entries: in the plane the world velocity of a scaled one (q * v + frame);
    the least |r|^2 and when, the previous node (time, g = r . r_dot, r, r_dot), how many
    steps have g turn from - to +, and the first such step (its two nodes' times, r and
    r_dot)."""
    return (("q", "fx", "fy") if dim == 2 else ()) + (
        "sq", "t_sq", "t_prev", "g_prev", *_vec("r_prev_", dim), *_vec("v_prev_", dim),
        "turns", "t0", "t1", *_vec("r0", dim), *_vec("r1", dim), *_vec("v0", dim),
        *_vec("v1", dim))


#: The scans of each UAV with ``inner`` (rk4._LEG_SCAN each): overload, speed, - speed.
_SCANS = ("overload", "speed", "slow")


def pass_out(dim=2):
    """What :func:`pass_function` returns first (one vector), in order; with ``inner`` then
    :data:`PASS_PEAKS` and :data:`PASS_SUMS`."""
    return ("sq", "t_sq", "turns", "t0", "t1", *_vec("r0", dim), *_vec("r1", dim),
            *_vec("v0", dim), *_vec("v1", dim), *_vec("r", dim), *_vec("v", dim))


#: :func:`pass_out` of the plane.
PASS_OUT = pass_out(2)
#: Each UAV's peak overload, least speed and largest speed (scaled; in the plane the speeds
#: are the world's).
PASS_PEAKS = ("peak_a", "slow_a", "fast_a", "peak_b", "slow_b", "fast_b")
#: ... and the sums of each UAV's overload and speed samples: NaN when one is (a scan skips a
#: NaN sample, as the largest it keeps is compared with >; the caller refuses such a flight).
PASS_SUMS = ("sum_a", "speed_sum_a", "sum_b", "speed_sum_b")


def pass_in(dim=2):
    """Entries of the input: each UAV's state (x, y, theta), parameters and t_reach (in 3D
    then :data:`_PLANE`), and in the plane q, fx, fy."""
    m = 3 + len(PARAMS) + 1 + (len(_PLANE) if dim == 3 else 0)
    return 2 * m + (3 if dim == 2 else 0)


#: :func:`pass_in` of the plane.
PASS_IN = pass_in(2)


def _layout(inner, dim):
    extra = _PLANE if dim == 3 else ()
    names = [f"{k}_{i}" for i in range(2) for k in (*_UAV, *extra)] + list(_pair(dim))
    if inner:
        names += [f"{s}_{k}_{i}" for i in range(2) for s in _SCANS for k in _LEG_SCAN]
    return {k: j for j, k in enumerate(names)}


def _uav(v, i):
    return ({k: v[f"{k}_{i}"] for k in ("x", "y", "theta")},
            tuple(v[f"{k}_{i}"] for k in ("vx", "vy", "theta_dot")),
            [v[f"{k}_{i}"] for k in PARAMS])


def _in_space(v, i, q, t=None):
    """Plane coordinates of UAV i to 3D, as designer.flight.space._track has them: the
    position x0 + W t + E q at time t, or (t None) the velocity W + E q of their rates q."""
    out = []
    for a in _AXES:
        e = v[f"e0{a}_{i}"] * q[0] + v[f"e1{a}_{i}"] * q[1]
        base = v[f"W{a}_{i}"] if t is None else v[f"s{a}_{i}"] + v[f"W{a}_{i}"] * t
        out.append(base + e)
    return tuple(out)


def _node(v, t, dim):
    """The node at time t into the pair's entries of ``v`` (a dict of expressions): the
    separation's least value, its turns, and the node as the previous one. Returns the
    nodes' overloads of both UAVs (0 after their t_reach), r and r_dot there."""
    sel = ca.if_else
    pos, vel, out = [], [], []
    for i in range(2):
        s, k, _ = _uav(v, i)
        tr = v[f"t_reach_{i}"]
        law = t < tr
        q = (sel(law, s["x"], s["x"] + k[0] * (t - tr)),
             sel(law, s["y"], s["y"] + k[1] * (t - tr)))
        if dim == 2:
            pos.append(q)
            vel.append(k[:2])
        else:
            pos.append(_in_space(v, i, q, t))
            vel.append(_in_space(v, i, k[:2]))
        out.append(sel(t <= tr, v[f"n_{i}"], 0.0))
    r = tuple(a - b for a, b in zip(pos[0], pos[1], strict=True))
    w = tuple(a - b for a, b in zip(vel[0], vel[1], strict=True))
    sq, g = range_terms(r, w)
    better = sq < v["sq"]
    v["sq"], v["t_sq"] = sel(better, sq, v["sq"]), sel(better, t, v["t_sq"])
    turn = ca.logic_and(v["g_prev"] < 0.0, g >= 0.0)
    first = ca.logic_and(turn, v["turns"] == 0.0)
    news = [("t0", v["t_prev"]), ("t1", t)]
    for j, a in enumerate(_AXES[:dim]):
        news += [(f"r0{a}", v[f"r_prev_{a}"]), (f"r1{a}", r[j]), (f"v0{a}", v[f"v_prev_{a}"]),
                 (f"v1{a}", w[j])]
    for key, new in news:
        v[key] = sel(first, new, v[key])
    v["turns"] = sel(turn, v["turns"] + 1.0, v["turns"])
    v["t_prev"], v["g_prev"] = t, g
    for j, a in enumerate(_AXES[:dim]):
        v[f"r_prev_{a}"], v[f"v_prev_{a}"] = r[j], w[j]
    return out, r, w


def _push(v, name, i, t, value, active):
    """The sample (t, value) into UAV i's scan ``name`` when ``active``."""
    scan = {k: v[f"{name}_{k}_{i}"] for k in _LEG_SCAN}
    _scan_push(scan, t, value, active)
    v.update({f"{name}_{k}_{i}": scan[k] for k in _LEG_SCAN})


def _speeds(v, i, t, rates, active, dim):
    """The speed of UAV i at time t (its scaled rates there) into its speed scans: in the
    plane the world's, in 3D the scaled |W + g + E rates|."""
    if dim == 2:
        sp = ca.hypot(rates[0] * v["q"] + v["fx"], rates[1] * v["q"] + v["fy"])
    else:
        w = [v[f"W{a}_{i}"] + v[f"g{a}_{i}"] + (v[f"e0{a}_{i}"] * rates[0]
                                                 + v[f"e1{a}_{i}"] * rates[1])
             for a in _AXES]
        sp = np.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
    _push(v, "speed", i, t, sp, active)
    _push(v, "slow", i, t, -sp, active)


_STEPS = {}


def _prefix(dim):
    return "rk4_pass" if dim == 2 else "rk4_pass3"


def _step(inner, dim):
    """One step of the pass (t, h, t + h): the node at its start measured (:func:`_node`),
    each UAV's RK4 step (or held), with ``inner`` its samples scanned. (carry, the start
    node's overloads (2))."""
    if (inner, dim) not in _STEPS:
        lay = _layout(inner, dim)
        acc = ca.SX.sym("y", len(lay))
        th = ca.SX.sym("th", 3)
        t, h, t_next = th[0], th[1], th[2]
        v = {k: acc[j] for k, j in lay.items()}
        out, _, _ = _node(v, t, dim)
        sel = ca.if_else
        new = {}
        for i in range(2):
            s, k1, prm = _uav(v, i)
            s0 = (s["x"], s["y"], s["theta"])
            tr = v[f"t_reach_{i}"]
            law = t < tr
            nxt, k_end = step_from_rates(t, h, t_next, s0, k1, prm)
            V = prm[PARAMS.index("V")]
            n_end = V * _turn_rate(k_end[2], t_next, prm)
            if inner:
                _push(v, "overload", i, t, v[f"n_{i}"], law)
                _speeds(v, i, t, k1, law, dim)
                for sub in SUBSTEPS:
                    y_s = [_hermite(sub, h, a, b, c, d)
                           for a, b, c, d in zip(s0, k1, nxt, k_end, strict=True)]
                    t_s = t + sub * h
                    r_s = law_rates(t_s, y_s[0], y_s[1], y_s[2], prm)
                    _push(v, "overload", i, t_s, V * _turn_rate(r_s[2], t_s, prm), law)
                    _speeds(v, i, t_s, r_s, law, dim)
                last = ca.logic_and(law, t_next >= tr)  # t_reach's node: the law's last
                _push(v, "overload", i, t_next, n_end, last)
                _speeds(v, i, t_next, k_end, last, dim)
            for key, a, b in zip(("x", "y", "theta", "vx", "vy", "theta_dot", "n"),
                                 (*nxt, *k_end, n_end), (*s0, *k1, v[f"n_{i}"]),
                                 strict=True):
                new[f"{key}_{i}"] = sel(law, a, b)
        v.update(new)
        carry = ca.vertcat(*(v[k] for k in lay))
        _STEPS[inner, dim] = ca.Function(f"{_prefix(dim)}_step_{int(inner)}", [acc, th],
                                         [ca.cse(carry), ca.vertcat(*out)])
    return _STEPS[inner, dim]


_CHUNKS = {}


def _chunk(inner, dim):
    """:data:`CHUNK` steps of :func:`_step`: (carry, th (3, CHUNK)) -> [the last carry,
    the start nodes' overloads (2, CHUNK)]."""
    if (inner, dim) not in _CHUNKS:
        step = _step(inner, dim)
        acc = ca.MX.sym("acc", step.size1_in(0))
        th = ca.MX.sym("th", 3, CHUNK)
        name = f"{_prefix(dim)}_steps_{int(inner)}"
        carries, outs = step.mapaccum(name, CHUNK, 1)(acc, th)
        _CHUNKS[inner, dim] = ca.Function(f"{_prefix(dim)}_chunk_{int(inner)}", [acc, th],
                                          [carries[:, CHUNK - 1], outs])
    return _CHUNKS[inner, dim]


def _peak(scan):
    """:func:`designer.flight.rk4.peak_of_three` of a scan's largest sample and neighbours."""
    return peak_of_three(scan["pt"], scan["bt"], scan["nt"], scan["pn"], scan["bn"], scan["nn"],
                         neighbours=ca.logic_and(scan["has_prev"] > 0.5, scan["has_next"] > 0.5))


_FUNCS = {}


def pass_function(n, segments, *, inner, dim=2):
    """The pass of a pair, n RK4 steps per segment, ``segments`` 1 (both t_reach equal) or 2
    (the first segment to the earlier t_reach), in the plane (``dim`` 2, named
    ``rk4_pass_{n}_{segments}_{0 or 1}``) or in 3D (``dim`` 3, each UAV in its own plane,
    ``rk4_pass3_...``): (:func:`pass_in` entries, the segments' ends (t_1, t_2; t_2 unused
    for one segment)) -> [:func:`pass_out` (and with ``inner`` :data:`PASS_PEAKS` and
    :data:`PASS_SUMS`), the nodes' overloads (2, segments * n + 1: 0 after a UAV's
    t_reach)]."""
    key = (n, segments, inner, dim)
    if key in _FUNCS:
        return _FUNCS[key]
    if n % CHUNK:
        raise ValueError(f"a pass takes a multiple of {CHUNK} steps per segment, got {n}")
    lay = _layout(inner, dim)
    u0 = ca.MX.sym("y", pass_in(dim))
    ends = ca.MX.sym("ends", 2)
    ts = grid_nodes(0.0, ends[0], n)
    if segments == 2:
        ts = ca.vertcat(ts, grid_nodes(ends[0], ends[1], n)[1:])
    steps = segments * n
    th = grid_steps(ts)
    # the carry at t = 0: each UAV's state, its rates and overload at the first node
    m = 3 + len(PARAMS) + 1
    m_all = m + (len(_PLANE) if dim == 3 else 0)
    init = {}
    for i in range(2):
        part = u0[i * m_all:(i + 1) * m_all]
        prm = [part[3 + j] for j in range(len(PARAMS))]
        k1 = law_rates(0.0, part[0], part[1], part[2], prm)
        n0 = prm[PARAMS.index("V")] * _turn_rate(k1[2], 0.0, prm)
        vals = [part[0], part[1], part[2], *k1, n0, *prm, part[m - 1]]
        init.update({f"{k}_{i}": x for k, x in zip(_UAV, vals, strict=True)})
        if dim == 3:
            init.update({f"{k}_{i}": part[m + j] for j, k in enumerate(_PLANE)})
    if dim == 2:
        init.update(q=u0[2 * m], fx=u0[2 * m + 1], fy=u0[2 * m + 2])
    init.update(sq=ca.inf, t_sq=0.0, t_prev=0.0, g_prev=0.0, turns=0.0)
    if inner:  # every scan's best below any sample
        init.update({f"{s}_bn_{i}": -ca.inf for s in _SCANS for i in range(2)})
    acc0 = ca.vertcat(*(init.get(k, 0.0) for k in lay))
    carries, outs = _chunk(inner, dim).mapaccum(f"{_prefix(dim)}_loop_{steps}_{int(inner)}",
                                                steps // CHUNK, 1)(acc0, th)
    last = carries[:, steps // CHUNK - 1]
    v = {k: last[j] for k, j in lay.items()}
    final, r, w = _node(v, ts[steps], dim)
    nodes = ca.horzcat(outs, ca.vertcat(*final))
    names = pass_out(dim)
    res = [v[k] for k in names[:-2 * dim]] + [*r, *w]
    if inner:
        for i in range(2):
            res.append(_peak({k: v[f"overload_{k}_{i}"] for k in _LEG_SCAN}))
            res.append(-_peak({k: v[f"slow_{k}_{i}"] for k in _LEG_SCAN}))
            res.append(_peak({k: v[f"speed_{k}_{i}"] for k in _LEG_SCAN}))
        res += [v[f"{s}_sum_{i}"] for i in range(2) for s in ("overload", "speed")]
    f = ca.Function(f"{_prefix(dim)}_{n}_{segments}_{int(inner)}", [u0, ends],
                    [ca.vertcat(*res), nodes])
    _FUNCS[key] = f
    return f


_KERNELS = {}


def _call(n, segments, inner, dim, u0, ends):
    key = (n, segments, inner, dim)
    if key not in _KERNELS:
        name = f"{_prefix(dim)}_{n}_{segments}_{int(inner)}"
        _KERNELS[key] = kernel(name, lambda: pass_function(n, segments, inner=inner, dim=dim))
    res, nodes = _KERNELS[key](u0, ends)
    names = pass_out(dim) + (PASS_PEAKS + PASS_SUMS if inner else ())
    return dict(zip(names, res.tolist(), strict=True)), nodes


def _law_part(u0, j, u):
    """A planar UAV's state, parameters and t_reach into u0 from j."""
    u0[j:j + 2] = u.position_m
    u0[j + 2] = u.theta0_rad
    u0[j + 3:j + 3 + len(PARAMS)] = u.law_params()
    u0[j + 3 + len(PARAMS)] = u.t_reach_s


def fly_pass(uavs, q, frame, n, *, inner):
    """The pass of two scaled planar UAVs under the law (each with gains and t_reach > 0),
    n steps per segment (:func:`pass_function`, compiled where the library has it): (the
    dict of :data:`PASS_OUT` and with ``inner`` :data:`PASS_PEAKS` and :data:`PASS_SUMS`,
    floats; the nodes' overloads (2, k))."""
    t = sorted({u.t_reach_s for u in uavs})
    m = 3 + len(PARAMS) + 1
    u0 = np.empty(PASS_IN)
    for i, u in enumerate(uavs):
        _law_part(u0, i * m, u)
    u0[2 * m], u0[2 * m + 1], u0[2 * m + 2] = q, frame[0], frame[1]
    return _call(n, len(t), inner, 2, u0, (t[0], t[-1]))


def fly_pass_space(planes, n, *, inner):
    """:func:`fly_pass` of a 3D pair: ``planes`` the two scaled UAVs of
    :class:`designer.flight.space.Scale` (each with gains, its planar UAV's t_reach > 0):
    (the dict of :func:`pass_out` (3) and with ``inner`` :data:`PASS_PEAKS` and
    :data:`PASS_SUMS`, the speeds scaled; the nodes' overloads (2, k))."""
    t = sorted({p.planar.t_reach_s for p in planes})
    m = 3 + len(PARAMS) + 1
    m_all = m + len(_PLANE)
    u0 = np.empty(pass_in(3))
    for i, p in enumerate(planes):
        j = i * m_all
        _law_part(u0, j, p.planar)
        u0[j + m:j + m + 3] = p.start
        u0[j + m + 3:j + m + 6] = p.frame
        u0[j + m + 6:j + m + 9] = p.basis[:, 0]
        u0[j + m + 9:j + m + 12] = p.basis[:, 1]
        u0[j + m + 12:j + m + 15] = p.world
    return _call(n, len(t), inner, 3, u0, (t[0], t[-1]))


def kernel_functions():
    """The functions of this module the designer compiles (looked up by their names,
    :func:`designer.calls.kernel`): a pair's validation and screening passes of
    :data:`PASS_KERNELS`, planar and 3D, one and two segments."""
    return [pass_function(n, segments, inner=inner, dim=dim) for dim in (2, 3)
            for n, inner in PASS_KERNELS for segments in (1, 2)]
