"""An independent re-flyer of a whole mission (CONTRACT.md sections 3, 3b and 6), from the
result's JSON alone: phase 1, the hold, phase 2 to the target, the hold after its end.

Nothing here imports the package (neither ``designer`` nor ``models``), nor
tests/contract_flight.py's flight: each UAV is flown by its own entry,

    phase 1 (0 <= t <= t_reach_s):  theta = atan2(d.e2, d.e1),  d = aim_point + w*t - x,
                                    psi = N*theta + c + b0*exp(-b1*t),
                                    v = w + V*(cos psi*e1 + sin psi*e2)
    then held to phase2.switch_time_s (or for ever, without a phase 2);
    phase 2 (tau' = t - switch):    theta_T = atan2(d.e2, d.e1), d = target - x,
                                    chi = N*theta_T + c + b0*exp(-b1*tau'),
                                    v = s*(cos chi*e1 + sin chi*e2)   until arrival_time_s,
    then held,

with a hand-written fixed-step RK4 on every UAV's own time grid (a step boundary on each of
its t_reach, switch and arrival), every pair's separation then measured on a common fine
grid of the tracks' cubic Hermite interpolants, with a golden-section refinement around each
sampled local minimum, and in closed form for the straight tails after the last event.
"""

import math

TWO_PI = 2.0 * math.pi


def _unwrap(angle, ref):
    return angle + TWO_PI * round((ref - angle) / TWO_PI)


def _dot(a, b):
    return sum(x * y for x, y in zip(a, b, strict=True))


def _basis(entry, dim):
    b = entry.get("plane_basis")
    if b is None:
        return [1.0, 0.0], [0.0, 1.0]
    return [float(x) for x in b[0]], [float(x) for x in b[1]]


class _Leg:
    """One law: (aim at t, frame velocity, speed, gains, basis, theta0, duration)."""

    def __init__(self, aim, w, speed, gains, basis, theta0, duration):
        self.aim, self.w, self.speed = aim, w, speed
        self.N, self.b0, self.b1, self.c = (float(gains[k]) for k in ("N", "b0", "b1", "c"))
        self.e1, self.e2 = basis
        self.theta0, self.duration = theta0, duration

    def velocity(self, tau, x, theta_ref):
        d = [a + wi * tau - xi for a, wi, xi in zip(self.aim, self.w, x, strict=True)]
        theta = _unwrap(math.atan2(_dot(d, self.e2), _dot(d, self.e1)), theta_ref)
        psi = self.N * theta + self.c + self.b0 * math.exp(-self.b1 * tau)
        c, s = math.cos(psi), math.sin(psi)
        return [wi + self.speed * (c * a + s * b)
                for wi, a, b in zip(self.w, self.e1, self.e2, strict=True)], theta


def _fly_leg(leg, x0, dt):
    """RK4 of one leg: (times from its start, positions, velocities)."""
    n = max(1, math.ceil(leg.duration / dt - 1e-9))
    h = leg.duration / n
    x, theta = list(x0), leg.theta0
    v, theta = leg.velocity(0.0, x, theta)
    ts, xs, vs = [0.0], [list(x)], [v]
    for k in range(n):
        t = k * h
        k1, _ = leg.velocity(t, x, theta)
        k2, _ = leg.velocity(t + h / 2, [a + h / 2 * b for a, b in zip(x, k1, strict=True)],
                             theta)
        k3, _ = leg.velocity(t + h / 2, [a + h / 2 * b for a, b in zip(x, k2, strict=True)],
                             theta)
        k4, _ = leg.velocity(t + h, [a + h * b for a, b in zip(x, k3, strict=True)], theta)
        x = [a + h / 6 * (p + 2 * q + 2 * r + s)
             for a, p, q, r, s in zip(x, k1, k2, k3, k4, strict=True)]
        v, theta = leg.velocity(t + h, x, theta)
        ts.append(t + h)
        xs.append(list(x))
        vs.append(v)
    return ts, xs, vs


