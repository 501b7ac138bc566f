"""One UAV under the law as flown (docs/law.md), in the world frame.

The velocity of UAV i at time tau, from its own design entry alone::

    P(tau)   = aim_point_m + frame_velocity_mps * tau
    theta    = bearing from the UAV to P (integrated as a state, so it stays continuous)
    psi      = N*theta + c + b0*exp(-b1*tau)
    v        = frame_velocity_mps + relative_speed_mps * (cos psi, sin psi),  tau <= t_reach
    v        = v(t_reach) afterwards

theta_dot follows from the geometry of the line to the moving aim point,
theta_dot = (d x d_dot) / |d|^2 with d = P - x.
"""

import math
from dataclasses import dataclass

import numpy as np

from models.law import heading_rate, offset_heading, overload_g


@dataclass(frozen=True, kw_only=True)
class FlownUav:
    """What a flight needs of one UAV's design (the result file's own numbers).

    ``gains`` is (N, b0, b1, c), or None for a UAV that flies straight at
    ``initial_velocity_mps``.
    """

    position_m: np.ndarray
    initial_velocity_mps: np.ndarray
    max_overload_g: float
    gains: tuple | None = None
    aim_point_m: np.ndarray | None = None
    frame_velocity_mps: np.ndarray | None = None
    relative_speed_mps: float = 0.0
    theta0_rad: float = 0.0
    t_reach_s: float = 0.0

    @classmethod
    def straight(cls, position_m, velocity_mps, max_overload_g):
        """A UAV that keeps its initial velocity."""
        return cls(position_m=np.asarray(position_m, dtype=float),
                   initial_velocity_mps=np.asarray(velocity_mps, dtype=float),
                   max_overload_g=float(max_overload_g))

    def scaled(self, origin_m, frame_mps, length_m, time_s):
        """The same UAV in scaled variables: lengths / ``length_m`` from ``origin_m``, times /
        ``time_s``, velocities in the frame moving with ``frame_mps`` (the law is the same in
        every frame moving uniformly: it sees only the line to the aim point and its rate).
        ``max_overload_g`` is kept (the verdict compares dimensional overloads)."""
        o, u0 = np.asarray(origin_m, dtype=float), np.asarray(frame_mps, dtype=float)
        speed = length_m / time_s
        base = dict(position_m=(self.position_m - o) / length_m,
                    initial_velocity_mps=(self.initial_velocity_mps - u0) / speed,
                    max_overload_g=self.max_overload_g, theta0_rad=self.theta0_rad)
        if self.gains is None:
            return FlownUav(**base)
        N, b0, b1, c = self.gains
        return FlownUav(**base, gains=(N, b0, b1 * time_s, c),
                        aim_point_m=(np.asarray(self.aim_point_m, dtype=float) - o) / length_m,
                        frame_velocity_mps=(np.asarray(self.frame_velocity_mps, dtype=float)
                                            - u0) / speed,
                        relative_speed_mps=self.relative_speed_mps / speed,
                        t_reach_s=self.t_reach_s / time_s)

    def law_params(self):
        """The parameters of :func:`designer.flight.rk4.law_rates` (in this UAV's units)."""
        w, a = self.frame_velocity_mps, self.aim_point_m
        return np.array([*self.gains, self.relative_speed_mps, w[0], w[1], a[0], a[1]],
                        dtype=float)

    def _values(self):
        vals = [*self.position_m, *self.initial_velocity_mps]
        if self.gains is not None:
            vals += [*self.aim_point_m, *self.frame_velocity_mps, *self.gains,
                     self.relative_speed_mps, self.theta0_rad, self.t_reach_s]
        return vals

    def finite(self):
        """Whether every number of the design is finite (:meth:`numbers`, without the array)."""
        return all(map(math.isfinite, self._values()))

    def numbers(self):
        """Every number of the design (to refuse non-finite ones before flying)."""
        return np.array(self._values(), dtype=float)


def velocity(u: FlownUav, tau, pos, theta):
    """Velocity (m/s, shape (2, ...)), theta_dot (rad/s) and psi of UAV u at time(s) tau.

    ``tau``, ``theta`` scalars or arrays of one shape, ``pos`` of shape (2, ...). After
    t_reach the velocity is held at its value there and theta is frozen (theta_dot = 0).
    """
    if u.gains is None:
        v = np.multiply.outer(u.initial_velocity_mps, np.ones_like(tau))
        return v, np.zeros_like(tau), None
    N, b0, b1, c = u.gains
    after = np.asarray(tau) > u.t_reach_s
    psi = offset_heading(theta, np.minimum(tau, u.t_reach_s), N, b0, b1, c)
    w = np.reshape(u.frame_velocity_mps, (2,) + (1,) * np.ndim(tau))
    v = w + u.relative_speed_mps * np.array([np.cos(psi), np.sin(psi)])
    a = np.reshape(u.aim_point_m, w.shape)
    d = a + w * tau - pos
    d_dot = w - v
    # the floor only keeps the held part (after t_reach, where theta_dot is 0) finite: while
    # the law flies, the aim point is at least the terminal radius away
    R2 = float(np.sum((np.asarray(u.aim_point_m, dtype=float) - u.position_m) ** 2))
    floor = max(1e-18 * R2, 1e-300)
    theta_dot = (d[0] * d_dot[1] - d[1] * d_dot[0]) / np.maximum(d[0] ** 2 + d[1] ** 2, floor)
    return v, np.where(after, 0.0, theta_dot), psi


def overload(u: FlownUav, t, pos, theta):
    """Overload (g) of UAV u at times t (arrays of one shape); 0 after t_reach, where the
    velocity is held, and 0 for a UAV that flies straight."""
    if u.gains is None:
        return np.zeros_like(t)
    N, b0, b1, _ = u.gains
    _, theta_dot, _ = velocity(u, t, pos, theta)
    n = overload_g(u.relative_speed_mps, heading_rate(theta_dot, t, N, b0, b1))
    return np.where(t <= u.t_reach_s, n, 0.0)
