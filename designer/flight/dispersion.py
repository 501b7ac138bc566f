"""The Monte Carlo flight of a design under the errors of real flight (docs/dispersion.md).

Every run is flown n-body over the whole flight: each UAV flies straight until its (delayed)
start, then its phase-1 law (:class:`models.law.OffsetLaw`), then holds its velocity, then
(with a target) its phase-2 law back to the target, then holds again. Every UAV of every run
is one *column*; the columns are flown side by side by one fixed-step RK4.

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

Written once, compiled (docs/speed.md, "Dispersion"): one column's step -- the events due at
its start, the rates (:func:`_rates`, the law object on symbols), the RK4 step of position and
heading (the bearing from the measured position measured at the step's start and integrated
by its rate inside it, as the nominal flights carry it), the events inside the step and the
split of the step at the first -- is written here once with arithmetic, numpy ufuncs and
:func:`_where` (``numpy.where`` on arrays, ``casadi.if_else`` on symbols), and evaluated on
CasADi symbols: :func:`block_function` makes of it one CasADi function that flies
:data:`BLOCK_STEPS` steps of :data:`BLOCK_COLUMNS` columns (the steps unrolled, the columns
mapped in each). The rare branches (events at the step's start, the split step) are
short-circuit conditionals, taken only in the steps and columns that have an event. The
function is compiled into the designer's library (``dispersion_2d``, ``dispersion_3d``:
designer.compiled) and run by CasADi's virtual machine with ``DESIGNER_COMPILED=0``
(:data:`VM_COLUMNS` wide), with the same numbers. The random draws (biases, speed errors,
non-compliance, wind, the held white noise of every guidance update) are numpy's, in a
fixed order, and are the kernel's inputs. A column flying straight through a whole block
(before its start, on a hold, after its last law) is not stepped: its line is exact.

The separation of every pair is measured, in numpy on the step states the kernel returns, at
every step start and, between two, at the closest point of the step's straight-line motion
from its start; after the last event the straight tails are solved in closed form.
"""

from dataclasses import dataclass

import casadi as ca
import numpy as np

from designer.calls import kernel
from models.law import G0, OffsetGains, OffsetLaw, sight_rate

try:  # numpy ufuncs on CasADi symbols return CasADi expressions (models/ is written so)
    ca.GlobalOptions.setNumpyMode(-1)
except AttributeError:  # pragma: no cover - older CasADi has the legacy behaviour only
    pass

#: The largest integration step (s): the step is the guidance update (default 0.01 s), or an
#: even part of it no longer than this ...
MAX_STEP_S = 0.05
#: ... and no longer than this fraction of the shortest autopilot lag flown: the lag's
#: response is then integrated stably and to ~3e-4 a step (RK4 at h / lag = 0.5; at h / lag
#: above 2.8 it diverges, the heading chattering at its rate limit).
LAG_STEP_FRACTION = 0.5
PRESTART, LAW1, HELD1, LAW2, HELD2 = range(5)
#: A law counted as ended on range when its end came this much before t_reach (s).
EARLY_S = 1e-3
#: One call of the compiled flight: this many steps of this many columns (the columns of a
#: chunk are padded to a multiple; the flight ends at the first whole block after the last
#: event, the held straight lines after it being exact).
BLOCK_STEPS = 64
BLOCK_COLUMNS = 128
#: The block's columns in CasADi's virtual machine (``DESIGNER_COMPILED=0``): a narrower block
#: wastes less on the padding of small chunks. Each column is flown by the same operations
#: whatever the block's width, so the numbers are the same.
VM_COLUMNS = 16
#: Events due within this of a step's start fire at its start (s).
DUE_S = 1e-12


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


# ---------------------------------------------------------------------------------------
# one column's flight, written once (evaluated on CasADi symbols)

_LEG_SCALARS = ("N", "b0", "b1", "c", "V", "theta0", "psi0", "end_radius")
_LEG_VECTORS = ("w", "a", "e1", "e2")


