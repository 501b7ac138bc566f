"""Figures of a fleet design (``designer plot`` on a ``designer.design/3`` result).

- ``fleet_trajectories``: every UAV's flown path and its unavoided straight line, and at each
  binding pair's closest approach both safety circles and the line between the centres;
- ``fleet_separations``: the separation against time of every pair that comes within
  :data:`NEAR_FACTOR` required separations, divided by its required separation (1 = touch);
- ``fleet_overload``: each manoeuvring UAV's overload against time, its limit dashed.

A swarm (more than :data:`SWARM_SIZE` UAVs) is drawn under the same three names, for its
many UAVs: ``fleet_trajectories`` in two panels, the airspace (paths thin, no legend, each
binding pair a red segment between its UAVs at its closest approach) and the conflict graph
(:func:`plot_fleet_conflict_graph`: the UAVs at t0, every pair in conflict at t0 an edge,
binding pairs bold, each cluster of the reachable-pair graph its own colour);
``fleet_separations`` as the histogram of every listed pair's least separation / required
(:func:`plot_fleet_ratios`, binding pairs apart); ``fleet_overload`` as the histogram of each
manoeuvring UAV's peak / limit.

Each takes a :class:`FleetResult` (or its JSON dict) and ``ax=None``, returns (fig, ax).
"""

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Circle

from designer.flight.fleet import fly_history
from designer.gains.fleet_result import FleetResult
from designer.output.figure_files import axes_for, write_each

#: Pairs drawn in the separation figure: those within this many required separations.
NEAR_FACTOR = 3.0
#: The non-binding pairs named in the separation figure's legend, at most.
OTHERS_NAMED = 6
#: What each figure shows.
FLEET_FIGURES = {
    "fleet_trajectories": "every UAV's path; safety circles of each binding pair at its "
                          "closest approach (a swarm: binding pairs, and the conflict graph "
                          "with its clusters)",
    "fleet_separations": "separation / required of every pair that comes near, against time "
                         "(a swarm: a histogram of each pair's least)",
    "fleet_overload": "overload of each manoeuvring UAV with its limit (a swarm: a "
                      "histogram of peak / limit)",
}
#: A fleet of more UAVs than this is drawn as a swarm (module notes).
SWARM_SIZE = 16


def _typed(result):
    return result if isinstance(result, FleetResult) else FleetResult.from_dict(result)


def _history(result):
    swarm = len(result.uavs) > SWARM_SIZE  # a swarm: to its conflicts' closest approaches
    t_ca = [p.time_of_closest_approach_s for p in result.pairs
            if p.time_of_closest_approach_s is not None
            and np.isfinite(p.time_of_closest_approach_s)
            and (not swarm or p.binding or p.in_conflict)]
    legs2 = result.legs2()
    if any(leg is not None for leg in legs2):
        t_end = None  # with phase 2: the whole mission, to the end of the last law
    else:
        t_end = max(([1.2 * max(t_ca)] if t_ca else [0.0])
                    + [1.25 * (u.t_reach_s or 0.0) for u in result.uavs] + [1.0])
    return fly_history(result.flown(), [u.radius_m for u in result.uavs], t_end_s=t_end,
                       legs2=legs2)


def _title(result, what):
    head = f"{result.name}: {what}"
    if not result.success:
        head += f"\nNOT DESIGNED ({result.status})"
    return head


def plot_fleet_trajectories(result, *, history=None, ax=None):
    """Paths (km), straight lines dashed, binding pairs' circles at their closest approach."""
    result = _typed(result)
    h = history or _history(result)
    fig, ax = axes_for(ax, (7.0, 6.0))
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    index = {u.name: i for i, u in enumerate(result.uavs)}
    for i, u in enumerate(result.uavs):
        c = colors[i % len(colors)]
        intruder = not u.cooperative  # keeps its velocity: drawn thick, marked with a triangle
        ax.plot(*(h.position_m[i][:2] / 1000.0), color=c, lw=2.6 if intruder else 1.4,
                label=f"{u.name} (intruder, not cooperative)" if intruder else u.name)
        end = u.initial_position_m + u.initial_velocity_mps * h.t_s[-1]
        ax.plot(*(np.c_[u.initial_position_m, end][:2] / 1000.0), color=c, ls="--", lw=0.7)
        ax.plot(*(u.initial_position_m[:2] / 1000.0), "^" if intruder else "s", color=c,
                ms=9 if intruder else 4)
        if u.phase2 is not None:
            ax.plot(*(u.phase2.target_m[:2] / 1000.0), "x", color=c, ms=8, mew=2)
    for p in result.pairs:
        if not p.binding or p.time_of_closest_approach_s is None:
            continue
        for name in p.uavs:
            i = index[name]
            xy = np.array([np.interp(p.time_of_closest_approach_s, h.t_s, h.position_m[i, k])
                           for k in range(2)])  # (in 3D: the circles of the plan view)
            ax.add_patch(Circle(xy / 1000.0, result.uavs[i].radius_m / 1000.0, fill=False,
                                color=colors[i % len(colors)], lw=0.9))
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (km)")
    ax.set_ylabel("y (km)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small", ncol=2, loc="upper right")
    ax.set_title(_title(result, "paths, binding pairs' circles at closest approach"))
    return fig, ax


