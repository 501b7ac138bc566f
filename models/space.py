"""3D encounters (z up): the collision cone in space, the three resolutions, manoeuvre planes.

The collision cone of a pair in 3D is the circular cone of half-angle
alpha = asin((r_A + r_B)/|d|) about the line of sight d = p_B - p_A. Turning v_AB onto it at
constant |v_AB| can be done in many planes; :func:`resolve` offers three:

- ``"minimal"``: the smallest rotation, in the plane of d and v_AB;
- ``"horizontal"``: the new relative velocity keeps its vertical component (only headings
  change);
- ``"vertical"``: it stays in the vertical plane of v_AB (only climb angles change).

Once the new relative velocity is chosen, each UAV's initial relative velocity and its
virtual one span a plane; its aim point lies in that plane and under the law d(x - P)/dt stays
in it, so each UAV's manoeuvre is the paper's planar problem in its own plane
(:func:`plane_basis`). Numpy only.
"""

from dataclasses import dataclass

import numpy as np

from models.cone import SPEED_EPS_MPS

RESOLUTIONS = ("minimal", "horizontal", "vertical")
#: Sides of each resolution ("auto": the smaller turn).
SIDES = {"minimal": ("auto",), "horizontal": ("auto", "left", "right"),
         "vertical": ("auto", "up", "down")}
#: |angle| below this (rad) is a tie: the tie-break side is taken.
TIE_EPS_RAD = 1e-9

Z = np.array([0.0, 0.0, 1.0])


def velocity(speed_mps, heading_rad, flight_path_rad):
    """The velocity (m/s) of a UAV: heading = azimuth in x-y from +x, flight path = climb."""
    c = np.cos(flight_path_rad)
    return speed_mps * np.array([c * np.cos(heading_rad), c * np.sin(heading_rad),
                                 np.sin(flight_path_rad)])


def _unit(v):
    n = float(np.linalg.norm(v))
    return v / n if n > 0 else v * 0.0


@dataclass(frozen=True)
class Conflict3:
    """Judgement of a 3D pair at t0 (the fields of :class:`models.cone.Conflict` that mean
    the same in space, plus the vectors)."""

    in_conflict: bool
    range_m: float
    cone_half_angle_rad: float
    relative_speed_mps: float
    off_axis_rad: float  # angle between v_AB and the line of sight
    time_to_closest_approach_s: float
    unavoided_miss_m: float
    time_to_contact_s: float | None
    required_separation_m: float
    line_of_sight: tuple  # unit vector A -> B
    relative_velocity_mps: tuple  # v_AB


def judge_conflict(p_a, v_a, p_b, v_b, r_a, r_b, *, inside_ok=False):
    """Judge a 3D pair: in conflict when v_AB is strictly inside the cone about d.

    ``inside_ok``: for a pair already within r_A + r_B, return its geometry instead of
    raising (in conflict, time to contact 0, no cone: half-angle NaN), as
    :func:`models.cone.judge_conflict` does in the plane.

    Raises
    ------
    ValueError
        When the pair is already within r_A + r_B (too late to avoid).
    """
    p_a, v_a, p_b, v_b = (np.asarray(x, dtype=float) for x in (p_a, v_a, p_b, v_b))
    r_sum = float(r_a + r_b)
    d = p_b - p_a
    rng = float(np.linalg.norm(d))
    if rng <= r_sum and inside_ok:
        w = v_a - v_b
        speed = float(np.linalg.norm(w))
        t_cpa = max(0.0, float(d @ w) / speed**2) if speed > SPEED_EPS_MPS else 0.0
        miss = float(np.linalg.norm(-d + w * t_cpa))
        los = tuple(float(x) for x in d / rng) if rng > 0.0 else (1.0, 0.0, 0.0)
        off = (float(np.arccos(np.clip(w @ d / (speed * rng), -1.0, 1.0)))
               if speed > SPEED_EPS_MPS and rng > 0.0 else 0.0)
        return Conflict3(True, rng, float("nan"), speed, off, t_cpa, miss, 0.0, r_sum, los,
                         tuple(float(x) for x in w))
    if rng <= r_sum:
        raise ValueError(f"the UAVs are already within r_A + r_B = {r_sum:g} m of each other "
                         f"(range {rng:g} m): too late to avoid")
    alpha = float(np.arcsin(r_sum / rng))
    w = v_a - v_b
    speed = float(np.linalg.norm(w))
    los = tuple(float(x) for x in d / rng)
    if speed <= SPEED_EPS_MPS:
        return Conflict3(False, rng, alpha, speed, 0.0, 0.0, rng, None, r_sum, los,
                         tuple(float(x) for x in w))
    off = float(np.arccos(np.clip(w @ d / (speed * rng), -1.0, 1.0)))
    t_cpa = max(0.0, float(d @ w) / speed**2)
    miss = float(np.linalg.norm(-d + w * t_cpa))
    in_conflict = off < alpha
    t_contact = None
    if in_conflict:
        t_contact = t_cpa - float(np.sqrt(max(r_sum**2 - miss**2, 0.0))) / speed
    return Conflict3(in_conflict, rng, alpha, speed, off, t_cpa, miss, t_contact, r_sum, los,
                     tuple(float(x) for x in w))


