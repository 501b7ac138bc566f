"""Phase 2: back to the target after the avoidance (paper, section 4 and Fig. 10).

After its avoidance manoeuvre (past its ``t_reach``) and once the pair is past the closest
approach, a UAV with a ``target_m`` steers its *own* heading with the offset law towards its
target, holding the speed it has at the switch (CONTRACT.md section 3b)::

    chi(tau') = N*theta_T(tau') + c + b0*exp(-b1*tau'),   v = s*(cos chi, sin chi)

That is the problem of :mod:`designer.nlp` with V = s (the UAV's own speed at the switch),
R = its distance to the target, theta0 = the bearing to the target and psi0 = its heading,
so the gains come from the same IPOPT program: eq. (5) at the switch, eq. (6) at arrival.

This module also flies a whole mission from a result dictionary alone (phase 1 as CONTRACT.md
section 3, then phase 2 as section 3b), which is what the plots and the report draw.
No matplotlib here.
"""

from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from designer.nlp import GainProblem, GainProgram
from designer.validate import ATOL, RTOL, FlownUav, _velocity
from models.law import G0, heading_rate, offset_heading

SCHEMA = "designer.design/2"
#: The NLP keeps the peak this fraction under the limit, so the flown peak stays under it
#: (the same margin as the avoidance design in :mod:`designer.pipeline`).
OVERLOAD_MARGIN = 1e-3
#: Phase 2 cannot start this close to the target (m).
CAPTURE_RADIUS_M = 1.0
#: A UAV "arrives" when its miss at the target is at most this fraction of the straight-line
#: distance from its initial position to the target (issue 5: under 1 % of the initial range).
ARRIVAL_FRACTION = 0.01
#: Phase 2 is flown for at most this multiple of the straight time R/s from the switch.
TIME_FACTOR = 4.0
#: Samples per second of the flown histories.
SAMPLES_PER_S = 20.0

TWO_PI = 2.0 * np.pi


# ---------------------------------------------------------------- flown histories
@dataclass
class Track:
    """One UAV's flown history (time on the last axis).

    ``phase`` is 1 during the avoidance manoeuvre (0 <= t <= t_reach), 0 while it holds its
    velocity (t_reach < t < switch), 2 on the way back to the target under the law, 3 holding
    its velocity after the law's terminal radius, to the closest point to the target.
    ``sight_rad`` is the sight angle of the law flown at that time: phase 1, the virtual UAV's
    bearing to its aim point (CONTRACT.md 3); phase 2, the bearing to the target (3b); NaN while
    holding. ``psi_rad`` is the commanded direction: phase 1 the relative velocity's, phase 2
    the UAV's own heading.
    """

    name: str
    t_s: np.ndarray
    position_m: np.ndarray  # (2, k)
    velocity_mps: np.ndarray  # (2, k)
    sight_rad: np.ndarray
    psi_rad: np.ndarray
    overload_g: np.ndarray
    phase: np.ndarray
    path_m: np.ndarray  # path length flown since t0

    @property
    def heading_rad(self):
        """Direction of the UAV's own velocity, continuous (unwrapped)."""
        return np.unwrap(np.arctan2(self.velocity_mps[1], self.velocity_mps[0]))

    @property
    def speed_mps(self):
        return np.hypot(self.velocity_mps[0], self.velocity_mps[1])

    def at(self, t):
        """Position (m) at time t (linear interpolation of the dense samples)."""
        return np.array([np.interp(t, self.t_s, self.position_m[0]),
                         np.interp(t, self.t_s, self.position_m[1])])

    def extend(self, other):
        """This track followed by ``other`` (its first sample dropped when it repeats ours)."""
        k = 1 if other.t_s.size and self.t_s.size and other.t_s[0] <= self.t_s[-1] else 0
        cat = np.concatenate
        return Track(self.name, cat([self.t_s, other.t_s[k:]]),
                     cat([self.position_m, other.position_m[:, k:]], axis=1),
                     cat([self.velocity_mps, other.velocity_mps[:, k:]], axis=1),
                     cat([self.sight_rad, other.sight_rad[k:]]),
                     cat([self.psi_rad, other.psi_rad[k:]]),
                     cat([self.overload_g, other.overload_g[k:]]),
                     cat([self.phase, other.phase[k:]]),
                     cat([self.path_m, other.path_m[k:]]))


