"""The fast paths of phase 2 (issue 11, "phase 2 at the speed of phase 1") against the
computation they replace.

- The leg's event, located by the compiled secant (rk4.event_function), against the same
  secant run in Python on rk4.one_step (what designer.flight.phase2 did), and its fall-back
  when the compiled iterations do not suffice.
- The whole RK4 leg (rates and inner rates from the flight itself, rk4.fly_track; the event
  compiled) against the leg as it was computed before: rk4.fly_law, then numpy's law_rates
  on the nodes, rk4.with_substeps and law_rates inside the steps, the secant in Python.
- A design's numbers (fly_phase2(track=False)) are the numbers of the flight with a track,
  whatever its samples, bit for bit.
"""


import numpy as np
import pytest

from designer.flight import phase2 as P
from designer.flight import rk4
from designer.flight.validate import _peak, peak_of_three
from models.law import G0, heading_rate


def _args(p2):
    return ((p2.position_at_switch_m, p2.speed_mps, p2.gains, p2.theta0_rad, p2.target_m,
             p2.switch_time_s),
            dict(path0_m=p2.path_at_switch_m, terminal_fraction=p2.terminal_fraction,
                 t_reach_s=p2.t_reach_s))


def _scaled(p2):
    """The scaled leg of a designed phase 2, as _fly_rk4 sets it up: (prm, y0, r_T, T,
    t_max, L, T_u, law)."""
    (pos, s, gains, theta0, target, _), kw = _args(p2)
    law = P._HeadingLaw(gains, s, target, kw["terminal_fraction"] * float(
        np.hypot(*(np.asarray(target) - pos))))
    L = float(np.hypot(*(law.target - pos)))
    T_u = L / law.s
    prm = np.array([law.N, law.b0, law.b1 * T_u, law.c, 1.0, 0.0, 0.0, 0.0, 0.0])
    y0 = np.array([(pos[0] - law.target[0]) / L, (pos[1] - law.target[1]) / L, theta0])
    t_max = P.TIME_FACTOR * max(L, 1.0) / law.s / T_u
    return prm, y0, law.r_T / L, min(kw["t_reach_s"] / T_u, t_max), t_max, L, T_u, law


def _old_leg(prm, y0, r_T, T, n, t_max):
    """The leg as computed before the fast paths (numpy rates, Python secant): (t_end,
    y_end, end rates, kind, the peak's times and theta_dot on the nodes and inside the
    steps)."""
    grids = [rk4.cosine_grid(0.0, T, n)]
    parts = [rk4.fly_law(prm, y0, grids[0])]
    for _ in range(64):
        ts, st = np.concatenate(grids), np.concatenate(parts, axis=1)
        r = np.hypot(st[0], st[1])
        vx, vy, th = rk4.law_rates(ts, st[0], st[1], st[2], prm)
        closing = -(st[0] * vx + st[1] * vy)
        hit = np.flatnonzero((r[1:] <= r_T) | (closing[1:] < 0.0))
        if hit.size:
            j = int(hit[0]) + 1
            kind = "terminal" if r[j] <= r_T else "closest"
            break
        t_a = ts[-1]
        t_b = min(t_a + max(2.0 * (r[-1] - r_T), 1e-3), t_max)
        grids.append(rk4.cosine_grid(t_a, t_b, 16)[1:])
        parts.append(rk4.fly_law(prm, st[:, -1], np.concatenate([[t_a], grids[-1]]))[:, 1:])
    else:
        raise AssertionError("no end")
    t0 = ts[j - 1]
    h, y_end = P._secant(prm, t0, ts[j], st[:, j - 1], r_T, kind)
    t_end = t0 + h
    end = np.array(rk4.law_rates(t_end, *y_end, prm))
    tn = np.r_[ts[:j], t_end]
    sn = np.concatenate([st[:, :j], y_end[:, None]], axis=1)
    rates = np.concatenate([np.vstack([vx[:j], vy[:j], th[:j]]), end[:, None]], axis=1)
    t_pk, y_pk = rk4.with_substeps(tn, sn, rates, rk4.SUBSTEPS)
    _, _, th_pk = rk4.law_rates(t_pk, y_pk[0], y_pk[1], y_pk[2], prm)
    return t_end, y_end, end, kind, t_pk, th_pk


