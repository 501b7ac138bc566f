"""Phase 2: back to the target after the avoidance (paper, section 4 and Fig. 10).

After its avoidance manoeuvre (past its ``t_reach``) and once the pair is past the closest
approach, a UAV with a ``target_m`` steers its *own* heading with the offset law towards its
target, holding the speed it has at the switch (docs/law.md, phase 2)::

    chi(tau') = N*theta_T(tau') + c + b0*exp(-b1*tau'),   v = s*(cos chi, sin chi)

That is the problem of :mod:`designer.solver` with V = s (the UAV's own speed at the switch),
R = its distance to the target, theta0 = the bearing to the target and psi0 = its heading,
so the gains come from the same IPOPT program: eq. (5) at the switch, eq. (6) at arrival.
The flights are :mod:`designer.flight`'s.
"""

from dataclasses import replace

import numpy as np

from designer.flight.phase2 import fly_phase2
from designer.flight.tracks import state_at
from designer.gains.result import (
    DesignResult,
    Mission,
    MissionUav,
    Phase2Record,
    SolverRecord,
    UavRecord,
)
from designer.gains.uav import needed_overload
from designer.inputs.phase2 import Phase2Settings
from designer.solver.problem import GainProblem
from designer.solver.program import GainProgram
from models.angles import branch, unwrap_near
from models.law import closest_approach_time, design_limit_g, paper_return_gains

#: Phase 2 cannot start this close to the target (m).
CAPTURE_RADIUS_M = 1.0
#: A UAV "arrives" when its miss at the target is at most this fraction of the straight-line
#: distance from its initial position to the target (issue 5: under 1 % of the initial range).
ARRIVAL_FRACTION = 0.01


def switch_time(u: UavRecord, result: DesignResult, delay=1.0):
    """When UAV u switches to phase 2: after its t_reach and after the pair's closest approach
    (``delay`` times that: a later switch, :mod:`designer.gains.whole_flight`)."""
    v = result.validation
    t_ca = (v.time_of_closest_approach_s if v is not None else 0.0) or 0.0
    return float(delay * max(u.t_reach_s or 0.0, t_ca))


def conflict_point(result: DesignResult):
    """The nominal conflict point of a pair: the midpoint of the two UAVs where their
    unmanoeuvred (straight) flights are closest ((15 km, 15 km) on Table 1)."""
    a, b = result.uavs[0], result.uavs[1]
    t = closest_approach_time(b.initial_position_m - a.initial_position_m,
                              b.initial_velocity_mps - a.initial_velocity_mps)
    return 0.5 * (a.initial_position_m + b.initial_position_m
                  + t * (a.initial_velocity_mps + b.initial_velocity_mps))


def _state_at_switch(u, result, target_m, delay=1.0, t_sw=None):
    """Where the UAV is at the switch (``t_sw``, default :func:`switch_time`): the start of
    its phase-2 problem."""
    t_sw = switch_time(u, result, delay) if t_sw is None else float(t_sw)
    p, v, path = state_at(u.flown(), t_sw)
    d = np.asarray(target_m, dtype=float) - p
    psi0, theta0 = branch(np.arctan2(v[1], v[0]), np.arctan2(d[1], d[0]))
    return dict(target_m=np.asarray(target_m, dtype=float), switch_time_s=t_sw,
                theta0_rad=float(theta0), psi0_rad=float(psi0), speed_mps=float(np.hypot(*v)),
                position_at_switch_m=p, distance_at_switch_m=float(np.hypot(*d)),
                path_at_switch_m=float(path))


