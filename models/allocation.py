"""The velocity change, its split between the UAVs and the aim points (paper, section 3)."""

from dataclasses import dataclass

import numpy as np

from models.angles import heading, unwrap_near, wrap_pi
from models.cone import Conflict

#: |psi_AB - los| below this (rad) is a head-on tie: "auto" then turns left (docs/law.md).
TIE_EPS_RAD = 1e-9


def _unit(angle):
    return np.array([np.cos(angle), np.sin(angle)])


def velocity_change(conflict: Conflict, side="auto", *, aim_correction_rad=0.0):
    """Change of v_AB, at constant |v_AB|, that turns it onto a cone tangent.

    Parameters
    ----------
    conflict : Conflict
        The judgement at t0.
    side : {"auto", "left", "right"}
        Tangent to turn onto; "left" is counter-clockwise (los + alpha). "auto" takes the
        smaller rotation, a tie (head-on within 1e-9 rad) goes left.
    aim_correction_rad : float, optional
        Widens (> 0) or narrows the tangent used, ``alpha + aim_correction_rad``. The design
        uses it to cancel the small penetration of the paper's construction (refine_aim).

    Returns
    -------
    dv : ndarray, shape (2,)
        Delta v_AB (m/s).
    side : str
        The side taken, "left" or "right".
    tangent_rad : float
        Direction of the new relative velocity v'_AB.
    """
    off = wrap_pi(conflict.relative_heading_rad - conflict.line_of_sight_rad)
    if side == "auto":
        side = "right" if off < -TIE_EPS_RAD else "left"
    if side not in ("left", "right"):
        raise ValueError(f"`side` must be 'auto', 'left' or 'right', got {side!r}")
    sign = 1.0 if side == "left" else -1.0
    widened = conflict.cone_half_angle_rad + aim_correction_rad
    tangent = conflict.line_of_sight_rad + sign * widened
    speed = conflict.relative_speed_mps
    v_ab = speed * _unit(conflict.relative_heading_rad)
    return speed * _unit(tangent) - v_ab, side, float(tangent)


@dataclass(frozen=True)
class AimGeometry:
    """Where one virtual UAV is guided to (docs/law.md).

    Attributes
    ----------
    psi0_rad : float
        Initial direction of the UAV's relative velocity, on [0, 2*pi).
    theta0_rad : float
        Direction of the aim point (= of the allocated virtual relative velocity),
        unwrapped to within pi of ``psi0_rad``.
    aim_point_m : ndarray, shape (2,)
        Aim point (E for A, F for B) in the world frame at t0.
    frame_velocity_mps : ndarray, shape (2,)
        The partner's initial velocity: the aim point moves with it.
    relative_speed_mps : float
        |v_AB|, kept by the law.
    aim_distance_m : float
        R, the distance to the aim point at t0.
    """

    psi0_rad: float
    theta0_rad: float
    aim_point_m: np.ndarray
    frame_velocity_mps: np.ndarray
    relative_speed_mps: float
    aim_distance_m: float


def aim_geometry(p_a, v_a, p_b, v_b, conflict, dv, share, aim_distance_m=None):
    """Aim points of A and B for a split of the velocity change.

    Parameters
    ----------
    p_a, v_a, p_b, v_b : array_like, shape (2,)
        Positions (m) and velocities (m/s) at t0.
    conflict : Conflict
    dv : array_like, shape (2,)
        Delta v_AB from :func:`velocity_change`.
    share : float
        A's share of the change, 0..1; B takes ``1 - share``.
    aim_distance_m : float, optional
        R; default ``V * t_touch`` (t_touch: when the straight-line separation first
        equals r_A + r_B).

    Returns
    -------
    (AimGeometry, AimGeometry)
        For A and for B.

    Notes
    -----
    Eqs. (1), (7), (11), (12): A's virtual relative velocity is v_AB + share*dv, B's is
    v_BA - (1 - share)*dv. The law keeps |v_AB|, so only their directions matter.
    """
    p_a, v_a, p_b, v_b, dv = (np.asarray(x, dtype=float) for x in (p_a, v_a, p_b, v_b, dv))
    if aim_distance_m is None:
        aim_distance_m = conflict.relative_speed_mps * conflict.time_to_contact_s
    v_ab = v_a - v_b
    out = []
    for p_i, v_frame, v_rel, v_new in (
        (p_a, v_b, v_ab, v_ab + share * dv),
        (p_b, v_a, -v_ab, -v_ab - (1.0 - share) * dv),
    ):
        psi0 = heading(v_rel)
        theta0 = unwrap_near(np.arctan2(v_new[1], v_new[0]), psi0)
        out.append(
            AimGeometry(
                psi0_rad=float(psi0),
                theta0_rad=float(theta0),
                aim_point_m=p_i + aim_distance_m * _unit(theta0),
                frame_velocity_mps=v_frame.copy(),
                relative_speed_mps=conflict.relative_speed_mps,
                aim_distance_m=float(aim_distance_m),
            )
        )
    return tuple(out)