class Track:
    """One UAV's whole flight: nodes (t, x, v); straight with the last velocity afterwards."""

    def __init__(self, u, dt):
        x0 = [float(a) for a in u["initial_position_m"]]
        dim = len(x0)
        self.t, self.x, self.v = [0.0], [x0], [[float(a) for a in u["initial_velocity_mps"]]]
        if u.get("gains") is not None and float(u.get("t_reach_s") or 0.0) > 0.0:
            leg = _Leg([float(a) for a in u["aim_point_m"]],
                       [float(a) for a in u["frame_velocity_mps"]],
                       float(u["relative_speed_mps"]), u["gains"], _basis(u, dim),
                       float(u["theta0_rad"]), float(u["t_reach_s"]))
            self._append(_fly_leg(leg, x0, dt), 0.0, first=True)
        p2 = u.get("phase2")
        if p2 is not None and p2.get("gains") is not None:
            t_sw = float(p2["switch_time_s"])
            self._hold_to(t_sw)
            leg = _Leg([float(a) for a in p2["target_m"]], [0.0] * dim, float(p2["speed_mps"]),
                       p2["gains"], _basis(p2, dim), float(p2["theta0_rad"]),
                       float(p2["arrival_time_s"]) - t_sw)
            # phase 2 starts with the velocity of its law (its psi0: the heading at the switch)
            self._append(_fly_leg(leg, self.x[-1], dt), t_sw)

    def _hold_to(self, t):
        dt = t - self.t[-1]
        if dt > 0.0:
            self.t.append(t)
            self.x.append([a + b * dt for a, b in zip(self.x[-1], self.v[-1], strict=True)])
            self.v.append(list(self.v[-1]))

    def _append(self, leg, t0, first=False):
        ts, xs, vs = leg
        if first:
            self.v[0] = vs[0]
        else:  # the switch: a node with the phase-2 velocity at the same time
            self.t.append(t0)
            self.x.append(xs[0])
            self.v.append(vs[0])
        self.t += [t0 + t for t in ts[1:]]
        self.x += xs[1:]
        self.v += vs[1:]

    @property
    def end(self):
        return self.t[-1]

    def at(self, t):
        """Position at t: cubic Hermite between nodes, straight after the last."""
        if t >= self.t[-1]:
            return [a + b * (t - self.t[-1]) for a, b in zip(self.x[-1], self.v[-1], strict=True)]
        lo, hi = 0, len(self.t) - 1
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if self.t[mid] <= t:
                lo = mid
            else:
                hi = mid
        h = self.t[hi] - self.t[lo]
        if h <= 0.0:
            return list(self.x[hi])
        s = (t - self.t[lo]) / h
        h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
        h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
        return [h00 * a + h10 * h * va + h01 * b + h11 * h * vb
                for a, va, b, vb in zip(self.x[lo], self.v[lo], self.x[hi], self.v[hi],
                                        strict=True)]


def _golden(f, a, b, iterations=60):
    g = (math.sqrt(5.0) - 1.0) / 2.0
    c, d = b - g * (b - a), a + g * (b - a)
    fc, fd = f(c), f(d)
    for _ in range(iterations):
        if fc < fd:
            b, d, fd = d, c, fc
            c = b - g * (b - a)
            fc = f(c)
        else:
            a, c, fc = c, d, fd
            d = a + g * (b - a)
            fd = f(d)
    return (fc, c) if fc < fd else (fd, d)


def fly_mission(data, *, dt=0.01, grid_dt=0.05):
    """Fly every UAV of a result dict (pair, 3D pair or fleet) over the whole mission.

    Returns
    -------
    dict
        ``tracks`` (one :class:`Track` a UAV) and ``pairs``: a list of
        ``{"uavs": (i, j), "min_separation_m", "time_s"}``, the least separation of every
        pair over the whole flight (to infinity on the straight tails).
    """
    tracks = [Track(u, dt) for u in data["uavs"]]
    if not tracks:  # a result without UAV entries (a failed fleet allocation): nothing flies
        return {"tracks": [], "pairs": []}
    t_end = max(tr.end for tr in tracks)
    n = max(8, math.ceil(t_end / grid_dt))
    grid = [t_end * k / n for k in range(n + 1)]
    pos = [[tr.at(t) for t in grid] for tr in tracks]
    pairs = []
    for i in range(len(tracks)):
        for j in range(i + 1, len(tracks)):
            def sep(t, i=i, j=j):
                a, b = tracks[i].at(t), tracks[j].at(t)
                return math.dist(a, b)

            s = [math.dist(a, b) for a, b in zip(pos[i], pos[j], strict=True)]
            best = (s[0], 0.0)
            for k in range(1, n):
                if s[k] <= s[k - 1] and s[k] <= s[k + 1]:
                    best = min(best, _golden(sep, grid[k - 1], grid[k + 1]))
            best = min(best, (s[-1], t_end))
            d = [a - b for a, b in zip(pos[i][-1], pos[j][-1], strict=True)]
            w = [a - b for a, b in zip(tracks[i].v[-1], tracks[j].v[-1], strict=True)]
            ww = _dot(w, w)
            if ww > 0.0:
                t_star = max(0.0, -_dot(d, w) / ww)
                best = min(best, (math.dist([a + b * t_star for a, b in zip(d, w, strict=True)],
                                            [0.0] * len(d)), t_end + t_star))
            pairs.append({"uavs": (i, j), "min_separation_m": best[0], "time_s": best[1]})
    return {"tracks": tracks, "pairs": pairs}