@pytest.mark.parametrize("n", [64, 256])
def test_leg_with_its_own_rates_is_the_old_leg(designed, n):
    """Rates from the flight (C) instead of numpy's afterwards, the event by the compiled
    secant: the end to 1e-14 (scaled: fractions of the distance at the switch; the flights'
    accuracy is 1e-11; measured: the same bits), the overloads on the nodes and inside the
    steps to 1e-11 of the largest (measured 1.1e-12: numpy's sine and cosine and C's differ
    in their last bits, and theta_dot near the terminal radius divides by r^2 ~ 1e-4), the
    peak to 1e-12 of itself (measured: the same bits)."""
    for u in designed.uavs:
        prm, y0, r_T, T, t_max, *_ = _scaled(u.phase2)
        leg = P._Rk4Leg(prm, y0, r_T, T, n, t_max, inner=True)
        t_end, y_end, end, kind, t_pk, th_pk = _old_leg(prm, y0, r_T, T, n, t_max)
        assert leg.kind == kind
        assert abs(leg.t_end - t_end) <= 1e-14
        np.testing.assert_allclose(leg.y_end, y_end, rtol=0, atol=1e-14)
        np.testing.assert_allclose(leg.rates[:, -1], end, rtol=0, atol=1e-13)
        np.testing.assert_allclose(leg.t_pk, t_pk, rtol=0, atol=1e-14)
        N, b0, b1 = prm[:3]
        new = np.abs(heading_rate(leg.r_pk[2], leg.t_pk, N, b0, b1))
        old = np.abs(heading_rate(th_pk, t_pk, N, b0, b1))
        assert np.max(np.abs(new - old)) <= 1e-11 * np.max(old)
        assert _peak(leg.t_pk, new) == pytest.approx(_peak(t_pk, old), rel=1e-12)


def _event_cases(designed):
    """Steps with an event: each designed leg's last (the terminal radius, on 256 steps);
    a crossing of a radius in the middle of a long step; a range minimum (a law aimed
    beside the target: N = 0, c = 0.5), each (t0, t1, state at t0, prm, r_T, terminal)."""
    out = []
    for u in designed.uavs:
        prm, y0, r_T, T, *_ = _scaled(u.phase2)
        ts = rk4.cosine_grid(0.0, T, 256)
        st = rk4.fly_law(prm, y0, ts)
        j = int(np.flatnonzero(np.hypot(st[0], st[1])[1:] <= r_T)[0]) + 1
        out.append((ts[j - 1], ts[j], st[:, j - 1], prm, r_T, True))
    y0 = np.array([-1.0, 0.05, 0.05])
    for prm, terminal in ((np.array([3.0, 0.4, 1.0, 0.3, 1.0, 0.0, 0.0, 0.0, 0.0]), True),
                          (np.array([0.0, 0.4, 1.0, 0.5, 1.0, 0.0, 0.0, 0.0, 0.0]), False)):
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


def test_compiled_event_is_the_python_secant(designed):
    """The compiled secant against the same secant in Python on one RK4 step (h* to 1e-15
    of the step's time, the state at it to 1e-15: the same iterations; sqrt(x^2 + y^2) for
    the range instead of hypot could move the last bits; measured: the same bits), for both
    kinds of event; its end rates and inner rates are numpy's to 1e-13 (measured: the same
    bits and 8.7e-15)."""
    for t0, t1, y, prm, rT, terminal in _event_cases(designed):
        done, h, y_end, end, inside = rk4.locate_event(t0, t1, y, prm, rT, terminal)
        hp, yp = P._secant(prm, t0, t1, y, rT, "terminal" if terminal else "closest")
        assert done
        assert 0.0 < h <= t1 - t0
        assert abs(h - hp) <= 1e-15 * max(t1, 1.0)
        np.testing.assert_allclose(y_end, yp, rtol=0, atol=1e-15)
        np.testing.assert_allclose(end, rk4.law_rates(t0 + h, *y_end, prm), rtol=0,
                                   atol=1e-13)
        ref = P._inside(prm, t0, t0 + h, y, np.array(rk4.law_rates(t0, *y, prm)), y_end, end)
        np.testing.assert_allclose(inside, ref, rtol=0, atol=1e-13)


