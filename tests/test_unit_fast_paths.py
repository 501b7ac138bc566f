"""The fast paths of issue 11 against what they replace: the angle branches of one number
(float arithmetic) against numpy's on arrays, bit for bit; and the RK4 track (the law's
rates out of the flight itself, rk4.fly_track) against the flight re-evaluated by numpy
afterwards (rk4.fly_law, rk4.law_rates, rk4.with_substeps)."""

import numpy as np
import pytest

from designer.flight import rk4
from models import angles
from models.law import OffsetGains, OffsetLaw


def test_angle_branches_of_one_number_are_numpys_bits():
    rng = np.random.default_rng(5)
    xs = np.concatenate([rng.uniform(-50.0, 50.0, 4000),
                         [0.0, -0.0, 1e-300, -1e-300, -1e-17, 2 * np.pi, -2 * np.pi, np.pi,
                          -np.pi, 1e17, -1e17, 2 * np.pi - 1e-16, -5e-324]])
    refs = rng.uniform(-20.0, 20.0, xs.size)
    for x, r in zip(xs, refs, strict=True):
        for f in (angles.wrap_2pi, angles.wrap_pi):
            one = f(float(x))
            assert type(one) is float and one == f(np.array([x]))[0], (f.__name__, x)
            assert f(np.float64(x)) == one
        assert angles.unwrap_near(float(x), float(r)) == angles.unwrap_near(
            np.array([x]), np.array([r]))[0]
        assert angles.heading(np.array([x, r])) == angles.heading(np.array([[x], [r]]))[0]
    with np.errstate(invalid="ignore"):  # NaN and infinities as numpy has them, no error
        for a, r in [(np.nan, 1.0), (1.0, np.nan), (np.inf, 1.0), (1.0, np.inf),
                     (-np.inf, 1.0), (1.0, -np.inf)]:
            one = angles.unwrap_near(a, r)
            assert np.array_equal(one, angles.unwrap_near(np.array([a]), np.array([r]))[0],
                                  equal_nan=True), (a, r)


@pytest.mark.parametrize("n", [1, 48, 64, 100])
def test_track_rates_are_the_laws_at_the_nodes_and_inside_the_steps(n):
    rng = np.random.default_rng(n)
    gains = OffsetGains(rng.uniform(2.0, 6.0), rng.uniform(-0.3, 0.3), rng.uniform(0.05, 2.0),
                        rng.uniform(-0.3, 0.3))
    prm = np.array(OffsetLaw(gains, 1.0, rng.uniform(-0.2, 0.2, 2), (0.3, 0.02)).params())
    state = np.r_[rng.uniform(-1.0, -0.5), rng.uniform(-0.1, 0.1), rng.uniform(-0.2, 0.2)]
    ts = rk4.cosine_grid(0.0, rng.uniform(0.5, 0.95), n)
    law = rk4.fly_law(prm, state, ts)
    rates = np.array(rk4.law_rates(ts, law[0], law[1], law[2], prm))
    st, t_nodes, r_nodes = rk4.fly_track(prm, state, ts)
    assert np.array_equal(st, law) and np.array_equal(t_nodes, ts)
    # the same expressions, in C or CasADi's virtual machine instead of numpy's ufuncs
    assert np.allclose(r_nodes, rates, rtol=1e-14, atol=1e-14)
    t_all, st_all = rk4.with_substeps(ts, law, rates, rk4.SUBSTEPS)
    inner = np.array(rk4.law_rates(t_all, st_all[0], st_all[1], st_all[2], prm))
    st2, t2, r2 = rk4.fly_track(prm, state, ts, inner=True)
    assert np.array_equal(st2, law)
    assert np.allclose(t2, t_all, rtol=0.0, atol=1e-15)
    assert np.allclose(r2, inner, rtol=1e-13, atol=1e-13)
