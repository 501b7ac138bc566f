"""Phase 2's RK4 flight (issue 11, "phase 2 at the speed of phase 1") against independent
computations.

- The designed phase 2 of every example, and laws chosen to end at the terminal radius, at a
  range minimum and past the designed reach (the flight then extended), flown by
  fly_phase2 against a tight DOP853 of CONTRACT.md section 3b written here (scipy's
  solve_ivp at rtol 1e-13, events on the range and on d . v).
- The event located by the compiled secant (rk4.locate_event): where its function
  vanishes, on the RK4 step of that length; the secant finished with more iterations
  when the compiled ones do not suffice.
- The state at the switch (eighth order) against the same DOP853.
- A design's numbers (fly_phase2(track=False)) are the numbers of the flight with a track,
  whatever its samples, bit for bit: one flight, sampled.
"""

import math

import numpy as np
import pytest

from designer.flight import phase2 as P
from designer.flight import rk4
from models.law import G0, OffsetGains, OffsetLaw


def _prm(N, b0, b1, c, w=(0.0, 0.0), *extra):
    """The flat parameters (rk4.PARAMS) of a scaled law of speed 1 aimed at the origin, with
    ``extra`` after them (a path flight's w_n)."""
    law = OffsetLaw(OffsetGains(N, b0, b1, c), 1.0, w, (0.0, 0.0))
    return np.array([*law.params(), *extra])


def _args(p2):
    return ((p2.position_at_switch_m, p2.speed_mps, p2.gains, p2.theta0_rad, p2.target_m,
             p2.switch_time_s),
            dict(path0_m=p2.path_at_switch_m, terminal_fraction=p2.terminal_fraction,
                 t_reach_s=p2.t_reach_s))


def _dop853_phase2(position_m, speed_mps, gains, theta0_rad, target_m, r_T):
    """CONTRACT.md section 3b by DOP853 (rtol 1e-13, atol 1e-13 of the distance), written
    from the contract alone: (arrival time, position there, heading there, peak overload
    (g) on 40 000 samples refined by the parabola of their largest and its neighbours, the
    kind of end)."""
    from scipy.integrate import solve_ivp

    g = gains if isinstance(gains, dict) else gains.as_dict()
    N, b0, b1, c = (float(g[k]) for k in ("N", "b0", "b1", "c"))
    s, tgt = float(speed_mps), np.asarray(target_m, dtype=float)
    L = float(np.hypot(*(tgt - position_m)))

    def rates(t, y):
        chi = N * y[2] + c + b0 * math.exp(-b1 * t)
        v = s * np.array([math.cos(chi), math.sin(chi)])
        d = tgt - y[:2]
        return v, (d[0] * (-v[1]) - d[1] * (-v[0])) / (d @ d), chi

    def rhs(t, y):
        v, th, _ = rates(t, y)
        return [v[0], v[1], th]

    def terminal(t, y):
        return float(np.hypot(*(tgt - y[:2]))) - r_T

    def closest(t, y):
        return float((tgt - y[:2]) @ rates(t, y)[0])

    for ev in (terminal, closest):
        ev.terminal, ev.direction = True, -1.0
    sol = solve_ivp(rhs, (0.0, 4.0 * L / s), np.r_[position_m, theta0_rad], method="DOP853",
                    rtol=1e-13, atol=[1e-13 * L, 1e-13 * L, 1e-13], events=(terminal, closest),
                    dense_output=True)
    assert sol.status == 1
    kind = "terminal" if sol.t_events[0].size else "closest"
    t_end, y_end = float(sol.t[-1]), sol.y[:, -1]
    ts = np.unique(np.r_[np.linspace(0.0, t_end, 40001), sol.t])
    ys = sol.sol(ts)
    n = np.empty(ts.size)
    for k, (t, y) in enumerate(zip(ts, ys.T, strict=True)):
        _, th, _ = rates(t, y)
        n[k] = s * abs(N * th - b0 * b1 * math.exp(-b1 * t)) / G0
    k = int(np.argmax(n))
    peak = float(n[k])
    if 0 < k < n.size - 1:  # the parabola's top through the largest and its neighbours
        a, b, cc = np.polyfit(ts[k - 1:k + 2] - ts[k], n[k - 1:k + 2], 2)
        if a < 0.0:
            peak = max(peak, cc - b * b / (4.0 * a))
    return t_end, y_end[:2], rates(t_end, y_end)[2], peak, kind


