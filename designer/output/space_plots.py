"""Figures of a 3D pair design (``designer plot`` on a 3D ``designer.design/3`` result).

- ``space_view``: both trajectories in 3D, the unavoided straight lines dashed, the closest
  approach marked with both safety spheres;
- ``space_plan``: the plan view (x-y) with the safety circles at the closest approach;
- ``space_side``: the side view, altitude against the distance along the initial horizontal
  line of sight (one axis for both UAVs);
- ``space_angles``: each UAV's sight angle theta and commanded direction psi in its plane;
- ``space_overload``: each UAV's overload with its limit.

Each takes a 3D :class:`~designer.gains.result.DesignResult` (or its JSON dict) and returns
(fig, ax or axes).
"""

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Circle

from designer.flight.fleet import fly_history as fly_whole
from designer.flight.space import SpaceHistory, SpaceUav, fly_history
from designer.gains.fleet_result import legs2_of
from designer.gains.result import as_result
from designer.output.figure_files import axes_for, write_each

COLORS = ("tab:blue", "tab:red")
SPACE_FIGURES = {
    "space_view": "both trajectories in 3D, safety spheres at the closest approach",
    "space_plan": "plan view (x-y), safety circles at the closest approach",
    "space_side": "side view: altitude against the distance along the initial line of sight",
    "space_angles": "sight angle and commanded direction of each UAV in its own plane",
    "space_overload": "overload of each UAV with its limit",
}


def _flown(u):
    if u.gains is None:
        return SpaceUav(position_m=u.initial_position_m,
                        initial_velocity_mps=u.initial_velocity_mps,
                        max_overload_g=u.max_overload_g)
    return SpaceUav(position_m=u.initial_position_m, initial_velocity_mps=u.initial_velocity_mps,
                    max_overload_g=u.max_overload_g, gains=u.gains,
                    aim_point_m=u.aim_point_m, frame_velocity_mps=u.frame_velocity_mps,
                    relative_speed_mps=u.relative_speed_mps, theta0_rad=u.theta0_rad,
                    t_reach_s=u.t_reach_s, plane_basis=tuple(u.plane_basis))


def _t_ca(result):
    v = result.validation
    return v.time_of_closest_approach_s if v is not None and v.success else None


def _legs2(result):
    """Per UAV: None, or (switch time, the SpaceUav of its designed phase 2)."""
    return legs2_of(result.uavs)


def _history(result):
    """The pair flown for the figures: phase 1 to a little past the closest approach, or,
    with phase 2, the whole mission (positions and overloads over both phases; the sight
    angle and psi of phase 1, NaN afterwards). Before issue 22 the figures stopped at
    phase 1 (space_overload ended at ~113 s and missed a 0.76 g return peak)."""
    t_ca = _t_ca(result) or result.conflict.time_to_closest_approach_s or 1.0
    t_end = max([1.3 * t_ca] + [(u.t_reach_s or 0.0) for u in result.uavs])
    flown = [_flown(u) for u in result.uavs]
    legs2 = _legs2(result)
    if not any(leg is not None for leg in legs2):
        return fly_history(flown, t_end)
    whole = fly_whole(flown, [u.radius_m for u in result.uavs], legs2=legs2, samples=12000)
    one = fly_history(flown, min(t_end, float(whole.t_s[-1])))

    def phase1(a):  # phase 1's angles on the whole grid, NaN past their flight
        return np.array([np.interp(whole.t_s, one.t_s, row, right=np.nan) for row in a])

    return SpaceHistory(t_s=whole.t_s, position_m=whole.position_m,
                        sight_rad=phase1(one.sight_rad), psi_rad=phase1(one.psi_rad),
                        overload_g=whole.overload_g)


def _title(result, what):
    head = f"{result.name}: {what}"
    return head if result.success else head + f"\nNOT DESIGNED ({result.status})"


def _at(h, i, t):
    return np.array([np.interp(t, h.t_s, h.position_m[i, k]) for k in range(3)])


