"""A design report: ``designer report SCENARIO.toml --out report/``.

One command that designs (both phases), validates, flies the mission and writes
``report/index.html`` beside ``report/result.json`` and ``report/figs/*.png``: the scenario,
the conflict judgement, the allocation, the gains and figures of merit, every figure of
:mod:`designer.plots`, and one pass/fail line for tangency and overload. The page uses
relative image paths only and no script, font or style from the network, so it opens as it is.

Exit codes as ``designer design`` (CONTRACT.md section 5): 0 designed and validated (or no
conflict), 1 infeasible or failed (the report is still written, saying why), 2 bad input.
"""

from html import escape
import math
from pathlib import Path

from designer.io import dumps, write_atomic
from designer.validate import BAND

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


def verdict(data):
    """(passed, text) of the one pass/fail line: tangency and overload, both phases."""
    v = data.get("validation")
    if not data.get("conflict"):
        return False, f"FAIL: {data.get('message', 'no design')}"
    if not data["conflict"]["in_conflict"]:
        return True, f"PASS: {data.get('message', 'no conflict')}"
    if not v:
        return False, f"FAIL: {data.get('message', 'not designed')}"
    err = v.get("tangency_error")
    tang_ok = err is not None and BAND[0] <= err <= BAND[1]
    parts = [f"tangency error {_f(err and 100 * err, '+.3f')} % "
             f"({'within' if tang_ok else 'outside'} the band {100 * BAND[0]:+.1f} % .. "
             f"{100 * BAND[1]:+.1f} %; min separation {_f(v.get('min_separation_m'), '.1f')} m "
             f"of {_f(v.get('required_separation_m'), '.1f')} m)"]
    load_ok = True
    for u, p1 in zip(data["uavs"], v.get("peak_overload_g") or [None, None], strict=True):
        peaks = [p1]
        p2 = u.get("phase2") or {}
        if "peak_overload_g" in p2:
            peaks.append(p2["peak_overload_g"])
        ok = all(p is not None and p <= u["max_overload_g"] for p in peaks)
        load_ok &= ok
        parts.append(f"{u['name']} peak {' / '.join(_f(p, '.3f') for p in peaks)} g "
                     f"{'≤' if ok else '>'} {u['max_overload_g']:g} g")
    mission = data.get("mission")
    arrive_ok = True
    if mission:
        arrive_ok = bool(mission.get("all_arrived"))
        parts.append("all UAVs arrive" if arrive_ok else "not every UAV arrives")
    passed = tang_ok and load_ok and arrive_ok and bool(data.get("success"))
    return passed, f"{'PASS' if passed else 'FAIL'}: " + "; ".join(parts)


