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
