"""The paper's figures from a result file: ``designer plot result.json --out figs/``.

Every figure is re-flown from the result alone (:func:`fly_mission`, docs/law.md), with at
most :data:`MAX_SAMPLES` samples per flown phase whatever the mission's duration. Each
plotting function takes a :class:`DesignResult` (or its JSON dict) and ``ax=None`` (or
``axes=None``), draws, and returns the figure and its axes; none calls ``plt.show()`` nor
chooses a backend (the caller's stays; files are written through the figure's own canvas).
The computation modules never import this one.

References: paper Figs. 4 and 7 (sight angles), 5 and 8 (direction angles), 6 (overload),
9 (the tangent pass), 10 (the whole mission to the targets).
"""


import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Circle

from designer.flight.tracks import SAMPLES_PER_S
from designer.gains.mission import fly_mission as fly_whole_mission
from designer.gains.result import DesignResult, as_result
from designer.inputs.checks import ScenarioError
from designer.output.figure_files import save_atomic, write_each

FORMATS = ("png", "svg", "pdf")
COLORS = ("tab:blue", "tab:red")
#: Figure name -> what it shows (the paper's figure numbers).
FIGURES = {
    "sight_angles": "sight angle of each virtual UAV to its aim point (Figs. 4, 7)",
    "headings": "direction angles: relative velocity and own heading (Figs. 5, 8)",
    "overload": "overload of each UAV with its limit (Fig. 6)",
    "trajectories": "the pass: safety circles at the closest approach (Fig. 9)",
    "mission": "the whole mission to the targets (Fig. 10)",
}


#: Most samples a figure's flown history holds per UAV and phase: a mission of 10^10 s (two
#: UAVs at 1e-6 m/s) sampled at 20 per second once asked for 736 GiB.
MAX_SAMPLES = 5_000


# ---------------------------------------------------------------- the flights drawn
def mission_horizon_s(result):
    """How long the mission of ``result`` is flown for its figures (s from t0)."""
    v = result.validation
    t_ca = v.time_of_closest_approach_s if v is not None and v.success else None
    if t_ca is None and result.conflict is not None:
        t_ca = result.conflict.time_to_closest_approach_s
    ends = [1.0]
    for u in result.uavs:
        p2 = u.phase2
        if p2 is not None and p2.designed:
            ends += [p2.switch_time_s or 0.0, p2.closest_time_s or 0.0, p2.arrival_time_s or 0.0]
        else:
            ends += [u.t_reach_s or 0.0, 1.25 * (t_ca or 0.0)]
    return float(max(e for e in ends if e is not None and np.isfinite(e)))


def samples_per_s(result, *, max_samples=MAX_SAMPLES):
    """The sampling rate of the figures: the flights' own 20 per second, or fewer, so that
    the whole mission holds at most ``max_samples`` samples (the time scale of the flight:
    a pass of hours is sampled every few seconds, one of 10^10 s every 5e5 s)."""
    return min(SAMPLES_PER_S, max_samples / mission_horizon_s(result))


def fly_mission(result, *, max_samples=MAX_SAMPLES):
    """Re-fly every UAV of ``result`` for its figures, at :func:`samples_per_s`:
    :func:`designer.gains.mission.fly_mission` with the number of samples capped."""
    result = as_result(result)
    return fly_whole_mission(result,
                             samples_per_s=samples_per_s(result, max_samples=max_samples))


# ---------------------------------------------------------------- helpers
def _axes(ax, shape=None, *, figsize=(7.0, 4.5)):
    """(fig, axes) from ``ax`` (an Axes, a sequence of them, or None: new figure)."""
    if ax is None:
        if shape is None:
            fig, ax = plt.subplots(figsize=figsize, layout="constrained")
        else:
            fig, ax = plt.subplots(*shape, figsize=figsize, layout="constrained", squeeze=False)
            ax = ax.ravel() if shape[0] == 1 or shape[1] == 1 else ax
        return fig, ax
    first = np.ravel(ax)[0] if not hasattr(ax, "figure") else ax
    return first.figure, ax


def _legend(ax, loc="best"):
    """A legend when something is labelled (matplotlib warns on an empty one)."""
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc=loc, fontsize="small")


def _title(result, what):
    """The title: the scenario's name, what is drawn, and NOT DESIGNED for a failed design
    (what was flown is then drawn as what it is, not as a pass)."""
    head = f"{result.name}: {what}"
    if not result.success:
        head += f"\nNOT DESIGNED ({result.status}): {_short(result.message)}"
    return head


