"""The HTML report of a fleet design: the fleet, every UAV's gains, the pairs, the figures.

Self-contained like the pair report (:mod:`designer.output.report`): relative image paths, no
script, font or style from the network.
"""

from html import escape
from pathlib import Path

from designer.files import dumps, write_atomic
from designer.gains.fleet_result import FleetResult
from designer.output.fleet_plots import FLEET_FIGURES, write_fleet_figures
from designer.output.report import CSS, _f, _table, figures_section

#: A fleet of more UAVs than this is reported as a swarm: its counts first.
SWARM_SIZE = 16


def verdict(result: FleetResult):
    """(passed, text) of the one pass/fail line."""
    ratio = result.least_ratio()
    m = result.mission
    if result.success and result.passed and m is not None and not m.success:
        return False, f"FAIL: mission failed: {m.message}"  # CONTRACT.md section 5
    if result.success and result.passed:
        return True, (f"PASS: every pair at or beyond its required separation (least "
                      f"{_f(ratio, '.5f')} of required), binding pairs tangent, overloads "
                      "within limits")
    return False, f"FAIL: {result.message}"


def render(result: FleetResult, figures, *, extra=()):
    """The report's HTML text."""
    passed, line = verdict(result)
    h = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
         f"<title>Fleet report: {escape(result.name)}</title>",
         f"<style>{CSS}</style></head><body>",
         f"<h1>Fleet report: {escape(result.name)}</h1>",
         f'<p id="verdict" class="verdict {"pass" if passed else "fail"}">{escape(line)}</p>',
         f"<p>{escape(result.message)} (status {escape(str(result.status))}, schema "
         f"{escape(result.schema)})</p>"]
    swarm = len(result.uavs) > SWARM_SIZE
    shown = result.uavs
    if swarm:  # a swarm: its counts first; only the manoeuvring UAVs unless it failed
        c = result.counts()
        h += ["<h2>Counts</h2>", _table(["what", "how many"], [
            ["UAVs", str(c["uavs"])], ["manoeuvring UAVs", str(c["manoeuvring"])],
            ["pairs that can meet in the horizon (listed)",
             f"{c['reachable_pairs']} of {c['all_pairs']}"],
            ["pairs in conflict at t0", str(c["conflicts"])],
            ["clusters", str(c["clusters"])], ["binding pairs", str(c["binding_pairs"])],
            ["pairs below their required separation", str(c["too_close"])],
            ["least separation / required", _f(c["least_ratio"], ".5f")],
            ["largest peak overload (g)", _f(c["peak_overload_g"], ".3f")]])]
        if result.success:
            shown = [u for u in result.uavs if u.manoeuvres]
    h.append("<h2>UAVs</h2>")
    if swarm and len(shown) < len(result.uavs):
        h.append(f"<p>The {len(shown)} manoeuvring UAVs; the other "
                 f"{len(result.uavs) - len(shown)} keep their velocity (result.json lists "
                 "every one).</p>")
    rows = []
    for u in shown:
        g = u.gains
        rows.append([u.name, "yes" if u.cooperative else "no", _f(u.importance, "g"),
                     _f(u.radius_m, ".0f"), _f(g and g.N, ".4f"), _f(g and g.b0, ".5f"),
                     _f(g and g.b1, ".4f"), _f(g and g.c, ".5f"), _f(u.t_reach_s, ".3f"),
                     _f(u.peak_overload_g, ".3f"), _f(u.max_overload_g, "g"),
                     u.message or ""])
    h.append(_table(["UAV", "cooperative", "importance", "radius (m)", "N", "b0 (rad)",
                     "b1 (1/s)", "c (rad)", "t_reach (s)", "peak (g)", "limit (g)", "note"],
                    rows))
    h.append("<h2>Pairs</h2>")
    rows = [[f"{p.uavs[0]}–{p.uavs[1]}", _f(p.in_conflict), _f(p.binding),
             _f(p.min_separation_m, ".1f"), _f(p.required_separation_m, ".1f"),
             _f(p.tangency_error and 100 * p.tangency_error, "+.3f", " %"),
             _f(p.time_of_closest_approach_s, ".2f")]
            for p in result.pairs if p.in_conflict or p.binding]
    h.append(_table(["pair", "in conflict at t0", "binding", "min separation (m)",
                     "required (m)", "error", "at t (s)"], rows))
    if result.mission is not None:
        rows = []
        for u in result.uavs:
            p2 = u.phase2
            if p2 is None:
                continue
            m = next(x for x in result.mission.uavs if x.name == u.name)
            rows.append([u.name, _f(p2.switch_time_s, ".2f"), _f(p2.arrival_time_s, ".2f"),
                         _f(p2.closest_time_s, ".2f"), _f(m.miss_at_target_m, ".3g"),
                         _f(p2.peak_overload_g, ".3f"), _f(m.arrived), p2.error or ""])
        h += ["<h2>Phase 2 and mission</h2>",
              _table(["UAV", "switch (s)", "law ends (s)", "closest to the target (s)",
                      "miss (m)", "peak (g)", "arrived", "note"], rows),
              "<p>Every pair is checked over the whole flight, phase 2 included.</p>"]
    h += list(extra)  # further sections (a dispersion campaign)
    h += figures_section(figures, FLEET_FIGURES)
    h.append('<p><a href="result.json">result.json</a> holds every number of this page.</p>')
    h.append("</body></html>")
    return "\n".join(h) + "\n"


def write_fleet_report(result: FleetResult, out_dir, *, extra=()):
    """Write ``index.html``, ``result.json`` and ``figs/`` of a fleet; returns index's path."""
    out = Path(out_dir)
    write_atomic(out / "result.json", dumps(result.to_dict()))
    figures = {}
    if result.uavs:
        written = write_fleet_figures(result, out / "figs")
        figures = {k: p.relative_to(out).as_posix() for k, p in written.items()}
    index = out / "index.html"
    write_atomic(index, render(result, figures, extra=extra))
    return index