class Layout:
    """Where each quantity of a column sits in its carried vector (state, then the two legs'
    parameters, then the column's errors and event times) and in its per-step noise input."""

    def __init__(self, dim):
        self.dim = dim
        fields = [("t", 1), ("x", dim), ("psi", 1), ("mode", 1), ("t_law0", 1),
                  ("theta_ref", 1), ("v_hold", dim), ("peak1", 1), ("peak2", 1),
                  ("range_end", 1)]
        self.n_state = sum(n for _, n in fields)  # the state: carried step to step
        for k in (1, 2):
            fields += [(f"{n}{k}", 1) for n in _LEG_SCALARS]
            fields += [(f"{n}{k}", dim) for n in _LEG_VECTORS]
        fields += [(n, 1) for n in ("eps", "los_bias", "lag", "n_max", "t01", "t12", "t23",
                                    "t34", "dt")]
        fields += [("bias", dim), ("wind", dim)]
        self.slices, i = {}, 0
        for name, n in fields:
            self.slices[name] = slice(i, i + n)
            i += n
        self.size = i
        self.vectors = {name for name, n in fields if n == dim and dim > 1}
        self.names = [name for name, _ in fields]
        self.noise = dim + 1  # the held white position noise, then that of the sight line

    def unpack(self, acc):
        """{name: entry} of a carried vector (a CasADi column)."""
        return {n: acc[s] if n in self.vectors else acc[s.start]
                for n, s in self.slices.items()}

    def pack(self, d):
        """The state of the entries ``d`` (the parameters are not carried)."""
        names = [n for n in self.names if self.slices[n].start < self.n_state]
        return ca.vertcat(*[d[n] for n in names])


def _where(cond, a, b):
    """a where ``cond``, else b: ``casadi.if_else`` on symbols, ``numpy.where`` on arrays."""
    if any(isinstance(z, (ca.SX, ca.MX)) for z in (cond, a, b)):
        return ca.if_else(cond, a, b)
    return np.where(cond, a, b)


def _dot(a, b, dim):
    out = a[0] * b[0]
    for k in range(1, dim):
        out = out + a[k] * b[k]
    return out


def _wrap(z):
    """z wrapped into [-pi, pi)."""
    return z - 2.0 * np.pi * np.floor((z + np.pi) / (2.0 * np.pi))


def _lawing(mode):
    return (mode == LAW1) + (mode == LAW2)


def _flown(s):
    """What a column's mode fixes for its rates (computed once a step): the law it flies (or
    last flew: its parameters), whether it flies it, its lag and heading-rate limit."""
    mode = s["mode"]
    two = mode > LAW2 - 0.5
    lg = {n: _where(two, s[n + "2"], s[n + "1"]) for n in _LEG_SCALARS + _LEG_VECTORS}
    lg["law"] = OffsetLaw(gains=OffsetGains(lg["N"], lg["b0"], lg["b1"], lg["c"]),
                          speed=lg["V"], frame_velocity=lg["w"], aim_point=lg["a"],
                          basis=(lg["e1"], lg["e2"]))
    lg["lawing"] = _lawing(mode)
    lg["lagged"] = s["lag"] > 0.0
    lg["lag"] = _where(lg["lagged"], s["lag"], 1.0)
    lg["rate"] = s["n_max"] * G0 / ((1.0 + s["eps"]) * lg["V"])  # the true overload's limit
    return lg


