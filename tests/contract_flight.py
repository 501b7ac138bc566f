"""An independent re-flyer of a design result: CONTRACT.md section 3, from the JSON alone.

Nothing here imports the package (neither ``designer`` nor ``models``): the inputs are the
numbers of the result file (section 4) and the lines of section 3,

    P_i(tau)   = aim_point_m + frame_velocity_mps * tau
    theta_i    = bearing from UAV i to P_i, continuous, starting at theta0_rad
    psi_i      = N*theta_i + c + b0*exp(-b1*tau)
    v_i        = frame_velocity_mps + relative_speed_mps*(cos psi_i, sin psi_i), tau <= t_reach_s
    v_i        = v_i(t_reach_s) afterwards
    n_i        = relative_speed_mps*|dpsi_i/dtau| / g0

integrated with a hand-written fixed-step RK4 (a step boundary falls exactly on each
t_reach), the bearing taken with atan2 and unwrapped against the previous step's value, the
closest approach found on the sampled relative track with a segment-wise refinement, and in
closed form for the straight tail after the last t_reach.
"""

import math

G0 = 9.80665  # CONTRACT.md: overload in g with g0 = 9.80665 m/s^2
TWO_PI = 2.0 * math.pi


def unwrap_to(angle, reference):
    """``angle + 2*pi*k`` closest to ``reference`` (keeps a bearing continuous)."""
    return angle + TWO_PI * round((reference - angle) / TWO_PI)


class _Law:
    """One UAV's phase-1 law, from its entry in the result's ``uavs`` list."""

    def __init__(self, u):
        self.p0 = tuple(float(x) for x in u["initial_position_m"])
        self.aim = tuple(float(x) for x in u["aim_point_m"])
        self.w = tuple(float(x) for x in u["frame_velocity_mps"])
        self.speed = float(u["relative_speed_mps"])
        self.theta0 = float(u["theta0_rad"])
        g = u["gains"]
        self.N, self.b0, self.b1, self.c = (float(g[k]) for k in ("N", "b0", "b1", "c"))
        self.t_reach = float(u["t_reach_s"])
        self.v_hold = None  # velocity held after t_reach (set when the flight gets there)

    def _geometry(self, t, x, y, theta_ref):
        dx = self.aim[0] + self.w[0] * t - x
        dy = self.aim[1] + self.w[1] * t - y
        theta = unwrap_to(math.atan2(dy, dx), theta_ref)
        return dx, dy, theta

    def psi(self, t, theta):
        return self.N * theta + self.c + self.b0 * math.exp(-self.b1 * t)

    def velocity(self, t, x, y, theta_ref):
        """World velocity of the UAV at time t (phase 1, or held after t_reach)."""
        if t > self.t_reach:
            return self.v_hold
        _, _, theta = self._geometry(t, x, y, theta_ref)
        psi = self.psi(t, theta)
        return (self.w[0] + self.speed * math.cos(psi), self.w[1] + self.speed * math.sin(psi))

    def state(self, t, x, y, theta_ref):
        """(theta, psi, overload_g) at time t <= t_reach; dpsi/dt analytic from the geometry."""
        dx, dy, theta = self._geometry(t, x, y, theta_ref)
        psi = self.psi(t, theta)
        vx = self.w[0] + self.speed * math.cos(psi)
        vy = self.w[1] + self.speed * math.sin(psi)
        ddx, ddy = self.w[0] - vx, self.w[1] - vy  # rate of the line UAV -> aim point
        theta_dot = (dx * ddy - dy * ddx) / (dx * dx + dy * dy)
        psi_dot = self.N * theta_dot - self.b0 * self.b1 * math.exp(-self.b1 * t)
        return theta, psi, self.speed * abs(psi_dot) / G0


def _segment_min(ax, ay, bx, by):
    """Closest distance of the origin to the segment from a to b."""
    ex, ey = bx - ax, by - ay
    ee = ex * ex + ey * ey
    s = 0.0 if ee == 0.0 else min(1.0, max(0.0, -(ax * ex + ay * ey) / ee))
    return math.hypot(ax + s * ex, ay + s * ey), s