def test_event_not_done_in_its_iterations_is_finished_in_python(monkeypatch):
    """With one iteration the compiled secant of a crossing in the middle of a long step is
    not done; the leg then finishes it in Python: the same end (to 1e-15)."""
    prm = np.array([3.0, 0.4, 1.0, -0.2, 1.0, 0.0, 0.0, 0.0, 0.0])
    y0 = np.array([-1.0, 0.05, 0.05])
    ts = rk4.cosine_grid(0.0, 1.0, 8)
    st = rk4.fly_law(prm, y0, ts)
    r = np.hypot(st[0], st[1])
    rT = 0.5 * (r[4] + r[5])
    done, *_ = rk4.locate_event(ts[4], ts[5], st[:, 4], prm, rT, True, iterations=1)
    assert not done
    full = rk4.locate_event(ts[4], ts[5], st[:, 4], prm, rT, True)
    assert full[0]
    hp, yp = P._secant(prm, ts[4], ts[5], st[:, 4], rT, "terminal")
    assert abs(full[1] - hp) <= 1e-15
    np.testing.assert_allclose(full[2], yp, rtol=0, atol=1e-15)
    # a leg whose compiled secant never suffices: the Python secant ends it
    a = P._Rk4Leg(prm, y0, 0.02, 0.97, 64, 4.0, inner=True)
    real, calls = rk4.locate_event, []

    def none_done(*args, **kw):  # no compiled iteration: never done
        calls.append(1)
        return real(*args, iterations=0)

    monkeypatch.setattr(rk4, "locate_event", none_done)
    b = P._Rk4Leg(prm, y0, 0.02, 0.97, 64, 4.0, inner=True)
    assert calls and a.kind is not None
    assert a.kind == b.kind and abs(a.t_end - b.t_end) <= 1e-15
    np.testing.assert_allclose(a.y_end, b.y_end, rtol=0, atol=1e-15)
    np.testing.assert_allclose(a.r_pk, b.r_pk, rtol=0, atol=1e-13)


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


def test_a_design_flown_by_dop853_records_the_numbers_of_no_samples(designed, monkeypatch):
    """Where the RK4 leg cannot be used (here: asked for the precise flight), a design's
    numbers (no track) are those of a track without samples (the solver's nodes and 8 more,
    as a design recorded before tracks could be left out), not of 20 samples a second."""
    asked = []
    real = P._sampled

    def sampled(law, legs, samples_per_s):
        asked.append(samples_per_s)
        return real(law, legs, samples_per_s)

    monkeypatch.setattr(P, "_sampled", sampled)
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
        assert asked[-3:] == [0.0, 0.0, 200.0]


def test_peak_of_the_whole_flight_is_the_old_computation(designed):
    """The peak of fly_phase2 (the flight's own rates) against the old one (numpy's rates on
    the kept flight's nodes and inside its steps), to 1e-12 of itself."""
    for u in designed.uavs:
        p2 = u.phase2
        args, kw = _args(p2)
        fl = P.fly_phase2(*args, **kw, track=False)
        prm, y0, r_T, T, t_max, L, T_u, law = _scaled(p2)
        n, prev, q = P.RK4_FIRST, None, 4
        while True:
            cur = _old_leg(prm, y0, r_T, T, n, t_max)
            if prev is not None:
                dchi = np.angle(np.exp(1j * (np.arctan2(cur[2][1], cur[2][0])
                                             - np.arctan2(prev[2][1], prev[2][0]))))
                gap = max(abs(cur[0] - prev[0]), *np.abs(cur[1][:2] - prev[1][:2]),
                          r_T * abs(dchi))
                err = rk4.richardson(gap, q)
                if err <= P.RK4_ACCURACY:
                    break
                q = rk4.steps_factor(err, P.RK4_ACCURACY)
            prev, n = cur, q * n
        t_end, y_end, end, kind, t_pk, th_pk = cur
        old = law.s / T_u / G0 * _peak(t_pk, np.abs(heading_rate(th_pk, t_pk, *prm[:3])))
        assert fl.peak_overload_g == pytest.approx(old, rel=1e-12)
        assert fl.arrival_time_s == pytest.approx(t_end * T_u + p2.switch_time_s, rel=0,
                                                  abs=1e-12 * T_u)


