"""Figures of a dispersion campaign (docs/dispersion.md): the separation-ratio histogram with
the required line, the fan of flown paths, the loss probability against the aim margin.

Each function takes the plain data of the campaign (the ``designer.dispersion/1`` dict, the
ratios, the kept paths) and ``ax=None``, draws and returns (fig, ax), as
:mod:`designer.output.plots` does; :func:`write_figures` saves them atomically.
"""

import matplotlib.pyplot as plt  # noqa: F401  (the pyplot state of the figure helpers)
import numpy as np

from designer.output.figure_files import axes_for, write_each

FIGURES = {
    "dispersion_ratio": "least separation / required over the runs, the required line at 1",
    "dispersion_fan": "flown paths of the first runs (a run that lost separation in red)",
    "dispersion_pass": "the worst pair's separation against time through its closest approach, "
                       "each kept run, with the required separation",
    "dispersion_margin": "loss probability (95 % interval) against the aim margin",
}


def ratio_histogram(data, ratio, *, ax=None):
    fig, ax = axes_for(ax, (6.4, 4.0))
    worst = np.min(ratio, axis=0)
    ax.hist(worst, bins=60, color="tab:blue", alpha=0.8)
    ax.axvline(1.0, color="tab:red", lw=1.5, label="required separation")
    lp = data["loss_probability"]
    ax.set_xlabel("least separation / required (worst pair of each run)")
    ax.set_ylabel("runs")
    ax.set_title(f"{data['name']}: {data['runs']} runs, loss {100 * lp['estimate']:.2f}% "
                 f"(95% CI {100 * lp['low']:.2f}-{100 * lp['high']:.2f}%)")
    ax.legend()
    return fig, ax


#: The UAVs' colours in the fan: the default cycle without its red ("C3"), which marks a run
#: that lost separation.
FAN_COLOURS = tuple(f"C{k}" for k in range(10) if k != 3)
LOST_COLOUR = "tab:red"


def path_fan(data, fan, *, ax=None):
    from matplotlib.lines import Line2D

    fig, ax = axes_for(ax, (6.4, 6.0))
    x = fan["x"]  # (samples, dim, U, runs)
    lost = fan["ratio"] < 1.0
    for u, name in enumerate(fan["names"]):
        colour = FAN_COLOURS[u % len(FAN_COLOURS)]
        for r in np.flatnonzero(~lost):  # the runs that kept their separation first
            ax.plot(x[:, 0, u, r], x[:, 1, u, r], lw=0.6, color=colour, alpha=0.4)
        ax.plot(x[0, 0, u, 0], x[0, 1, u, 0], "ko", ms=3)
        ax.annotate(name, (x[0, 0, u, 0], x[0, 1, u, 0]))
    for u in range(len(fan["names"])):  # the lost runs on top, every UAV of them in red
        for r in np.flatnonzero(lost):
            ax.plot(x[:, 0, u, r], x[:, 1, u, r], lw=0.7, color=LOST_COLOUR, alpha=0.7)
    handles = [Line2D([], [], color=FAN_COLOURS[u % len(FAN_COLOURS)], label=name)
               for u, name in enumerate(fan["names"][:8])]
    handles.append(Line2D([], [], color=LOST_COLOUR,
                          label=f"lost separation ({int(lost.sum())} of {lost.size} runs)"))
    ax.legend(handles=handles, loc="best", fontsize="small")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"{x.shape[-1]} flown runs (red: separation lost)")
    return fig, ax


def worst_pair(data):
    """The pair whose 1 % separation-ratio quantile is lowest (its entry of ``pairs``)."""
    return min(data["pairs"], key=lambda p: p["separation_ratio_quantiles"]["0.01"])