#: Laws (N, b0, b1, c) flown from (-1000, 0) m to a target at the origin at 100 m/s (time
#: unit 10 s): three whose |heading rate| peaks inside the flight, one at its start, one
#: aimed beside the target (its range has a minimum above r_T: the "closest" end); each
#: with t_reach 20 s (after the terminal radius) and 9 s (before it: the flight is extended
#: past its nodes by fixed 16-step grids, which the step doubling does not refine:
#: EXTENDED_TOL below).
LAWS = ((2.38, -0.244, 0.3211, 0.349), (3.442, 0.043, 0.4758, -0.106),
        (3.214, 0.198, 0.2331, -0.303), (3.0, 0.4, 0.1, -0.2), (0.0, 0.4, 0.1, 0.5))


#: How well a phase 2 extended past its designed reach is flown (fractions of the distance
#: and time units): the extension's fixed 16-step grids are not refined by the step
#: doubling (a known limit, measured: the position to 7.9e-6, the arrival to 3.1e-8, the
#: peak to 6e-9); the designs' phase 2 are not extended (their t_reach is the designed
#: arrival).
EXTENDED_TOL = 2e-5


def _cases(designed, laws=True):
    """(fly_phase2's arguments, keywords, the distance L at the switch, the tolerance in
    units of L and L/s): the design's phase 2 and, with ``laws``, those of :data:`LAWS`."""
    for u in designed.uavs:
        p2 = u.phase2
        args, kw = _args(p2)
        yield (args, kw, float(np.hypot(*(np.asarray(p2.target_m) - p2.position_at_switch_m))),
               1e-9)
    for g in LAWS if laws else ():
        gains = dict(zip(("N", "b0", "b1", "c"), g, strict=True))
        for t_reach, tol in ((20.0, 1e-9), (9.0, EXTENDED_TOL)):
            yield ((np.array([-1000.0, 0.0]), 100.0, gains, 0.0, np.zeros(2), 0.0),
                   dict(terminal_fraction=0.01, t_reach_s=t_reach), 1000.0, tol)


def test_phase2_is_a_tight_dop853(designed):
    """fly_phase2's RK4 (its steps refined until two flights agree to 1e-11 of the distance
    and time units) against the DOP853 of the contract (1e-13): the kind of end, the
    arrival time to 1e-9 of the time unit L/s, the position to 1e-9 of L, the heading there
    to 4e-7 rad (N <= 4 times the bearing's error, the position's over r_T = L/100), the peak
    overload to 1e-7 of itself (the DOP853's peak is sampled 40 000 times and refined by a
    parabola, the RK4's on its nodes and substeps); a flight extended past its reach to
    :data:`EXTENDED_TOL`."""
    kinds = set()
    laws = designed.name == "paper-table1"  # the example-free laws once, not per example
    for args, kw, L, tol in _cases(designed, laws):
        fl = P.fly_phase2(*args, **kw, samples_per_s=0.0)
        r_T = kw["terminal_fraction"] * L
        t_end, y_end, chi, peak, kind = _dop853_phase2(*args[:5], r_T)
        kinds.add(kind)
        T_u = L / args[1]
        assert fl.message.startswith("law flown" if kind == "terminal" else "closest"), kind
        assert abs(fl.arrival_time_s - args[5] - t_end) <= tol * T_u
        last = fl.track.phase == 2
        np.testing.assert_allclose(fl.track.position_m[:, last][:, -1], y_end, rtol=0,
                                   atol=tol * L)
        d = fl.track.psi_rad[last][-1] - chi
        assert abs(math.atan2(math.sin(d), math.cos(d))) <= 400 * tol
        assert fl.peak_overload_g == pytest.approx(peak, rel=1e-7)
    if laws:  # both kinds of end met
        assert kinds == {"terminal", "closest"}