def render(data, figures, *, scenario=None):
    """The report's HTML text.

    Parameters
    ----------
    data : dict
        The design result (with phase 2 and the mission when the UAVs have targets).
    figures : dict
        Figure name -> path relative to the report (see :data:`designer.plots.FIGURES`).
    scenario : designer.scenario.Scenario, optional
        For the scenario section (the result echoes most of it).
    """
    from designer.plots import FIGURES

    name = data.get("name", "scenario")
    passed, line = verdict(data)
    h = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
         f"<title>Design report: {escape(name)}</title>", f"<style>{CSS}</style></head><body>",
         f"<h1>Design report: {escape(name)}</h1>",
         f'<p id="verdict" class="verdict {"pass" if passed else "fail"}">{escape(line)}</p>',
         f"<p>{escape(str(data.get('message', '')))} (status {escape(str(data.get('status')))}, "
         f"schema {escape(str(data.get('schema')))})</p>"]

    h.append("<h2>Scenario</h2>")
    rows = []
    for i, u in enumerate(data.get("uavs") or []):
        sc = scenario.uavs[i] if scenario is not None else None
        v = u.get("initial_velocity_mps") or [math.nan, math.nan]
        tgt = (u.get("phase2") or {}).get("target_m")
        if sc is not None and sc.target_m is not None:
            tgt = list(sc.target_m)
        rows.append([u["name"], f"({u['initial_position_m'][0]:.0f}, {u['initial_position_m'][1]:.0f})",
                     _f(math.hypot(*v), ".1f"), _deg(math.atan2(v[1], v[0]), ".2f"),
                     _f(u.get("radius_m"), ".0f"), _f(u["max_overload_g"], "g"),
                     "–" if tgt is None else f"({tgt[0]:.0f}, {tgt[1]:.0f})"])
    h.append(_table(["UAV", "position (m)", "speed (m/s)", "heading", "radius (m)",
                     "limit (g)", "target (m)"], rows))
    d = data.get("design") or {}
    h.append(f"<p>Design: objective {escape(str(d.get('objective')))}, N "
             f"{escape(_f(d.get('N')) if d.get('N') is not None else 'free in ' + str(d.get('N_bounds')))}, "
             f"b1 {escape(_f(d.get('b1')) if d.get('b1') is not None else 'free in ' + str(d.get('b1_bounds')))}"
             f", t_reach_max {escape(_f(d.get('t_reach_max_s'), 'g', ' s'))}, "
             f"refine_aim {escape(str(d.get('refine_aim')))}.</p>")

    c = data.get("conflict")
    h.append("<h2>Conflict judgement</h2>")
    if c:
        h.append(_table(["in conflict", "range (m)", "line of sight", "cone half-angle",
                         "relative speed (m/s)", "unavoided miss (m)", "time to contact (s)",
                         "time to closest approach (s)"],
                        [[_f(c["in_conflict"]), _f(c["range_m"], ".1f"),
                          _deg(c["line_of_sight_rad"]), _deg(c["cone_half_angle_rad"]),
                          _f(c["relative_speed_mps"], ".2f"), _f(c["unavoided_miss_m"], ".1f"),
                          _f(c.get("time_to_contact_s"), ".2f"),
                          _f(c.get("time_to_closest_approach_s"), ".2f")]], left=0))
    else:
        h.append("<p>Not judged.</p>")

    a = data.get("allocation") or {}
    h.append("<h2>Allocation</h2>")
    h.append(_table(["rule", "share of A", "side", "tangent", "aim correction (rad)",
                     "refine rounds"],
                    [[a.get("rule", "share"), _f(a.get("share"), ".4f"), a.get("side", "–"),
                      _deg(a.get("tangent_rad")), _f(a.get("aim_correction_rad"), ".3e"),
                      _f(a.get("refine_rounds"), "d")]], left=0))

    h.append("<h2>Gains and figures of merit</h2>")
    h.append("<h3>Phase 1: the avoidance (law on the relative velocity, CONTRACT.md §3)</h3>")
    rows = []
    for u in data.get("uavs") or []:
        g = u.get("gains") or {}
        rows.append([u["name"], _f(u.get("share"), ".4f"), _f(g.get("N"), ".4f"),
                     _f(g.get("b0"), ".5f"), _f(g.get("b1"), ".4f"), _f(g.get("c"), ".5f"),
                     _deg(u.get("theta0_rad")), _f(u.get("t_reach_s"), ".3f"),
                     _f(u.get("peak_overload_g"), ".3f"), _f(u["max_overload_g"], "g")])
    h.append(_table(["UAV", "share", "N", "b0 (rad)", "b1 (1/s)", "c (rad)", "θ0", "t_reach (s)",
                     "peak (g)", "limit (g)"], rows))
    v = data.get("validation")
    if v:
        h.append(f"<p>Flown (independent forward simulation): min separation "
                 f"{_f(v.get('min_separation_m'), '.1f')} m against the required "
                 f"{_f(v.get('required_separation_m'), '.1f')} m, tangency error "
                 f"{_f(v.get('tangency_error') and 100 * v['tangency_error'], '+.3f')} % at t = "
                 f"{_f(v.get('time_of_closest_approach_s'), '.2f')} s; peak overloads "
                 f"{escape(', '.join(_f(p, '.3f') + ' g' for p in v.get('peak_overload_g') or []))}"
                 "; " + escape(str(v.get("message", ""))) + ".</p>")
    p2rows = []
    for u in data.get("uavs") or []:
        p2 = u.get("phase2")
        if not p2:
            continue
        if "error" in p2:
            p2rows.append([u["name"]] + ["–"] * 8 + [p2["error"]])
            continue
        g = p2["gains"]
        p2rows.append([u["name"], _f(g["N"], ".4f"), _f(g["b0"], ".5f"), _f(g["b1"], ".4f"),
                       _f(g["c"], ".5f"), _f(p2["switch_time_s"], ".2f"),
                       _f(p2["speed_mps"], ".1f"), _f(p2["arrival_time_s"], ".2f"),
                       _f(p2["peak_overload_g"], ".3f"), p2.get("end", "")])
    if p2rows:
        h.append("<h3>Phase 2: back to the target (law on the UAV's heading, CONTRACT.md §3b)</h3>")
        h.append(_table(["UAV", "N", "b0 (rad)", "b1 (1/s)", "c (rad)", "switch (s)",
                         "speed (m/s)", "arrival (s)", "peak (g)", "note"], p2rows))
    mission = data.get("mission")
    if mission:
        h.append("<h3>Mission</h3>")
        rows = []
        for m in mission["uavs"]:
            rows.append([m["name"], _f(m.get("arrived")), _f(m.get("miss_at_target_m"), ".3g"),
                         _f(m.get("total_time_s"), ".2f"), _f(m.get("straight_time_s"), ".2f"),
                         _f(m.get("extra_time_s"), "+.2f"), _f(m.get("path_length_m"), ".1f"),
                         _f(m.get("extra_path_m"), "+.1f")])
        h.append(_table(["UAV", "arrived", "miss at target (m)", "total time (s)",
                         "straight time (s)", "extra time (s)", "path (m)", "extra path (m)"],
                        rows))
        h.append(f"<p>Arrived: miss at most {100 * mission['arrival_fraction']:g} % of the "
                 "straight distance to the target. Straight: flying from the initial position to "
                 "the target at the initial speed, without the conflict.</p>")

    h.append("<h2>Figures</h2>")
    if figures:
        for fig_name, rel in figures.items():
            cap = FIGURES.get(fig_name, fig_name)
            h.append(f'<figure><img src="{escape(rel)}" alt="{escape(cap)}">'
                     f"<figcaption>{escape(cap)}</figcaption></figure>")
    else:
        h.append("<p>No figures: nothing was designed to draw.</p>")
    h.append("<p><a href=\"result.json\">result.json</a> holds every number of this page.</p>")
    h.append("</body></html>")
    return "\n".join(h) + "\n"


