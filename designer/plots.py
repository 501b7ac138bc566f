"""The paper's figures from a result file: ``designer plot result.json --out figs/``.

Every figure is re-flown from the result dictionary alone (:func:`designer.phase2.fly_mission`,
CONTRACT.md sections 3 and 3b). Each plotting function takes ``ax=None`` (or ``axes=None``),
draws, and returns the figure and its axes; none calls ``plt.show()``. The computation modules
never import this one.

References: paper Figs. 4 and 7 (sight angles), 5 and 8 (direction angles), 6 (overload),
9 (the tangent pass), 10 (the whole mission to the targets).
"""

import json
import os
from pathlib import Path
import tempfile

import matplotlib

matplotlib.use("Agg")  # headless: the library never opens a window

import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import Circle  # noqa: E402
import numpy as np  # noqa: E402

from designer.phase2 import fly_mission  # noqa: E402
from designer.scenario import ScenarioError  # noqa: E402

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


# ---------------------------------------------------------------- helpers
def load_result(path):
    """Read a design result (JSON); raises ScenarioError naming the problem."""
    try:
        with open(path, encoding="utf-8") as fh:
            data = json.load(fh)
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read the file ({exc.strerror or exc})") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ScenarioError(f"{path}: not a result file (invalid JSON: {exc})") from None
    check_result(data, str(path))
    return data


def check_result(data, where="result"):
    """The keys the figures need; ScenarioError otherwise."""
    if not isinstance(data, dict) or not str(data.get("schema", "")).startswith("designer.design/"):
        raise ScenarioError(f"{where}: not a design result (schema designer.design/1 or /2 expected)")
    uavs = data.get("uavs")
    if not isinstance(uavs, list) or len(uavs) != 2:
        raise ScenarioError(f"{where}: uavs: two UAV entries expected (was the design run?)")
    for i, u in enumerate(uavs):
        for key in ("name", "initial_position_m", "initial_velocity_mps", "max_overload_g"):
            if key not in u:
                raise ScenarioError(f"{where}: uavs[{i}].{key}: required key is missing")
        if u.get("gains") is not None:
            for key in ("aim_point_m", "frame_velocity_mps", "relative_speed_mps", "theta0_rad",
                        "t_reach_s"):
                if key not in u:
                    raise ScenarioError(f"{where}: uavs[{i}].{key}: required key is missing")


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


def _title(data, what):
    return f"{data.get('name', 'scenario')}: {what}"


def _t_ca(data):
    return (data.get("validation") or {}).get("time_of_closest_approach_s")


def _mark_times(ax, data, u):
    """Dotted verticals at the closest approach and the switch to phase 2."""
    t_ca = _t_ca(data)
    if t_ca is not None:
        ax.axvline(t_ca, color="0.5", ls=":", lw=1)
    p2 = u.get("phase2") or {}
    if "switch_time_s" in p2 and (t_ca is None or abs(p2["switch_time_s"] - t_ca) > 1e-6):
        ax.axvline(p2["switch_time_s"], color="0.3", ls="-.", lw=0.8)


# ---------------------------------------------------------------- time histories
def plot_sight_angles(data, *, tracks=None, axes=None):
    """Sight angle of each virtual UAV to its aim point during the avoidance (Figs. 4, 7).

    Parameters
    ----------
    data : dict
        A design result (CONTRACT.md section 4).
    tracks : dict, optional
        :func:`designer.phase2.fly_mission` of ``data`` (flown when not given).
    axes : sequence of two Axes, optional

    Returns
    -------
    fig, axes
    """
    tracks = tracks or fly_mission(data)
    fig, axes = _axes(axes, (1, 2), figsize=(10.0, 4.0))
    for ax, u, color in zip(axes, data["uavs"], COLORS, strict=True):
        tr = tracks[u["name"]]
        m = tr.phase == 1
        if m.any():
            ax.plot(tr.t_s[m], np.degrees(tr.sight_rad[m]), color=color,
                    label=f"UAV {u['name']}: virtual UAV to its aim point")
        else:
            ax.text(0.5, 0.5, "no manoeuvre: flies straight", transform=ax.transAxes,
                    ha="center")
        ax.set_xlabel("time t (s)")
        ax.set_ylabel(f"sight angle θ_{u['name']} (deg)")
        ax.grid(True, alpha=0.3)
        _legend(ax)
        ax.set_title(f"UAV {u['name']}", fontsize="medium")
    fig.suptitle(_title(data, "sight angles of the virtual UAVs (Figs. 4, 7)"))
    return fig, axes