def plot_space_view(result, *, history=None, ax=None):
    result = as_result(result)
    h = history or _history(result)
    if ax is None:
        fig = plt.figure(figsize=(7.5, 6.5), layout="constrained")
        ax = fig.add_subplot(projection="3d")
    fig = ax.figure
    t_ca = _t_ca(result)
    # a cube about the closest approach, one scale on every axis, so that the spheres are
    # spheres: half a side of 3 required separations, or a twentieth of the range
    r_sum = sum(u.radius_m for u in result.uavs)
    t_mid = t_ca if t_ca is not None else h.t_s[len(h.t_s) // 2]
    centre = (_at(h, 0, t_mid) + _at(h, 1, t_mid)) / 2.0
    half = max(3.0 * r_sum, 0.05 * result.conflict.range_m)
    for i, (u, c) in enumerate(zip(result.uavs, COLORS, strict=True)):
        inside = np.all(np.abs(h.position_m[i] - centre[:, None]) <= half, axis=0)
        p = np.where(inside, h.position_m[i], np.nan) / 1000.0
        ax.plot(p[0], p[1], p[2], color=c, label=f"UAV {u.name}")
        line = u.initial_position_m[:, None] + u.initial_velocity_mps[:, None] * h.t_s
        keep = np.all(np.abs(line - centre[:, None]) <= half, axis=0)
        line = np.where(keep, line, np.nan) / 1000.0
        ax.plot(line[0], line[1], line[2], color=c, ls="--", lw=0.8)
        if t_ca is not None:  # the safety sphere at the closest approach
            ctr = _at(h, i, t_ca) / 1000.0
            a, b = np.mgrid[0:2 * np.pi:24j, 0:np.pi:12j]
            r = u.radius_m / 1000.0
            ax.plot_wireframe(ctr[0] + r * np.cos(a) * np.sin(b),
                              ctr[1] + r * np.sin(a) * np.sin(b), ctr[2] + r * np.cos(b),
                              color=c, lw=0.3)
    if t_ca is not None:
        pa, pb = (_at(h, i, t_ca) / 1000.0 for i in range(2))
        ax.plot(*np.c_[pa, pb], color="k", lw=1.0, label="closest approach")
    for k, setter in enumerate((ax.set_xlim, ax.set_ylim, ax.set_zlim)):
        setter((centre[k] - half) / 1000.0, (centre[k] + half) / 1000.0)
    ax.set_box_aspect((1, 1, 1))
    ax.set_xlabel("x (km)")
    ax.set_ylabel("y (km)")
    ax.set_zlabel("z (km)")
    ax.legend(fontsize="small")
    ax.set_title(_title(result, "3D view about the closest approach (dashed: unavoided)"))
    return fig, ax


def plot_space_plan(result, *, history=None, ax=None):
    result = as_result(result)
    h = history or _history(result)
    fig, ax = axes_for(ax, (7.0, 6.0))
    t_ca = _t_ca(result)
    for i, (u, c) in enumerate(zip(result.uavs, COLORS, strict=True)):
        ax.plot(*(h.position_m[i, :2] / 1000.0), color=c, label=f"UAV {u.name}")
        end = u.initial_position_m + u.initial_velocity_mps * h.t_s[-1]
        ax.plot(*(np.c_[u.initial_position_m, end][:2] / 1000.0), color=c, ls="--", lw=0.8)
        if t_ca is not None:
            ax.add_patch(Circle(_at(h, i, t_ca)[:2] / 1000.0, u.radius_m / 1000.0,
                                fill=False, color=c))
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (km)")
    ax.set_ylabel("y (km)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small")
    ax.set_title(_title(result, "plan view"))
    return fig, ax


def plot_space_side(result, *, history=None, ax=None):
    result = as_result(result)
    h = history or _history(result)
    fig, ax = axes_for(ax, (8.0, 4.0))
    t_ca = _t_ca(result)
    # one horizontal axis for both: the distance along the initial horizontal line of sight
    a0, b0 = (u.initial_position_m for u in result.uavs)
    los = np.array([b0[0] - a0[0], b0[1] - a0[1], 0.0])
    norm = float(np.linalg.norm(los))
    los = los / norm if norm > 0.0 else np.array([1.0, 0.0, 0.0])  # one above the other: x
    for i, (u, c) in enumerate(zip(result.uavs, COLORS, strict=True)):
        p = h.position_m[i]
        along = (p - a0[:, None]).T @ los
        ax.plot(along / 1000.0, p[2], color=c, label=f"UAV {u.name}")
        if t_ca is not None:
            q = _at(h, i, t_ca)
            x = (q - a0) @ los
            ax.plot(x / 1000.0, q[2], "o", color=c)
            ax.errorbar(x / 1000.0, q[2], yerr=u.radius_m, color=c, capsize=3)
    ax.set_xlabel("distance along the initial horizontal line of sight A→B (km)")
    ax.set_ylabel("altitude z (m)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small")
    ax.set_title(_title(result, "side view (bars: safety radius at the closest approach)"))
    return fig, ax


def plot_space_angles(result, *, history=None, axes=None):
    result = as_result(result)
    h = history or _history(result)
    if axes is None:
        fig, axes = plt.subplots(1, 2, figsize=(10.0, 4.0), layout="constrained")
    fig = np.ravel(axes)[0].figure
    for i, (ax, u, c) in enumerate(zip(np.ravel(axes), result.uavs, COLORS, strict=True)):
        ax.plot(h.t_s, np.degrees(h.sight_rad[i]), color=c, label="θ: sight angle in its plane")
        ax.plot(h.t_s, np.degrees(h.psi_rad[i]), color=c, ls="--",
                label="ψ: relative velocity in its plane")
        ax.set_xlabel("time t (s)")
        ax.set_ylabel("angle (deg)")
        ax.ticklabel_format(axis="y", useOffset=False)  # degrees as they are
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="small")
        ax.set_title(f"UAV {u.name}", fontsize="medium")
    fig.suptitle(_title(result, "angles in each UAV's manoeuvre plane"))
    return fig, axes


def plot_space_overload(result, *, history=None, ax=None):
    result = as_result(result)
    h = history or _history(result)
    fig, ax = axes_for(ax, (7.0, 4.0))
    for i, (u, c) in enumerate(zip(result.uavs, COLORS, strict=True)):
        # B dashed over A: identical curves (a symmetric encounter) stay visible
        ax.plot(h.t_s, h.overload_g[i], color=c, label=f"UAV {u.name}",
                ls="-" if i == 0 else (0, (5, 4)), lw=1.6 if i == 0 else 1.2)
        ax.axhline(u.max_overload_g, color=c, ls=":", lw=0.8)
        p2 = getattr(u, "phase2", None)
        if p2 is not None and p2.designed:
            ax.axvline(p2.switch_time_s, color=c, ls="-.", lw=0.7)
    ax.set_ylim(bottom=0.0)
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("overload n (g)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small")
    ax.set_title(_title(result, "overload (limits dotted, phase-2 switch dash-dotted)"))
    return fig, ax


def write_space_figures(result, out_dir, *, fmt="png"):
    """Draw every figure of :data:`SPACE_FIGURES` and write them to ``out_dir``."""
    result = as_result(result)
    h = _history(result)
    makers = {"space_view": plot_space_view, "space_plan": plot_space_plan,
              "space_side": plot_space_side, "space_angles": plot_space_angles,
              "space_overload": plot_space_overload}
    return write_each({name: (lambda m=m: m(result, history=h)) for name, m in makers.items()},
                      out_dir, fmt=fmt)
