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


def path_fan(data, fan, *, ax=None):
    fig, ax = axes_for(ax, (6.4, 6.0))
    x = fan["x"]  # (samples, dim, U, runs)
    lost = fan["ratio"] < 1.0
    for u, name in enumerate(fan["names"]):
        for r in range(x.shape[-1]):
            ax.plot(x[:, 0, u, r], x[:, 1, u, r], lw=0.6,
                    color="tab:red" if lost[r] else f"C{u % 10}", alpha=0.5)
        ax.plot(x[0, 0, u, 0], x[0, 1, u, 0], "ko", ms=3)
        ax.annotate(name, (x[0, 0, u, 0], x[0, 1, u, 0]))
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"{x.shape[-1]} flown runs (red: separation lost)")
    return fig, ax


def margin_plot(data, *, ax=None):
    fig, ax = axes_for(ax, (6.4, 4.0))
    pts = data.get("robust", {}).get("tried") or []
    est = data.get("margin_curve") or []
    if est:
        m = np.array([p["margin"] for p in est]) * 100
        ax.plot(m, [100 * p["estimate"] for p in est], "o--", color="tab:gray",
                label="estimated from these runs (ratios scaled by 1 + m)")
        ax.fill_between(m, [100 * p["low"] for p in est], [100 * p["high"] for p in est],
                        color="tab:gray", alpha=0.2)
    if pts:
        m = np.array([p["margin"] for p in pts]) * 100
        est_ = np.array([p["estimate"] for p in pts]) * 100
        err = np.array([[p["estimate"] - p["low"], p["high"] - p["estimate"]]
                        for p in pts]).T * 100
        ax.errorbar(m, est_, yerr=err, fmt="s", color="tab:blue",
                    label="flown designs (robust design)")
    target = data.get("robust", {}).get("loss_probability")
    if target is not None:
        ax.axhline(100 * target, color="tab:red", lw=1, label="declared loss probability")
    ax.set_xlabel("aim margin m (%)")
    ax.set_ylabel("loss of separation (%)")
    ax.legend()
    return fig, ax


def write_figures(data, fan, ratio, out_dir, *, fmt="png"):
    """The three figures in ``out_dir`` (name -> path)."""
    return write_each({"dispersion_ratio": lambda: ratio_histogram(data, ratio),
                       "dispersion_fan": lambda: path_fan(data, fan),
                       "dispersion_margin": lambda: margin_plot(data)}, out_dir, fmt=fmt)
