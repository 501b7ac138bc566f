"""The design of a 3D pair: the conflict-plane reduction (docs/space.md).

1. judge the pair with the cone in space (:func:`models.space.judge_conflict`);
2. turn v_AB onto the cone by the scenario's resolution (minimal, horizontal, vertical;
   :func:`models.space.resolve`) -- a resolution that cannot clear the cone is an infeasible
   result with the reason;
3. split the change by the share as in the plane: A's virtual relative velocity
   v_AB + share*dv, B's v_BA - (1 - share)*dv;
4. each UAV's initial and virtual relative velocities span its manoeuvre plane
   (:func:`models.space.plane_basis`); in that plane its problem *is* the paper's planar one,
   so its gains come from the same per-UAV model (:func:`designer.gains.uav.design_uav`);
5. fly both in 3D (:mod:`designer.flight.space`: each UAV's plane by the planar validation's
   adaptive RK4, or with ``validate="precise"`` both by DOP853 in 3D) and re-aim by the secant
   iteration of the planar design until the pass is inside the band (the first round of the
   construction screened by one RK4 flight, as the planar pair's: far outside the window it
   only steps the correction, and only validated rounds are answers);
6. phase 2 to the targets (:mod:`designer.gains.space_phase2`), its legs flown as the
   validation is (``"rk4"`` in each UAV's plane, or ``"precise"`` by DOP853), and the pair
   checked over the whole flight (:mod:`designer.gains.whole_flight`).
"""

import time

import numpy as np

from designer.flight.space import METHODS, SpaceUav
from designer.flight.space import fly as fly_space
from designer.flight.space import screen as screen_space
from designer.gains.pair import (
    REFINE_MAX_ROUNDS,
    REFINE_TARGET,
    REFINE_WINDOW,
    Refinement,
    uav_record,
    warm_solutions,
)
from designer.gains.result import AllocationRecord, DesignResult, Status, WarmStart
from designer.gains.space_phase2 import add_phase2
from designer.gains.uav import design_uav
from designer.gains.whole_flight import checked_phase2
from designer.solver.program import GainProgram
from models.allocation import AimGeometry
from models.angles import branch
from models.space import ResolutionError, in_plane_angle, judge_conflict, plane_basis, resolve


def _geometry(p_i, v_rel, v_new, v_frame, R):
    """The aim geometry of one UAV in its manoeuvre plane, and the plane."""
    e1, e2 = plane_basis(v_rel, v_new)
    psi0, theta0 = branch(in_plane_angle(v_rel, e1, e2), in_plane_angle(v_new, e1, e2))
    aim = p_i + R * (np.cos(theta0) * e1 + np.sin(theta0) * e2)
    geom = AimGeometry(psi0_rad=float(psi0), theta0_rad=float(theta0), aim_point_m=aim,
                       frame_velocity_mps=np.asarray(v_frame, dtype=float).copy(),
                       relative_speed_mps=float(np.linalg.norm(v_rel)), aim_distance_m=float(R))
    return geom, (e1, e2)


def _flown(d, uav, basis):
    g, s = d.geometry, d.solution
    return SpaceUav(position_m=uav.position_m, initial_velocity_mps=uav.velocity_mps,
                    max_overload_g=uav.max_overload_g,
                    gains=s.gains,
                    aim_point_m=g.aim_point_m, frame_velocity_mps=g.frame_velocity_mps,
                    relative_speed_mps=g.relative_speed_mps, theta0_rad=g.theta0_rad,
                    t_reach_s=s.t_reach_s, plane_basis=basis)


def _round(program, scenario, conflict, share, correction, starts):
    """Resolution, split, planes and both solves: (designs, bases, side, new v_AB)."""
    ua, ub = scenario.uavs
    st = scenario.design
    dv, side = resolve(conflict, st.resolution, scenario.allocation.side,
                       aim_correction_rad=correction)
    v_ab = ua.velocity_mps - ub.velocity_mps
    R = st.aim_distance_m or conflict.relative_speed_mps * conflict.time_to_contact_s
    parts = ((ua, v_ab, v_ab + share * dv, ub.velocity_mps, share),
             (ub, -v_ab, -v_ab - (1.0 - share) * dv, ua.velocity_mps, 1.0 - share))
    designs, bases = [], []
    for (u, v_rel, v_new, v_frame, sh), s0 in zip(parts, starts, strict=True):
        geom, basis = _geometry(u.position_m, v_rel, v_new, v_frame, R)
        designs.append(design_uav(program, geom, u, sh, st, start=s0))
        bases.append(basis)
    return designs, bases, side, v_ab + dv


def _result(scenario, status, message, timings, t0, **parts):
    timings["total_s"] = time.perf_counter() - t0
    return DesignResult(name=scenario.name, settings=scenario.design, status=status,
                        message=message, timings=timings, **parts)


def _records(scenario, designs, bases):
    out = []
    for u, d, basis in zip(scenario.uavs, designs, bases, strict=True):
        rec = uav_record(u, d)
        out.append(type(rec)(**{**rec.__dict__, "plane_basis": basis}))
    return tuple(out)