def plot_headings(data, *, tracks=None, axes=None):
    """Direction angles (Figs. 5, 8): relative velocity ψ (top), own heading (bottom).

    The bottom row covers the whole mission and shows the bearing to the target in phase 2
    (dashed), so the heading is seen returning to the target.

    Returns
    -------
    fig, axes : axes of shape (2, 2), column per UAV
    """
    tracks = tracks or fly_mission(data)
    fig, axes = _axes(axes, (2, 2), figsize=(10.0, 6.5))
    axes = np.asarray(axes).reshape(2, 2)
    for j, (u, color) in enumerate(zip(data["uavs"], COLORS, strict=True)):
        tr = tracks[u["name"]]
        top, bottom = axes[0, j], axes[1, j]
        m1 = tr.phase == 1
        if m1.any():
            top.plot(tr.t_s[m1], np.degrees(tr.psi_rad[m1]), color=color,
                     label=f"UAV {u['name']}: ψ of its relative velocity")
            top.axhline(np.degrees(u["theta0_rad"]), color=color, ls="--", lw=0.8,
                        label="θ0: the allocated direction")
        top.set_xlabel("time t (s)")
        top.set_ylabel(f"ψ_{u['name']} (deg)")
        top.set_title(f"UAV {u['name']}", fontsize="medium")
        bottom.plot(tr.t_s, np.degrees(tr.heading_rad), color=color,
                    label=f"UAV {u['name']}: heading")
        m2 = tr.phase == 2
        if m2.any():
            # the bearing to the target, on the heading's branch (2 pi shifts are invisible)
            shift = np.round((tr.heading_rad[m2][0] - tr.sight_rad[m2][0]) / (2 * np.pi))
            bottom.plot(tr.t_s[m2], np.degrees(tr.sight_rad[m2] + 2 * np.pi * shift),
                        color="k", ls="--", lw=0.8, label="bearing to its target θ_T")
        _mark_times(bottom, data, u)
        bottom.set_xlabel("time t (s)")
        bottom.set_ylabel(f"heading of {u['name']} (deg)")
        for ax in (top, bottom):
            ax.grid(True, alpha=0.3)
            _legend(ax)
    fig.suptitle(_title(data, "direction angles (Figs. 5, 8)"))
    return fig, axes


def plot_overload(data, *, tracks=None, ax=None):
    """Overload of each UAV over the mission, its limit dashed (Fig. 6).

    Returns
    -------
    fig, ax
    """
    tracks = tracks or fly_mission(data)
    fig, ax = _axes(ax)
    for u, color in zip(data["uavs"], COLORS, strict=True):
        tr = tracks[u["name"]]
        ax.plot(tr.t_s, tr.overload_g, color=color, label=f"UAV {u['name']}")
        ax.axhline(u["max_overload_g"], color=color, ls="--", lw=1,
                   label=f"limit of {u['name']}: {u['max_overload_g']:g} g")
    t_ca = _t_ca(data)
    if t_ca is not None:
        ax.axvline(t_ca, color="0.5", ls=":", lw=1, label="closest approach")
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("overload n (g)")
    ax.set_ylim(bottom=0.0)
    ax.grid(True, alpha=0.3)
    _legend(ax)
    ax.set_title(_title(data, "overload (Fig. 6)"))
    return fig, ax


