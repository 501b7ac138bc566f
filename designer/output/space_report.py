"""The HTML report of a 3D pair design (self-contained, like the planar report)."""

from html import escape
from pathlib import Path

from designer.files import dumps, write_atomic
from designer.gains.result import DesignResult
from designer.output.report import CSS, _f, _table, figures_section
from designer.output.space_plots import SPACE_FIGURES, write_space_figures


def verdict(result: DesignResult):
    v = result.validation
    if not result.success or v is None or not v.success:
        return False, f"FAIL: {result.message}"
    m = result.mission
    arrive = m is None or (m.all_arrived and m.success)  # CONTRACT.md section 5
    ok = v.passed and arrive
    return ok, (f"{'PASS' if ok else 'FAIL'}: tangency error {100 * v.tangency_error:+.3f} % "
                f"(min separation {v.min_separation_m:.1f} m of {v.required_separation_m:.1f} m), "
                f"peaks {', '.join(f'{p:.3f} g' for p in v.peak_overload_g)}"
                + ("" if m is None else
                   ("; all UAVs arrive" if arrive else f"; mission failed: {m.message}")))


def render(result: DesignResult, figures, *, extra=()):
    passed, line = verdict(result)
    c, a = result.conflict, result.allocation
    h = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
         f"<title>3D design report: {escape(result.name)}</title>",
         f"<style>{CSS}</style></head><body>",
         f"<h1>3D design report: {escape(result.name)}</h1>",
         f'<p id="verdict" class="verdict {"pass" if passed else "fail"}">{escape(line)}</p>',
         f"<p>{escape(result.message)} (status {escape(str(result.status))}, schema "
         f"{escape(result.schema)})</p>", "<h2>Conflict and resolution</h2>"]
    if c is not None:
        h.append(_table(["in conflict", "range (m)", "cone half-angle (rad)",
                         "relative speed (m/s)", "unavoided miss (m)", "resolution", "side",
                         "share of A", "aim correction (rad)"],
                        [[_f(c.in_conflict), _f(c.range_m, ".1f"), _f(c.cone_half_angle_rad, ".5f"),
                          _f(c.relative_speed_mps, ".2f"), _f(c.unavoided_miss_m, ".1f"),
                          a.resolution or "–", a.side, _f(a.share, ".4f"),
                          _f(a.aim_correction_rad, ".3e")]], left=0))
    rows = []
    for u in result.uavs:
        g = u.gains
        basis = "–" if u.plane_basis is None else " / ".join(
            "(" + ", ".join(f"{x:.3f}" for x in e) + ")" for e in u.plane_basis)
        rows.append([u.name, _f(g and g.N, ".4f"), _f(g and g.b0, ".5f"), _f(g and g.b1, ".4f"),
                     _f(g and g.c, ".5f"), _f(u.t_reach_s, ".3f"), _f(u.peak_overload_g, ".3f"),
                     _f(u.max_overload_g, "g"), basis])
    h += ["<h2>Gains (each in its own manoeuvre plane)</h2>",
          _table(["UAV", "N", "b0 (rad)", "b1 (1/s)", "c (rad)", "t_reach (s)", "peak (g)",
                  "limit (g)", "plane basis e1 / e2"], rows)]
    if result.mission is not None:
        h += ["<h2>Phase 2 and mission</h2>", _table(
            ["UAV", "arrived", "miss at target (m)", "arrival of the law (s)",
             "closest to the target (s)", "extra path (m)"],
            [[m.name, _f(m.arrived), _f(m.miss_at_target_m, ".3g"),
              _f(u.phase2.arrival_time_s if u.phase2 else None, ".2f"),
              _f(m.total_time_s, ".2f"), _f(m.extra_path_m, "+.1f")]
             for m, u in zip(result.mission.uavs, [u for u in result.uavs if u.phase2],
                             strict=True)])]
    h += list(extra)  # further sections (a dispersion campaign)
    h += figures_section(figures, SPACE_FIGURES)
    h.append('<p><a href="result.json">result.json</a> holds every number of this page.</p>')
    h.append("</body></html>")
    return "\n".join(h) + "\n"


def write_space_report(result: DesignResult, out_dir, *, extra=()):
    """Write ``index.html``, ``result.json`` and ``figs/`` of a 3D pair; returns index's path."""
    out = Path(out_dir)
    write_atomic(out / "result.json", dumps(result.to_dict()))
    figures = {}
    if result.conflict is not None and result.uavs:
        written = write_space_figures(result, out / "figs")
        figures = {k: p.relative_to(out).as_posix() for k, p in written.items()}
    index = out / "index.html"
    write_atomic(index, render(result, figures, extra=extra))
    return index
