"""A design report: ``designer report SCENARIO.toml --out report/``.

The command designs (both phases), validates, flies the mission and writes
``report/index.html`` beside ``report/result.json`` and ``report/figs/*.png``: the scenario,
the conflict judgement, the allocation, the gains and figures of merit, every figure of
:mod:`designer.output.plots`, and one pass/fail line for tangency and overload. The page uses
relative image paths only and no script, font or style from the network, so it opens as it is.

Exit codes as ``designer design`` (docs/cli.md): 0 designed and validated (or no
conflict), 1 infeasible or failed (the report is still written, saying why), 2 bad input.
"""

import math
from html import escape
from pathlib import Path

from designer.files import dumps, write_atomic
from designer.flight.validate import BAND
from designer.gains.result import DesignResult
from designer.output.plots import FIGURES, write_figures

#: The files of a report folder besides ``figs/``.
REPORT_FILES = ("index.html", "result.json")

CSS = """
body { font-family: sans-serif; max-width: 70em; margin: 1em auto; padding: 0 1em; color: #222; }
table { border-collapse: collapse; margin: 0.5em 0 1em; }
th, td { border: 1px solid #bbb; padding: 0.2em 0.6em; text-align: right; }
th { background: #eee; } td.l, th.l { text-align: left; }
.verdict { font-size: 1.2em; font-weight: bold; padding: 0.4em 0.6em; }
.pass { background: #dfd; color: #060; } .fail { background: #fdd; color: #900; }
figure { margin: 1em 0; } figure img { max-width: 100%; border: 1px solid #ddd; }
figcaption { font-size: 0.9em; color: #555; }
"""


def _f(x, spec=".4g", unit=""):
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "–"
    if isinstance(x, bool):
        return "yes" if x else "no"
    return f"{format(x, spec)}{unit}"


def _deg(rad, spec=".4f"):
    return "–" if rad is None else f"{format(math.degrees(rad), spec)}°"


def _table(head, rows, *, left=1):
    """An HTML table; the first ``left`` columns are left-aligned."""
    out = ["<table>", "<tr>" + "".join(
        f'<th class="{"l" if i < left else ""}">{escape(h)}</th>' for i, h in enumerate(head))
        + "</tr>"]
    for r in rows:
        out.append("<tr>" + "".join(
            f'<td class="{"l" if i < left else ""}">{escape(str(c))}</td>'
            for i, c in enumerate(r)) + "</tr>")
    out.append("</table>")
    return "\n".join(out)


def verdict(result: DesignResult):
    """(passed, text) of the one pass/fail line: tangency and overload, both phases."""
    v = result.validation
    if result.conflict is None:
        return False, f"FAIL: {result.message or 'no design'}"
    if not result.conflict.in_conflict:
        return True, f"PASS: {result.message or 'no conflict'}"
    if v is None:
        return False, f"FAIL: {result.message or 'not designed'}"
    err = v.tangency_error if v.success else None
    tang_ok = err is not None and BAND[0] <= err <= BAND[1]
    parts = [f"tangency error {_f(err and 100 * err, '+.3f')} % "
             f"({'within' if tang_ok else 'outside'} the band {100 * BAND[0]:+.1f} % .. "
             f"{100 * BAND[1]:+.1f} %; min separation {_f(v.min_separation_m, '.1f')} m "
             f"of {_f(v.required_separation_m, '.1f')} m)"]
    load_ok = True
    for u, p1 in zip(result.uavs, v.peak_overload_g, strict=True):
        peaks = [p1]
        if u.phase2 is not None and u.phase2.peak_overload_g is not None:
            peaks.append(u.phase2.peak_overload_g)
        ok = all(p is not None and math.isfinite(p) and p <= u.max_overload_g for p in peaks)
        load_ok &= ok
        parts.append(f"{u.name} peak {' / '.join(_f(p, '.3f') for p in peaks)} g "
                     f"{'≤' if ok else '>'} {u.max_overload_g:g} g")
    arrive_ok = True
    if result.mission is not None:  # CONTRACT.md section 5: the whole mission
        arrive_ok = bool(result.mission.all_arrived and result.mission.success)
        parts.append("all UAVs arrive" if result.mission.all_arrived else
                     "not every UAV arrives: " + ", ".join(
                         m.name for m in result.mission.uavs if not m.arrived))
        if not result.mission.success and result.mission.message:
            parts.append(f"mission failed: {result.mission.message}")
    if result.whole_flight is not None:
        w = result.whole_flight
        parts.append("whole flight holds its separation" if w.passed
                     else f"whole flight: {w.message}")
    passed = tang_ok and load_ok and arrive_ok and result.success
    return passed, f"{'PASS' if passed else 'FAIL'}: " + "; ".join(parts)