def make_report(scenario, out_dir, *, program=None):
    """Design, validate, fly and write the report folder.

    Returns
    -------
    (DesignResult, Path)
        The design and the path of ``index.html``.
    """
    from designer.pipeline import design
    from designer.plots import write_figures

    out = Path(out_dir)
    result = design(scenario, program=program)
    data = result.data
    write_atomic(out / "result.json", dumps(data))  # an ordinary, readable file
    figures = {}
    if data.get("conflict") and len(data.get("uavs") or []) == 2:
        written = write_figures(data, out / "figs")
        figures = {k: p.relative_to(out).as_posix() for k, p in written.items()}
    index = out / "index.html"
    write_atomic(index, render(data, figures, scenario=scenario))
    return result, index


def _cmd(args):
    from designer.scenario import Scenario

    scenario = Scenario.from_toml(args.scenario)
    result, index = make_report(scenario, args.out)
    print(verdict(result.data)[1])
    print(f"report written to {index}")
    return result.exit_code


def register(subparsers):
    """Add ``designer report`` to the command line."""
    p = subparsers.add_parser(
        "report", help="design, validate, fly the mission and write an HTML report")
    p.add_argument("scenario", help="scenario file (TOML, CONTRACT.md section 1)")
    p.add_argument("--out", default="report", help="folder of the report (default report/)")
    p.set_defaults(func=_cmd)


__all__ = ["make_report", "register", "render", "verdict"]
