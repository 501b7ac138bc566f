"""The short human summary of a design that ``designer design`` prints (README: "Reading
the output")."""

from designer.gains.fleet_result import FleetResult
from designer.gains.result import DesignResult, Status
from designer.output.fleet_summary import fleet_summary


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


def summary(result: DesignResult):
    """A short human summary of a design result (what ``designer design`` prints)."""
    if isinstance(result, FleetResult):
        return fleet_summary(result)
    lines = [f"scenario {result.name}: {result.message}"]
    c = result.conflict
    if c is not None:
        lines.append(_conflict_line(c))
        if c.in_conflict and result.status is not Status.TOO_LATE and result.allocation:
            if result.allocation.share is not None and result.uavs:
                lines += _gains_lines(result)
    if result.validation is not None:
        lines.append(_flown_line(result))
    return "\n".join(lines)