def _short(text, n=90):
    return text if len(text) <= n else text[: n - 1] + "…"


def _t_ca(result):
    v = result.validation
    if v is None or not v.success:
        return None
    return v.time_of_closest_approach_s


def _mark_times(ax, result, u):
    """Dotted verticals at the closest approach and the switch to phase 2."""
    t_ca = _t_ca(result)
    if t_ca is not None:
        ax.axvline(t_ca, color="0.5", ls=":", lw=1)
    p2 = u.phase2
    if p2 is not None and p2.switch_time_s is not None and (
            t_ca is None or abs(p2.switch_time_s - t_ca) > 1e-6):
        ax.axvline(p2.switch_time_s, color="0.3", ls="-.", lw=0.8)


# ---------------------------------------------------------------- time histories
def plot_sight_angles(result, *, tracks=None, axes=None):
    """Sight angle of each virtual UAV to its aim point during the avoidance (Figs. 4, 7).

    Parameters
    ----------
    result : DesignResult
    tracks : dict, optional
        :func:`fly_mission` of ``result`` (flown when not given).
    axes : sequence of two Axes, optional

    Returns
    -------
    fig, axes
    """
    result = as_result(result)
    tracks = tracks or fly_mission(result)
    fig, axes = _axes(axes, (1, 2), figsize=(10.0, 4.0))
    for ax, u, color in zip(axes, result.uavs, COLORS, strict=True):
        tr = tracks[u.name]
        m = tr.phase == 1
        if m.any():
            ax.plot(tr.t_s[m], np.degrees(tr.sight_rad[m]), color=color,
                    label=f"UAV {u.name}: virtual UAV to its aim point")
        else:
            ax.text(0.5, 0.5, "no manoeuvre: flies straight", transform=ax.transAxes,
                    ha="center")
        ax.set_xlabel("time t (s)")
        ax.set_ylabel(f"sight angle θ_{u.name} (deg)")
        ax.ticklabel_format(axis="y", useOffset=False)  # degrees as they are, no "+3.164e2"
        ax.grid(True, alpha=0.3)
        _legend(ax)
        ax.set_title(f"UAV {u.name}", fontsize="medium")
    fig.suptitle(_title(result, "sight angles of the virtual UAVs (Figs. 4, 7)"))
    return fig, axes


def plot_headings(result, *, tracks=None, axes=None):
    """Direction angles (Figs. 5, 8): relative velocity ψ (top), own heading (bottom).

    The bottom row covers the whole mission and shows the bearing to the target in phase 2
    (dashed), so the heading is seen returning to the target.

    Returns
    -------
    fig, axes : axes of shape (2, 2), column per UAV
    """
    result = as_result(result)
    tracks = tracks or fly_mission(result)
    fig, axes = _axes(axes, (2, 2), figsize=(10.0, 6.5))
    axes = np.asarray(axes).reshape(2, 2)
    for j, (u, color) in enumerate(zip(result.uavs, COLORS, strict=True)):
        tr = tracks[u.name]
        top, bottom = axes[0, j], axes[1, j]
        m1 = tr.phase == 1
        if m1.any():
            top.plot(tr.t_s[m1], np.degrees(tr.psi_rad[m1]), color=color,
                     label=f"UAV {u.name}: ψ of its relative velocity")
            top.axhline(np.degrees(u.theta0_rad), color=color, ls="--", lw=0.8,
                        label="θ0: the allocated direction")
        top.set_xlabel("time t (s)")
        top.set_ylabel(f"ψ_{u.name} (deg)")
        top.set_title(f"UAV {u.name}", fontsize="medium")
        bottom.plot(tr.t_s, np.degrees(tr.heading_rad), color=color,
                    label=f"UAV {u.name}: heading")
        m2 = tr.phase == 2
        if m2.any():
            # the bearing to the target, on the heading's branch (2 pi shifts are invisible)
            shift = np.round((tr.heading_rad[m2][0] - tr.sight_rad[m2][0]) / (2 * np.pi))
            bottom.plot(tr.t_s[m2], np.degrees(tr.sight_rad[m2] + 2 * np.pi * shift),
                        color="k", ls="--", lw=0.8, label="bearing to its target θ_T")
        _mark_times(bottom, result, u)
        bottom.set_xlabel("time t (s)")
        bottom.set_ylabel(f"heading of {u.name} (deg)")
        for ax in (top, bottom):
            ax.ticklabel_format(axis="y", useOffset=False)
            ax.grid(True, alpha=0.3)
            _legend(ax)
    fig.suptitle(_title(result, "direction angles (Figs. 5, 8)"))
    return fig, axes