def _rates(s, lg, nz, dim, t, x, psi, geo=None):
    """Ground velocity, heading rate, overload, measured range less the end radius (inf: no
    law flown), geometric bearing, air velocity and the bearing's rate of a column flying
    ``lg`` (:func:`_flown`). The bearing ``geo`` is that of the measured position (held
    noise and bias: a smooth function within a step), measured when not given."""
    law, lawing, lagged = lg["law"], lg["lawing"], lg["lagged"]
    eps = s["eps"]
    tau = t - s["t_law0"]
    e1, e2, w = lg["e1"], lg["e2"], lg["w"]
    xm = x + s["bias"] + nz[:dim]
    d = law.aim_point + w * tau - xm
    d1, d2 = _dot(d, e1, dim), _dot(d, e2, dim)
    if geo is None:
        ref = s["theta_ref"]
        geo = ref + _wrap(np.arctan2(d2, d1) - ref)
    theta = geo + s["los_bias"] + nz[dim]
    cmd = law.heading(theta, tau)
    rate = lg["rate"]
    psi_l = np.minimum(np.maximum((cmd - psi) / lg["lag"], -rate), rate)
    heading = _where(lagged, psi, cmd)
    v_air = _where(lawing, law.velocity(heading), s["v_hold"])
    v = (1.0 + eps) * v_air + s["wind"]
    dd = w - v
    theta_dot = sight_rate(d1, d2, _dot(dd, e1, dim), _dot(dd, e2, dim))
    psi_dot = _where(lagged, psi_l, law.heading_rate(theta_dot, tau))
    psi_dot = _where(lawing, psi_dot, 0.0)
    n = (1.0 + eps) * lg["V"] * np.abs(psi_dot) / G0
    gap = _where(lawing, np.sqrt(d1 * d1 + d2 * d2) - lg["end_radius"], np.inf)
    return v, psi_dot, n, gap, geo, v_air, theta_dot


def _rk4(s, lg, nz, dim, t, x, psi, h, k1=None):
    """One RK4 step of (position, heading, the bearing from the measured position): the
    bearing is measured at the step's start and integrated by its rate within it (as the
    nominal flight carries it, designer.flight.rk4)."""
    if k1 is None:
        k1 = _rates(s, lg, nz, dim, t, x, psi)
    v1, p1, g0, q1 = k1[0], k1[1], k1[4], k1[6]
    v2, p2, *_, q2 = _rates(s, lg, nz, dim, t + h / 2, x + h / 2 * v1, psi + h / 2 * p1,
                            g0 + h / 2 * q1)
    v3, p3, *_, q3 = _rates(s, lg, nz, dim, t + h / 2, x + h / 2 * v2, psi + h / 2 * p2,
                            g0 + h / 2 * q2)
    v4, p4, *_ = _rates(s, lg, nz, dim, t + h, x + h * v3, psi + h * p3, g0 + h * q3)
    return (x + h / 6 * (v1 + 2 * v2 + 2 * v3 + v4),
            psi + h / 6 * (p1 + 2 * p2 + 2 * p3 + p4))


def _next_event(s):
    m = s["mode"]
    return _where(m == PRESTART, s["t01"], _where(m == LAW1, s["t12"], _where(
        m == HELD1, s["t23"], _where(m == LAW2, s["t34"], np.inf))))


def _switch(s, nz, dim, t_event, x, psi):
    """The column's event at ``t_event`` (state x, psi there): a law ends (its velocity held,
    its overload there in its peak) or starts (its clock, bearing and heading set). Returns
    the column's entries after it."""
    s = dict(s)
    _, _, n, _, _, v_air, _ = _rates(s, _flown(s), nz, dim, t_event, x, psi)
    mode = s["mode"]
    s["peak1"] = _where(mode == LAW1, np.maximum(s["peak1"], n), s["peak1"])
    s["peak2"] = _where(mode == LAW2, np.maximum(s["peak2"], n), s["peak2"])
    s["v_hold"] = _where(_lawing(mode), v_air, s["v_hold"])
    early = (mode == LAW1) * (t_event < s["t12"] - EARLY_S)
    s["range_end"] = _where(early, 1.0, s["range_end"])
    one, two = mode == PRESTART, mode == HELD1
    s["t_law0"] = _where(one + two, t_event, s["t_law0"])
    s["theta_ref"] = _where(one, s["theta01"], _where(two, s["theta02"], s["theta_ref"]))
    # phase 2 starts from the heading flown at the switch, in its plane, near its psi0
    va = s["v_hold"]
    ang = np.arctan2(_dot(va, s["e22"], dim), _dot(va, s["e12"], dim))
    psi = _where(one, s["psi01"], _where(two, s["psi02"] + _wrap(ang - s["psi02"]), psi))
    s["mode"] = mode + 1
    n0 = _rates(s, _flown(s), nz, dim, t_event, x, psi)[2]  # the new law's overload at its start
    s["peak1"] = _where(one, np.maximum(s["peak1"], n0), s["peak1"])
    s["peak2"] = _where(two, np.maximum(s["peak2"], n0), s["peak2"])
    s["psi"] = psi
    return s


