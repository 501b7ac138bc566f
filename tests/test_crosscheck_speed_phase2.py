"""Phase 2 and the state at the switch by the RK4 machinery (issue 11), against DOP853.

``fly_phase2(..., method="rk4")`` (the default) and ``state_at`` (the start of phase 2) are
checked against the precise DOP853 flights of the same law, tightened to rtol 1e-13, on every
example with targets. Tolerances are what the numbers are used for: the miss at the target to
1e-6 m absolute (the result files print it to the micrometre; measured agreement 5e-8 m, and
2.3e-9 m since the leg's rates are the flight's own), the arrival time to 1e-8 s (measured
3e-10 s, now 1.5e-10 s), the peak overload to 1e-6 of itself (measured 1.4e-7, now 7.5e-9),
the path to 1e-6 m (measured 1e-7 m); the position at the switch to 1e-5 m and the velocity
to 1e-6 m/s (measured 1e-7 m and 3e-8 m/s against DOP853 at rtol 1e-13, atol 1e-12 m; at
atol 1e-10 the reference itself was 9e-6 m and 3e-6 m/s off. Measured again when the flight
to the switch became eighth order (designer.flight.tracks.state_at): 2.5e-7 m and 8.2e-8
m/s, where the RK4 flight it replaced was then 2.9e-7 m and 9.6e-8 m/s off: the two agree
to 6e-8 m and 3e-8 m/s; the rest is the reference's).
"""


import numpy as np
import pytest

from designer.flight import phase2 as flight_phase2
from designer.flight import tracks
from designer.flight.phase2 import fly_phase2
from designer.flight.tracks import fly_phase1, state_at


def test_phase2_rk4_equals_tight_dop853(designed, monkeypatch):
    monkeypatch.setattr(flight_phase2, "RTOL", 1e-13)
    monkeypatch.setattr(flight_phase2, "ATOL", 1e-9)
    for u in designed.uavs:
        p2 = u.phase2
        args = (p2.position_at_switch_m, p2.speed_mps, p2.gains, p2.theta0_rad, p2.target_m,
                p2.switch_time_s)
        kw = dict(path0_m=p2.path_at_switch_m, terminal_fraction=p2.terminal_fraction)
        fast = fly_phase2(*args, **kw, t_reach_s=p2.t_reach_s)
        tight = fly_phase2(*args, **kw, method="precise")
        assert fast.message == tight.message
        assert fast.miss_at_target_m == pytest.approx(tight.miss_at_target_m, rel=0, abs=1e-6)
        assert fast.arrival_time_s == pytest.approx(tight.arrival_time_s, rel=0, abs=1e-8)
        assert fast.closest_time_s == pytest.approx(tight.closest_time_s, rel=0, abs=1e-8)
        assert fast.peak_overload_g == pytest.approx(tight.peak_overload_g, rel=1e-6)
        assert fast.track.path_m[-1] == pytest.approx(tight.track.path_m[-1], rel=0, abs=1e-6)
        # what the design recorded is the RK4 flight
        assert p2.miss_at_target_m == fast.miss_at_target_m
        # without the designed t_reach (the figures' call) the flight finds the same end
        blind = fly_phase2(*args, **kw)
        assert blind.arrival_time_s == pytest.approx(fast.arrival_time_s, rel=0, abs=1e-8)
        assert blind.miss_at_target_m == pytest.approx(fast.miss_at_target_m, rel=0, abs=1e-6)


def test_state_at_switch_equals_tight_dop853(designed, monkeypatch):
    monkeypatch.setattr(tracks, "RTOL", 1e-13)
    monkeypatch.setattr(tracks, "ATOL", 1e-12)
    for u in designed.uavs:
        t_sw = u.phase2.switch_time_s
        p, v, path = state_at(u.flown(), t_sw)
        tr = fly_phase1(u.flown(), t_sw)
        assert np.max(np.abs(p - tr.position_m[:, -1])) < 1e-5
        assert np.max(np.abs(v - tr.velocity_mps[:, -1])) < 1e-6
        assert path == pytest.approx(tr.path_m[-1], rel=0, abs=1e-5)
        np.testing.assert_array_equal(p, u.phase2.position_at_switch_m)


def test_unknown_method_refused():
    with pytest.raises(ValueError, match="`method` must be one of"):
        fly_phase2([0.0, 0.0], 100.0, dict(N=3.0, b0=0.0, b1=0.1, c=0.0), 0.0, [1e4, 0.0],
                   0.0, method="euler")
