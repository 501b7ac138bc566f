"""A whole mission re-flown from a result alone (phase 1, the hold, phase 2): what the
figures and the report draw (docs/law.md)."""

from designer.flight.phase2 import fly_phase2
from designer.flight.tracks import SAMPLES_PER_S, fly_phase1
from designer.gains.result import DesignResult, as_result


def fly_mission(result: DesignResult, *, samples_per_s=SAMPLES_PER_S):
    """Re-fly every UAV of a result (a :class:`DesignResult` or its JSON dict), sampled
    ``samples_per_s`` times a second.

    Returns
    -------
    dict
        UAV name -> :class:`~designer.flight.tracks.Track` over the whole mission; UAVs
        without a phase 2 are flown to the pair's closest approach plus a quarter of that
        time (or to their t_reach).
    """
    result = as_result(result)
    v = result.validation
    t_ca = v.time_of_closest_approach_s if v is not None and v.success else None
    if t_ca is None:  # not flown (a failed design): the unavoided closest approach
        t_ca = None if result.conflict is None else result.conflict.time_to_closest_approach_s
    tracks = {}
    for u in result.uavs:
        p2 = u.phase2
        if p2 is not None and p2.designed:
            tr = fly_phase1(u.flown(), p2.switch_time_s, name=u.name,
                            samples_per_s=samples_per_s)
            fl = fly_phase2(tr.position_m[:, -1], p2.speed_mps, p2.gains, p2.theta0_rad,
                            p2.target_m, p2.switch_time_s, path0_m=float(tr.path_m[-1]),
                            terminal_fraction=p2.terminal_fraction or 0.01, name=u.name,
                            t_reach_s=p2.t_reach_s, samples_per_s=samples_per_s)
            tr = tr.extend(fl.track)
        else:
            t_end = max(u.t_reach_s or 0.0, 1.25 * (t_ca or 0.0))
            if t_end <= 0.0:
                t_end = 1.0
            tr = fly_phase1(u.flown(), t_end, name=u.name, samples_per_s=samples_per_s)
        tracks[u.name] = tr
    return tracks