def _xy(p):
    return "–" if p is None else f"({p[0]:.0f}, {p[1]:.0f})"


def _scenario_section(result, scenario):
    rows = []
    for i, u in enumerate(result.uavs):
        v = u.initial_velocity_mps
        tgt = None if u.phase2 is None else u.phase2.target_m
        if scenario is not None and scenario.uavs[i].target_m is not None:
            tgt = scenario.uavs[i].target_m
        rows.append([u.name, _xy(u.initial_position_m), _f(math.hypot(*v), ".1f"),
                     _deg(math.atan2(v[1], v[0]), ".2f"), _f(u.radius_m, ".0f"),
                     _f(u.max_overload_g, "g"), _xy(tgt)])
    d = result.settings
    free = {k: (_f(x) if x is not None else f"free in {list(b)}")
            for k, x, b in (("N", d.N, d.N_bounds), ("b1", d.b1, d.b1_bounds))}
    return ["<h2>Scenario</h2>",
            _table(["UAV", "position (m)", "speed (m/s)", "heading", "radius (m)", "limit (g)",
                    "target (m)"], rows),
            f"<p>Design: objective {escape(d.objective)}, N {escape(free['N'])}, "
            f"b1 {escape(free['b1'])}, t_reach_max {escape(_f(d.t_reach_max_s, 'g', ' s'))}, "
            f"refine_aim {escape(str(d.refine_aim))}.</p>"]


def _conflict_section(result):
    c = result.conflict
    out = ["<h2>Conflict judgement</h2>"]
    if c is None:
        return out + ["<p>Not judged.</p>"]
    out.append(_table(["in conflict", "range (m)", "line of sight", "cone half-angle",
                       "relative speed (m/s)", "unavoided miss (m)", "time to contact (s)",
                       "time to closest approach (s)"],
                      [[_f(c.in_conflict), _f(c.range_m, ".1f"), _deg(c.line_of_sight_rad),
                        _deg(c.cone_half_angle_rad), _f(c.relative_speed_mps, ".2f"),
                        _f(c.unavoided_miss_m, ".1f"), _f(c.time_to_contact_s, ".2f"),
                        _f(c.time_to_closest_approach_s, ".2f")]], left=0))
    return out


def _allocation_section(result):
    a = result.allocation
    row = ["–"] * 6 if a is None else [
        a.rule, _f(a.share, ".4f"), a.side, _deg(a.tangent_rad), _f(a.aim_correction_rad, ".3e"),
        _f(a.refine_rounds, "d")]
    return ["<h2>Allocation</h2>",
            _table(["rule", "share of A", "side", "tangent", "aim correction (rad)",
                    "refine rounds"], [row], left=0)]


def _phase1_section(result):
    rows = []
    for u in result.uavs:
        g = u.gains
        rows.append([u.name, _f(u.share, ".4f"), _f(g and g.N, ".4f"), _f(g and g.b0, ".5f"),
                     _f(g and g.b1, ".4f"), _f(g and g.c, ".5f"), _deg(u.theta0_rad),
                     _f(u.t_reach_s, ".3f"), _f(u.peak_overload_g, ".3f"),
                     _f(u.max_overload_g, "g")])
    out = ["<h3>Phase 1: the avoidance (law on the relative velocity, docs/law.md)</h3>",
           _table(["UAV", "share", "N", "b0 (rad)", "b1 (1/s)", "c (rad)", "θ0", "t_reach (s)",
                   "peak (g)", "limit (g)"], rows)]
    v = result.validation
    if v is not None:
        err = v.tangency_error if v.success else None
        out.append(f"<p>Flown (independent forward simulation): min separation "
                   f"{_f(v.min_separation_m, '.1f')} m against the required "
                   f"{_f(v.required_separation_m, '.1f')} m, tangency error "
                   f"{_f(err and 100 * err, '+.3f')} % at t = "
                   f"{_f(v.time_of_closest_approach_s, '.2f')} s; peak overloads "
                   f"{escape(', '.join(_f(p, '.3f') + ' g' for p in v.peak_overload_g))}"
                   "; " + escape(v.message) + ".</p>")
    return out