def _event_cases(designed):
    """Steps with an event: each designed leg's last (the terminal radius, on 256 steps);
    a crossing of a radius in the middle of a long step; a range minimum (a law aimed
    beside the target: N = 0, c = 0.5), each (t0, t1, state at t0, prm, r_T, terminal)."""
    out = []
    for u in designed.uavs:
        p2 = u.phase2
        L = float(np.hypot(*(np.asarray(p2.target_m) - p2.position_at_switch_m)))
        T_u = L / p2.speed_mps
        g = p2.gains
        prm = _prm(g.N, g.b0, g.b1 * T_u, g.c)
        y0 = np.r_[(np.asarray(p2.position_at_switch_m) - p2.target_m) / L, p2.theta0_rad]
        r_T = p2.terminal_fraction
        ts = rk4.cosine_grid(0.0, p2.t_reach_s / T_u, 256)
        st = rk4.fly_law(prm, y0, ts)
        j = int(np.flatnonzero(np.hypot(st[0], st[1])[1:] <= r_T)[0]) + 1
        out.append((ts[j - 1], ts[j], st[:, j - 1], prm, r_T, True))
    y0 = np.array([-1.0, 0.05, 0.05])
    for prm, terminal in ((_prm(3.0, 0.4, 1.0, 0.3), True),
                          (_prm(0.0, 0.4, 1.0, 0.5), False)):
        ts = rk4.cosine_grid(0.0, 2.0, 64)
        st = rk4.fly_law(prm, y0, ts)
        vx, vy, _ = rk4.law_rates(ts, st[0], st[1], st[2], prm)
        r = np.hypot(st[0], st[1])
        if terminal:
            out.append((ts[30], ts[31], st[:, 30], prm, 0.5 * (r[30] + r[31]), True))
        else:
            j = int(np.flatnonzero(-(st[0] * vx + st[1] * vy) < 0.0)[0])
            out.append((ts[j - 1], ts[j], st[:, j - 1], prm, 0.0, False))
    return out


def test_event_is_where_its_function_vanishes(designed):
    """The compiled secant's h* is where the event's function of the RK4 step of that
    length vanishes: the range less r_T to 4e-15 (a few roundings of O(1) numbers), or
    d . v to 1e-14 of |d| |v|; the state there is that step's (rk4.one_step) to 1e-15, its
    rates the law's there, its inner rates those of the step's cubic Hermite interpolant
    (rk4.with_substeps), to 1e-13 (theta_dot divides by r^2 ~ 1e-4 near r_T)."""
    for t0, t1, y, prm, rT, terminal in _event_cases(designed):
        done, h, y_end, end, inside = rk4.locate_event(t0, t1, y, prm, rT, terminal)
        assert done and 0.0 < h <= t1 - t0
        np.testing.assert_allclose(y_end, rk4.one_step(t0, h, y, prm), rtol=0, atol=1e-15)
        v = np.array(rk4.law_rates(t0 + h, *y_end, prm))
        if terminal:
            assert abs(math.hypot(y_end[0], y_end[1]) - rT) <= 4e-15
        else:
            assert abs(y_end[:2] @ v[:2]) <= 1e-14 * np.hypot(*y_end[:2]) * np.hypot(*v[:2])
        np.testing.assert_allclose(end, v, rtol=0, atol=1e-13)
        k0 = np.array(rk4.law_rates(t0, *y, prm))
        tn = np.array([t0, t0 + h])
        t_all, s_all = rk4.with_substeps(tn, np.c_[y, y_end], np.c_[k0, end], rk4.SUBSTEPS)
        ref = np.array(rk4.law_rates(t_all[1:-1], *s_all[:, 1:-1], prm))
        np.testing.assert_allclose(inside, ref, rtol=0, atol=1e-13)