class ResolutionError(ValueError):
    """A resolution that cannot turn the relative velocity onto the cone (the reason said)."""


def _minimal(w, d, beta, side):
    V = float(np.linalg.norm(w))
    perp = w - (w @ d) * d
    if np.linalg.norm(perp) <= TIE_EPS_RAD * V:  # head-on: the plane is not defined
        # tie-break: turn left in the horizontal plane (or, looking straight up or down, +y)
        perp = np.cross(Z, d)
        if np.linalg.norm(perp) <= TIE_EPS_RAD:
            perp = np.array([0.0, 1.0, 0.0])
    e = _unit(perp)
    return V * (np.cos(beta) * d + np.sin(beta) * e), "minimal"


def _horizontal(w, d, beta, side):
    V = float(np.linalg.norm(w))
    h = float(np.hypot(w[0], w[1]))
    dh = float(np.hypot(d[0], d[1]))
    if h <= TIE_EPS_RAD * V or dh <= TIE_EPS_RAD:
        raise ResolutionError("horizontal resolution cannot clear the cone: the relative "
                              "velocity or the line of sight is vertical, a change of heading "
                              "does not move it off the cone's axis")
    kappa = (np.cos(beta) * V - w[2] * d[2]) / (h * dh)
    if kappa > 1.0:  # every azimuth is inside the cone
        raise ResolutionError(f"horizontal resolution cannot clear the cone: keeping the "
                              f"vertical component {w[2]:.3g} m/s, every heading stays inside "
                              f"it (needs cos = {kappa:.4f} > 1)")
    lam = np.arctan2(d[1], d[0])
    phi0 = np.arctan2(w[1], w[0])
    cands = [lam + np.arccos(np.clip(kappa, -1.0, 1.0)), lam - np.arccos(np.clip(kappa, -1, 1))]
    turns = [float(np.remainder(c - phi0 + np.pi, 2 * np.pi) - np.pi) for c in cands]
    if side == "left":
        k = 0
    elif side == "right":
        k = 1
    else:
        k = 0 if abs(turns[0]) <= abs(turns[1]) + TIE_EPS_RAD else 1
    phi = phi0 + turns[k]
    return np.array([h * np.cos(phi), h * np.sin(phi), w[2]]), ("left", "right")[k]