# --------------------------------------------------------------- the state at the switch
def _old_state_at(u, t_s):
    """The state at the switch as it was computed before: RK4 (rk4.fly_law), 64 then 256
    steps and more until two flights agree to 1e-11 (the same scaling and hold)."""
    p0 = np.asarray(u.position_m, dtype=float)
    L = float(np.hypot(*(np.asarray(u.aim_point_m, dtype=float) - p0)))
    T_u = L / u.relative_speed_mps
    su = u.scaled(p0, np.zeros(2), L, T_u)
    prm = su.law_params()
    t_law = min(t_s, u.t_reach_s) / T_u
    y0 = np.array([su.position_m[0], su.position_m[1], su.theta0_rad, 0.0])
    n, q, prev = 64, 4, None
    while True:
        end = rk4.fly_law(prm, y0, rk4.cosine_grid(0.0, t_law, n))[:, -1]
        if prev is not None:
            err = rk4.richardson(float(np.max(np.abs(end - prev))), q)
            if err <= 1e-11:
                break
            q = rk4.steps_factor(err, 1e-11)
        prev, n = end, q * n
    vx, vy, _ = rk4.law_rates(t_law, end[0], end[1], end[2], prm)
    v = np.array([vx, vy]) * (L / T_u)
    held = t_s - t_law * T_u
    return p0 + end[:2] * L + v * held, v, float(end[3] * L + np.hypot(*v) * held), L


def test_state_at_switch_is_the_old_rk4s(designed):
    """The eighth-order flight to the switch against the RK4 one it replaced (each accurate
    to 1e-11 of the aim distance): positions and paths to 1e-10 of it, velocities to 1e-10
    of the speed (measured: 2.1e-12, 1.5e-12 and 2.8e-11, the old RK4's own error; the
    velocity is V times the bearing's error)."""
    from designer.flight.tracks import state_at
    from designer.gains.phase2 import switch_time

    for u in designed.uavs:
        fl, t_sw = u.flown(), switch_time(u, designed)
        p, v, path = state_at(fl, t_sw)
        po, vo, patho, L = _old_state_at(fl, t_sw)
        assert np.max(np.abs(p - po)) <= 1e-10 * L
        assert abs(path - patho) <= 1e-10 * L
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
    prm = np.array([3.0, 0.4, 1.0, -0.2, 1.0, 0.1, -0.05, 0.0, 0.0])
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

    prm = np.array([3.0, 0.4, 1.0, -0.2, 1.0, 0.1, -0.05, 0.0, 0.0, 0.0])
    y0 = np.array([-1.0, 0.05, 0.05, 0.0])
    ts = rk4.cosine_grid(0.0, 0.9, 24)
    out = rk4.fly_rk8(prm, y0, ts)
    th = np.vstack([ts[:-1], np.diff(ts)])
    one = Evaluator(rk4.rk8_chunk_function(24, path=True))(np.concatenate([y0, prm]), th)[0]
    assert np.array_equal(out[:, 1:], one[:4])


# ------------------------------------------------------------ the leg in one compiled call
#: Laws (N, b0, b1, c; scaled) from (-1, 0) to a target at the origin: three whose |heading
#: rate| peaks inside the flight, one at its start, and one aimed beside the target (its
#: range has a minimum above r_T: the "closest" end).
LAWS = ((2.38, -0.244, 3.211, 0.349), (3.442, 0.043, 4.758, -0.106),
        (3.214, 0.198, 2.331, -0.303), (3.0, 0.4, 1.0, -0.2), (0.0, 0.4, 1.0, 0.5))