def flown_uav(u):
    """The :class:`~designer.validate.FlownUav` of one UAV of a result dictionary."""
    g = u.get("gains")
    v0 = np.asarray(u["initial_velocity_mps"], dtype=float)
    p0 = np.asarray(u["initial_position_m"], dtype=float)
    if g is None:  # flies straight at its initial velocity
        return FlownUav(p0, p0, v0, 0.0, 0.0, None, 0.0, float(u["max_overload_g"]), v0)
    return FlownUav(p0, np.asarray(u["aim_point_m"], dtype=float),
                    np.asarray(u["frame_velocity_mps"], dtype=float),
                    float(u["relative_speed_mps"]), float(u["theta0_rad"]),
                    (g["N"], g["b0"], g["b1"], g["c"]), float(u["t_reach_s"]),
                    float(u["max_overload_g"]), v0)


def fly_phase1(u: FlownUav, t_end_s, *, name="", samples_per_s=SAMPLES_PER_S):
    """Fly one UAV under CONTRACT.md section 3 from t0 to ``t_end_s``.

    The UAVs of a pair do not see each other in the law, so each is flown on its own:
    state (x, y, theta, path length), theta_dot from the geometry of the line to the moving
    aim point (as :mod:`designer.validate` does), the velocity held after t_reach.

    Returns
    -------
    Track
    """
    t_end_s = float(max(t_end_s, 0.0))

    def rhs(tau, y):
        v, theta_dot, _ = _velocity(u, tau, y[0:2], y[2])
        return [v[0], v[1], theta_dot, float(np.hypot(v[0], v[1]))]

    t_reach = u.t_reach_s if u.gains is not None else 0.0
    stops = sorted({0.0, min(t_reach, t_end_s), t_end_s})
    y = np.r_[u.position_m, u.theta0_rad, 0.0]
    ts_all, ys_all = [np.array([0.0])], [y[:, None]]
    for t_a, t_b in zip(stops[:-1], stops[1:], strict=True):
        if t_b <= t_a:
            continue
        sol = solve_ivp(rhs, (t_a, t_b), y, method="DOP853", rtol=RTOL, atol=ATOL,
                        dense_output=True)
        if sol.status < 0:
            raise RuntimeError(f"the phase-1 flight of {name} failed: {sol.message}")
        n = max(int((t_b - t_a) * samples_per_s), 8)
        ts = np.unique(np.r_[np.linspace(t_a, t_b, n + 1), sol.t])[1:]
        ts_all.append(ts)
        ys_all.append(sol.sol(ts))
        y = sol.y[:, -1]
    t = np.concatenate(ts_all)
    ys = np.concatenate(ys_all, axis=1)
    vel = np.empty((2, t.size))
    psi = np.full(t.size, np.nan)
    sight = np.full(t.size, np.nan)
    n_g = np.zeros(t.size)
    phase = np.zeros(t.size, dtype=int)
    for k, tau in enumerate(t):
        v, theta_dot, ps = _velocity(u, tau, ys[0:2, k], ys[2, k])
        vel[:, k] = v
        if u.gains is not None and tau <= u.t_reach_s:
            N, b0, b1, _ = u.gains
            psi[k], sight[k], phase[k] = ps, ys[2, k], 1
            n_g[k] = u.relative_speed_mps * abs(heading_rate(theta_dot, tau, N, b0, b1)) / G0
    return Track(name, t, ys[0:2], vel, sight, psi, n_g, phase, ys[3])


@dataclass
class Phase2Flight:
    """Phase 2 flown from the switch (times are mission times, from t0)."""

    track: Track
    arrival_time_s: float  # the law ends: the range is down to the terminal radius
    closest_time_s: float  # the closest point to the target (of the held straight line)
    miss_at_target_m: float
    peak_overload_g: float
    terminal_radius_m: float
    message: str