def phase2_gains(program, name, uav, settings, at):
    """Solve the phase-2 problem of UAV ``name`` from its state at the switch ``at``
    (speed, distance to the target, psi0 and theta0 in the plane of phase 2; the same problem
    in the plane and in 3D): (GainSolution, None), or (the failed solve, why it cannot be
    designed, with the g it would need when its limit binds)."""
    prob = GainProblem(speed_mps=at["speed_mps"], aim_distance_m=at["distance_at_switch_m"],
                       theta0_rad=float(at["theta0_rad"]), psi0_rad=float(at["psi0_rad"]),
                       max_overload_g=design_limit_g(uav.max_overload_g),
                       N_bounds=tuple(settings.N_range), b1_bounds=tuple(settings.b1_range),
                       objective=settings.objective, terminal_fraction=settings.terminal_fraction)
    sol = program.solve(prob)
    if sol.success:
        return sol, None
    needed = needed_overload(program, prob)
    why = (f"needs {needed:.2f} g to turn back to its target; its limit is "
           f"{uav.max_overload_g:g} g" if needed is not None
           else f"{sol.message} (IPOPT status {sol.status})")
    return sol, f"UAV {name}: phase 2 cannot be designed: {why}"


def design_phase2(u: UavRecord, uav, target_m, result, settings, *, program=None, delay=1.0,
                  switching=None):
    """Design and fly one UAV's phase 2.

    Parameters
    ----------
    u : UavRecord
        The UAV's entry of the result (phase 1 as designed).
    uav : designer.inputs.scenario.Uav
        Its scenario entry (the overload limit).
    target_m : array (2,)
    result : DesignResult
        The validated design (its validation gives the closest approach).
    settings : designer.inputs.scenario.DesignSettings
    delay : float
        The switch ``delay`` times later than after t_reach and the closest approach.
    switching : designer.inputs.phase2.Phase2Settings, optional
        The scenario's ``[phase2]``: the construction ("designer": the NLP; "paper": the
        paper's closed form, :func:`models.law.paper_return_gains`) and a fixed switch time.

    Returns
    -------
    Phase2Record
        With ``error`` (and what is known) when it cannot be designed.
    """
    program = program or GainProgram.shared()
    switching = switching or Phase2Settings()
    earliest = switch_time(u, result)
    at = _state_at_switch(u, result, target_m, delay, switching.switch_time_s)
    if at["switch_time_s"] < earliest - 1e-9:
        return Phase2Record(**at, error=(
            f"UAV {u.name}: phase2.switch_time_s = {switching.switch_time_s:g} s is before its "
            f"t_reach and the pair's closest approach ({earliest:.3f} s); phase 2 starts "
            "after both"))
    s, R = at["speed_mps"], at["distance_at_switch_m"]
    psi0, theta0 = at["psi0_rad"], at["theta0_rad"]
    if s <= 0.0 or R <= CAPTURE_RADIUS_M:
        return Phase2Record(**at, error=f"UAV {u.name}: phase 2 cannot be designed: speed "
                                        f"{s:g} m/s, distance to the target {R:g} m at the switch")
    if np.cos(theta0 - psi0) <= 0.05:
        return Phase2Record(**at, error=(
            f"UAV {u.name}: at the switch its heading is {np.degrees(psi0 - theta0):.1f} deg "
            "off the bearing to its target; the offset law (eqs. (2)-(6)) needs the range to "
            "decrease from the start"))
    if switching.switch == "paper":
        # the paper's construction: c from the conflict point, b0 from eq. (5) at the switch
        d = np.asarray(target_m, dtype=float) - conflict_point(result)
        gains = paper_return_gains(theta0, psi0, unwrap_near(np.arctan2(d[1], d[0]), theta0),
                                   u.gains.N, u.gains.b1)
        solver, t_reach, design_peak = None, None, None
    else:
        sol, error = phase2_gains(program, u.name, uav, settings, at)
        solver = SolverRecord.of(sol)
        if error is not None:
            return Phase2Record(**at, solver=solver, error=error)
        gains, t_reach = sol.gains, float(sol.t_reach_s)  # the NLP's: switch to terminal radius
        design_peak = float(sol.peak_overload_g)
    fl = fly_phase2(at["position_at_switch_m"], s, gains, theta0, target_m,
                    at["switch_time_s"], path0_m=at["path_at_switch_m"],
                    terminal_fraction=settings.terminal_fraction, name=u.name,
                    t_reach_s=t_reach, track=False)  # no history kept
    if t_reach is None:  # the paper's gains: the time flown from the switch to the terminal radius
        t_reach = float(fl.arrival_time_s - at["switch_time_s"])
    return Phase2Record(
        **at, solver=solver, gains=gains, arrival_time_s=fl.arrival_time_s,
        miss_at_target_m=fl.miss_at_target_m, peak_overload_g=fl.peak_overload_g,
        t_reach_s=t_reach, design_peak_overload_g=design_peak,
        terminal_fraction=float(settings.terminal_fraction),
        terminal_radius_m=fl.terminal_radius_m, closest_time_s=fl.closest_time_s,
        path_length_m=fl.path_length_m, end=fl.message,
        construction="paper" if switching.switch == "paper" else None)


