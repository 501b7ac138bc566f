"""Collision judgement with the collision cone (paper, section 2)."""

from dataclasses import dataclass

import numpy as np

from models.angles import heading, wrap_pi

#: Relative speeds below this (m/s) are treated as zero: the pair keeps its distance.
SPEED_EPS_MPS = 1e-9


@dataclass(frozen=True)
class Conflict:
    """Judgement of a pair encounter at t0.

    Attributes
    ----------
    in_conflict : bool
        True when the relative velocity of A to B points strictly inside the collision cone.
    range_m : float
        Distance |AB| at t0.
    line_of_sight_rad : float
        Direction of B seen from A, on [0, 2*pi).
    cone_half_angle_rad : float
        asin((r_A + r_B) / |AB|).
    relative_speed_mps : float
        |v_A - v_B|.
    relative_heading_rad : float
        Direction of v_AB = v_A - v_B on [0, 2*pi) (psi0 of A).
    time_to_closest_approach_s : float
        Time of the straight-line closest approach (0 when the pair is diverging).
    unavoided_miss_m : float
        Straight-line miss distance if nobody manoeuvres.
    time_to_contact_s : float or None
        When the straight-line separation first equals r_A + r_B (None without a conflict).
    """

    in_conflict: bool
    range_m: float
    line_of_sight_rad: float
    cone_half_angle_rad: float
    relative_speed_mps: float
    relative_heading_rad: float
    time_to_closest_approach_s: float
    unavoided_miss_m: float
    time_to_contact_s: float | None
    required_separation_m: float


def judge_conflict(p_a, v_a, p_b, v_b, r_a, r_b, *, inside_ok=False):
    """Judge whether A and B are on a collision course.

    Parameters
    ----------
    p_a, v_a, p_b, v_b : array_like, shape (2,)
        Positions (m) and velocities (m/s) at t0.
    r_a, r_b : float
        Safety radii (m). The pair must keep ``r_a + r_b``.
    inside_ok : bool
        For a pair already within ``r_a + r_b``, return its geometry instead of raising:
        in conflict, time to contact 0, and no cone (half-angle NaN).

    Returns
    -------
    Conflict

    Raises
    ------
    ValueError
        When the pair is already closer than ``r_a + r_b`` (too late to avoid).

    Notes
    -----
    A conflict is ``|wrap(psi_AB - los)| < alpha`` with ``alpha = asin((r_A + r_B)/|AB|)``;
    this is the same as "closing and straight-line miss below r_A + r_B", so the cone and
    the miss never disagree. A miss of exactly r_A + r_B is a tangent pass: no conflict.
    """
    p_a, v_a, p_b, v_b = (np.asarray(x, dtype=float) for x in (p_a, v_a, p_b, v_b))
    r_sum = float(r_a + r_b)
    d = p_b - p_a
    rng = float(np.hypot(*d))
    if rng <= r_sum and inside_ok:
        w = np.asarray(v_a) - np.asarray(v_b)
        speed = float(np.hypot(*w))
        t_cpa = max(0.0, float(d @ w) / speed**2) if speed > SPEED_EPS_MPS else 0.0
        miss = float(np.hypot(*(-d + w * t_cpa)))
        psi = heading(w) if speed > SPEED_EPS_MPS else 0.0
        return Conflict(True, rng, heading(d), float("nan"), speed, psi, t_cpa, miss, 0.0, r_sum)
    if rng <= r_sum:
        raise ValueError(
            f"the UAVs are already within r_A + r_B = {r_sum:g} m of each other "
            f"(range {rng:g} m): too late to avoid"
        )
    los = heading(d)
    alpha = float(np.arcsin(r_sum / rng))
    w = v_a - v_b
    speed = float(np.hypot(*w))
    if speed <= SPEED_EPS_MPS:
        return Conflict(False, rng, los, alpha, speed, 0.0, 0.0, rng, None, r_sum)
    psi = heading(w)
    off = float(wrap_pi(psi - los))
    t_cpa = max(0.0, float(d @ w) / speed**2)
    miss = float(np.hypot(*(-d + w * t_cpa)))
    in_conflict = abs(off) < alpha
    t_contact = None
    if in_conflict:
        t_contact = t_cpa - float(np.sqrt(max(r_sum**2 - miss**2, 0.0))) / speed
    return Conflict(in_conflict, rng, los, alpha, speed, psi, t_cpa, miss, t_contact, r_sum)