def pass_fan(data, fan, *, ax=None):
    """The worst pair's separation against time through its closest approach, each kept run
    (its samples, lines) with its exact least separation (a dot, at its sampled minimum's
    time): a dot under the required line is a run that lost separation."""
    fig, ax = axes_for(ax, (6.4, 4.0))
    pair = worst_pair(data)
    i, j = (list(fan["names"]).index(n) for n in pair["uavs"])
    t = np.asarray(fan["t"], dtype=float)
    x = fan["x"]  # (samples, dim, U, runs)
    sep = np.linalg.norm(x[:, :, j, :] - x[:, :, i, :], axis=1)  # (samples, runs)
    req = float(pair["required_separation_m"])
    least = np.asarray(fan["ratio"], dtype=float) * req  # exact, the worst pair's of each run
    top = 1.25 * req
    near = np.flatnonzero(np.min(sep, axis=1) < top)
    lo, hi = (near[0], near[-1]) if near.size else (0, t.size - 1)
    lo, hi = max(lo - 1, 0), min(hi + 1, t.size - 1)
    lost = least < req
    for r in np.argsort(lost, kind="stable"):  # the lost runs drawn last, on top
        colour = LOST_COLOUR if lost[r] else FAN_COLOURS[0]
        ax.plot(t[lo:hi + 1], sep[lo:hi + 1, r], lw=0.7, alpha=0.5, color=colour)
        ax.plot(t[np.argmin(sep[:, r])], least[r], "o", ms=3, color=colour)
    ax.axhline(req, color="k", lw=1.2, ls="--", label=f"required {req:.0f} m")
    ax.set_ylim(min(0.97 * req, 0.995 * float(least.min())), top)
    ax.set_xlabel("t (s)")
    ax.set_ylabel(f"separation {pair['uavs'][0]}-{pair['uavs'][1]} (m)")
    ax.set_title(f"{x.shape[-1]} runs: {int(lost.sum())} lost (red); dots: each run's least")
    ax.legend(loc="upper right", fontsize="small")
    return fig, ax


def margin_plot(data, *, ax=None):
    """The loss of separation against the aim margin, on a log scale (the losses that matter
    are the small ones): the estimate from these runs with its 95 % band, the robust design's
    flown margins, the declared loss probability. A margin that lost no run is drawn at its
    95 % upper bound, as a triangle pointing down."""
    fig, ax = axes_for(ax, (6.4, 4.0))
    pts = data.get("robust", {}).get("tried") or []
    est = data.get("margin_curve") or []
    target = data.get("robust", {}).get("loss_probability")
    values = [100 * p[k] for p in est + pts for k in ("estimate", "high") if p[k] > 0]
    if target:
        values.append(100 * target)
    floor = min(values) / 3 if values else 1e-3  # the axis' bottom: below every bound
    for curve, colour, marker, line, label in (
            (est, "tab:gray", "o", "--", "estimated from these runs (ratios scaled by 1 + m)"),
            (pts, "tab:blue", "s", "none", "flown designs (robust design)")):
        if not curve:
            continue
        m = np.array([p["margin"] for p in curve]) * 100
        e = np.array([p["estimate"] for p in curve]) * 100
        lo = np.maximum(np.array([p["low"] for p in curve]) * 100, floor)
        hi = np.array([p["high"] for p in curve]) * 100
        lost = e > 0
        if line != "none":
            ax.fill_between(m, lo, hi, color=colour, alpha=0.2)
            ax.plot(m[lost], e[lost], ls=line, color=colour, lw=1)
        else:
            ax.vlines(m, lo, hi, color=colour, lw=1.5)
        ax.plot(m[lost], e[lost], marker, color=colour, ls="none", label=label)
        if np.any(~lost):
            ax.plot(m[~lost], hi[~lost], "v", color=colour, ls="none", mfc="white",
                    label="no run lost: its 95 % upper bound" if line != "none" else None)
    if target is not None:
        ax.axhline(100 * target, color="tab:red", lw=1, label="declared loss probability")
    ax.set_yscale("log")
    ax.set_ylim(bottom=floor)
    ax.set_xlabel("aim margin m (%)")
    ax.set_ylabel("loss of separation (%)")
    ax.legend(fontsize="small")
    return fig, ax


def write_figures(data, fan, ratio, out_dir, *, fmt="png"):
    """The figures of :data:`FIGURES` in ``out_dir`` (name -> path)."""
    return write_each({"dispersion_ratio": lambda: ratio_histogram(data, ratio),
                       "dispersion_fan": lambda: path_fan(data, fan),
                       "dispersion_pass": lambda: pass_fan(data, fan),
                       "dispersion_margin": lambda: margin_plot(data)}, out_dir, fmt=fmt)
