"""The RK4 flights' two evaluations (designer/flight/rk4.py): CasADi's mapaccum of the one-step
function, and, from the EXPAND_AFTER-th use of a flight in a process, the same flight expanded
into one SX function. They must give the same numbers bit for bit (the expansion only removes
the per-step call), so that a result never depends on how often a process flew before it; and
designer/calls.Evaluator must give what an ordinary CasADi call gives."""

import numpy as np
import pytest

from designer.calls import Evaluator
from designer.flight import rk4
from models.law import OffsetGains, OffsetLaw


def _inputs(n, path, seed):
    rng = np.random.default_rng(seed)
    m = 4 if path else 3
    state = np.r_[rng.uniform(-1.0, -0.5), rng.uniform(-0.1, 0.1), rng.uniform(-0.2, 0.2),
                  [0.0][: m - 3]]
    gains = OffsetGains(rng.uniform(2.0, 6.0), rng.uniform(-0.3, 0.3), rng.uniform(0.05, 2.0),
                        rng.uniform(-0.3, 0.3))
    prm = np.r_[OffsetLaw(gains, 1.0, rng.uniform(-0.2, 0.2, 2), (0.0, 0.0)).params(),
                [rng.uniform(0.0, 0.3)][: m - 3]]  # a path flight's w_n
    ts = rk4.cosine_grid(0.0, rng.uniform(0.5, 0.95), n)
    return np.concatenate([state, prm]), np.vstack([ts[:-1], np.diff(ts)])


@pytest.mark.parametrize("n", [16, 64, 256])
@pytest.mark.parametrize("path", [False, True])
def test_expanded_flight_is_the_same_bits(n, path):
    f = rk4.chunk_function(n, path=path)
    acc, th = _inputs(n, path, n + path)
    a = Evaluator(f)(acc, th)[0]
    b = Evaluator(f.expand())(acc, th)[0]
    c = np.asarray(f(acc, th))  # an ordinary CasADi call (DM conversions)
    assert a.shape == (acc.size, n)
    assert np.array_equal(a, b)
    assert np.array_equal(a, c)


def test_flight_function_expands_after_its_uses_and_keeps_the_numbers():
    """(In CasADi's virtual machine: with the compiled library a flight runs compiled and is
    never expanded; tests/test_unit_compiled.py.)"""
    from designer import calls

    before = calls.set_library(None)
    try:
        flight = rk4.Flight(48, False)  # a fresh flight function, whatever flew before
    finally:
        calls.set_library(before)
    acc, th = _inputs(48, False, 7)
    assert flight.uses == 0 and not flight.expanded
    outs = [flight(acc, th)[0] for _ in range(rk4.EXPAND_AFTER + 1)]
    assert flight.expanded
    for o in outs[1:]:
        assert np.array_equal(o, outs[0])


def test_evaluator_refuses_a_transposed_or_misshaped_argument():
    """An (m, n) input takes (m, n) or m*n column-major entries; the (n, m) transpose has the
    same number of entries and would silently fly another flight: it is refused, as an
    ordinary CasADi call refuses it."""
    n = 16
    f = Evaluator(rk4.chunk_function(n))
    acc, th = _inputs(n, False, 3)
    f(acc, th)
    f(acc, np.ravel(th, order="F"))
    with pytest.raises(ValueError, match="must be"):
        f(acc, th.T)
    with pytest.raises(ValueError, match="must be"):
        f(acc[:-1], th)