def fly_phase2(position_m, speed_mps, gains, theta0_rad, target_m, switch_time_s, *,
               terminal_fraction=0.01, path0_m=0.0, name="", samples_per_s=SAMPLES_PER_S):
    """Fly phase 2 (CONTRACT.md 3b) from the switch to the closest point to the target.

    The law is flown until the range falls to the terminal radius ``terminal_fraction * R``
    (R the distance at the switch), the radius the gains were designed to reach (the law is
    singular at the target: below a few metres theta_dot, hence the overload, grows without
    bound). That instant is ``arrival_time_s``. Afterwards the velocity is held, as after
    t_reach in phase 1, and the miss is the closest distance of that straight line to the
    target. Should the range reach its minimum before the terminal radius, that minimum is the
    arrival and the miss.

    Parameters
    ----------
    position_m : array (2,)
        Position at the switch.
    speed_mps : float
        Speed held, s.
    gains : dict or OffsetGains
        N, b0, b1, c.
    theta0_rad : float
        Bearing to the target at the switch (on the branch of the heading, section 2).
    target_m : array (2,)
    switch_time_s : float

    Returns
    -------
    Phase2Flight
    """
    g = gains if isinstance(gains, dict) else gains.as_dict()
    N, b0, b1, c = (float(g[k]) for k in ("N", "b0", "b1", "c"))
    s = float(speed_mps)
    target = np.asarray(target_m, dtype=float)
    p0 = np.asarray(position_m, dtype=float)
    R0 = float(np.hypot(*(target - p0)))
    r_T = terminal_fraction * R0

    def state_rates(tau, y):
        chi = offset_heading(y[2], tau, N, b0, b1, c)
        v = s * np.array([np.cos(chi), np.sin(chi)])
        d = target - y[0:2]
        theta_dot = (d[0] * (-v[1]) - d[1] * (-v[0])) / max(d @ d, 1e-12)
        return v, theta_dot, chi

    def rhs(tau, y):
        v, theta_dot, _ = state_rates(tau, y)
        return [v[0], v[1], theta_dot, s]

    def closest(tau, y):  # d . v: + while closing, crosses to - at the range minimum
        v, _, _ = state_rates(tau, y)
        return float((target - y[0:2]) @ v)

    closest.terminal, closest.direction = True, -1.0

    def terminal(tau, y):
        return float(np.hypot(*(target - y[0:2]))) - r_T

    terminal.terminal, terminal.direction = True, -1.0
    t_max = TIME_FACTOR * max(R0, 1.0) / s
    y0 = np.r_[p0, theta0_rad, path0_m]

    def approach(tau, y):
        return float(np.hypot(*(target - y[0:2]))) - 5.0 * r_T

    approach.terminal, approach.direction = True, -1.0
    # two legs: steps up to 8 r_T long to within 5 r_T, then steps shorter than r_T / 2, so
    # that no step jumps over the terminal radius (and the target); a step of the first leg
    # that crossed the 5 r_T circle and left it again (a chord <= 8 r_T) stays 3 r_T away, and
    # its range minimum is caught by ``closest``
    legs, t_a, y_a, events = [], 0.0, y0, None
    for limit, stop in ((8.0 * r_T / s, approach), (0.5 * r_T / s, terminal)):
        sol = solve_ivp(rhs, (t_a, t_max), y_a, method="DOP853", rtol=RTOL, atol=ATOL,
                        events=(closest, stop), dense_output=True, max_step=limit)
        if sol.status < 0:
            raise RuntimeError(f"the phase-2 flight of {name} failed: {sol.message}")
        legs.append(sol)
        t_a, y_a, events = float(sol.t[-1]), sol.y[:, -1], sol.t_events
        if not (sol.status == 1 and stop is approach and sol.t_events[1].size):
            break  # the range minimum, the terminal radius, or out of time
    sol_t = np.concatenate([leg.t for leg in legs])

    def dense(ts):
        out = np.empty((4, ts.size))
        for leg in legs:
            m = (ts >= leg.t[0]) & (ts <= leg.t[-1])
            out[:, m] = leg.sol(ts[m])
        return out

    status_end = legs[-1].status
    t_end = t_a
    n = max(int(t_end * samples_per_s), 8)
    w = np.linspace(0.0, 1.0, n + 1)
    # finer samples at the start, where the law turns hardest, and near the end
    ts = np.unique(np.r_[t_end * (1.0 - np.cos(np.pi * w)) / 2.0, sol_t])
    ys = dense(ts)
    vel = np.empty((2, ts.size))
    chi = np.empty(ts.size)
    n_g = np.empty(ts.size)
    for k, tau in enumerate(ts):
        v, theta_dot, ch = state_rates(tau, ys[:, k])
        vel[:, k], chi[k] = v, ch
        n_g[k] = s * abs(heading_rate(theta_dot, tau, N, b0, b1)) / G0
    track = Track(name, ts + switch_time_s, ys[0:2], vel, ys[2], chi, n_g,
                  np.full(ts.size, 2, dtype=int), ys[3])
    y_end = y_a
    d = target - y_end[0:2]
    v_end = vel[:, -1]
    if status_end == 1 and events[1].size:
        why = f"law flown to the terminal radius {r_T:.1f} m, then the velocity held"
        t_star = max(0.0, float(d @ v_end) / (s * s))
        miss = float(np.hypot(*(d - v_end * t_star)))
        if t_star > 0.0:  # the held straight line to its closest point (phase code 3)
            th = np.linspace(0.0, t_star, 5)[1:]
            hold = Track(name, t_end + th + switch_time_s, y_end[0:2, None] + v_end[:, None] * th,
                         np.repeat(v_end[:, None], th.size, axis=1), np.full(th.size, np.nan),
                         np.full(th.size, chi[-1]), np.zeros(th.size),
                         np.full(th.size, 3, dtype=int), y_end[3] + s * th)
            track = track.extend(hold)
    elif status_end == 1:
        why = "closest approach to the target before the terminal radius"
        t_star, miss = 0.0, float(np.hypot(*d))
    else:
        why = f"did not reach the target within {t_max:.1f} s"
        t_star, miss = 0.0, float(np.hypot(*d))
    return Phase2Flight(track, t_end + switch_time_s, t_end + t_star + switch_time_s, miss,
                        float(np.max(n_g)), r_T, why)