def add_phase2(result: DesignResult, scenario, *, program=None, delay=1.0):
    """The result with phase 2 and the mission summary added (a new result).

    Each UAV with a ``target_m`` gets a ``phase2`` entry (docs/law.md, phase 2), holding
    ``error`` when it cannot be designed; the schema becomes ``designer.design/2`` and
    ``mission`` says, per UAV, whether it arrived, its miss, total time, and its extra path
    and time against flying straight to the target. Never raises for a phase-2 failure: it
    is recorded.
    """
    program = program or GainProgram.shared()
    uavs = []
    for u, uav in zip(result.uavs, scenario.uavs, strict=True):
        if uav.target_m is not None:
            try:
                p2 = design_phase2(u, uav, uav.target_m, result, scenario.design,
                                   program=program, delay=delay,
                                   switching=getattr(scenario, "phase2", None))
            except Exception as exc:  # recorded, not raised: phase 1 stays a valid design
                p2 = Phase2Record(target_m=np.asarray(uav.target_m, dtype=float),
                                  error=f"UAV {u.name}: phase 2 failed: {exc}")
            u = replace(u, phase2=p2)
        uavs.append(u)
    out = replace(result, uavs=tuple(uavs))
    if any(u.phase2 is not None for u in uavs):
        out = replace(out, mission=mission_summary(out))
    out.warm = result.warm
    return out


def mission_summary(result, peaks=None):
    """Arrival, total time, extra path and time against the straight flight, per UAV, in any
    dimension (a pair's, a 3D pair's, a fleet's). ``peaks``: each UAV's phase-1 peak
    (default: the pair validation's)."""
    out = []
    v = getattr(result, "validation", None)
    if peaks is None:
        peaks = v.peak_overload_g if v is not None else [0.0] * len(result.uavs)
    for k, u in enumerate(result.uavs):
        p2 = u.phase2
        if p2 is None:
            continue
        straight = float(np.linalg.norm(p2.target_m - u.initial_position_m))
        s0 = float(np.linalg.norm(u.initial_velocity_mps))
        base = dict(name=u.name, target_m=[float(x) for x in p2.target_m],
                    straight_length_m=straight, straight_time_s=straight / s0)
        if p2.error is not None:
            out.append(MissionUav(**base, arrived=False, message=p2.error))
            continue
        out.append(MissionUav(
            **base, arrived=bool(p2.miss_at_target_m <= ARRIVAL_FRACTION * straight),
            miss_at_target_m=p2.miss_at_target_m, total_time_s=p2.closest_time_s,
            path_length_m=p2.path_length_m, extra_path_m=p2.path_length_m - straight,
            extra_time_s=p2.closest_time_s - straight / s0,
            peak_overload_g=max(p2.peak_overload_g, peaks[k] or 0.0),
            max_overload_g=u.max_overload_g))
    why = None
    for m in out:
        if not m.arrived:
            why = m.message if m.message else (
                f"UAV {m.name} misses its target by {m.miss_at_target_m:.1f} m (arrival: "
                f"within {100 * ARRIVAL_FRACTION:g} % of {m.straight_length_m:.1f} m)")
            break
    for m in out:  # a peak over both phases above the limit fails the mission too
        if why is None and m.peak_overload_g is not None and m.max_overload_g is not None \
                and m.peak_overload_g > m.max_overload_g:
            why = (f"UAV {m.name} flies {m.peak_overload_g:.3f} g over both phases, above "
                   f"its limit {m.max_overload_g:g} g")
    return Mission(uavs=tuple(out), all_arrived=all(m.arrived for m in out),
                   arrival_fraction=ARRIVAL_FRACTION, success=why is None, message=why)
