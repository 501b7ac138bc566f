"""The printed summary of a fleet design: one line per UAV, then the pairs that matter.

A swarm (more than :data:`SWARM_SIZE` UAVs) leads with counts instead -- conflicts, clusters,
binding pairs, the least separation ratio, the peaks -- and lists its UAVs only when asked
(``list_uavs=True``, ``designer design --uavs``) or when the design failed.
"""

from designer.gains.fleet_result import FleetResult
from designer.output.headline import headline


def _fmt(x, spec):
    return "-" if x is None else format(x, spec)


def _pct(e):
    return "-" if e is None else f"{100 * e:+.3f}%"


def _phase(result, p):
    """" in phase 2" when the pair's closest approach is after the first switch of either of
    its UAVs (the whole flight is checked, phase 2 included), else ""."""
    t = p.time_of_closest_approach_s
    sw = [u.phase2.switch_time_s for u in result.uavs if u.name in p.uavs
          and u.phase2 is not None and u.phase2.switch_time_s is not None
          and u.phase2.gains is not None]
    if t is None or not sw or t <= min(sw) + 1e-6 * max(1.0, min(sw)):
        return ""
    return " in phase 2"


#: A fleet of more UAVs than this is summarised by counts (module notes).
SWARM_SIZE = 16
#: A swarm's summary lists at most this many pairs of each kind (the closest first).
SWARM_PAIRS = 10


def fleet_summary(result: FleetResult, *, list_uavs=None):
    """One line per UAV (gains, t_reach, peak g), then the conflicting and binding pairs
    (min separation vs required, error, time), then the closest pair that neither conflicted
    nor binds. A swarm: counts first (module notes); ``list_uavs`` True lists every UAV and
    pair all the same, False never (default: on failure only)."""
    if len(result.uavs) > SWARM_SIZE and not list_uavs and (result.success
                                                             or list_uavs is False):
        return swarm_summary(result)
    if len(result.uavs) > SWARM_SIZE:
        return swarm_summary(result) + "\n" + _listing(result)
    return _listing(result)


def _ratio(p):
    return (p.min_separation_m / p.required_separation_m if p.min_separation_m is not None
            else float("inf"))


def swarm_summary(result: FleetResult):
    """A swarm's counts, its closest pairs and its verdict (module notes)."""
    c = result.counts()
    sc = (result.allocation or {}).get("screening", {})
    horizon = f" within {sc['horizon_s']:g} s" if "horizon_s" in sc else ""
    peaks = [(p, u) for p, u in zip(result.peaks if result.peaks is not None
                                    else result.phase1_peaks, result.uavs, strict=False)
             if p is not None]
    top = max(peaks, key=lambda pu: pu[0] / pu[1].max_overload_g, default=None)
    if c["peak_overload_g"] is None:  # not flown: no UAV to name
        top = None
    lines = [headline(result),
             f"swarm of {c['uavs']} UAVs ({c['manoeuvring']} manoeuvre): "
             f"{c['reachable_pairs']} of {c['all_pairs']} pairs can meet{horizon}, "
             f"{c['conflicts']} in conflict at t0, {c['clusters']} "
             f"cluster{'' if c['clusters'] == 1 else 's'}"
             + (f" (largest {sc['largest_cluster']} UAVs)" if "largest_cluster" in sc else ""),
             f"binding pairs {c['binding_pairs']}, pairs too close {c['too_close']}; least "
             f"separation / required {_fmt(c['least_ratio'], '.5f')}; peak "
             f"{_fmt(c['peak_overload_g'], '.3f')} g"
             + (f" ({top[1].name}, limit {top[1].max_overload_g:g} g)" if top else "")]
    bad = sorted((p for p in result.pairs if p.tangency_error is not None
                  and p.tangency_error < -0.001), key=_ratio)
    if bad:
        lines.append(f"pairs below their required separation ({len(bad)}):")
        lines += [f"  {p.uavs[0]}-{p.uavs[1]} at {_pct(p.tangency_error)} at t = "
                  f"{_fmt(p.time_of_closest_approach_s, '.2f')} s" for p in bad[:SWARM_PAIRS]]
    binding = sorted((p for p in result.pairs if p.binding), key=_ratio)
    if binding:
        some = f" ({SWARM_PAIRS} of {len(binding)})" if len(binding) > SWARM_PAIRS else ""
        lines.append(f"closest binding pairs{some}:")
        lines += [f"  {p.uavs[0]}-{p.uavs[1]}: {_fmt(p.min_separation_m, '.1f')} m vs "
                  f"{p.required_separation_m:.1f} m ({_pct(p.tangency_error)})"
                  for p in binding[:SWARM_PAIRS]]
    if result.pairs and result.pairs[0].min_separation_m is not None:
        lines.append(f"flown: {'PASSED' if result.passed else 'NOT passed'}"
                     + ("" if result.passed else f": {result.validation_message}")
                     + ("" if not result.success else "  (every UAV: designer design --uavs)"))
    return "\n".join(lines)