def fly_result(data, *, dt=0.005):
    """Fly the two UAVs of a result dict as CONTRACT.md section 3 says.

    Returns
    -------
    dict
        ``min_separation_m``, ``time_of_closest_approach_s``, ``peak_overload_g`` (list of
        two), ``psi_at_reach_rad`` and ``theta_at_reach_rad`` (lists of two), and
        ``max_speed_error_mps``: the largest | |v - frame_velocity| - relative_speed | met,
        a self-check of the flyer.
    """
    laws = [_Law(u) for u in data["uavs"]]
    stops = sorted({0.0, *(law.t_reach for law in laws)})
    pos = [list(law.p0) for law in laws]
    theta = [law.theta0 for law in laws]
    # the bearing at t0 must be theta0 (the aim point lies at theta0 from the UAV)
    for i, law in enumerate(laws):
        theta[i], _, _ = law.state(0.0, *pos[i], law.theta0)
    peaks = [0.0, 0.0]
    speed_err = 0.0
    psi_end = [None, None]
    theta_end = [None, None]

    def sample(t):
        nonlocal speed_err
        for i, law in enumerate(laws):
            if t <= law.t_reach:
                theta[i], psi, n = law.state(t, *pos[i], theta[i])
                peaks[i] = max(peaks[i], n)
                v = law.velocity(t, *pos[i], theta[i])
                rel = math.hypot(v[0] - law.w[0], v[1] - law.w[1])
                speed_err = max(speed_err, abs(rel - law.speed))
                if t == law.t_reach:
                    law.v_hold = v
                    psi_end[i], theta_end[i] = psi, theta[i]

    def rhs(t, y):
        out = []
        for i, law in enumerate(laws):
            out.extend(law.velocity(t, y[2 * i], y[2 * i + 1], theta[i]))
        return out

    t = 0.0
    sample(t)
    rel = (pos[0][0] - pos[1][0], pos[0][1] - pos[1][1])
    best = (math.hypot(*rel), 0.0)
    for t_a, t_b in zip(stops[:-1], stops[1:], strict=True):
        n_steps = max(1, math.ceil((t_b - t_a) / dt - 1e-9))
        h = (t_b - t_a) / n_steps
        for k in range(n_steps):
            t = t_a + k * h
            t_next = t_b if k == n_steps - 1 else t_a + (k + 1) * h
            y = [pos[0][0], pos[0][1], pos[1][0], pos[1][1]]
            k1 = rhs(t, y)
            k2 = rhs(t + h / 2, [a + h / 2 * b for a, b in zip(y, k1, strict=True)])
            k3 = rhs(t + h / 2, [a + h / 2 * b for a, b in zip(y, k2, strict=True)])
            k4 = rhs(t_next, [a + h * b for a, b in zip(y, k3, strict=True)])
            y = [a + h / 6 * (p + 2 * q + 2 * r + s)
                 for a, p, q, r, s in zip(y, k1, k2, k3, k4, strict=True)]
            pos = [[y[0], y[1]], [y[2], y[3]]]
            sample(t_next)
            new_rel = (y[0] - y[2], y[1] - y[3])
            s, frac = _segment_min(*rel, *new_rel)
            if s < best[0]:
                best = (s, t + frac * h)
            rel = new_rel
    # both straight after the last t_reach: closest approach of two lines, in closed form
    wx = laws[0].v_hold[0] - laws[1].v_hold[0]
    wy = laws[0].v_hold[1] - laws[1].v_hold[1]
    t_star = max(0.0, -(rel[0] * wx + rel[1] * wy) / max(wx * wx + wy * wy, 1e-300))
    s = math.hypot(rel[0] + wx * t_star, rel[1] + wy * t_star)
    if s < best[0]:
        best = (s, stops[-1] + t_star)
    return {
        "min_separation_m": best[0],
        "time_of_closest_approach_s": best[1],
        "peak_overload_g": peaks,
        "psi_at_reach_rad": psi_end,
        "theta_at_reach_rad": theta_end,
        "max_speed_error_mps": speed_err,
    }