def _due(s):
    """Whether an event is due at the step's start (a delay of 0, or one left over)."""
    return _next_event(s) <= s["t"] + DUE_S


def _fire(s, nz, dim):
    """The events due at the step's start, fired (at most two)."""
    for _ in range(2):
        new = _switch(s, nz, dim, s["t"], s["x"], s["psi"])
        due = _due(s)
        s = {k: _where(due, new[k], v) for k, v in s.items()}
    return s


def _step_start(s, nz, dim):
    """The rates at the step's start; the law's peak and its bearing's reference there."""
    s = dict(s)
    lg = _flown(s)
    k1 = _rates(s, lg, nz, dim, s["t"], s["x"], s["psi"])
    v1, p1, n1, g1, geo, _, _ = k1
    mode = s["mode"]
    s["peak1"] = _where(mode == LAW1, np.maximum(s["peak1"], n1), s["peak1"])
    s["peak2"] = _where(mode == LAW2, np.maximum(s["peak2"], n1), s["peak2"])
    s["theta_ref"] = _where(_lawing(mode), geo, s["theta_ref"])
    return s, lg, k1, g1


def _step(s, nz, dim):
    """One whole step: (the entries after it, whether an event falls inside it, the
    fraction of the step where it does, the step's start (t, x, v))."""
    t, dt = s["t"], s["dt"]
    s0, lg, k1, g1 = _step_start(s, nz, dim)
    s1 = dict(s0)
    s1["x"], s1["psi"] = _rk4(s, lg, nz, dim, t, s["x"], s["psi"], dt, k1=k1)
    s1["t"] = t + dt
    # events inside the step: on the clock, or the law's end on range (the secant of gap)
    te = _next_event(s)
    frac = _where(te < t + dt, (te - t) / dt, np.inf)
    g_new = _rates(s0, lg, nz, dim, t + dt, s1["x"], s1["psi"])[3]
    hit = _lawing(s["mode"]) * (g_new <= 0.0)
    gap = _where(hit, g1 - g_new, 1.0)
    s_r = _where(hit * (g1 > 0.0), _where(hit, g1, 0.0) / _where(gap > 0.0, gap, 1.0), 0.0)
    frac = _where(hit, np.minimum(frac, s_r), frac)
    return s1, frac <= 1.0, frac, (t, s["x"], k1[0])


def _split(s, nz, dim, frac):
    """The step split at the fraction ``frac`` of it: to the event, the event, the rest."""
    t, dt = s["t"], s["dt"]
    s0, lg, _, _ = _step_start(s, nz, dim)
    h1 = np.minimum(np.maximum(frac, 0.0), 1.0) * dt
    xa, pa = _rk4(s0, lg, nz, dim, t, s0["x"], s0["psi"], h1)
    s1 = _switch(s0, nz, dim, t + h1, xa, pa)
    s1["x"], s1["psi"] = _rk4(s1, _flown(s1), nz, dim, t + h1, xa, s1["psi"], dt - h1)
    s1["t"] = t + dt
    return s1


_BLOCKS = {}


