"""A pair's separation over the whole flight, phase 2 included (issue 22, part 1).

The pass of phase 1 is validated by :mod:`designer.flight.validate`; once the UAVs turn back
to their targets, their return legs may bring them together again. This flies both UAVs of a
pair (planar or 3D) over the whole mission -- phase 1, the hold, phase 2, the hold after it --
as dense tracks (:mod:`designer.flight.dense`: each law by RK4 on nodes to 1e-10 of its aim
distance, cubic Hermite between them, the straight flight in closed form) and measures the
pair's least separation after the earliest switch (phase 2) exactly on those tracks; before
the switch the flight is the validated pass (its least separation is the validation's, when
its closest approach comes before the switch, else the whole flight is searched). A UAV
whose phase 2 was not designed flies on straight from its t_reach.

When phase 2 brings the pair closer than its required separation less 0.1 % (the band's
lower edge), the design re-tries phase 2 with later switches (both UAVs fly straight, apart,
for longer before turning back: :data:`SWITCH_DELAYS`); if none keeps the separation the
mission fails with the reason (which phase, how close, when).
"""

from dataclasses import replace

import numpy as np

from designer.flight.space import SpaceUav
from designer.flight.validate import BAND
from designer.gains.result import WholeFlightRecord
from designer.gains.space_phase2 import phase2_uav
from models.law import tangency_error

#: Later switches tried when phase 2 brings the pair together again, as multiples of the
#: time from t0 to the switch the designer takes first (max(t_reach, closest approach)).
SWITCH_DELAYS = (1.25, 1.5, 2.0, 3.0)


def _record(s, required, t, phase, p2, delay, message=""):
    e = None if s is None or not np.isfinite(s) else float(tangency_error(s, required))
    e2 = None if p2 is None else float(tangency_error(p2, required))
    passed = phase != 0 and (e2 is None or e2 >= BAND[0])
    if not message:
        message = ("every separation at or beyond the required one over the whole flight"
                   if passed else
                   f"phase 2 brings the pair to {p2:.1f} m for a required {required:.1f} m "
                   f"({100 * e2:+.2f}%) at t = {t:.2f} s")
    return WholeFlightRecord(
        min_separation_m=None if e is None else float(s), required_separation_m=required,
        tangency_error=e, time_of_closest_approach_s=None if e is None else float(t),
        phase=phase, phase2_min_separation_m=p2, phase2_tangency_error=e2,
        switch_delay=float(delay), passed=passed, message=message)


def space_uav(u):
    """The :class:`SpaceUav` of a result's UAV entry (planar or 3D) for its phase 1."""
    p = np.asarray(u.initial_position_m, dtype=float)
    v = np.asarray(u.initial_velocity_mps, dtype=float)
    if u.gains is None or not u.t_reach_s:
        return SpaceUav(position_m=p, initial_velocity_mps=v,
                        max_overload_g=float(u.max_overload_g))
    basis = u.plane_basis if getattr(u, "plane_basis", None) is not None else _xy(len(p))
    return SpaceUav(position_m=p, initial_velocity_mps=v, max_overload_g=float(u.max_overload_g),
                    gains=u.gains, aim_point_m=np.asarray(u.aim_point_m, dtype=float),
                    frame_velocity_mps=np.asarray(u.frame_velocity_mps, dtype=float),
                    relative_speed_mps=float(u.relative_speed_mps),
                    theta0_rad=float(u.theta0_rad), t_reach_s=float(u.t_reach_s),
                    plane_basis=tuple(np.asarray(e, dtype=float) for e in basis))


def _xy(dim):
    e1, e2 = np.zeros(dim), np.zeros(dim)
    e1[0], e2[1] = 1.0, 1.0
    return (e1, e2)


def phase2_leg(rec, max_overload_g):
    """(switch time, the SpaceUav of the phase-2 leg) of a designed Phase2Record, or None."""
    if rec is None or not rec.designed:
        return None
    p = np.asarray(rec.position_at_switch_m, dtype=float)
    basis = rec.plane_basis if rec.plane_basis is not None else _xy(len(p))
    at = dict(position_at_switch_m=p, target_m=np.asarray(rec.target_m, dtype=float),
              speed_mps=rec.speed_mps, psi0_rad=rec.psi0_rad, theta0_rad=rec.theta0_rad,
              plane_basis=tuple(np.asarray(e, dtype=float) for e in basis))
    return (float(rec.switch_time_s),
            phase2_uav(at, rec.gains, rec.law_s, max_overload_g))  # to arrival_time_s


