"""A table's answer as a result file (``designer lookup``, CONTRACT section 7; docs/tables.md).

The answer of :meth:`~designer.sweeps.tables.gaintable.GainTable.answer` becomes a
:class:`~designer.gains.result.DesignResult` of the design schema: the answered gains of both
UAVs, their aim points, angles and t_reach, and as ``validation`` the designer's own flight of
those gains (not of a fresh design). Nothing is solved: each UAV's ``solver`` entry says
``table_lookup``, 0 iterations. ``status`` is ``designed`` when the answered gains pass (band
and g-limits), ``validation_failed`` when they do not, and ``infeasible`` when the table
refuses the encounter (outside it and its mirror image, a cell without designs on the tangent
taken, an uncertified cell, no conflict to resolve); ``message`` says why.

The result file adds the key ``lookup`` (:func:`lookup_record`).
"""

import math

from designer.gains.result import (
    AllocationRecord,
    DesignResult,
    SolverRecord,
    Status,
    UavRecord,
)

#: The solver entry of an answered UAV: nothing was solved.
SOLVER = dict(success=True, status="table_lookup", iterations=0, solve_time_s=None,
              message="answered by a gain table, not solved")


def lookup_result(table, scenario):
    """(DesignResult, lookup record) of ``table``'s answer for ``scenario``.

    Never raises for a refused lookup: the result says ``infeasible`` with the reason, and the
    record has ``refused`` set (the cell and certification empty).
    """
    conflict = _conflict(scenario)
    try:
        answer = table.answer(scenario)
    except ValueError as exc:
        reason = f"lookup refused: {exc}"
        uavs = tuple(UavRecord(name=u.name, initial_position_m=u.position_m,
                               initial_velocity_mps=u.velocity_mps,
                               max_overload_g=u.max_overload_g, radius_m=u.radius_m,
                               message="not answered") for u in scenario.uavs)
        result = DesignResult(name=scenario.name, settings=scenario.design, conflict=conflict,
                              allocation=AllocationRecord(rule="share",
                                                          share=scenario.allocation.share,
                                                          side=scenario.allocation.side),
                              uavs=uavs, status=Status.INFEASIBLE, message=reason)
        return result, lookup_record(table, None, refused=reason)
    val = answer.validation
    share = scenario.allocation.share
    peaks = val.peak_overload_g if val.success else [None, None]
    uavs = tuple(_uav(u, answer.uavs[tag], sh, pk) for tag, u, sh, pk in
                 zip("AB", scenario.uavs, (share, 1.0 - share), peaks, strict=True))
    cert = table.certification(answer.cell)
    if val.passed:
        status, message = Status.DESIGNED, "answered by the table and validated"
    else:
        status, message = Status.VALIDATION_FAILED, (f"the answered gains do not pass: "
                                                     f"{val.message}")
    alloc = AllocationRecord(rule="share", share=share, side=answer.side,
                             aim_correction_rad=answer.aim_correction_rad)
    result = DesignResult(name=scenario.name, settings=scenario.design, conflict=conflict,
                          allocation=alloc, uavs=uavs, validation=val, status=status,
                          message=message)
    return result, lookup_record(table, answer, certification=cert)


def lookup_record(table, answer, *, refused=None, certification=None):
    """The result file's ``lookup`` key (CONTRACT section 7)."""
    cert = certification or {}
    return {
        "table": table.path,
        "cell": None if answer is None else {k: [float(a), float(b)]
                                             for k, (a, b) in answer.cell.items()},
        "mirrored": None if answer is None else bool(answer.mirrored),
        "side": None if answer is None else answer.side,
        "certified": bool(cert.get("certified", False)),
        "cell_worst_tangency_error": cert.get("worst_tangency_error"),
        "cell_worst_overload_ratio": cert.get("worst_overload_ratio"),
        "refused": refused,
    }


def _uav(u, a, share, peak):
    """The result entry of UAV ``u`` answered with ``a`` (:meth:`GainTable.gains_for`), its
    peak overload the flown one (nothing was solved)."""
    from models.law import OffsetGains

    g = a["gains"]
    extra = {"plane_basis": tuple(a["plane_basis"])} if "plane_basis" in a else {}
    return UavRecord(name=u.name, initial_position_m=u.position_m,
                     initial_velocity_mps=u.velocity_mps, max_overload_g=u.max_overload_g,
                     radius_m=u.radius_m, designed=True, share=share,
                     gains=OffsetGains(N=float(g["N"]), b0=float(g["b0"]), b1=float(g["b1"]),
                                       c=float(g["c"])),
                     psi0_rad=float(a["psi0_rad"]), theta0_rad=float(a["theta0_rad"]),
                     aim_point_m=a["aim_point_m"], frame_velocity_mps=a["frame_velocity_mps"],
                     relative_speed_mps=float(a["relative_speed_mps"]),
                     aim_distance_m=float(a["aim_distance_m"]), t_reach_s=float(a["t_reach_s"]),
                     peak_overload_g=None if peak is None else float(peak),
                     solver=SolverRecord(**SOLVER), **extra)


def _conflict(scenario):
    """The cone judgement at t0 (None when it cannot be made: already too close)."""
    ua, ub = scenario.uavs
    args = (ua.position_m, ua.velocity_mps, ub.position_m, ub.velocity_mps, ua.radius_m,
            ub.radius_m)
    try:
        if scenario.dimension == 3:
            from models.space import judge_conflict
        else:
            from models.cone import judge_conflict
        c = judge_conflict(*args)
    except ValueError:
        return None
    return c if all(math.isfinite(x) for x in (c.range_m,)) else None