def step_function(dim, columns=BLOCK_COLUMNS):
    """One step of ``columns`` columns, (states, parameters, noise) -> (states, each
    column's step start t, x, v): the whole step of every column, and, only in the columns
    that have one, the events at the start and the split step (short-circuit conditionals,
    column by column: a test over the block's columns around them, measured, made every
    step 1.9 times slower)."""
    L = Layout(dim)
    st = ca.SX.sym("state", L.n_state)
    prm = ca.SX.sym("prm", L.size - L.n_state)
    nz = ca.SX.sym("nz", L.noise)
    frac = ca.SX.sym("frac")
    ev = ca.SX.sym("ev")
    after = ca.SX.sym("after", L.n_state)
    s = L.unpack(ca.vertcat(st, prm))

    def fn(name, ins, outs, when=None):
        """The columns' function (common subexpressions once: the law's exp, the legs);
        with ``when``, evaluated only in the columns where it holds (else the last input)."""
        f = ca.Function(f"disp_{name}_{dim}", ins, ca.cse(list(outs)))
        if when is not None:
            sym = [ca.MX.sym(f"i{i}", *x.shape) for i, x in enumerate(ins)]
            cond = ca.Function(f"disp_{name}_if_{dim}", ins, [when])
            f = ca.Function(f"disp_{name}_col_{dim}", sym, [ca.if_else(
                cond(*sym), f(*sym), sym[-1], True)])
        return f.map(f"disp_{name}_{dim}_{columns}", "serial", columns, [], [])

    fire = fn("fire", [st, prm, nz, after], [L.pack(_fire(s, nz, dim))], when=_due(s))
    s1, event, fr, (t, x, v) = _step(s, nz, dim)
    whole = fn("whole", [st, prm, nz], [L.pack(s1), event, fr, ca.vertcat(t, x, v)])
    split = fn("split", [st, prm, nz, frac, ev, after], [L.pack(_split(s, nz, dim, frac))],
               when=ev)
    S = ca.MX.sym("state", L.n_state, columns)
    P = ca.MX.sym("prm", L.size - L.n_state, columns)
    Z = ca.MX.sym("nz", L.noise, columns)
    S1 = fire(S, P, Z, S)
    S2, EV, FR, OUT = whole(S1, P, Z)
    S3 = split(S1, P, Z, FR, EV, S2)
    return ca.Function(f"disp_step_{dim}", [S, P, Z], [S3, OUT])


def block_function(dim, steps=BLOCK_STEPS, columns=BLOCK_COLUMNS):
    """``steps`` steps of ``columns`` columns in one call, named ``dispersion_{dim}d``:
    (states (n_state, columns), parameters, noise (dim + 1, steps * columns), step by step)
    -> (states after the steps, each step's start (t, x, v) of every column, as
    (1 + 2 dim, steps * columns), step by step)."""
    L = Layout(dim)
    step = step_function(dim, columns)
    S = ca.MX.sym("state", L.n_state, columns)
    P = ca.MX.sym("prm", L.size - L.n_state, columns)
    Z = ca.MX.sym("nz", L.noise, steps * columns)
    outs, s = [], S
    for k in range(steps):
        s, o = step(s, P, Z[:, k * columns:(k + 1) * columns])
        outs.append(o)
    return ca.Function(f"dispersion_{dim}d", [S, P, Z], [s, ca.horzcat(*outs)])


def kernel_functions():
    """The functions of this module the designer compiles: the block of the plane and of
    space."""
    return [block_function(2), block_function(3)]


def _block(dim):
    """The evaluator of the block (compiled, or in the virtual machine) and its columns."""
    if dim not in _BLOCKS:
        ev = kernel(f"dispersion_{dim}d", lambda: block_function(dim, columns=VM_COLUMNS))
        ev.columns = BLOCK_COLUMNS if ev.kind == "compiled" else VM_COLUMNS
        _BLOCKS[dim] = ev
    return _BLOCKS[dim]


# ---------------------------------------------------------------------------------------
# a chunk of runs: the draws (numpy), the columns' carried vectors, the blocks flown