def plot_overload(result, *, tracks=None, ax=None):
    """Overload of each UAV over the mission, its limit dashed (Fig. 6).

    Returns
    -------
    fig, ax
    """
    result = as_result(result)
    tracks = tracks or fly_mission(result)
    fig, ax = _axes(ax)
    for k, (u, color) in enumerate(zip(result.uavs, COLORS, strict=True)):
        tr = tracks[u.name]
        # B dashed over A: identical curves (a symmetric pair, Table 1) stay visible
        ax.plot(tr.t_s, tr.overload_g, color=color, label=f"UAV {u.name}",
                ls="-" if k == 0 else (0, (5, 4)), lw=1.8 if k == 0 else 1.2)
        ax.axhline(u.max_overload_g, color=color, ls="--", lw=1,
                   label=f"limit of {u.name}: {u.max_overload_g:g} g")
    t_ca = _t_ca(result)
    if t_ca is not None:
        ax.axvline(t_ca, color="0.5", ls=":", lw=1, label="closest approach")
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("overload n (g)")
    ax.set_ylim(bottom=0.0)
    ax.grid(True, alpha=0.3)
    _legend(ax)
    ax.set_title(_title(result, "overload (Fig. 6)"))
    return fig, ax


# ---------------------------------------------------------------- the plane
def _km(p):
    return np.asarray(p, dtype=float) / 1000.0


def _circles(ax, result, tracks, t):
    """Both safety circles at time t, and the line between the centres."""
    centres = []
    for u, color in zip(result.uavs, COLORS, strict=True):
        c = tracks[u.name].at(t)
        centres.append(c)
        r = u.radius_m
        if r:
            ax.add_patch(Circle(_km(c), r / 1000.0, fill=False, color=color, lw=1.2))
        ax.plot(*_km(c), "o", color=color, ms=3)
    ax.plot(*_km(np.array(centres).T), color="0.3", lw=0.6)
    return np.hypot(*(centres[0] - centres[1]))


def plot_trajectories(result, *, tracks=None, ax=None):
    """The pass (Fig. 9): flown paths to a little past the closest approach, the unavoided
    straight lines dashed, both safety circles at the closest approach (for a failed design:
    at the least separation of what was flown, said so in the title).

    Returns
    -------
    fig, ax
    """
    result = as_result(result)
    tracks = tracks or fly_mission(result)
    fig, ax = _axes(ax, figsize=(7.0, 6.5))
    t_ca = _t_ca(result)
    t_end = 1.3 * t_ca if t_ca else max(tr.t_s[-1] for tr in tracks.values())
    flown = "flown" if result.success else "flown (not a design)"
    for u, color in zip(result.uavs, COLORS, strict=True):
        tr = tracks[u.name]
        m = tr.t_s <= t_end
        ax.plot(*_km(tr.position_m[:, m]), color=color, label=f"UAV {u.name} {flown}")
        p0, v0 = u.initial_position_m, u.initial_velocity_mps
        ax.plot(*_km(np.c_[p0, p0 + v0 * t_end]), color=color, ls="--", lw=1,
                label=f"UAV {u.name} unavoided")
        ax.plot(*_km(p0), "s", color=color, ms=5)
    if t_ca is not None:
        sep = _circles(ax, result, tracks, t_ca)
        req = result.validation.required_separation_m
        note = f"closest approach t = {t_ca:.2f} s: separation {sep:.0f} m"
        if req:
            note += f" (required {req:.0f} m)"
        ax.text(0.5, -0.1, note, transform=ax.transAxes, fontsize="small", ha="center",
                va="top")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (km)")
    ax.set_ylabel("y (km)")
    ax.grid(True, alpha=0.3)
    _legend(ax, "upper right")
    ax.set_title(_title(result, "the tangent pass (Fig. 9)" if result.success
                        else "what was flown"))
    return fig, ax


