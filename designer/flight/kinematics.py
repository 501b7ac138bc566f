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
from functools import cached_property

import numpy as np

from models.law import OffsetGains, OffsetLaw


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
        return FlownUav(**base, gains=OffsetGains.of(self.gains).in_time(time_s).values(),
                        aim_point_m=(np.asarray(self.aim_point_m, dtype=float) - o) / length_m,
                        frame_velocity_mps=(np.asarray(self.frame_velocity_mps, dtype=float)
                                            - u0) / speed,
                        relative_speed_mps=self.relative_speed_mps / speed,
                        t_reach_s=self.t_reach_s / time_s)

    def law(self):
        """The UAV's law (:class:`models.law.OffsetLaw`, in this UAV's units)."""
        return self._law

    @cached_property
    def _law(self):  # built once a UAV: the flights ask for it at every evaluation
        return OffsetLaw(gains=OffsetGains.of(self.gains), speed=self.relative_speed_mps,
                         frame_velocity=tuple(self.frame_velocity_mps),
                         aim_point=tuple(self.aim_point_m), t_reach=self.t_reach_s)

    def law_params(self):
        """The parameters of :func:`designer.flight.rk4.law_rates` (in this UAV's units)."""
        return np.array(self.law().params(), dtype=float)

    def _values(self):
        vals = [*self.position_m, *self.initial_velocity_mps]
        if self.gains is not None:
            vals += [*self.aim_point_m, *self.frame_velocity_mps,
                     *OffsetGains.of(self.gains).values(),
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
    law = u.law()
    t = np.minimum(tau, u.t_reach_s)
    vx, vy, theta_dot = law.rates(t, pos[0], pos[1], theta)
    v = np.array(np.broadcast_arrays(vx, vy))
    return v, np.where(np.asarray(tau) > u.t_reach_s, 0.0, theta_dot), law.heading(theta, t)


def overload(u: FlownUav, t, pos, theta):
    """Overload (g) of UAV u at times t (arrays of one shape); 0 after t_reach, where the
    velocity is held, and 0 for a UAV that flies straight."""
    if u.gains is None:
        return np.zeros_like(t)
    _, theta_dot, _ = velocity(u, t, pos, theta)
    return np.where(t <= u.t_reach_s, u.law().overload_g(theta_dot, t), 0.0)
