"""A result (pair, 3D pair or fleet) as the Monte Carlo flight's plans: each UAV's phase-1 law
(its own entry: CONTRACT.md sections 3 and 6) and its phase-2 leg (section 3b), in world
vectors."""

import numpy as np

from designer.flight.dispersion import Leg, UavPlan
from designer.gains.result import DesignResult


def _basis(b, dim):
    if b is None:
        e = np.eye(dim)
        return (e[0], e[1])
    return tuple(np.asarray(v, dtype=float) for v in b)


def plans_of(result):
    """The :class:`UavPlan` of every UAV of ``result`` (a DesignResult or FleetResult)."""
    frac = float(result.settings.terminal_fraction)
    out = []
    for u in result.uavs:
        p = np.asarray(u.initial_position_m, dtype=float)
        dim = len(p)
        v = np.asarray(u.initial_velocity_mps, dtype=float)
        law1 = None
        if u.gains is not None and u.t_reach_s:
            law1 = Leg(gains=tuple(float(x) for x in u.gains.values()),
                       speed=float(u.relative_speed_mps),
                       frame_velocity=np.asarray(u.frame_velocity_mps, dtype=float),
                       aim_point=np.asarray(u.aim_point_m, dtype=float),
                       basis=_basis(getattr(u, "plane_basis", None), dim),
                       theta0=float(u.theta0_rad), psi0=float(u.psi0_rad),
                       t_reach=float(u.t_reach_s),
                       end_radius=frac * float(u.aim_distance_m))
        law2, target = None, None
        p2 = getattr(u, "phase2", None)
        if p2 is not None and p2.target_m is not None:
            target = np.asarray(p2.target_m, dtype=float)
        if p2 is not None and p2.designed:
            f2 = p2.terminal_fraction if p2.terminal_fraction is not None else frac
            law2 = Leg(gains=tuple(float(x) for x in p2.gains.values()),
                       speed=float(p2.speed_mps), frame_velocity=np.zeros(dim),
                       aim_point=np.asarray(p2.target_m, dtype=float),
                       basis=_basis(p2.plane_basis, dim), theta0=float(p2.theta0_rad),
                       psi0=float(p2.psi0_rad), t_reach=float(p2.law_s),
                       end_radius=float(f2) * float(p2.distance_at_switch_m),
                       start=float(p2.switch_time_s))
        out.append(UavPlan(name=u.name, position=p, velocity=v,
                           max_overload_g=float(u.max_overload_g),
                           radius=float(u.radius_m), law1=law1, law2=law2, target=target,
                           cooperative=bool(getattr(u, "cooperative", True))))
    return out


def nominal_of(result):
    """The nominal validation's numbers a zero-error run must reproduce: per pair (names)
    the least separation over the whole flight, and per UAV its phase-1 and phase-2 peaks."""
    seps = {}
    if isinstance(result, DesignResult):
        v, w = result.validation, result.whole_flight
        s = v.min_separation_m
        if w is not None and w.min_separation_m is not None:
            s = min(s, w.min_separation_m)
        seps[tuple(u.name for u in result.uavs)] = s
    else:
        for p in result.pairs:
            seps[tuple(p.uavs)] = p.min_separation_m
    peaks = {}
    for u in result.uavs:
        p1 = u.peak_overload_g if u.gains is not None else 0.0
        p2 = getattr(u, "phase2", None)
        peaks[u.name] = (p1 or 0.0, p2.peak_overload_g if p2 is not None and p2.designed
                         else 0.0)
    return seps, peaks
