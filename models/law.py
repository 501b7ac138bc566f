"""The offset guidance law and the relative kinematics (paper, eqs. (2)-(6), (8)-(10)).

The functions use only arithmetic and numpy ufuncs, so they evaluate on floats and arrays
and, unchanged, on CasADi symbols (the designer builds its NLP from these same lines).
"""

from dataclasses import dataclass, fields, replace

import numpy as np

#: Standard gravity (m/s^2); overloads are |dv/dt| / G0.
G0 = 9.80665


#: The one singularity floor of the law: the squared length of the line of sight below
#: which its rate is not divided by it (a UAV on its aim point; the law never flies there,
#: the floor only keeps a held or degenerate state finite).
SIGHT_FLOOR = 1e-300


@dataclass(frozen=True)
class OffsetGains:
    """Gains of psi(t) = N*theta(t) + c + b0*exp(-b1*t) (eq. (4); b1 in 1/s, b0 and c in rad).

    The one place the law's heading and its rate are written (:meth:`heading`,
    :meth:`heading_rate`), and how the gains change with the time unit (:meth:`in_time`) and
    the angle origin (:meth:`rotated`): a new gain term is a field here with its part of the
    two methods (and of :meth:`in_time` when it carries a time unit).
    """

    N: float
    b0: float
    b1: float
    c: float

    def as_dict(self):
        return {f.name: getattr(self, f.name) for f in fields(self)}

    def values(self):
        """The gains in the order of their fields (how a flight's parameters carry them)."""
        return tuple(getattr(self, f.name) for f in fields(self))

    @classmethod
    def of(cls, gains):
        """The gains of an :class:`OffsetGains`, a dict, or a sequence in field order."""
        if isinstance(gains, cls):
            return gains
        if isinstance(gains, dict):
            return cls(**{f.name: gains[f.name] for f in fields(cls) if f.name in gains})
        return cls(*gains)

    def heading(self, theta, t):
        """Direction of the relative velocity commanded by the law at time t, eq. (4)/(8)."""
        return self.N * theta + self.c + self.b0 * np.exp(-self.b1 * t)

    def heading_rate(self, theta_dot, t):
        """d psi / dt of the law: N*theta_dot - b0*b1*exp(-b1*t)."""
        return self.N * theta_dot - self.b0 * self.b1 * np.exp(-self.b1 * t)

    def in_time(self, time_s):
        """The same law with times measured in units of ``time_s`` (b1 in 1/unit)."""
        return replace(self, b1=self.b1 * time_s)

    def rotated(self, angle_rad):
        """The same law in a frame whose angles are ``angle_rad`` larger (:func:`rotate_offset`)."""
        return replace(self, c=rotate_offset(self.c, self.N, angle_rad))


#: The gains' names, in the order a flight's parameters carry them.
GAIN_NAMES = tuple(f.name for f in fields(OffsetGains))


def offset_heading(theta, t, N, b0, b1, c):
    """Direction of the relative velocity commanded by the offset law, eq. (4)/(8)."""
    return OffsetGains(N, b0, b1, c).heading(theta, t)


def heading_rate(theta_dot, t, N, b0, b1):
    """d psi / dt of the offset law: N*theta_dot - b0*b1*exp(-b1*t)."""
    return OffsetGains(N, b0, b1, 0.0).heading_rate(theta_dot, t)


def sight_rate(dx, dy, ddx, ddy):
    """Rate of the bearing of the line d = (dx, dy) turning at d_dot = (ddx, ddy):
    (d x d_dot) / |d|^2, floored at :data:`SIGHT_FLOOR` (the law's one floor)."""
    return (dx * ddy - dy * ddx) / np.maximum(dx * dx + dy * dy, SIGHT_FLOOR)


