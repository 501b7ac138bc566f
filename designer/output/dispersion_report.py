"""The dispersion section of the HTML report (docs/dispersion.md): a robust design's margin,
the margins tried and the dispersion at the chosen one."""

from html import escape


def _pct(x):
    return "–" if x is None else f"{100 * x:.3g} %"


def _table(head, rows):
    out = ["<table>", "<tr>" + "".join(f"<th>{escape(h)}</th>" for h in head) + "</tr>"]
    out += ["<tr>" + "".join(f"<td>{escape(str(c))}</td>" for c in r) + "</tr>" for r in rows]
    return out + ["</table>"]


def section(result):
    """HTML lines of the dispersion section (none for a result without a robust design)."""
    margin = getattr(result, "margin", None)
    data = getattr(result, "dispersion", None)
    if margin is None and data is None:
        return []
    h = ["<h2>Dispersion and robust design</h2>"]
    if margin is not None:
        m = margin.get("margin")
        if m is None:
            h.append(f"<p>Robust design infeasible: {escape(str(margin.get('reason')))}</p>")
        else:
            h.append(f"<p>Aim margin {_pct(m)}: the loss of separation is at most "
                     f"{margin['loss_probability']:g} (95 % upper bound) over "
                     f"{margin['dispersion_runs']} runs, the same draws for every margin. "
                     "Radii and required separations are the scenario's; the tangency "
                     "errors show the margin.</p>")
            cost = margin.get("cost") or {}
            h += _table(["UAV", "peak (g)", "peak increase (g)", "path increase (m)",
                         "arrival delay (s)"],
                        [[n, f"{c['peak_overload_g']:.3f}",
                          f"{c['peak_overload_increase_g']:+.3f}",
                          f"{c.get('path_increase_m', float('nan')):+.2f}",
                          f"{c.get('arrival_delay_s', float('nan')):+.3f}"]
                         for n, c in cost.items()])
        tried = [t for t in margin.get("tried") or [] if t.get("designed")]
        if tried:
            h.append("<h3>Margins flown</h3>")
            h += _table(["margin", "runs", "loss", "95 % interval"],
                        [[_pct(t["margin"]), t["runs"], _pct(t["estimate"]),
                          f"{_pct(t['low'])} – {_pct(t['high'])}"] for t in tried])
    if data is not None and data.get("pairs"):
        h.append("<h3>Dispersion at the chosen margin</h3>")
        h += _campaign_tables(data)
    return h


def _campaign_tables(data):
    """The pairs' loss and separation-ratio quantiles, and the UAVs' peaks, of a campaign."""
    h = _table(["pair", "loss", "95 % interval", "ratio 0.1 %", "ratio 1 %", "median",
                "worst"],
               [["–".join(p["uavs"]), _pct(p["loss_probability"]["estimate"]),
                 f"{_pct(p['loss_probability']['low'])} – "
                 f"{_pct(p['loss_probability']['high'])}",
                 f"{p['separation_ratio_quantiles']['0.001']:.4f}",
                 f"{p['separation_ratio_quantiles']['0.01']:.4f}",
                 f"{p['separation_ratio_quantiles']['0.5']:.4f}",
                 f"{p['worst_separation_ratio']:.4f}"] for p in data["pairs"]])
    return h + _table(["UAV", "peak median (g)", "peak 99 % (g)", "peak max (g)"],
                      [[n, f"{q['0.5']:.3f}", f"{q['0.99']:.3f}", f"{q['max']:.3f}"]
                       for n, q in data["peak_overload_g"].items()])


def campaign_section(data, figures=()):
    """HTML lines of a dispersion campaign flown for the report (``designer report`` of a
    scenario with ``[uncertainty]``): its loss probability, the tables of
    :func:`_campaign_tables` and ``figures``, the HTML lines of its figures."""
    h = ["<h2>Dispersion under the declared errors</h2>"]
    if not data.get("success", True):
        return h + [f"<p>Not flown: {escape(str(data.get('message')))}</p>"]
    lp = data["loss_probability"]
    h.append(f"<p>{data['runs']} runs (seed {data['seed']}), each flown over the whole "
             f"flight under the scenario's <code>[uncertainty]</code>, the law ended on "
             f"range: loss of separation {_pct(lp['estimate'])} (95 % Clopper–Pearson "
             f"interval {_pct(lp['low'])} – {_pct(lp['high'])}); the worst run kept "
             f"{data['worst_separation_ratio']:.4f} of its required separation. The numbers "
             "are in <a href=\"dispersion.json\">dispersion.json</a>.</p>")
    return h + _campaign_tables(data) + list(figures)