def fly_whole(uavs, records, radii, *, delay=1.0, phase1=None):
    """Fly a pair over the whole flight.

    Parameters
    ----------
    uavs : sequence of UavRecord
        The result's two entries (phase 1 as designed).
    records : sequence of Phase2Record or None
        Each UAV's phase 2 (None: no target; not designed: flies on straight).
    radii : sequence of float
    delay : float
        The switch factor the records were designed with (recorded).
    phase1 : (float, float), optional
        The validated pass's least separation and its time (``validation``): the flight
        before the first switch is the validated one, so only the flight from the switch on
        is flown here when the pass's closest approach is before it; without it (or when it
        is not) the whole flight is.

    Returns
    -------
    WholeFlightRecord
    """
    from designer.flight.dense import DenseTrack, least_separation

    flown = [space_uav(u) for u in uavs]
    legs = [phase2_leg(r, u.max_overload_g) for u, r in zip(uavs, records, strict=True)]
    required = float(sum(radii))
    nan = float("nan")
    if not all(np.all(np.isfinite(u.numbers())) for u in flown):
        return _record(nan, required, nan, 0, None, delay,
                       "the whole flight could not be flown: numbers not finite")
    switches = [leg[0] for leg in legs if leg is not None]
    t_sw = min(switches) if switches else None
    known = (phase1 is not None and all(np.isfinite(phase1))
             and (t_sw is None or phase1[1] <= t_sw))
    if known and t_sw is None:  # no phase 2: the whole flight is the validated one
        return _record(float(phase1[0]), required, float(phase1[1]), 1, None, delay)
    t_from = t_sw if known else 0.0
    tracks = [DenseTrack(u, leg, t_from=t_from) for u, leg in zip(flown, legs, strict=True)]
    if not all(tr.ok for tr in tracks):
        return _record(nan, required, nan, 0, None, delay,
                       "the whole flight could not be flown")
    s, t = (float(phase1[0]), float(phase1[1])) if known else least_separation(*tracks, 0.0)
    p2 = None
    if t_sw is not None:  # from the first switch on
        p2, t2 = least_separation(*tracks, t_sw)
        if p2 < s:
            s, t = p2, t2
    # phase 2 only after the switch (the pass's own minimum may sit at it, to rounding)
    phase = 2 if t_sw is not None and t > t_sw + 1e-6 * max(1.0, t_sw) else 1
    return _record(s, required, t, phase, p2, delay)


def checked_phase2(result, radii, add, *, fixed=False):
    """Phase 2 added by ``add(delay)`` (a result with phase 2, switching ``delay`` times as
    late), checked over the whole flight; a phase 2 that brings the pair together again is
    re-tried with the later switches of :data:`SWITCH_DELAYS` (none when the scenario
    ``fixed`` the switch time, ``[phase2] switch_time_s``), and when none keeps the
    separation (with every UAV's phase 2 designed) the first is kept and the result fails
    its validation with the reason. Returns the result with ``whole_flight`` set."""
    v = result.validation
    phase1 = None if v is None else (v.min_separation_m, v.time_of_closest_approach_s)
    delays = () if fixed else SWITCH_DELAYS
    first = add(1.0)
    w = fly_whole(first.uavs, [u.phase2 for u in first.uavs], radii, delay=1.0, phase1=phase1)
    if w.passed:
        return _settled(first, w)
    for f in delays:
        cand = add(f)
        if cand.mission is not None and not cand.mission.all_arrived:
            continue
        wc = fly_whole(cand.uavs, [u.phase2 for u in cand.uavs], radii, delay=f,
                       phase1=phase1)
        if wc.passed:
            note = (f"; phase 2 switched {f:g} times as late: the first switch brought the "
                    f"pair to {100 * w.phase2_tangency_error:+.2f}% of its separation")
            out = _settled(cand, wc)
            out.message += note
            return out
    out = _settled(first, w)
    tried = (f"no later switch (up to {max(delays):g} times as late) keeps it"
             if delays else "no later switch tried" + (" (phase2.switch_time_s fixes it)"
                                                       if fixed else ""))
    why = f"validation failed over the whole flight (phase 2 included): {w.message}; {tried}"
    return _failed(out, why)


def _settled(result, w):
    out = replace(result, whole_flight=w)
    m = out.mission
    if m is not None and not w.passed:
        out = replace(out, mission=replace(m, success=False, message=w.message))
    out.warm = result.warm
    return out


def _failed(result, why):
    from designer.gains.result import Status

    v = result.validation
    out = replace(result, status=Status.VALIDATION_FAILED, message=why,
                  validation=replace(v, passed=False, message=why) if v is not None else v)
    if out.mission is not None:
        out = replace(out, mission=replace(out.mission, success=False, message=why))
    out.warm = result.warm
    return out