# ---------------------------------------------------------------- the plane
def _km(p):
    return np.asarray(p, dtype=float) / 1000.0


def _circles(ax, data, tracks, t):
    """Both safety circles at time t, and the line between the centres."""
    centres = []
    for u, color in zip(data["uavs"], COLORS, strict=True):
        c = tracks[u["name"]].at(t)
        centres.append(c)
        r = u.get("radius_m")
        if r:
            ax.add_patch(Circle(_km(c), r / 1000.0, fill=False, color=color, lw=1.2))
        ax.plot(*_km(c), "o", color=color, ms=3)
    ax.plot(*_km(np.array(centres).T), color="0.3", lw=0.6)
    return np.hypot(*(centres[0] - centres[1]))


def plot_trajectories(data, *, tracks=None, ax=None):
    """The pass (Fig. 9): flown paths to a little past the closest approach, the unavoided
    straight lines dashed, both safety circles at the closest approach.

    Returns
    -------
    fig, ax
    """
    tracks = tracks or fly_mission(data)
    fig, ax = _axes(ax, figsize=(7.0, 6.5))
    t_ca = _t_ca(data)
    t_end = 1.3 * t_ca if t_ca else max(tr.t_s[-1] for tr in tracks.values())
    for u, color in zip(data["uavs"], COLORS, strict=True):
        tr = tracks[u["name"]]
        m = tr.t_s <= t_end
        ax.plot(*_km(tr.position_m[:, m]), color=color, label=f"UAV {u['name']} flown")
        p0 = np.asarray(u["initial_position_m"])
        v0 = np.asarray(u["initial_velocity_mps"])
        ax.plot(*_km(np.c_[p0, p0 + v0 * t_end]), color=color, ls="--", lw=1,
                label=f"UAV {u['name']} unavoided")
        ax.plot(*_km(p0), "s", color=color, ms=5)
    if t_ca is not None:
        sep = _circles(ax, data, tracks, t_ca)
        req = (data.get("validation") or {}).get("required_separation_m")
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
    ax.set_title(_title(data, "the tangent pass (Fig. 9)"))
    return fig, ax


def plot_mission(data, *, tracks=None, ax=None):
    """The whole mission to the targets (Fig. 10): both phases, targets, the straight paths
    without conflict dotted, the safety circles at the closest approach.

    Returns
    -------
    fig, ax
    """
    tracks = tracks or fly_mission(data)
    fig, ax = _axes(ax, figsize=(7.0, 6.5))
    for u, color in zip(data["uavs"], COLORS, strict=True):
        tr = tracks[u["name"]]
        ax.plot(*_km(tr.position_m), color=color, label=f"UAV {u['name']}")
        p0 = np.asarray(u["initial_position_m"])
        ax.plot(*_km(p0), "s", color=color, ms=5)
        p2 = u.get("phase2") or {}
        if "target_m" in p2:
            tgt = np.asarray(p2["target_m"])
            ax.plot(*_km(tgt), "x", color=color, ms=9, mew=2, label=f"target of {u['name']}")
            ax.plot(*_km(np.c_[p0, tgt]), color=color, ls=":", lw=1)
            if "switch_time_s" in p2:
                ax.plot(*_km(tr.at(p2["switch_time_s"])), "^", color=color, ms=5)
    t_ca = _t_ca(data)
    if t_ca is not None:
        _circles(ax, data, tracks, t_ca)
    mission = data.get("mission")
    if mission:
        lines = []
        for m in mission["uavs"]:
            if m.get("arrived") is not None and "miss_at_target_m" in m:
                lines.append(f"{m['name']}: miss {m['miss_at_target_m']:.2g} m, "
                             f"{m['total_time_s']:.1f} s, +{m['extra_path_m']:.0f} m path")
            else:
                lines.append(f"{m['name']}: {m.get('message', 'no phase 2')}")
        # below the axes, where it hides no path
        ax.text(0.5, -0.1, "\n".join(lines), transform=ax.transAxes, fontsize="small",
                ha="center", va="top")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (km)")
    ax.set_ylabel("y (km)")
    ax.grid(True, alpha=0.3)
    _legend(ax, "upper right")
    ax.set_title(_title(data, "avoidance and return to the targets (Fig. 10)"))
    return fig, ax