def test_event_not_done_in_its_iterations_is_finished_by_more(monkeypatch):
    """With one iteration the compiled secant of a crossing in the middle of a long step is
    not done; with phase2.SECANT_MOST it ends where the default does, bit for bit (the
    iterations after the bracket closed leave every number). A phase 2 whose compiled
    secant never suffices is finished so: the same flight (to 1e-15 of its time unit)."""
    prm = _prm(3.0, 0.4, 1.0, -0.2)
    y0 = np.array([-1.0, 0.05, 0.05])
    ts = rk4.cosine_grid(0.0, 1.0, 8)
    st = rk4.fly_law(prm, y0, ts)
    r = np.hypot(st[0], st[1])
    rT = 0.5 * (r[4] + r[5])
    done, *_ = rk4.locate_event(ts[4], ts[5], st[:, 4], prm, rT, True, iterations=1)
    assert not done
    full = rk4.locate_event(ts[4], ts[5], st[:, 4], prm, rT, True)
    more = rk4.locate_event(ts[4], ts[5], st[:, 4], prm, rT, True, iterations=P.SECANT_MOST)
    assert full[0] and more[0] and full[1] == more[1]
    np.testing.assert_array_equal(full[2], more[2])
    args = (np.array([-1000.0, 50.0]), 100.0, dict(N=3.0, b0=0.4, b1=0.1, c=-0.2), 0.05,
            np.zeros(2), 0.0)
    a = P.fly_phase2(*args, t_reach_s=9.7, track=False)
    real, calls = rk4.locate_event, []

    def none_done(*a_, iterations=rk4.EVENT_ITERATIONS, **kw):
        calls.append(iterations)
        return real(*a_, iterations=0 if iterations == rk4.EVENT_ITERATIONS else iterations,
                    **kw)

    monkeypatch.setattr(rk4, "locate_event", none_done)
    b = P.fly_phase2(*args, t_reach_s=9.7, samples_per_s=0.0)
    assert P.SECANT_MOST in calls
    assert abs(a.arrival_time_s - b.arrival_time_s) <= 1e-15 * 10.0
    assert a.miss_at_target_m == pytest.approx(b.miss_at_target_m, rel=1e-12)


def test_design_numbers_are_the_tracked_flights(designed):
    """What a design records (no track) is what the flight with a track gives, at its
    nodes and at 20 samples a second, bit for bit; the path is the track's last."""
    for u in designed.uavs:
        p2 = u.phase2
        args, kw = _args(p2)
        bare = P.fly_phase2(*args, **kw, track=False)
        assert bare.track is None
        for samples in (0.0, 20.0):
            fl = P.fly_phase2(*args, **kw, samples_per_s=samples)
            for k in ("arrival_time_s", "closest_time_s", "miss_at_target_m",
                      "terminal_radius_m", "message", "path_length_m"):
                assert getattr(fl, k) == getattr(bare, k), k
            assert fl.path_length_m == fl.track.path_m[-1]
            assert fl.peak_overload_g >= bare.peak_overload_g
            assert fl.peak_overload_g == pytest.approx(bare.peak_overload_g, rel=1e-12)
        assert bare.peak_overload_g == p2.peak_overload_g
        assert bare.miss_at_target_m == p2.miss_at_target_m


def test_a_design_flown_by_dop853_records_the_numbers_of_no_samples(designed):
    """Where the RK4 leg cannot be used (here: asked for the precise flight), a design's
    numbers (no track) are those of a track without samples (the solver's nodes and 8 more,
    as a design recorded before tracks could be left out), not of 20 samples a second."""
    for u in designed.uavs:
        args, kw = _args(u.phase2)
        bare = P.fly_phase2(*args, **kw, method="precise", track=False)
        none = P.fly_phase2(*args, **kw, method="precise", samples_per_s=0.0)
        dense = P.fly_phase2(*args, **kw, method="precise", samples_per_s=200.0)
        assert bare.track is None
        for k in ("arrival_time_s", "closest_time_s", "miss_at_target_m", "peak_overload_g",
                  "path_length_m"):
            assert getattr(bare, k) == getattr(none, k), k
        assert dense.peak_overload_g >= bare.peak_overload_g


