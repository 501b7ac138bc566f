"""The law object (models/law.py): one definition that evaluates on floats, numpy arrays and
CasADi symbols, against the contract's lines (CONTRACT.md section 3) written here."""

import math

import casadi as ca
import numpy as np
import pytest

from models.law import (
    SIGHT_FLOOR,
    OffsetGains,
    OffsetLaw,
    closest_approach_time,
    sight_rate,
    tangency_error,
)

ca.GlobalOptions.setNumpyMode(-1)  # numpy ufuncs on symbols give CasADi expressions

GAINS = OffsetGains(N=3.2, b0=-0.07, b1=0.35, c=0.2)
LAW = OffsetLaw(gains=GAINS, speed=700.0, frame_velocity=(30.0, -12.0),
                aim_point=(27000.0, 1500.0))


def _contract(t, x, y, theta):
    """CONTRACT.md section 3 at one instant: the velocity and the bearing's rate."""
    psi = GAINS.N * theta + GAINS.c + GAINS.b0 * math.exp(-GAINS.b1 * t)
    vx, vy = 30.0 + 700.0 * math.cos(psi), -12.0 + 700.0 * math.sin(psi)
    dx, dy = 27000.0 + 30.0 * t - x, 1500.0 - 12.0 * t - y
    ddx, ddy = 30.0 - vx, -12.0 - vy
    return vx, vy, (dx * ddy - dy * ddx) / (dx * dx + dy * dy)


def test_rates_are_the_contracts_on_floats_arrays_and_casadi():
    """The same lines on floats, on arrays (vectorised over the states) and on CasADi
    symbols: the contract's numbers to 1e-12 of their size (d_dot written w - v there,
    -V (cos, sin) here: rounding only), numpy and CasADi to 1e-15 of each other."""
    rng = np.random.default_rng(0)
    t = rng.uniform(0.0, 30.0, 50)
    x, y = rng.uniform(-3e3, 2e4, 50), rng.uniform(-2e3, 2e3, 50)
    theta = rng.uniform(-0.3, 0.3, 50)
    many = np.array(LAW.rates(t, x, y, theta))
    sym = ca.SX.sym("s", 4)
    f = ca.Function("rates", [sym], [ca.vertcat(*LAW.rates(*(sym[i] for i in range(4))))])
    for k in range(50):
        one = np.array(LAW.rates(t[k], x[k], y[k], theta[k]))
        ref = np.array(_contract(t[k], x[k], y[k], theta[k]))
        np.testing.assert_array_equal(one, many[:, k])
        np.testing.assert_allclose(one[:2], ref[:2], rtol=1e-12, atol=0)
        assert one[2] == pytest.approx(ref[2], rel=1e-9, abs=1e-12 * abs(ref[2]) + 1e-15)
        np.testing.assert_allclose(np.ravel(f([t[k], x[k], y[k], theta[k]])), one,
                                   rtol=1e-15, atol=1e-15 * 700.0)


def test_params_round_trip_and_the_overload():
    """params()/from_params() carry the law whole (the kernels' vector, gains first); the
    overload is V |dpsi/dt| / g0."""
    back = OffsetLaw.from_params(LAW.params())
    assert back.gains == GAINS and back.speed == LAW.speed
    assert tuple(back.frame_velocity) == LAW.frame_velocity
    assert tuple(back.aim_point) == LAW.aim_point
    assert len(LAW.params()) == len(OffsetLaw.PARAMS)
    rate = GAINS.N * 0.01 - GAINS.b0 * GAINS.b1 * math.exp(-GAINS.b1 * 2.0)
    assert LAW.overload_g(0.01, 2.0) == pytest.approx(700.0 * abs(rate) / 9.80665, rel=1e-15)


def test_gains_in_another_time_unit_and_frame_are_the_same_law():
    """in_time: the same heading at the same instant in another unit (b1 in 1/unit), to
    1e-15; rotated: the heading of the rotated bearing is the rotated heading, to 1e-14."""
    g2 = GAINS.in_time(7.5)
    for t in (0.0, 3.0, 40.0):
        assert g2.heading(0.1, t / 7.5) == pytest.approx(GAINS.heading(0.1, t), rel=1e-15)
    a = 0.9
    assert GAINS.rotated(a).heading(0.1 + a, 2.0) == pytest.approx(GAINS.heading(0.1, 2.0) + a,
                                                                     rel=1e-14)


def test_the_one_floor_and_the_straight_line_measures():
    """The sight rate is finite on the aim point (its one floor); the closest approach of two
    straight lines is the least of a fine scan of |d + w t| (to its step, 1e-4 s); the
    tangency error is d_min / required - 1."""
    assert sight_rate(0.0, 0.0, 1.0, 2.0) == 0.0
    assert math.isfinite(sight_rate(1e-160, 0.0, 0.0, 1.0))
    assert SIGHT_FLOOR > 0.0
    d, w = np.array([3000.0, -400.0]), np.array([-200.0, 35.0])
    ts = np.linspace(0.0, 40.0, 400001)
    scan = ts[np.argmin(np.hypot(d[0] + w[0] * ts, d[1] + w[1] * ts))]
    assert closest_approach_time(d, w) == pytest.approx(scan, abs=1e-4)
    assert closest_approach_time(d, -w) == 0.0  # opening: now is the closest
    assert closest_approach_time(d, np.zeros(2)) == 0.0
    assert tangency_error(3030.0, 3000.0) == pytest.approx(0.01, rel=1e-13)