def plot_mission(result, *, tracks=None, ax=None):
    """The whole mission to the targets (Fig. 10): both phases, targets, the straight paths
    without conflict dotted, the safety circles at the closest approach.

    Returns
    -------
    fig, ax
    """
    result = as_result(result)
    tracks = tracks or fly_mission(result)
    fig, ax = _axes(ax, figsize=(7.0, 6.5))
    for u, color in zip(result.uavs, COLORS, strict=True):
        tr = tracks[u.name]
        ax.plot(*_km(tr.position_m), color=color, label=f"UAV {u.name}")
        p0 = u.initial_position_m
        ax.plot(*_km(p0), "s", color=color, ms=5)
        p2 = u.phase2
        if p2 is not None:
            ax.plot(*_km(p2.target_m), "x", color=color, ms=9, mew=2,
                    label=f"target of {u.name}")
            ax.plot(*_km(np.c_[p0, p2.target_m]), color=color, ls=":", lw=1)
            if p2.switch_time_s is not None:
                ax.plot(*_km(tr.at(p2.switch_time_s)), "^", color=color, ms=5)
    t_ca = _t_ca(result)
    if t_ca is not None:
        _circles(ax, result, tracks, t_ca)
    if result.mission is not None:
        lines = []
        for m in result.mission.uavs:
            if m.miss_at_target_m is not None:
                lines.append(f"{m.name}: miss {m.miss_at_target_m:.2g} m, "
                             f"{m.total_time_s:.1f} s, +{m.extra_path_m:.0f} m path")
            else:
                lines.append(f"{m.name}: {m.message or 'no phase 2'}")
        # below the axes, where it hides no path
        ax.text(0.5, -0.1, "\n".join(lines), transform=ax.transAxes, fontsize="small",
                ha="center", va="top")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (km)")
    ax.set_ylabel("y (km)")
    ax.grid(True, alpha=0.3)
    _legend(ax, "upper right")
    ax.set_title(_title(result, "avoidance and return to the targets (Fig. 10)"))
    return fig, ax


def plot_feasibility(sweep, *, name="scenario", ax=None):
    """Each UAV's peak overload against A's share, the limits dashed, the feasible interval(s)
    shaded (for ``designer feasibility --plot``; ``sweep`` is a
    :class:`~designer.sweeps.feasibility.FeasibilityResult`).

    Returns
    -------
    fig, ax
    """
    fig, ax = _axes(ax)
    rows = sweep.rows
    share = np.array([r["share"] for r in rows], dtype=float)
    for key, color in zip("AB", COLORS, strict=True):
        peak = np.array([np.nan if r.get(f"peak_{key}_g") is None else r[f"peak_{key}_g"]
                         for r in rows], dtype=float)
        ax.plot(share, peak, color=color, marker=".", ms=3, label=f"UAV {key} peak")
        need = np.array([np.nan if r.get(f"needed_{key}_g") is None else r[f"needed_{key}_g"]
                         for r in rows], dtype=float)
        if np.any(np.isfinite(need)):  # where the limit binds: what the share would need
            ax.plot(share, need, color=color, ls=":", marker="x", ms=3,
                    label=f"UAV {key} would need")
        limits = [r.get(f"limit_{key}_g") for r in rows if r.get(f"limit_{key}_g") is not None]
        if limits:
            ax.axhline(limits[0], color=color, ls="--", lw=1, label=f"limit of {key}")
    for k, (lo, hi) in enumerate(sweep.intervals):
        ax.axvspan(lo, hi, color="tab:green", alpha=0.15, label="feasible" if k == 0 else None)
    ax.set_xlabel("share of A (–)")
    ax.set_ylabel("peak overload (g)")
    ax.set_xlim(0.0, 1.0)
    ax.grid(True, alpha=0.3)
    _legend(ax)
    ax.set_title(f"{name}: peak overload against the share")
    return fig, ax


# ---------------------------------------------------------------- writing
def write_figures(result: DesignResult, out_dir, *, fmt="png"):
    """Draw every figure of :data:`FIGURES` for a result and write them to ``out_dir``.

    Returns
    -------
    dict
        Figure name -> path written.
    """
    if fmt not in FORMATS:
        raise ScenarioError(f"--format: must be one of {', '.join(FORMATS)}, got {fmt!r}")
    result = as_result(result)
    tracks = fly_mission(result)
    makers = {
        "sight_angles": lambda: plot_sight_angles(result, tracks=tracks),
        "headings": lambda: plot_headings(result, tracks=tracks),
        "overload": lambda: plot_overload(result, tracks=tracks),
        "trajectories": lambda: plot_trajectories(result, tracks=tracks),
        "mission": lambda: plot_mission(result, tracks=tracks),
    }
    return write_each(makers, out_dir, fmt=fmt)


__all__ = ["FIGURES", "FORMATS", "plot_feasibility", "plot_headings", "plot_mission",
           "plot_overload", "plot_sight_angles", "plot_trajectories", "save_atomic",
           "write_figures"]