def _refine(program, scenario, conflict, share, warm, timings, base_alloc, t0, method):
    """Rounds of resolution, solves and 3D flight until the pass is in the window: the best
    (allocation, designs, bases, validation), or the failed :class:`DesignResult`."""
    st = scenario.design
    ref = Refinement(conflict, 0.0 if warm is None else float(warm.aim_correction_rad))
    starts = warm_solutions(st, warm, lambda: resolve(conflict, st.resolution,
                                                      scenario.allocation.side)[1])
    best = None
    for k in range(REFINE_MAX_ROUNDS if st.refine_aim else 1):
        timings["rounds"] += 1
        try:
            designs, bases, side, v_new = _round(program, scenario, conflict, share,
                                                 ref.correction, starts)
        except ResolutionError as exc:
            return _result(scenario, Status.INFEASIBLE, str(exc), timings, t0,
                           conflict=conflict, allocation=AllocationRecord(**base_alloc),
                           uavs=tuple(uav_record(u, message=f"not designed: {exc}")
                                      for u in scenario.uavs))
        alloc = AllocationRecord(**{**base_alloc, "side": side}, new_relative_velocity_mps=v_new,
                                 aim_correction_rad=ref.correction,
                                 refine_rounds=timings["rounds"])
        failed = [d for d in designs if not d.solution.success]
        if failed:
            status = (Status.INFEASIBLE if any(d.infeasible for d in failed)
                      else Status.SOLVER_FAILED)
            return _result(scenario, status, "; ".join(d.explanation for d in failed), timings,
                           t0, conflict=conflict, allocation=alloc,
                           uavs=_records(scenario, designs, bases))
        tv = time.perf_counter()
        flown = [_flown(d, u, b) for d, u, b in zip(designs, scenario.uavs, bases, strict=True)]
        if ref.screens(st, k, method) and ref.stepped_by_screen(  # as the planar pair's
                screen_space(flown, conflict.required_separation_m)):
            timings["validations"].append(time.perf_counter() - tv)
            starts = tuple(d.solution for d in designs)
            continue
        val = fly_space(flown, conflict.required_separation_m, method=method)
        timings["validations"].append(time.perf_counter() - tv)
        cand = (alloc, designs, bases, val)
        if not val.resolved:  # no flight, or one that cannot see the pass: re-aiming is blind
            return cand
        err = val.tangency_error
        if not st.refine_aim or REFINE_WINDOW[0] <= err <= REFINE_WINDOW[1]:
            return cand
        if best is None or abs(err - REFINE_TARGET) < abs(best[3].tangency_error - REFINE_TARGET):
            best = cand
        ref.step(err)
        starts = tuple(d.solution for d in designs)
    return best


def design_space(scenario, *, program=None, share=None, phase2=True, warm=None,
                 validate="rk4"):
    """Design and validate a 3D pair (module notes); never raises for a failed design.

    ``warm``: a neighbouring design's :class:`WarmStart` (sweeps): the re-aiming starts from
    its correction, and with N or b1 free IPOPT from its solutions (same side only).
    ``validate``: the validation flight, ``"rk4"`` (each UAV's plane by the planar
    validation's adaptive RK4, the default) or ``"precise"`` (both by DOP853 in 3D at tight
    tolerances, slower), as :func:`designer.gains.pair.design`'s; phase 2's legs are flown
    the same way.
    """
    t0 = time.perf_counter()
    if validate not in METHODS:
        raise ValueError(f"`validate` must be one of {METHODS}, got {validate!r}")
    program = program or GainProgram.shared()
    timings = {"solves": [], "validations": [], "rounds": 0}
    ua, ub = scenario.uavs
    st = scenario.design
    share = scenario.allocation.share if share is None else float(share)
    base_alloc = dict(rule=scenario.allocation.rule, share=share, side=scenario.allocation.side,
                      resolution=st.resolution)
    try:
        conflict = judge_conflict(ua.position_m, ua.velocity_mps, ub.position_m, ub.velocity_mps,
                                  ua.radius_m, ub.radius_m)
    except ValueError as exc:  # too late: the geometry still recorded, as in the plane
        late = judge_conflict(ua.position_m, ua.velocity_mps, ub.position_m, ub.velocity_mps,
                              ua.radius_m, ub.radius_m, inside_ok=True)
        return _result(scenario, Status.TOO_LATE, str(exc), timings, t0, conflict=late,
                       allocation=AllocationRecord(**base_alloc),
                       uavs=tuple(uav_record(u, message=f"not designed: {exc}")
                                  for u in scenario.uavs))
    if not conflict.in_conflict:
        flown = [SpaceUav(position_m=u.position_m, initial_velocity_mps=u.velocity_mps,
                          max_overload_g=u.max_overload_g) for u in scenario.uavs]
        return _result(scenario, Status.NO_CONFLICT,
                       f"no conflict: the straight-line miss {conflict.unavoided_miss_m:.1f} m "
                       f"is not below r_A + r_B = {conflict.required_separation_m:g} m; nothing "
                       "to do", timings, t0, conflict=conflict,
                       allocation=AllocationRecord(**base_alloc),
                       uavs=tuple(uav_record(u) for u in scenario.uavs),
                       validation=fly_space(flown, conflict.required_separation_m,
                                            method=validate))
    best = _refine(program, scenario, conflict, share, warm, timings, base_alloc, t0,
                   validate)
    if isinstance(best, DesignResult):  # a resolution, or a UAV, that cannot be designed
        return best
    alloc, designs, bases, val = best
    parts = dict(conflict=conflict, allocation=alloc, uavs=_records(scenario, designs, bases),
                 validation=val)
    if not val.passed:
        return _result(scenario, Status.VALIDATION_FAILED, f"validation failed: {val.message}",
                       timings, t0, **parts)
    out = _result(scenario, Status.DESIGNED, "designed and validated", timings, t0, **parts)
    out.warm = WarmStart(alloc.aim_correction_rad, tuple(d.solution for d in designs),
                         side=alloc.side)
    if phase2 and any(u.target_m is not None for u in scenario.uavs):
        flown = [_flown(d, u, b) for d, u, b in zip(designs, scenario.uavs, bases, strict=True)]
        base = out
        out = checked_phase2(base, [u.radius_m for u in scenario.uavs],
                             lambda delay: add_phase2(base, scenario, flown, program, validate,
                                                      delay))
        out.timings["total_s"] = time.perf_counter() - t0
    return out