def _dop853_phase1(fl, t_law):
    """CONTRACT.md section 3 by DOP853 (rtol 1e-13) to t_law <= t_reach: (position, velocity
    and path length at t_law, the aim distance)."""
    from scipy.integrate import solve_ivp

    N, b0, b1, c = (fl.gains.as_dict()[k] for k in ("N", "b0", "b1", "c"))
    a, w, V = (np.asarray(fl.aim_point_m), np.asarray(fl.frame_velocity_mps),
               fl.relative_speed_mps)
    L = float(np.hypot(*(a - fl.position_m)))

    def vel(t, y):
        psi = N * y[2] + c + b0 * math.exp(-b1 * t)
        return w + V * np.array([math.cos(psi), math.sin(psi)])

    def rhs(t, y):
        v = vel(t, y)
        d, dd = a + w * t - y[:2], w - v
        return [v[0], v[1], (d[0] * dd[1] - d[1] * dd[0]) / (d @ d), math.hypot(*v)]

    sol = solve_ivp(rhs, (0.0, t_law), np.r_[fl.position_m, fl.theta0_rad, 0.0],
                    method="DOP853", rtol=1e-13, atol=[1e-13 * L] * 2 + [1e-13, 1e-13 * L])
    y = sol.y[:, -1]
    return y[:2], vel(t_law, y), y[3], L


def test_state_at_switch_is_a_tight_dop853(designed):
    """The eighth-order flight to the switch (tracks.state_at, accurate to 1e-11 of the aim
    distance) against DOP853 of the contract's law (section 3, rtol 1e-13): positions and
    paths to 1e-10 of the aim distance, velocities to 1e-10 of the speed (the velocity is V
    times the bearing's error)."""
    from designer.flight.tracks import state_at
    from designer.gains.phase2 import switch_time

    for u in designed.uavs:
        fl, t_sw = u.flown(), switch_time(u, designed)
        p, v, path = state_at(fl, t_sw)
        t_law = min(t_sw, fl.t_reach_s)
        po, vo, patho, L = _dop853_phase1(fl, t_law)
        held = t_sw - t_law
        assert np.max(np.abs(p - (po + vo * held))) <= 1e-10 * L
        assert abs(path - (patho + math.hypot(*vo) * held)) <= 1e-10 * L
        assert np.max(np.abs(v - vo)) <= 1e-10 * np.hypot(*vo)


def test_eighth_order_tableau_and_its_order():
    """Each row of the matrix sums to its node and the weights to 1 (to 1e-14: entries up to
    43 in size, rounded to doubles; measured 1.2e-15); a flight's
    error falls with the steps as steps**-8 (from 8 to 16 steps at least 128 times, 256 in
    theory, where RK4's falls 16 times; measured 495), against a 4096-step RK4 (2e-15 from
    8192 steps)."""
    for c, row in zip(rk4.DP8_C, rk4.DP8_A, strict=True):
        assert abs(sum(a for _, a in row) - c) <= 1e-14
    assert abs(sum(a for _, a in rk4.DP8_B) - 1.0) <= 1e-14
    prm = _prm(3.0, 0.4, 1.0, -0.2, (0.1, -0.05))
    y0 = np.array([-1.0, 0.05, 0.05, 0.0])
    ref = rk4.fly_law(prm, y0, rk4.cosine_grid(0.0, 0.9, 4096))[:, -1]
    err = {n: np.max(np.abs(rk4.fly_rk8(prm, y0, rk4.cosine_grid(0.0, 0.9, n))[:, -1] - ref))
           for n in (8, 16)}
    assert err[8] / err[16] >= 128.0, err
    assert err[16] <= 1e-11


def test_rk8_flight_in_chunks_is_one_flight():
    """A flight of n steps not a power of 2 runs as the chunks of n's binary digits; the
    same numbers, bit for bit, as the one n-step mapaccum in the virtual machine."""
    from designer.calls import Evaluator

    prm = _prm(3.0, 0.4, 1.0, -0.2, (0.1, -0.05), 0.0)
    y0 = np.array([-1.0, 0.05, 0.05, 0.0])
    ts = rk4.cosine_grid(0.0, 0.9, 24)
    out = rk4.fly_rk8(prm, y0, ts)
    th = np.vstack([ts[:-1], np.diff(ts)])
    one = Evaluator(rk4.rk8_chunk_function(24, path=True))(np.concatenate([y0, prm]), th)[0]
    assert np.array_equal(out[:, 1:], one[:4])


