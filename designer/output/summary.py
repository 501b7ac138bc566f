"""The short human summary of a design that ``designer design`` prints (README: "Reading
the output")."""

from designer.gains.result import DesignResult, Status
from designer.output.headline import headline


def _fmt(x, spec):
    return "-" if x is None else format(x, spec)


def _conflict_line(c):
    alpha = c.cone_half_angle_rad
    cone = ("no cone (already within r_A + r_B)" if alpha is None or alpha != alpha
            else f"cone half-angle {alpha:.5f} rad")
    return (f"conflict: {'yes' if c.in_conflict else 'no'}; range {c.range_m:.1f} m, {cone}, "
            f"relative speed {c.relative_speed_mps:.2f} m/s, unavoided miss "
            f"{c.unavoided_miss_m:.1f} m")


def _gains_lines(result):
    a = result.allocation
    lines = [f"allocation: share {a.share:.4g} for {result.uavs[0].name}, side {a.side}, "
             f"aim correction {a.aim_correction_rad or 0.0:.2e} rad",
             f"{'UAV':<6}{'share':>7}{'N':>9}{'b0 (rad)':>12}{'b1 (1/s)':>11}{'c (rad)':>12}"
             f"{'t_reach (s)':>13}{'peak (g)':>10}{'limit (g)':>10}"]
    for u in result.uavs:
        g = u.gains
        lines.append(
            f"{u.name:<6}{_fmt(u.share, '.4f'):>7}{_fmt(g and g.N, '.4f'):>9}"
            f"{_fmt(g and g.b0, '.5f'):>12}{_fmt(g and g.b1, '.4f'):>11}"
            f"{_fmt(g and g.c, '.5f'):>12}{_fmt(u.t_reach_s, '.3f'):>13}"
            f"{_fmt(u.peak_overload_g, '.3f'):>10}{u.max_overload_g:>10g}")
    return lines


def _flown_line(result):
    v = result.validation
    if result.status is Status.NO_CONFLICT:
        return (f"flown straight: min separation {_fmt(v.min_separation_m, '.1f')} m, "
                f"required {v.required_separation_m:.1f} m: no manoeuvre needed")
    err = v.tangency_error if v.success else None
    return (f"flown: min separation {_fmt(v.min_separation_m if v.success else None, '.1f')} m "
            f"vs required {v.required_separation_m:.1f} m (tangency error "
            f"{_fmt(err and 100 * err, '+.3f')}%) at t = "
            f"{_fmt(v.time_of_closest_approach_s if v.success else None, '.2f')} s; peak overload "
            + ", ".join(_fmt(p if v.success else None, '.3f') + " g" for p in v.peak_overload_g)
            + f"; {'PASSED' if v.passed else 'NOT passed'}")


def _phase2_lines(result):
    """Phase 2 of each UAV (gains, switch, the law's end and the arrival, its peak) and the
    whole mission's peak per UAV: the avoidance's peak above is not the mission's."""
    if not any(u.phase2 is not None for u in result.uavs):
        return []
    paper = any(u.phase2 is not None and u.phase2.construction == "paper"
                for u in result.uavs)
    how = ("the paper's construction, c from the conflict point" if paper
           else "the law on each UAV's own heading")
    lines = [f"phase 2, back to the targets ({how}):",
             f"{'UAV':<6}{'N':>9}{'b0 (rad)':>12}{'b1 (1/s)':>11}{'c (rad)':>12}"
             f"{'switch (s)':>12}{'law ends (s)':>14}{'arrival (s)':>13}{'miss (m)':>10}"
             f"{'peak (g)':>10}"]
    arrival = {}
    if result.mission is not None:
        arrival = {m.name: m for m in result.mission.uavs}
    for u in result.uavs:
        p2 = u.phase2
        if p2 is None:
            continue
        if not p2.designed:
            lines.append(f"{u.name:<6}not designed: {p2.error or 'no gains'}")
            continue
        g, m = p2.gains, arrival.get(u.name)
        lines.append(
            f"{u.name:<6}{g.N:>9.4f}{g.b0:>12.5f}{g.b1:>11.4f}{g.c:>12.5f}"
            f"{_fmt(p2.switch_time_s, '.2f'):>12}{_fmt(p2.arrival_time_s, '.2f'):>14}"
            f"{_fmt(m and m.total_time_s, '.2f'):>13}"
            f"{_fmt(m and m.miss_at_target_m, '.3g'):>10}{_fmt(p2.peak_overload_g, '.3f'):>10}")
    lines.append("  law ends: the law reaches its terminal radius and the velocity is held; "
                 "arrival: closest to the target")
    if result.whole_flight is not None:
        lines.append(_whole_line(result.whole_flight))
    if result.mission is not None:
        peaks = []
        limits = {u.name: u.max_overload_g for u in result.uavs}
        for m in result.mission.uavs:
            if m.peak_overload_g is None:  # its phase 2 was not designed: no peak to give
                peaks.append(f"{m.name} phase 2 not designed (limit "
                             f"{_fmt(m.max_overload_g or limits.get(m.name), 'g')} g)")
                continue
            peaks.append(f"{m.name} {_fmt(m.peak_overload_g, '.3f')} g "
                         f"(limit {_fmt(m.max_overload_g, 'g')} g)")
        arrived = ("all UAVs arrive" if result.mission.all_arrived
                   else "not every UAV arrives: " + ", ".join(
                       m.name for m in result.mission.uavs if not m.arrived))
        lines.append("mission: peak overload over both phases " + ", ".join(peaks)
                     + f"; {arrived}")
    return lines


def summary(result: DesignResult):
    """A short human summary of a design result (what ``designer design`` prints)."""
    if not isinstance(result, DesignResult):  # a fleet (loaded only for fleets)
        from designer.output.fleet_summary import fleet_summary

        return fleet_summary(result)
    lines = [headline(result)]
    c = result.conflict
    if c is not None:
        lines.append(_conflict_line(c))
        if c.in_conflict and result.status is not Status.TOO_LATE and result.allocation:
            if result.allocation.share is not None and result.uavs:
                lines += _gains_lines(result)
    if result.validation is not None:
        lines.append(_flown_line(result))
    if result.alone:
        lines.append("if the partner flies straight: " + "; ".join(
            f"{a.uav} alone keeps {a.separation_ratio:.3f} of the required separation "
            f"({a.min_separation_m:.1f} m, {a.partner_straight} straight)" for a in result.alone))
    lines += _phase2_lines(result)
    return "\n".join(lines)


def _whole_line(w):
    """The pair over the whole flight, phase 2 included (issue 22)."""
    where = {1: "in phase 1 (the pass)", 2: "in phase 2"}.get(w.phase, "not flown")
    later = "" if w.switch_delay == 1.0 else f"; phase 2 switched {w.switch_delay:g}x as late"
    if w.min_separation_m is None:
        return f"whole flight: {w.message}"
    return (f"whole flight, phase 2 included: least separation {w.min_separation_m:.1f} m vs "
            f"required {w.required_separation_m:.1f} m ({100 * w.tangency_error:+.3f}%) "
            f"{where} at t = {w.time_of_closest_approach_s:.2f} s{later}; "
            f"{'holds' if w.passed else 'LOST: ' + w.message}")