@dataclass(frozen=True)
class OffsetLaw:
    """One UAV's law as flown (docs/law.md, section 4; CONTRACT.md, section 3).

    ``psi = gains.heading(theta, t)``; the UAV flies ``v = w + V (cos psi, sin psi)`` in its
    plane (``basis`` (e1, e2) of the plane in the world, or None: the plane is the world),
    towards the aim point ``a + w t``. The fields may be floats, numpy arrays or CasADi
    symbols: every method is arithmetic and numpy ufuncs, so the same lines give the
    flights in numpy and the CasADi kernels (:meth:`params` / :meth:`from_params`: the flat
    parameter vector the kernels take).
    """

    gains: OffsetGains
    speed: object  # V, the relative speed
    frame_velocity: tuple  # w, in the plane coordinates (or the world's with ``basis``)
    aim_point: tuple  # a, at t = 0
    t_reach: float = np.inf
    basis: tuple | None = None  # (e1, e2)

    #: Names of the flat parameters (:meth:`params`): the gains, V, w, a (in the plane).
    PARAMS = (*GAIN_NAMES, "V", "wx", "wy", "ax", "ay")

    def params(self):
        """The flat parameters (:data:`PARAMS`) of the law in its plane."""
        w, a = self.frame_velocity, self.aim_point
        return [*self.gains.values(), self.speed, w[0], w[1], a[0], a[1]]

    @classmethod
    def from_params(cls, prm):
        """The law of the flat parameters ``prm`` (anything indexable: an array, a CasADi
        vector); entries after :data:`PARAMS` are ignored."""
        k = len(GAIN_NAMES)
        return cls(gains=OffsetGains(*(prm[i] for i in range(k))), speed=prm[k],
                   frame_velocity=(prm[k + 1], prm[k + 2]), aim_point=(prm[k + 3], prm[k + 4]))

    def heading(self, theta, t):
        return self.gains.heading(theta, t)

    def heading_rate(self, theta_dot, t):
        return self.gains.heading_rate(theta_dot, t)

    def overload_g(self, theta_dot, t):
        """|dv/dt| / g0 = V |dpsi/dt| / g0 (the speed V in units of g0's)."""
        return overload_g(self.speed, self.heading_rate(theta_dot, t))

    def turn(self, psi):
        """The relative velocity V (cos psi, sin psi) in the plane."""
        return self.speed * np.cos(psi), self.speed * np.sin(psi)

    def velocity(self, psi):
        """The UAV's velocity w + V (cos psi, sin psi): a pair of plane components, or with
        ``basis`` the world vector w + V (cos psi e1 + sin psi e2) (``psi`` a scalar, or
        (k,) with vectors as columns (dim, 1))."""
        if self.basis is None:
            cx, cy = self.turn(psi)
            return self.frame_velocity[0] + cx, self.frame_velocity[1] + cy
        e1, e2 = self.basis
        return self.frame_velocity + self.speed * (np.cos(psi) * e1 + np.sin(psi) * e2)

    def rates(self, t, x, y, theta):
        """(vx, vy, theta_dot) in the plane at time t, position (x, y), bearing theta: the
        line to the aim point is d = a + w t - x, its rate w - v = -V (cos psi, sin psi)."""
        psi = self.heading(theta, t)
        cx, cy = self.turn(psi)
        w, a = self.frame_velocity, self.aim_point
        dx, dy = a[0] + w[0] * t - x, a[1] + w[1] * t - y
        return w[0] + cx, w[1] + cy, sight_rate(dx, dy, -cx, -cy)


    def rates_in_space(self, t, x, theta):
        """(v, theta_dot) of a UAV at ``x`` of the world (dim, ...) flying the law of a
        ``basis`` law in its plane: v = :meth:`velocity`, theta_dot = the rate of the
        bearing of d = a + w t - x in the plane, d_dot = w - v (vectors as columns of
        (dim, 1) for arrays of states)."""
        psi = self.heading(theta, t)
        e1, e2 = self.basis
        v = self.velocity(psi)
        d = self.aim_point + self.frame_velocity * t - x
        dd = self.frame_velocity - v
        return v, sight_rate(_dot(d, e1), _dot(d, e2), _dot(dd, e1), _dot(dd, e2))


def _dot(u, e):
    """u . e over the first axis (vectors or columns of vectors)."""
    return np.sum(u * e, axis=0)


def tangency_error(min_separation_m, required_separation_m):
    """How far the closest approach is from tangency: d_min / (r_A + r_B) - 1."""
    return min_separation_m / required_separation_m - 1.0


def closest_approach_time(d, w):
    """When two points d apart, closing at the relative velocity w, are closest on straight
    lines: max(0, -(d . w) / (w . w)) (0 when w = 0); d, w vectors (a float), or arrays of
    them on the last axis (an array of times)."""
    d, w = np.asarray(d, dtype=float), np.asarray(w, dtype=float)
    if d.ndim == 1:
        ww = float(np.dot(w, w))
        return max(0.0, -float(np.dot(d, w)) / ww) if ww > 0.0 else 0.0
    ww = np.einsum("...k,...k->...", w, w)
    safe = np.where(ww > 0.0, ww, 1.0)
    return np.where(ww > 0.0, np.maximum(0.0, -np.einsum("...k,...k->...", d, w) / safe), 0.0)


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


def paper_return_gains(theta0, psi0, theta_point, N, b1):
    """The paper's phase-2 gains (section 4, Fig. 10) for given N, b1.

    ``c = (1 - N)*theta_point``, with theta_point the bearing to the target from the nominal
    conflict point, and b0 from eq. (5) at the switch, ``psi0 = N*theta0 + c + b0``, so that
    the heading is continuous (theta0, psi0: the bearing to the target and the heading where
    the UAV is at the switch). The law then steers the bearing to the target onto
    theta_point: the UAV rejoins the line from the conflict point to its target.
    """
    c = (1.0 - N) * theta_point
    return OffsetGains(N=float(N), b0=float(psi0 - N * theta0 - c), b1=float(b1), c=float(c))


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