def _listing(result: FleetResult):
    """A small fleet's summary (every UAV, the pairs that matter)."""
    n_conf = sum(p.in_conflict for p in result.pairs)
    n_bind = sum(p.binding for p in result.pairs)
    lines = [headline(result),
             f"fleet of {len(result.uavs)} UAVs, {len(result.pairs)} pairs: {n_conf} in conflict "
             f"at t0, {n_bind} binding; least separation / required "
             f"{_fmt(result.least_ratio(), '.5f')}",
             f"{'UAV':<6}{'N':>8}{'b0 (rad)':>11}{'b1 (1/s)':>10}{'c (rad)':>11}"
             f"{'t_reach (s)':>13}{'peak (g)':>10}{'limit (g)':>10}  note"]
    for u in result.uavs:
        g = u.gains
        note = "" if g is not None else (u.message or "")
        lines.append(f"{u.name:<6}{_fmt(g and g.N, '.4f'):>8}{_fmt(g and g.b0, '.5f'):>11}"
                     f"{_fmt(g and g.b1, '.4f'):>10}{_fmt(g and g.c, '.5f'):>11}"
                     f"{_fmt(u.t_reach_s, '.3f'):>13}{_fmt(u.peak_overload_g, '.3f'):>10}"
                     f"{u.max_overload_g:>10g}  {note}")
    listed = [p for p in result.pairs if p.in_conflict or p.binding]
    if listed:
        lines.append("pairs in conflict or binding:")
    for p in listed:
        lines.append(f"  {p.uavs[0]}-{p.uavs[1]}: {'binding' if p.binding else 'not binding'}"
                     f"{', in conflict at t0' if p.in_conflict else ''}; min separation "
                     f"{_fmt(p.min_separation_m, '.1f')} m vs required "
                     f"{p.required_separation_m:.1f} m ({_pct(p.tangency_error)})"
                     f"{_phase(result, p)} at t = {_fmt(p.time_of_closest_approach_s, '.2f')} s")
    others = [p for p in result.pairs if not (p.in_conflict or p.binding)
              and p.min_separation_m is not None]
    if others:
        p = min(others, key=lambda q: q.min_separation_m / q.required_separation_m)
        lines.append(f"closest other pair: {p.uavs[0]}-{p.uavs[1]} at "
                     f"{p.min_separation_m:.1f} m vs required {p.required_separation_m:.1f} m "
                     f"({_pct(p.tangency_error)}){_phase(result, p)} at t = "
                     f"{p.time_of_closest_approach_s:.2f} s")
    with_p2 = [u for u in result.uavs if u.phase2 is not None]
    if with_p2:
        lines.append("phase 2, back to the targets:")
        for u in with_p2:
            p2 = u.phase2
            if p2.error:
                lines.append(f"  {u.name}: {p2.error}")
                continue
            lines.append(f"  {u.name}: switch at {p2.switch_time_s:.2f} s, law ends "
                         f"{p2.arrival_time_s:.2f} s, closest to the target at "
                         f"{p2.closest_time_s:.2f} s, miss {p2.miss_at_target_m:.3g} m, "
                         f"peak {p2.peak_overload_g:.3f} g (limit {u.max_overload_g:g} g)")
        if result.mission is not None:
            lines.append("mission: " + ("all UAVs arrive" if result.mission.all_arrived
                                        else "not every UAV arrives: " + ", ".join(
                                            m.name for m in result.mission.uavs
                                            if not m.arrived))
                         + "; pairs checked over the whole flight")
    if result.pairs and result.pairs[0].min_separation_m is not None:
        lines.append(f"flown: {'PASSED' if result.passed else 'NOT passed'}"
                     + ("" if result.passed else f": {result.validation_message}"))
    return "\n".join(lines)