def _phase2_section(result):
    rows = []
    for u in result.uavs:
        p2 = u.phase2
        if p2 is None:
            continue
        if p2.error is not None:
            rows.append([u.name] + ["–"] * 8 + [p2.error])
            continue
        g = p2.gains
        rows.append([u.name, _f(g.N, ".4f"), _f(g.b0, ".5f"), _f(g.b1, ".4f"), _f(g.c, ".5f"),
                     _f(p2.switch_time_s, ".2f"), _f(p2.speed_mps, ".1f"),
                     _f(p2.arrival_time_s, ".2f"), _f(p2.peak_overload_g, ".3f"), p2.end or ""])
    if not rows:
        return []
    return ["<h3>Phase 2: back to the target (law on the UAV's heading, docs/law.md)</h3>",
            _table(["UAV", "N", "b0 (rad)", "b1 (1/s)", "c (rad)", "switch (s)", "speed (m/s)",
                    "law ends (s)", "peak (g)", "note"], rows),
            "<p>Law ends: the time the phase-2 law reaches its terminal radius around the "
            "target; from there the UAV holds its velocity. Its arrival (closest to the target) "
            "is in the mission table below.</p>"]


def _mission_section(result):
    mission = result.mission
    if mission is None:
        return []
    rows = [[m.name, _f(m.arrived), _f(m.miss_at_target_m, ".3g"), _f(m.total_time_s, ".2f"),
             _f(m.straight_time_s, ".2f"), _f(m.extra_time_s, "+.2f"),
             _f(m.path_length_m, ".1f"), _f(m.extra_path_m, "+.1f")] for m in mission.uavs]
    return ["<h3>Mission</h3>",
            _table(["UAV", "arrived", "miss at target (m)", "arrival at target (s)",
                    "straight time (s)", "extra time (s)", "path (m)", "extra path (m)"], rows),
            f"<p>Arrived: miss at most {100 * mission.arrival_fraction:g} % of the straight "
            "distance to the target. Arrival at target: the time of the closest point to the "
            "target (after the phase-2 law has ended at its terminal radius). Straight: flying "
            "from the initial position to the target at the initial speed, without the "
            "conflict.</p>"]


def figures_section(figures, captions=FIGURES):
    """The figures of a report (name -> relative path) with their captions."""
    out = ["<h2>Figures</h2>"]
    if not figures:
        return out + ["<p>No figures: nothing was designed to draw.</p>"]
    for fig_name, rel in figures.items():
        cap = captions.get(fig_name, fig_name)
        out.append(f'<figure><img src="{escape(rel)}" alt="{escape(cap)}">'
                   f"<figcaption>{escape(cap)}</figcaption></figure>")
    return out


def render(result: DesignResult, figures, *, scenario=None, extra=()):
    """The report's HTML text.

    Parameters
    ----------
    result : DesignResult
        The design (with phase 2 and the mission when the UAVs have targets).
    figures : dict
        Figure name -> path relative to the report (see :data:`designer.output.plots.FIGURES`).
    scenario : designer.inputs.scenario.Scenario, optional
        For the scenario section (the result echoes most of it).
    extra : sequence of str
        HTML lines of further sections (a dispersion campaign), before the figures.
    """
    name = result.name
    passed, line = verdict(result)
    h = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
         f"<title>Design report: {escape(name)}</title>", f"<style>{CSS}</style></head><body>",
         f"<h1>Design report: {escape(name)}</h1>",
         f'<p id="verdict" class="verdict {"pass" if passed else "fail"}">{escape(line)}</p>',
         f"<p>{escape(result.message)} (status {escape(str(result.status))}, "
         f"schema {escape(result.schema)})</p>"]
    h += _scenario_section(result, scenario)
    h += _conflict_section(result)
    h += _allocation_section(result)
    h += ["<h2>Gains and figures of merit</h2>"]
    h += _phase1_section(result) + _phase2_section(result) + _mission_section(result)
    from designer.output.dispersion_report import section  # a robust design's dispersion

    h += section(result)
    h += list(extra)
    h += figures_section(figures)
    h.append("<p><a href=\"result.json\">result.json</a> holds every number of this page.</p>")
    h.append("</body></html>")
    return "\n".join(h) + "\n"


def write_report(result: DesignResult, out_dir, *, scenario=None, extra=()):
    """Write the report folder of a design: ``index.html``, ``result.json``, ``figs/``.

    Returns
    -------
    Path
        The path of ``index.html``.
    """
    out = Path(out_dir)
    write_atomic(out / "result.json", dumps(result.to_dict()))  # an ordinary, readable file
    figures = {}
    if result.conflict is not None and len(result.uavs) == 2:
        written = write_figures(result, out / "figs")
        figures = {k: p.relative_to(out).as_posix() for k, p in written.items()}
    index = out / "index.html"
    write_atomic(index, render(result, figures, scenario=scenario, extra=extra))
    return index


__all__ = ["REPORT_FILES", "render", "verdict", "write_report"]