def _fused_cases(designed):
    for u in designed.uavs:
        prm, y0, r_T, T, t_max, *_ = _scaled(u.phase2)
        for n in (64, 256):
            yield prm, y0, r_T, T, n, t_max
    for law in LAWS:
        prm = np.array([*law, 1.0, 0.0, 0.0, 0.0, 0.0])
        for T in (1.0, 2.0):  # the event near the last node, and half way (a long step)
            yield prm, np.array([-1.0, 0.0, 0.0]), 0.01, T, 256, 4.0


def test_fused_leg_is_the_leg_in_numpy(designed):
    """The leg in one call (rk4.fly_leg: flight, first event, secant, peak scan) against
    _Rk4Leg (the flight's own rates assembled in numpy, itself checked against the old
    computation above): the same end and kind (to 1e-15, scaled), the same peak with its
    refinement (to 1e-14 of itself; measured: the same bits in every case). Not ok only
    for a leg that ends past its nodes (then _Rk4Leg extends it)."""
    kinds, inside = set(), 0
    for prm, y0, r_T, T, n, t_max in _fused_cases(designed):
        a = P._Rk4Leg(prm, y0, r_T, T, n, t_max, inner=True)
        b = P._FusedLeg(prm, y0, r_T, T, n, peak=True)
        if not b.ok:  # only when the nodes end before the event (the free-gain example's 64)
            assert a.t_end > T
            continue
        assert a.kind == b.kind
        kinds.add(b.kind)
        assert abs(a.t_end - b.t_end) <= 1e-15
        np.testing.assert_allclose(b.y_end, a.y_end, rtol=0, atol=1e-15)
        np.testing.assert_allclose(b.end_rates, a.end_rates, rtol=0, atol=1e-13)
        assert b.chi_end == pytest.approx(a.chi_end, rel=0, abs=1e-15)
        assert b.peak_rate() == pytest.approx(a.peak_rate(), rel=1e-14)
        scan = dict(zip(rk4.LEG_PEAK_OUT, b._scan, strict=True))
        inside += scan["has_prev"] == 1.0 and scan["has_next"] == 1.0
        c = P._FusedLeg(prm, y0, r_T, T, n)  # without the peak: the same end
        assert c.ok and (c.kind, c.t_end) == (b.kind, b.t_end)
        np.testing.assert_array_equal(c.y_end, b.y_end)
    assert kinds == {"terminal", "closest"} and inside >= 6


def test_fused_leg_without_an_event_on_its_nodes_is_not_used():
    """A leg whose nodes end before the terminal radius (the flight must be extended) is
    not ok; the flight is then _Rk4Leg's, extended."""
    prm = np.array([*LAWS[0], 1.0, 0.0, 0.0, 0.0, 0.0])
    y0 = np.array([-1.0, 0.0, 0.0])
    assert not P._FusedLeg(prm, y0, 0.01, 0.9, 256, peak=True).ok
    leg = P._Rk4Leg(prm, y0, 0.01, 0.9, 256, 4.0, inner=True)
    assert leg.kind == "terminal" and leg.t_end > 0.9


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
    """peak_of_three (validate._peak's refinement and the fused leg's, of its best sample
    and neighbours) against the parabola's top in exact arithmetic, to 1e-11 of it
    (measured: 2.6e-13 at most), on 5 000 triples whose middle sample is the largest; and
    validate._peak of the three is the same number."""
    rng = np.random.default_rng(5)
    refined = 0
    for _ in range(5000):
        t = np.sort(rng.uniform(0.0, 1.0, 3)) * 10.0 ** rng.integers(-3, 2)
        y = rng.uniform(0.0, 1.0, 3)
        y[1] = y.max() + rng.uniform(0.0, 1e-3)
        ref = float(_exact_top(t.tolist(), y.tolist()))
        got = peak_of_three(*t.tolist(), *y.tolist())
        assert got == pytest.approx(ref, rel=1e-11, abs=0.0)
        assert _peak(t, y) == got
        refined += ref > y[1]
    assert refined > 2500  # the parabola raised most of them: the refinement was tested