# ---------------------------------------------------------------- the design
def switch_time(u, data):
    """When UAV u switches to phase 2: after its t_reach and after the pair's closest approach."""
    v = data.get("validation") or {}
    t_ca = v.get("time_of_closest_approach_s") or 0.0
    t_reach = u.get("t_reach_s") or 0.0
    return float(max(t_reach, t_ca))


def _branch(heading, bearing):
    """psi0 in [0, 2 pi), theta0 unwrapped to within pi of it (CONTRACT.md section 2)."""
    psi0 = float(np.mod(heading, TWO_PI))
    theta0 = float(bearing + TWO_PI * np.round((psi0 - bearing) / TWO_PI))
    return psi0, theta0


def design_phase2(u, uav, target_m, data, settings, *, program=None):
    """Design and fly one UAV's phase 2.

    Parameters
    ----------
    u : dict
        The UAV's entry of the result (phase 1 as designed).
    uav : designer.scenario.Uav
        Its scenario entry (the overload limit).
    target_m : array (2,)
    data : dict
        The result (its validation gives the closest approach).
    settings : designer.scenario.DesignSettings
        N and b1 settings and the objective of the scenario.

    Returns
    -------
    dict
        The ``phase2`` entry of CONTRACT.md section 3b, or ``{"error": ...}`` (with what is
        known) when it cannot be designed.
    """
    program = program or GainProgram.shared()
    t_sw = switch_time(u, data)
    tr = fly_phase1(flown_uav(u), t_sw, name=u["name"])
    p, v = tr.position_m[:, -1], tr.velocity_mps[:, -1]
    s = float(np.hypot(*v))
    d = np.asarray(target_m, dtype=float) - p
    R = float(np.hypot(*d))
    psi0, theta0 = _branch(np.arctan2(v[1], v[0]), np.arctan2(d[1], d[0]))
    entry = {"target_m": [float(x) for x in target_m], "switch_time_s": t_sw,
             "theta0_rad": theta0, "psi0_rad": psi0, "speed_mps": s,
             "position_at_switch_m": [float(x) for x in p], "distance_at_switch_m": R,
             "path_at_switch_m": float(tr.path_m[-1])}
    if s <= 0.0 or R <= CAPTURE_RADIUS_M:
        entry["error"] = (f"UAV {u['name']}: phase 2 cannot be designed: speed {s:g} m/s, "
                          f"distance to the target {R:g} m at the switch")
        return entry
    if np.cos(theta0 - psi0) <= 0.05:
        entry["error"] = (f"UAV {u['name']}: at the switch its heading is "
                          f"{np.degrees(psi0 - theta0):.1f} deg off the bearing to its target; the "
                          "offset law (eqs. (2)-(6)) needs the range to decrease from the start")
        return entry
    prob = GainProblem(speed_mps=s, aim_distance_m=R, theta0_rad=theta0, psi0_rad=psi0,
                       max_overload_g=uav.max_overload_g * (1.0 - OVERLOAD_MARGIN),
                       N_bounds=tuple(settings.N_range), b1_bounds=tuple(settings.b1_range),
                       objective=settings.objective, terminal_fraction=settings.terminal_fraction,
                       t_reach_max_s=None, limit_overload=True)
    sol = program.solve(prob)
    entry["solver"] = {"success": sol.success, "status": sol.status,
                       "iterations": sol.iterations, "solve_time_s": sol.solve_time_s,
                       "message": sol.message}
    if not sol.success:
        probe = program.solve(GainProblem(**{**prob.__dict__, "limit_overload": False,
                                             "objective": "min_peak_overload"}))
        if probe.success and probe.peak_overload_g > prob.max_overload_g:
            why = (f"needs {probe.peak_overload_g:.2f} g to turn back to its target; its limit is "
                   f"{uav.max_overload_g:g} g")
        else:
            why = f"{sol.message} (IPOPT status {sol.status})"
        entry["error"] = f"UAV {u['name']}: phase 2 cannot be designed: {why}"
        return entry
    gains = {k: float(x) for k, x in sol.gains.as_dict().items()}
    fl = fly_phase2(p, s, gains, theta0, target_m, t_sw, path0_m=float(tr.path_m[-1]),
                    terminal_fraction=settings.terminal_fraction, name=u["name"])
    entry.update({
        "gains": gains,
        "arrival_time_s": fl.arrival_time_s,
        "miss_at_target_m": fl.miss_at_target_m,
        "peak_overload_g": fl.peak_overload_g,
        "t_reach_s": float(sol.t_reach_s),  # the NLP's: from the switch to the terminal radius
        "design_peak_overload_g": float(sol.peak_overload_g),
        "terminal_fraction": float(settings.terminal_fraction),
        "terminal_radius_m": fl.terminal_radius_m,
        "closest_time_s": fl.closest_time_s,
        "path_length_m": float(fl.track.path_m[-1]),
        "end": fl.message,
    })
    return _order(entry)


