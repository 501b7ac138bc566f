"""Phase 2 of a 3D pair: back to the target in the plane of the velocity and the line to it.

At the switch (after its t_reach and after the pair's closest approach) a UAV with a target
steers its own velocity, at the speed it has, with the heading law of the plane phase 2
(docs/law.md §6) in the plane spanned by its velocity and the line to its target
(:func:`models.space.plane_basis`): the phase-1 law with the target as a fixed aim point,
frame velocity 0 and V its own speed. So the gains come from the same model and solver, and
the flight is :func:`designer.flight.space.fly_leg`: the law to the designed t_reach (the
terminal radius), then the velocity held to the closest point to the target. ``method``
``"rk4"`` (the default) flies phase 1 to the switch and the leg each in its plane by the
planar RK4 (steps multiplied until two flights' ends agree to 1e-11 of the distance to the
aim point), ``"precise"`` by DOP853 in 3D (a 3D design with ``validate="precise"``, and the
tests).
"""

from dataclasses import replace

import numpy as np

from designer.flight.space import SpaceUav, fly_leg
from designer.gains.phase2 import CAPTURE_RADIUS_M, mission_summary, phase2_gains
from designer.gains.result import Phase2Record, SolverRecord
from models.angles import branch
from models.space import in_plane_angle, plane_basis


def design_phase2(u, uav, flown, result, settings, program, method="rk4", delay=1.0):
    """Design and fly one UAV's phase 2 of a 3D pair (``flown``: its phase-1 SpaceUav);
    the switch is after its t_reach and after the pair's closest approach (``delay`` times
    that: a later switch, :mod:`designer.gains.whole_flight`)."""
    t_sw = float(delay * max(u.t_reach_s or 0.0, result.validation.time_of_closest_approach_s))
    return phase2_from(u.name, uav, flown, t_sw, settings, program, method=method)


def phase2_from(name, uav, flown, t_sw, settings, program, *, method="rk4"):
    """Design and fly the phase 2 of UAV ``name`` (its scenario entry ``uav``, its phase-1
    :class:`SpaceUav` ``flown``) switching at ``t_sw``: the heading law in the plane of its
    velocity and the line to its target (x-y in a planar design); the leg flown by
    ``method`` (module docstring)."""
    p, v, path, _ = fly_leg(flown, t_sw, method=method, peak=False)  # the state at the switch
    target = np.asarray(uav.target_m, dtype=float)
    d = target - p
    s, R = float(np.linalg.norm(v)), float(np.linalg.norm(d))
    if len(p) == 2:
        e1, e2 = np.array([1.0, 0.0]), np.array([0.0, 1.0])
    else:
        e1, e2 = plane_basis(v, d)
    psi0, theta0 = branch(in_plane_angle(v, e1, e2), in_plane_angle(d, e1, e2))
    at = dict(target_m=target, switch_time_s=t_sw, theta0_rad=float(theta0),
              psi0_rad=float(psi0), speed_mps=s, position_at_switch_m=p,
              distance_at_switch_m=R, path_at_switch_m=path, plane_basis=(e1, e2))
    if R <= CAPTURE_RADIUS_M or np.cos(theta0 - psi0) <= 0.05:
        return Phase2Record(**at, error=f"UAV {name}: phase 2 cannot be designed: at the "
                            f"switch it is {R:.1f} m from its target, heading "
                            f"{np.degrees(psi0 - theta0):.1f} deg off the line to it")
    sol, error = phase2_gains(program, name, uav, settings, at)
    if error is not None:
        return Phase2Record(**at, solver=SolverRecord.of(sol), error=error)
    g = sol.gains
    leg = fly_leg(phase2_uav(at, g, sol.t_reach_s, uav.max_overload_g), float(sol.t_reach_s),
                  target_m=target, method=method)
    p_end, v_end, path_end, peak = leg
    w = target - p_end
    t_star = max(0.0, float(w @ v_end) / max(float(v_end @ v_end), 1e-300))
    miss = float(np.linalg.norm(w - v_end * t_star))
    return Phase2Record(
        **at, solver=SolverRecord.of(sol), gains=g,
        arrival_time_s=t_sw + float(sol.t_reach_s), miss_at_target_m=miss,
        peak_overload_g=peak, t_reach_s=float(sol.t_reach_s),
        design_peak_overload_g=float(sol.peak_overload_g),
        terminal_fraction=float(settings.terminal_fraction),
        terminal_radius_m=float(settings.terminal_fraction * R),
        closest_time_s=t_sw + float(sol.t_reach_s) + t_star,
        path_length_m=path + path_end + s * t_star,
        end="law flown to the terminal radius, then the velocity held")


def phase2_uav(at, gains, t_reach_s, max_overload_g):
    """The :class:`SpaceUav` of a phase-2 leg (its time from the switch): the phase-1 law with
    the target as a fixed aim point, frame velocity 0 and V its own speed."""
    p, target = at["position_at_switch_m"], at["target_m"]
    v = at["speed_mps"] * (np.cos(at["psi0_rad"]) * at["plane_basis"][0]
                           + np.sin(at["psi0_rad"]) * at["plane_basis"][1])
    return SpaceUav(position_m=p, initial_velocity_mps=v, max_overload_g=max_overload_g,
                    gains=gains, aim_point_m=target,
                    frame_velocity_mps=np.zeros(len(p)), relative_speed_mps=at["speed_mps"],
                    theta0_rad=at["theta0_rad"], t_reach_s=float(t_reach_s),
                    plane_basis=at["plane_basis"])


def add_phase2(result, scenario, flown, program, method="rk4", delay=1.0):
    """The result with each targeted UAV's 3D phase 2 (flown by ``method``) and the mission
    summary."""
    uavs = []
    for u, uav, fu in zip(result.uavs, scenario.uavs, flown, strict=True):
        if uav.target_m is not None:
            try:
                u = replace(u, phase2=design_phase2(u, uav, fu, result, scenario.design,
                                                    program, method, delay))
            except Exception as exc:  # recorded, not raised: phase 1 stays a valid design
                u = replace(u, phase2=Phase2Record(target_m=np.asarray(uav.target_m, float),
                                                   error=f"UAV {u.name}: phase 2 failed: {exc}"))
        uavs.append(u)
    out = replace(result, uavs=tuple(uavs))
    out = replace(out, mission=mission_summary(out))
    out.warm = result.warm
    return out