def plot_fleet_separations(result, *, history=None, ax=None):
    """Separation / required of every pair that comes within NEAR_FACTOR of required."""
    result = _typed(result)
    h = history or _history(result)
    fig, ax = axes_for(ax, (8.0, 4.5))
    index = {u.name: i for i, u in enumerate(result.uavs)}
    others = []
    for p in result.pairs:
        i, j = (index[n] for n in p.uavs)
        d = h.position_m[i] - h.position_m[j]
        ratio = np.linalg.norm(d, axis=0) / p.required_separation_m  # 2D or 3D
        if ratio.min() > NEAR_FACTOR:
            continue
        if p.binding:
            ax.plot(h.t_s, ratio, lw=1.6, label=f"{p.uavs[0]}-{p.uavs[1]} (binding)")
        else:  # the others thin and grey, one legend entry naming them all
            others.append((f"{p.uavs[0]}-{p.uavs[1]}", ax.plot(h.t_s, ratio, lw=0.8, ls=":",
                                                                color="0.45")[0]))
    if others:
        names = [n for n, _ in others]
        text = ", ".join(names[:OTHERS_NAMED]) + (
            f" and {len(names) - OTHERS_NAMED} more" if len(names) > OTHERS_NAMED else "")
        others[0][1].set_label(f"other pairs: {text}")
    ax.axhline(1.0, color="k", lw=1.0, label="required")
    ax.set_ylim(0.0, NEAR_FACTOR)
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("separation / required (–)")
    ax.grid(True, alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize="x-small", ncol=3)
    ax.set_title(_title(result, "pair separations"))
    return fig, ax


def plot_fleet_overload(result, *, history=None, ax=None):
    """Each manoeuvring UAV's overload against time, its limit dashed."""
    result = _typed(result)
    h = history or _history(result)
    fig, ax = axes_for(ax, (8.0, 4.5))
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, u in enumerate(result.uavs):
        if u.gains is None:
            continue
        c = colors[i % len(colors)]
        ax.plot(h.t_s, h.overload_g[i], color=c, label=u.name)
        ax.axhline(u.max_overload_g, color=c, ls="--", lw=0.7)
    ax.set_ylim(bottom=0.0)
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("overload n (g)")
    ax.grid(True, alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize="small", ncol=2)
    ax.set_title(_title(result, "overload (limits dashed)"))
    return fig, ax


def _swarm_paths(result, h, ax):
    """A swarm's paths: thin, no legend; binding pairs as red segments at closest approach."""
    index = {u.name: i for i, u in enumerate(result.uavs)}
    for i, u in enumerate(result.uavs):
        ax.plot(*(h.position_m[i][:2] / 1000.0), lw=0.6,
                color="C0" if u.manoeuvres else "0.6")
        ax.plot(*(u.initial_position_m[:2] / 1000.0), "s", ms=1.5,
                color="C0" if u.manoeuvres else "0.6")
    segs = 0
    for p in result.pairs:
        if not p.binding or p.time_of_closest_approach_s is None:
            continue
        xy = np.array([[np.interp(p.time_of_closest_approach_s, h.t_s, h.position_m[index[n], k])
                        for k in range(2)] for n in p.uavs]) / 1000.0
        ax.plot(xy[:, 0], xy[:, 1], color="C3", lw=2.0, label=None if segs else
                "binding pair at its closest approach")
        segs += 1
    ax.plot([], [], color="C0", lw=0.6, label="manoeuvring UAV")
    ax.plot([], [], color="0.6", lw=0.6, label="keeps its velocity")
    ax.legend(fontsize="small", loc="upper right")