_KEY_ORDER = ("gains", "switch_time_s", "theta0_rad", "psi0_rad", "speed_mps", "arrival_time_s",
              "miss_at_target_m", "peak_overload_g")


def _order(entry):
    """The contract's keys first, in its order, then the extra ones."""
    out = {k: entry[k] for k in _KEY_ORDER if k in entry}
    out.update({k: v for k, v in entry.items() if k not in out})
    return out


def add_phase2(base, scenario, *, program=None):
    """Add phase 2 and the mission summary to a validated result (in place).

    Each UAV with a ``target_m`` gets a ``phase2`` entry (CONTRACT.md section 3b), or a
    ``phase2`` holding ``error`` when it cannot be designed; ``base["schema"]`` becomes
    ``designer.design/2`` and ``base["mission"]`` says, per UAV, whether it arrived, its miss,
    total time, and its extra path and time against flying straight to the target.
    Never raises for a phase-2 failure: it is recorded.
    """
    program = program or GainProgram.shared()
    any_phase2 = False
    for u, uav in zip(base["uavs"], scenario.uavs, strict=True):
        if uav.target_m is None:
            continue
        try:
            u["phase2"] = design_phase2(u, uav, uav.target_m, base, scenario.design,
                                        program=program)
        except Exception as exc:  # recorded, not raised: phase 1 stays a valid design
            u["phase2"] = {"target_m": [float(x) for x in uav.target_m],
                           "error": f"UAV {u['name']}: phase 2 failed: {exc}"}
        any_phase2 = True
    if any_phase2:
        base["schema"] = SCHEMA
        base["mission"] = mission_summary(base)
    return base


