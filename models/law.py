"""The offset guidance law and the relative kinematics (paper, eqs. (2)-(6), (8)-(10)).

The functions use only arithmetic and numpy ufuncs, so they evaluate on floats and arrays
and, unchanged, on CasADi symbols (the designer builds its NLP from these same lines).
"""

from dataclasses import dataclass

import numpy as np

#: Standard gravity (m/s^2); overloads are |dv/dt| / G0.
G0 = 9.80665


@dataclass(frozen=True)
class OffsetGains:
    """Gains of psi(t) = N*theta(t) + c + b0*exp(-b1*t) (eq. (4); b1 in 1/s, b0 and c in rad)."""

    N: float
    b0: float
    b1: float
    c: float

    def as_dict(self):
        return {"N": self.N, "b0": self.b0, "b1": self.b1, "c": self.c}


def offset_heading(theta, t, N, b0, b1, c):
    """Direction of the relative velocity commanded by the offset law, eq. (4)/(8)."""
    return N * theta + c + b0 * np.exp(-b1 * t)


def heading_rate(theta_dot, t, N, b0, b1):
    """d psi / dt of the offset law: N*theta_dot - b0*b1*exp(-b1*t)."""
    return N * theta_dot - b0 * b1 * np.exp(-b1 * t)


def polar_rates(r, theta, psi, speed):
    """Range and sight-angle rates of a virtual UAV flying at ``speed`` towards a fixed point.

    Eq. (2): dr/dt = -V cos(theta - psi); eq. (3): r dtheta/dt = V sin(theta - psi).
    """
    return -speed * np.cos(theta - psi), speed * np.sin(theta - psi) / r


def paper_gains(theta0, psi0, N, b1, t_reach=np.inf):
    """The paper's closed-form b0 and c for given N, b1 (section 4).

    Eq. (5) and eq. (6) with theta(t0 + t_reach) taken equal to theta(t0):
    ``b0 = (psi0 - theta0) / (1 - exp(-b1*t_reach))``, ``c = psi0 - N*theta0 - b0``.
    With t_reach -> inf this is the paper's ``c = (1 - N)*theta0``, ``b0 = psi0 - theta0``
    (Table 1: b0 = -0.0501, c = -0.1503, c' = -9.5751). It ignores the drift of theta during
    the manoeuvre, which is why the flown pass is slightly too close; the designer uses it
    as the first guess of its NLP.
    """
    decay = 0.0 if not np.isfinite(t_reach) else float(np.exp(-b1 * t_reach))
    b0 = (psi0 - theta0) / (1.0 - decay)
    return OffsetGains(N=float(N), b0=float(b0), b1=float(b1), c=float(psi0 - N * theta0 - b0))


def overload_g(speed, psi_dot):
    """Overload (g) of a UAV whose velocity (relative or own) turns at psi_dot keeping
    |v| = speed: ``speed * |psi_dot| / G0`` (docs/law.md)."""
    return speed * np.abs(psi_dot) / G0


#: Designs keep the peak overload this fraction under the UAV's limit, so that the flown
#: peak (from an independent integration) stays under the limit itself.
OVERLOAD_MARGIN = 1e-3


def design_limit_g(max_overload_g):
    """The peak overload a design may use: the limit less :data:`OVERLOAD_MARGIN`."""
    return max_overload_g * (1.0 - OVERLOAD_MARGIN)


def least_reach_time(aim_distance_m, speed_mps, terminal_fraction):
    """t_min = (1 - f) R / V: the least time to close from R to the terminal radius f*R
    at the speed V (the paper's section-4 bound, with the terminal radius)."""
    return (1.0 - terminal_fraction) * aim_distance_m / speed_mps


def rotate_offset(c, N, angle_rad):
    """The offset c of the same law in a frame whose angles are ``angle_rad`` larger.

    psi = N*theta + c is rotation-covariant: with psi' = psi + a and theta' = theta + a,
    psi' = N*theta' + c' for ``c' = c - (N - 1)*a``; N, b0 and b1 do not change.
    """
    return c - (N - 1.0) * angle_rad