def test_switch_pair_in_one_call_is_two_flights(designed):
    """rk4.fly_switch (the first two flights to the switch, their grids built inside, and
    the rates at the second's end) against two rk4.fly_rk8 flights on rk4.cosine_grid and
    numpy's law_rates: the same ends bit for bit, the rates to 1e-15 (measured: the same
    bits)."""
    from designer.gains.phase2 import switch_time

    for u in designed.uavs:
        fl = u.flown()
        p0 = np.asarray(fl.position_m, dtype=float)
        L = float(np.hypot(*(np.asarray(fl.aim_point_m, dtype=float) - p0)))
        T_u = L / fl.relative_speed_mps
        su = fl.scaled(p0, np.zeros(2), L, T_u)
        prm = su.law_params()
        t_law = min(switch_time(u, designed), fl.t_reach_s) / T_u
        y0 = np.array([su.position_m[0], su.position_m[1], su.theta0_rad, 0.0])
        out = rk4.fly_switch(prm, y0, t_law)
        for i, n in enumerate(rk4.SWITCH_PAIR):
            end = rk4.fly_rk8(prm, y0, rk4.cosine_grid(0.0, t_law, n))[:, -1]
            np.testing.assert_array_equal(out[4 * i:4 * i + 4], end)
        np.testing.assert_allclose(out[8:11], rk4.law_rates(t_law, *out[4:7], prm), rtol=0,
                                   atol=1e-15)


def _exact_top(t, y):
    """The top of the parabola through three samples, in exact rational arithmetic, when it
    opens downwards and its vertex lies within [t0, t2] (and above y1); else y1."""
    from fractions import Fraction

    t = [Fraction(x) for x in t]
    y = [Fraction(x) for x in y]
    s = [x - t[1] for x in t]
    a = ((y[0] - y[1]) / s[0] - (y[2] - y[1]) / s[2]) / (s[0] - s[2])  # y = a s^2 + b s + y1
    b = (y[0] - y[1]) / s[0] - a * s[0]
    if a < 0 and s[0] <= -b / (2 * a) <= s[2]:
        sv = -b / (2 * a)
        return max(y[1], y[1] + a * sv * sv + b * sv)
    return y[1]


def test_the_peak_refinement_is_the_top_of_the_parabola():
    """rk4.peak_of_three (every scan's refinement of its best sample and neighbours: numpy's
    and, on CasADi symbols, the passes' and legs') against the parabola's top in exact
    arithmetic, to 1e-11 of it (measured: 2.6e-13 at most), on 5 000 triples whose middle
    sample is the largest; rk4.peak of the three is the same number, and the same lines
    evaluated by CasADi give it to 1e-15 (x**2 is pow in Python, x*x in CasADi)."""
    import casadi as ca

    sym = ca.SX.sym("x", 6)
    in_casadi = ca.Function("peak", [sym], [rk4.peak_of_three(*(sym[i] for i in range(6)))])
    rng = np.random.default_rng(5)
    refined = 0
    for _ in range(5000):
        t = np.sort(rng.uniform(0.0, 1.0, 3)) * 10.0 ** rng.integers(-3, 2)
        y = rng.uniform(0.0, 1.0, 3)
        y[1] = y.max() + rng.uniform(0.0, 1e-3)
        ref = float(_exact_top(t.tolist(), y.tolist()))
        got = rk4.peak_of_three(*t.tolist(), *y.tolist())
        assert got == pytest.approx(ref, rel=1e-11, abs=0.0)
        assert rk4.peak(t, y) == got
        assert float(in_casadi(np.r_[t, y])) == pytest.approx(got, rel=1e-15, abs=0.0)
        refined += ref > y[1]
    assert refined > 2500  # the parabola raised most of them: the refinement was tested