def plot_feasibility(sweep, *, name="scenario", ax=None):
    """Each UAV's peak overload against A's share, the limits dashed, the feasible interval(s)
    shaded (for ``designer feasibility --plot``; ``sweep`` is its JSON, schema
    ``designer.feasibility/1``).

    Returns
    -------
    fig, ax
    """
    fig, ax = _axes(ax)
    rows = sweep.get("rows") or []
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
    for k, (lo, hi) in enumerate(sweep.get("feasible_intervals") or []):
        ax.axvspan(lo, hi, color="tab:green", alpha=0.15, label="feasible" if k == 0 else None)
    ax.set_xlabel("share of A (–)")
    ax.set_ylabel("peak overload (g)")
    ax.set_xlim(0.0, 1.0)
    ax.grid(True, alpha=0.3)
    _legend(ax)
    ax.set_title(f"{name}: peak overload against the share")
    return fig, ax


# ---------------------------------------------------------------- writing
def readable(path):
    """Give ``path`` the permissions of an ordinary new file (mkstemp makes it 0600)."""
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(path, 0o666 & ~umask)


def save_atomic(fig, path, *, fmt=None):
    """Save a figure so that a reader sees the old file or the new one, whole."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fmt = fmt or path.suffix.lstrip(".")
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=f".{fmt}", dir=path.parent)
    os.close(fd)
    try:
        fig.savefig(tmp, format=fmt, dpi=120)
        readable(tmp)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def write_figures(data, out_dir, *, fmt="png"):
    """Draw every figure of :data:`FIGURES` for a result and write them to ``out_dir``.

    Returns
    -------
    dict
        Figure name -> path written.
    """
    if fmt not in FORMATS:
        raise ScenarioError(f"--format: must be one of {', '.join(FORMATS)}, got {fmt!r}")
    check_result(data)
    tracks = fly_mission(data)
    makers = {
        "sight_angles": lambda: plot_sight_angles(data, tracks=tracks),
        "headings": lambda: plot_headings(data, tracks=tracks),
        "overload": lambda: plot_overload(data, tracks=tracks),
        "trajectories": lambda: plot_trajectories(data, tracks=tracks),
        "mission": lambda: plot_mission(data, tracks=tracks),
    }
    written = {}
    for name, make in makers.items():
        fig, _ = make()
        try:
            written[name] = save_atomic(fig, Path(out_dir) / f"{name}.{fmt}", fmt=fmt)
        finally:
            plt.close(fig)
    return written


def _cmd(args):
    data = load_result(args.result)
    written = write_figures(data, args.out, fmt=args.format)
    for name, path in written.items():
        print(f"{path}  ({FIGURES[name]})")
    return 0


def register(subparsers):
    """Add ``designer plot`` to the command line."""
    p = subparsers.add_parser("plot", help="draw the paper's figures (Figs. 4-10) from a result")
    p.add_argument("result", help="a result file of `designer design --out` (JSON)")
    p.add_argument("--out", default="figs", help="folder for the figures (default figs/)")
    p.add_argument("--format", default="png", choices=FORMATS, help="file format (default png)")
    p.set_defaults(func=_cmd)


__all__ = ["FIGURES", "FORMATS", "load_result", "plot_feasibility", "plot_headings",
           "plot_mission", "plot_overload", "plot_sight_angles", "plot_trajectories",
           "register", "save_atomic", "write_figures"]