def _columns(plans, errors, runs, rng, dim, wind_mps, comply, dt):
    """The draws, in a fixed order (standard variates scaled: common random numbers), and
    every column's (UAV-major: UAV u's runs side by side) carried vector as (size, M)."""
    U, R = len(plans), runs
    M = U * R
    L = Layout(dim)
    acc = np.zeros((L.size, M))

    def put(name, value):
        acc[L.slices[name]] = value

    def rep(vals):  # per UAV -> per column
        return np.repeat(np.asarray(vals, dtype=float), R, axis=-1)

    e = errors
    u_delay = rng.random((U, R))
    u_speed = rng.random((U, R))
    z_bias = rng.standard_normal((dim, U, R))
    z_los = rng.standard_normal((U, R))
    u_comply = rng.random((U, R))
    wind_dir = rng.random(R) * 2.0 * np.pi

    col = lambda k: np.array([getattr(x, k) for x in e])[:, None]  # noqa: E731
    delay = (u_delay * col("start_delay_s")).reshape(M)
    put("eps", ((2.0 * u_speed - 1.0) * col("speed_error")).reshape(M))
    put("bias", (z_bias * col("position_bias_sigma_m")[None]).reshape(dim, M))
    put("los_bias", (z_los * np.radians(col("los_bias_sigma_deg"))).reshape(M))
    pos_sigma = rep([x.position_sigma_m for x in e])
    los_sigma = np.radians(rep([x.los_sigma_deg for x in e]))
    put("lag", rep([x.lag_s for x in e]))
    noncomp = u_comply < col("noncompliance")
    if comply is not None:  # who complies, given (the non-compliance study)
        noncomp = ~np.asarray(comply, dtype=bool)
    coop = np.repeat(np.array([p.cooperative for p in plans]), R)
    comply_m = ~noncomp.reshape(M) | ~coop  # an intruder flies straight anyway
    if wind_mps > 0.0:
        w = np.zeros((dim, R))
        w[0], w[1] = wind_mps * np.cos(wind_dir), wind_mps * np.sin(wind_dir)
        put("wind", np.tile(w, (1, U)))
    put("n_max", rep([p.max_overload_g for p in plans]))
    put("x", np.repeat(np.stack([p.position for p in plans], 1), R, axis=1))
    put("v_hold", np.repeat(np.stack([p.velocity for p in plans], 1), R, axis=1))
    put("dt", dt)
    legs = []
    for k in (1, 2):
        leg = _leg_arrays(plans, k, R, dim)
        for n, v in leg.items():
            if n in L.slices or f"{n}{k}" in L.slices:
                put(f"{n}{k}", v)
        legs.append(leg)
    has1 = rep([p.law1 is not None for p in plans]) > 0
    has2 = rep([p.law2 is not None for p in plans]) > 0
    fly1, fly2 = has1 & comply_m, has2 & comply_m
    inf = np.full(M, np.inf)
    t23 = np.where(fly2, delay + legs[1]["start"], inf)
    put("t01", np.where(fly1, delay, inf))
    put("t12", np.where(fly1, delay + legs[0]["t_reach"], inf))
    put("t23", t23)
    put("t34", np.where(fly2, t23 + legs[1]["t_reach"], inf))
    put("mode", np.where(fly1, PRESTART, HELD1))
    put("t_law0", delay)
    return L, acc, pos_sigma, los_sigma, comply_m


def _leg_arrays(plans, k, R, dim):
    out = {n: [] for n in (*_LEG_SCALARS, "t_reach", "start", *_LEG_VECTORS)}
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
        res[n] = np.repeat(a, R) if a.ndim == 1 else np.repeat(a.T, R, axis=1)
    return res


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


def _closest(r, u, h):
    """The least |r + u s| over s in [0, h] (rows: the dimension): (that least, its s, |r|,
    |r + u s|)."""
    dim = len(r)
    uu = _dot(u, u, dim)
    ts = np.clip(-_dot(r, u, dim) / np.maximum(uu, 1e-300), 0.0, h)
    rn = r + u * ts
    dist, near = np.sqrt(_dot(r, r, dim)), np.sqrt(_dot(rn, rn, dim))
    return np.minimum(dist, near), ts, dist, near


