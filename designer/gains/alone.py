"""Non-compliance (issue 21, part 6): what each UAV of a pair achieves alone.

A cooperative design shares the change of the relative velocity; if one UAV does not fly
its gains (a lost link, a failed autopilot) and keeps its initial velocity, the pair passes
at what its partner's own manoeuvre gives. For each UAV of a pair result that manoeuvres,
this flies it under its phase-1 law (then its velocity held) against its partner flying
straight, over t >= 0, by the dense tracks of the whole-flight check
(:mod:`designer.flight.dense`: RK4 on nodes to 1e-10 of the aim distance, the least
separation solved exactly on their interpolants), and records the least separation as a
ratio of the required one. On the paper's pair (share 1/2) each UAV alone keeps 0.502 of
it: half the change gives about half the miss.
"""

import numpy as np

from designer.flight.dense import DenseTrack, least_separation
from designer.flight.space import SpaceUav
from designer.gains.result import AloneRecord
from designer.gains.whole_flight import space_uav


def alone(result):
    """The :class:`AloneRecord` of each manoeuvring UAV of a pair result (planar or 3D), in
    the order of the UAVs; None for a result that is not a designed pair."""
    uavs = result.uavs
    if len(uavs) != 2 or not result.success or any(
            u.initial_position_m is None for u in uavs):
        return None
    required = float(sum(u.radius_m for u in uavs))
    out = []
    for me, other in ((0, 1), (1, 0)):
        u = uavs[me]
        if u.gains is None or not u.t_reach_s:
            continue
        p = uavs[other]
        straight = SpaceUav(position_m=np.asarray(p.initial_position_m, dtype=float),
                            initial_velocity_mps=np.asarray(p.initial_velocity_mps, float),
                            max_overload_g=float(p.max_overload_g))
        mine = DenseTrack(space_uav(u))
        if not mine.ok:
            continue
        s, t = least_separation(mine, DenseTrack(straight), 0.0)
        out.append(AloneRecord(uav=u.name, partner_straight=p.name, min_separation_m=s,
                               separation_ratio=s / required, time_of_closest_approach_s=t))
    return tuple(out)


def guarantee_cost(res, coop):
    """What the guarantee "alone" costs each UAV against the cooperative design ``coop`` of
    the same scenario: {name: {peak_overload_g, peak_overload_increase_g,
    t_reach_increase_s, and with phase 2 path_increase_m, arrival_delay_s}}."""
    out = {}
    for u, u0 in zip(res.uavs, coop.uavs, strict=True):
        p2, q2 = getattr(u, "phase2", None), getattr(u0, "phase2", None)
        peak = max(u.peak_overload_g or 0.0, (p2.peak_overload_g or 0.0) if p2 else 0.0)
        peak0 = max(u0.peak_overload_g or 0.0, (q2.peak_overload_g or 0.0) if q2 else 0.0)
        row = {"peak_overload_g": peak, "peak_overload_increase_g": peak - peak0,
               "phase1_peak_overload_increase_g": (u.peak_overload_g or 0.0)
               - (u0.peak_overload_g or 0.0)}
        if u.t_reach_s and u0.t_reach_s:
            row["t_reach_increase_s"] = u.t_reach_s - u0.t_reach_s
        if p2 is not None and q2 is not None and p2.designed and q2.designed:
            row["path_increase_m"] = p2.path_length_m - q2.path_length_m
            row["arrival_delay_s"] = p2.closest_time_s - q2.closest_time_s
        out[u.name] = row
    return out


def judged_alone(result, val):
    """The validation ``val`` of a guarantee-"alone" pair (its cooperative flight) judged as
    the design judged it: the tighter UAV alone (partner straight, flown here by
    :func:`alone`) in the band, the cooperative pass at or beyond the required separation."""
    from dataclasses import replace

    from designer.flight.validate import BAND

    solo = alone(replace(result, status=result.status)) if result.success else None
    if not solo or len(solo) < 2 or val.min_separation_m is None:
        return replace(val, passed=False, tangency_ok=False,
                       message="guarantee alone: each UAV's flight alone could not be made")
    worst = min(a.separation_ratio for a in solo) - 1.0
    ok = BAND[0] <= worst <= BAND[1] and val.tangency_error >= BAND[0]
    text = ("guarantee alone: " + ", ".join(f"{a.uav} alone {100 * (a.separation_ratio - 1):+.3f}%"
                                            for a in solo)
            + f" of the required separation (partner straight); both manoeuvring "
            f"{100 * val.tangency_error:+.2f}%")
    return replace(val, tangency_ok=ok, passed=ok and val.overload_ok,
                   message=text if ok and val.overload_ok else f"{text}; {val.message}")