# ---------------------------------------------------------------- the whole mission
def fly_mission(data):
    """Re-fly a result dictionary alone: phase 1, the hold, phase 2 (when designed).

    Returns
    -------
    dict
        UAV name -> :class:`Track` over the whole mission; UAVs without a phase 2 are flown to
        the pair's closest approach plus a quarter of that time (or to their t_reach).
    """
    v = data.get("validation") or {}
    t_ca = v.get("time_of_closest_approach_s")
    if t_ca is None:  # not flown (a failed design): the unavoided closest approach
        t_ca = (data.get("conflict") or {}).get("time_to_closest_approach_s")
    tracks = {}
    for u in data["uavs"]:
        p2 = u.get("phase2")
        if p2 and "gains" in p2:
            tr = fly_phase1(flown_uav(u), p2["switch_time_s"], name=u["name"])
            fl = fly_phase2(tr.position_m[:, -1], p2["speed_mps"], p2["gains"], p2["theta0_rad"],
                            p2["target_m"], p2["switch_time_s"], path0_m=float(tr.path_m[-1]),
                            terminal_fraction=p2.get("terminal_fraction", 0.01), name=u["name"])
            tr = tr.extend(fl.track)
        else:
            t_end = max(u.get("t_reach_s") or 0.0, 1.25 * (t_ca or 0.0))
            if t_end <= 0.0:
                t_end = 1.0
            tr = fly_phase1(flown_uav(u), t_end, name=u["name"])
        tracks[u["name"]] = tr
    return tracks


def mission_summary(data):
    """Arrival, total time, extra path and time against the straight flight, per UAV."""
    out = []
    phase1_peaks = (data.get("validation") or {}).get("peak_overload_g") or [0.0, 0.0]
    for k, u in enumerate(data["uavs"]):
        p2 = u.get("phase2")
        if not p2:
            continue
        p0 = np.asarray(u["initial_position_m"], dtype=float)
        v0 = np.asarray(u["initial_velocity_mps"], dtype=float)
        straight = float(np.hypot(*(np.asarray(p2["target_m"]) - p0)))
        s0 = float(np.hypot(*v0))
        row = {"name": u["name"], "target_m": p2["target_m"], "straight_length_m": straight,
               "straight_time_s": straight / s0}
        if "error" in p2:
            row.update({"arrived": False, "message": p2["error"]})
        else:
            miss = p2["miss_at_target_m"]
            row.update({
                "arrived": bool(miss <= ARRIVAL_FRACTION * straight),
                "miss_at_target_m": miss,
                "total_time_s": p2["closest_time_s"],
                "path_length_m": p2["path_length_m"],
                "extra_path_m": p2["path_length_m"] - straight,
                "extra_time_s": p2["closest_time_s"] - straight / s0,
                "peak_overload_g": max(p2["peak_overload_g"], phase1_peaks[k] or 0.0),
                "max_overload_g": u["max_overload_g"],
            })
        out.append(row)
    return {"uavs": out, "all_arrived": all(r["arrived"] for r in out),
            "arrival_fraction": ARRIVAL_FRACTION}