def fly_runs(plans, errors, runs, rng, *, wind_mps=0.0, update_s=0.01, keep_paths=0,
             path_every_s=0.5, max_step_s=MAX_STEP_S, comply=None):
    """Fly ``runs`` runs of the UAVs ``plans`` (UavPlan each) under ``errors`` (one
    :class:`~designer.inputs.uncertainty.Errors` per UAV), drawing from ``rng``; ``comply``
    ((U, runs) booleans) says who flies its gains instead of drawing non-compliance.

    Returns a :class:`Campaign`."""
    plans = list(plans)
    U, dim, R = len(plans), len(plans[0].position), runs
    lags = [e.lag_s for e in errors if e.lag_s > 0.0]
    longest = min([max_step_s] + [LAG_STEP_FRACTION * lag for lag in lags])
    sub = max(1, int(np.ceil(update_s / longest - 1e-9)))
    dt = update_s / sub
    L, acc, pos_sigma, los_sigma, comply_m = _columns(plans, errors, runs, rng, dim,
                                                      wind_mps, comply, dt)
    M = U * R
    block = _block(dim)
    W, K = block.columns, BLOCK_STEPS
    pairs = [(i, j) for i in range(U) for j in range(i + 1, U)]
    ii = np.array([p[0] for p in pairs], dtype=int)
    jj = np.array([p[1] for p in pairs], dtype=int)
    noisy = bool(np.any(pos_sigma > 0) or np.any(los_sigma > 0))
    sig = np.concatenate([np.repeat(pos_sigma[None], dim, 0), los_sigma[None]])  # (dim+1, M)
    events = acc[[L.slices[n].start for n in ("t01", "t12", "t23", "t34")], :M]
    finite = events[np.isfinite(events)]
    t_max = 1.5 * (float(finite.max()) if finite.size else 0.0) + 10.0
    t23 = acc[L.slices["t23"].start, :M]
    target = None
    if any(p.target is not None for p in plans):
        tg = [p.target if p.target is not None else np.full(dim, np.nan) for p in plans]
        target = np.repeat(np.stack(tg, 1), R, axis=1)[:, None, :]  # (dim, 1, M)
    best = np.full((len(pairs), R), np.inf)
    t_best = np.zeros((len(pairs), R))
    miss = np.full(M, np.inf)
    every = max(1, int(round(path_every_s / dt)))
    kept, kept_t = [], []
    noise = np.zeros((L.noise, K, M))
    held = np.zeros((L.noise, M))
    step = 0
    ns = L.n_state
    row = {n: L.slices[n].start for n in ("t", "mode", "eps", "t01", "t12", "t23", "t34")}
    xs, vs, ws = L.slices["x"], L.slices["v_hold"], L.slices["wind"]
    t = 0.0
    while True:
        if noisy:  # the white noise of every guidance update in the block, held between
            upd = (step + np.arange(K)) % sub == 0
            n_upd = int(upd.sum())
            if n_upd:  # drawn as one array: the same numbers as one draw an update
                draws = rng.standard_normal((n_upd, L.noise, M)) * sig
            # each step takes the last update's draw (the one before the block's first)
            which = np.cumsum(upd) - 1
            for k in range(K):
                if which[k] >= 0:
                    held = draws[which[k]]
                noise[:, k] = held
        ts = np.empty(K)  # the steps' starts, added up as the kernel adds them
        t_end = t
        for k in range(K):
            ts[k] = t_end
            t_end += dt
        # a column flying straight through the whole block (no law, its next event after
        # it) is not stepped: its straight line is exact
        mode = acc[row["mode"]]
        te = np.select([mode == PRESTART, mode == HELD1, mode == LAW2, mode == LAW1],
                       [acc[row["t01"]], acc[row["t23"]], acc[row["t34"]],
                        acc[row["t12"]]], np.inf)
        straight = ((mode == PRESTART) | (mode == HELD1) | (mode == HELD2)) & (te >= t_end)
        outs = np.empty((1 + 2 * dim, K, M))
        act = np.flatnonzero(~straight)
        if act.size:
            n_calls = -(-act.size // W)
            cols = np.concatenate([act, np.full(n_calls * W - act.size, act[0])])
            a_act = acc[:, cols]
            z_act = noise[:, :, cols]
            o_act = np.empty((1 + 2 * dim, K, cols.size))
            for c in range(n_calls):
                cs = slice(c * W, (c + 1) * W)
                a_new, o = block(a_act[:ns, cs], a_act[ns:, cs],
                                 z_act[:, :, cs].reshape(L.noise, K * W))
                a_act[:ns, cs] = a_new
                o_act[:, :, cs] = o.reshape(1 + 2 * dim, K, W)
            acc[:ns, act] = a_act[:ns, :act.size]
            outs[:, :, act] = o_act[:, :, :act.size]
        sl = np.flatnonzero(straight)
        if sl.size:
            v = (1.0 + acc[row["eps"], sl]) * acc[vs, sl] + acc[ws, sl]  # (dim, n)
            x0 = acc[xs, sl]
            outs[0, :, sl] = ts[None, :]
            outs[1:1 + dim, :, sl] = x0[:, None] + v[:, None] * (np.arange(K) * dt)[:, None]
            outs[1 + dim:, :, sl] = v[:, None]
            acc[xs, sl] = x0 + v * (K * dt)
            acc[row["t"], sl] = t_end
        t = t_end
        X = outs[1:1 + dim]  # (dim, K, M)
        V = outs[1 + dim:]
        Xr, Vr = X.reshape(dim, K, U, R), V.reshape(dim, K, U, R)
        cand, sc, dist, near = _closest(Xr[:, :, ii] - Xr[:, :, jj],
                                        Vr[:, :, ii] - Vr[:, :, jj], dt)
        tc = np.where(near < dist, ts[:, None, None] + sc, ts[:, None, None])
        kmin = np.argmin(cand, axis=0)  # the first least step
        cmin = np.take_along_axis(cand, kmin[None], 0)[0]
        better = cmin < best
        best[better] = cmin[better]
        t_best[better] = np.take_along_axis(tc, kmin[None], 0)[0][better]
        if target is not None:
            m = _closest(X - target, V, dt)[0]
            np.fmin(miss, np.fmin.reduce(m, axis=0), out=miss)
        if keep_paths:
            for k in range(K):
                if (step + k) % every == 0:
                    kept.append(Xr[:, k, :, :keep_paths].copy())
                    kept_t.append(ts[k])
        step += K
        mode = acc[row["mode"]]
        done = np.all((mode == HELD2) | ((mode == HELD1) & ~np.isfinite(t23)))
        if done or t > t_max:
            break
    x = acc[L.slices["x"]]
    eps, wind = acc[L.slices["eps"].start], acc[L.slices["wind"]]
    v_end = (1.0 + eps) * acc[L.slices["v_hold"]] + wind
    # straight tails in closed form
    X, Vv = x.reshape(dim, U, R), v_end.reshape(dim, U, R)
    r, u = X[:, ii] - X[:, jj], Vv[:, ii] - Vv[:, jj]
    tail, ts, _, _ = _closest(r, u, np.inf)
    better = tail < best
    best[better] = tail[better]
    t_best[better] = t + ts[better]
    miss_out = np.full((U, R), np.nan)
    if target is not None:
        m = _closest(x - target[:, 0], v_end, np.inf)[0]
        miss_out = np.fmin(miss, m).reshape(U, R)
        has_t = np.array([p.target is not None for p in plans])
        miss_out[~has_t] = np.nan
    if keep_paths:
        kept.append(X[:, :, :keep_paths].copy())
        kept_t.append(t)
    peak = np.stack([acc[L.slices["peak1"].start], acc[L.slices["peak2"].start]])
    peak = peak.reshape(2, U, R)
    return Campaign(min_sep=best, t_min=t_best, peak=peak.max(axis=0), peak1=peak[0],
                    peak2=peak[1], miss=miss_out,
                    range_end=acc[L.slices["range_end"].start].reshape(U, R) > 0.5,
                    comply=comply_m.reshape(U, R),
                    paths=np.array(kept) if keep_paths else None,
                    path_t=np.array(kept_t) if keep_paths else None)