def plot_fleet_conflict_graph(result, *, ax=None):
    """The UAVs at t0 (km); edges: pairs in conflict at t0 (binding bold); colours: the
    clusters of the listed (reachable) pairs."""
    result = _typed(result)
    fig, ax = axes_for(ax, (7.0, 6.0))
    index = {u.name: i for i, u in enumerate(result.uavs)}
    xy = np.array([u.initial_position_m[:2] for u in result.uavs]) / 1000.0
    groups = result.clusters()
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for g, names in enumerate(groups):
        k = [index[n] for n in names]
        ax.scatter(xy[k, 0], xy[k, 1], s=8, color=colors[g % len(colors)], zorder=3)
    for p in result.pairs:
        if not (p.in_conflict or p.binding):
            continue
        i, j = (index[n] for n in p.uavs)
        ax.plot(xy[[i, j], 0], xy[[i, j], 1], color="k" if p.binding else "C3",
                lw=1.6 if p.binding else 0.7, ls="-" if p.in_conflict else "--", zorder=2)
    ax.plot([], [], color="C3", lw=0.7, label="in conflict at t0")
    ax.plot([], [], color="k", lw=1.6, label="binding (dashed: binds, no conflict at t0)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (km)")
    ax.set_ylabel("y (km)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small", loc="upper right")
    c = result.counts()
    ax.set_title(_title(result, f"{c['conflicts']} conflicts at t0, {c['clusters']} "
                                f"clusters, {c['binding_pairs']} binding"))
    return fig, ax


def plot_fleet_ratios(result, *, ax=None):
    """Histogram of every listed pair's least separation / required (binding apart), up to
    :data:`NEAR_FACTOR`; 1 = touch."""
    result = _typed(result)
    fig, ax = axes_for(ax, (8.0, 4.5))
    r = [(p.min_separation_m / p.required_separation_m, p.binding) for p in result.pairs
         if p.min_separation_m is not None]
    bins = np.linspace(0.9, NEAR_FACTOR, 64)
    for binding, label, color in ((False, "other pairs", "0.55"), (True, "binding", "C3")):
        vals = np.clip([x for x, b in r if b is binding], bins[0], bins[-1])
        if len(vals):
            ax.hist(vals, bins=bins, color=color, alpha=0.8, label=f"{label} ({len(vals)})")
    far = sum(x > NEAR_FACTOR for x, _ in r)
    ax.axvline(1.0, color="k", lw=1.0, label="required")
    ax.set_xlabel(f"least separation / required (-), pairs beyond {NEAR_FACTOR:g} in the last "
                  f"bin ({far})")
    ax.set_ylabel("pairs")
    ax.set_yscale("log")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small")
    least = result.least_ratio()
    ax.set_title(_title(result, "least separation of each pair"
                        + ("" if least is None else f" (least {least:.5f})")))
    return fig, ax


def _swarm_peaks(result, ax):
    peaks = result.peaks if result.peaks is not None else result.phase1_peaks
    vals = [p / u.max_overload_g for p, u in zip(peaks, result.uavs, strict=False)
            if p is not None and u.manoeuvres]
    if vals:
        ax.hist(vals, bins=np.linspace(0.0, max(1.05, max(vals)), 40), color="C0")
    ax.axvline(1.0, color="k", lw=1.0, label="limit")
    ax.set_xlabel("peak overload / limit (-), manoeuvring UAVs")
    ax.set_ylabel("UAVs")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small")


def write_fleet_figures(result, out_dir, *, fmt="png"):
    """Draw every figure of :data:`FLEET_FIGURES` and write them to ``out_dir`` (a swarm's
    as the module notes say)."""
    result = _typed(result)
    h = _history(result)
    if len(result.uavs) > SWARM_SIZE:
        def paths():
            fig, (ax, ax2) = plt.subplots(1, 2, figsize=(13.0, 6.0), layout="constrained")
            _swarm_paths(result, h, ax)
            ax.set_aspect("equal", adjustable="datalim")
            ax.set_xlabel("x (km)")
            ax.set_ylabel("y (km)")
            ax.grid(True, alpha=0.3)
            ax.set_title(_title(result, "paths, binding pairs at closest approach"))
            plot_fleet_conflict_graph(result, ax=ax2)
            return fig, ax

        def peaks():
            fig, ax = axes_for(None, (8.0, 4.5))
            _swarm_peaks(result, ax)
            ax.set_title(_title(result, "peak overloads"))
            return fig, ax

        return write_each({"fleet_trajectories": paths,
                           "fleet_separations": lambda: plot_fleet_ratios(result),
                           "fleet_overload": peaks}, out_dir, fmt=fmt)
    return write_each({
        "fleet_trajectories": lambda: plot_fleet_trajectories(result, history=h),
        "fleet_separations": lambda: plot_fleet_separations(result, history=h),
        "fleet_overload": lambda: plot_fleet_overload(result, history=h)}, out_dir, fmt=fmt)