def _vertical(w, d, beta, side):
    V = float(np.linalg.norm(w))
    hv = np.array([w[0], w[1], 0.0])
    if np.linalg.norm(hv) <= TIE_EPS_RAD * V:  # climbing straight: the plane of d instead
        hv = np.array([d[0], d[1], 0.0])
    if np.linalg.norm(hv) <= TIE_EPS_RAD:
        raise ResolutionError("vertical resolution cannot clear the cone: the relative "
                              "velocity and the line of sight are both vertical")
    hh = _unit(hv)
    A, B = float(hh @ d), float(d[2])
    amp = float(np.hypot(A, B))
    if amp <= np.cos(beta):  # the whole vertical plane is already outside the cone
        return w.copy(), "up"
    gd = np.arctan2(B, A)
    g0 = np.arctan2(w[2], float(hh @ w))
    delta = np.arccos(np.cos(beta) / amp)
    cands = [gd + delta, gd - delta]  # up (larger climb), down
    turns = [float(np.remainder(c - g0 + np.pi, 2 * np.pi) - np.pi) for c in cands]
    # a side asked for is that side or refused (issue 22: "up" beyond 90 deg went down)
    order = [0] if side == "up" else [1] if side == "down" else (
        [0, 1] if abs(turns[0]) <= abs(turns[1]) + TIE_EPS_RAD else [1, 0])
    for k in order:
        g = g0 + turns[k]
        if abs(g) < np.pi / 2:
            return V * (np.cos(g) * hh + np.sin(g) * Z), ("up", "down")[k]
    if side in ("up", "down"):
        raise ResolutionError(f"vertical resolution cannot clear the cone on side {side!r}: "
                              f"in the vertical plane of v_AB that edge of the cone lies "
                              f"beyond a climb or dive of 90 deg (half-angle "
                              f"{np.degrees(beta):.2f} deg, v_AB {np.degrees(g0):.2f} deg from "
                              f"the horizontal); the other side may")
    raise ResolutionError(f"vertical resolution cannot clear the cone: in the vertical plane "
                          f"of v_AB the cone's edge lies beyond a climb or dive of 90 deg "
                          f"(half-angle {np.degrees(beta):.2f} deg, v_AB {np.degrees(g0):.2f} deg "
                          f"from the horizontal)")


def resolve(conflict: Conflict3, resolution="minimal", side="auto", *, aim_correction_rad=0.0):
    """The new relative velocity: v_AB turned at constant |v_AB| onto the cone (half-angle
    widened by ``aim_correction_rad``) by the given resolution.

    Returns
    -------
    dv : ndarray (3,)
        Delta v_AB.
    side : str
        The side taken ("minimal"; "left"/"right" for horizontal, "up"/"down" for vertical).

    Raises
    ------
    ResolutionError
        When the resolution cannot clear the cone (the message says why).
    """
    if resolution not in RESOLUTIONS:
        raise ValueError(f"`resolution` must be one of {RESOLUTIONS}, got {resolution!r}")
    w = np.asarray(conflict.relative_velocity_mps, dtype=float)
    d = np.asarray(conflict.line_of_sight, dtype=float)
    beta = conflict.cone_half_angle_rad + aim_correction_rad
    u, taken = {"minimal": _minimal, "horizontal": _horizontal,
                "vertical": _vertical}[resolution](w, d, beta, side)
    return u - w, taken


def plane_basis(initial, virtual):
    """Orthonormal (e1, e2) of the plane spanned by a UAV's initial and virtual relative
    velocities, oriented canonically: the normal n points up (n_z > 0; for a vertical plane,
    towards +y, then +x), e1 is the projection of +x onto the plane (of +y when +x is normal
    to it), e2 = n x e1. A horizontal plane gets e1 = +x, e2 = +y: a level encounter is the
    2D one. When the two velocities are parallel (no turn) the plane of the initial velocity
    and +z (or +y) is taken."""
    a, b = np.asarray(initial, dtype=float), np.asarray(virtual, dtype=float)
    n = np.cross(a, b)
    if np.linalg.norm(n) <= 1e-12 * np.linalg.norm(a) * max(np.linalg.norm(b), 1e-300):
        n = np.cross(a, Z)
        if np.linalg.norm(n) <= 1e-12 * np.linalg.norm(a):
            n = np.cross(a, np.array([0.0, 1.0, 0.0]))
    n = _unit(n)
    for axis in (2, 1, 0):
        if abs(n[axis]) > 1e-12:
            if n[axis] < 0:
                n = -n
            break
    e1 = np.array([1.0, 0.0, 0.0]) - n[0] * n
    if np.linalg.norm(e1) <= 1e-9:
        e1 = np.array([0.0, 1.0, 0.0]) - n[1] * n
    e1 = _unit(e1)
    e2 = np.cross(n, e1)
    return e1, e2


def in_plane_angle(v, e1, e2):
    """The direction of v in the plane (e1, e2): atan2(v.e2, v.e1)."""
    return float(np.arctan2(np.asarray(v) @ e2, np.asarray(v) @ e1))
