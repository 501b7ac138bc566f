"""A robust design (``[design] loss_probability``) re-flown by an independent Monte Carlo.

The independent flight here imports neither ``designer`` nor ``models`` for the flight: it
is the CONTRACT's section 3 lines and section 8's error model written again in numpy
(explicit midpoint steps of 0.005 s, the bearing from the measured position, a first-order
lag rate-limited at the g-limit, white position noise held over 0.01 s, speed U(-e, e), the
law ended on range to the aim point or at t_reach, the velocity held), over phase 1 and the
straight hold to well past the closest approach (the paper pair's least separation is its
pass: the whole-flight judge of the nominal design finds it in phase 1).
"""

import json
import math

import numpy as np
import pytest
from example_results import EXAMPLES

G0 = 9.80665


def independent_loss(result, *, runs, seed, lag_s, sigma_m, speed_error, update_s=0.01,
                     dt=0.005):
    """(losses, runs) of a pair result (its JSON dict) under the error model, flown here."""
    rng = np.random.default_rng(seed)
    uavs = result["uavs"]
    req = sum(u["radius_m"] for u in uavs)
    frac = result["design"]["terminal_fraction"]
    st = []
    for u in uavs:
        g = u["gains"]
        st.append(dict(x=np.tile(np.array(u["initial_position_m"], float)[:, None], runs),
                       a=np.array(u["aim_point_m"], float)[:, None],
                       w=np.array(u["frame_velocity_mps"], float)[:, None],
                       V=u["relative_speed_mps"], N=g["N"], b0=g["b0"], b1=g["b1"], c=g["c"],
                       th=np.full(runs, u["theta0_rad"]), psi=np.full(runs, u["psi0_rad"]),
                       tr=u["t_reach_s"], R=frac * u["aim_distance_m"],
                       eps=rng.uniform(-speed_error, speed_error, runs),
                       nmax=u["max_overload_g"], on=np.ones(runs, bool),
                       hold=np.zeros((2, runs)), noise=np.zeros((2, runs))))
    t_end = 1.3 * max(u["t_reach_s"] for u in uavs) + 5.0
    best = np.full(runs, np.inf)
    every = int(round(update_s / dt))
    n_steps = int(t_end / dt)

    def vel(s, t, x, psi):
        d = s["a"] + s["w"] * t - (x + s["noise"])
        th = np.arctan2(d[1], d[0])
        th = s["th"] + (th - s["th"] + math.pi) % (2 * math.pi) - math.pi
        cmd = s["N"] * th + s["c"] + s["b0"] * math.exp(-s["b1"] * t)
        rate = s["nmax"] * G0 / ((1 + s["eps"]) * s["V"])
        dpsi = np.clip((cmd - psi) / lag_s, -rate, rate)
        v = (1 + s["eps"]) * (s["w"] + s["V"] * np.array([np.cos(psi), np.sin(psi)]))
        v = np.where(s["on"], v, s["hold"])
        return v, np.where(s["on"], dpsi, 0.0), np.hypot(d[0], d[1]), th

    for k in range(n_steps):
        t = k * dt
        if k % every == 0:
            for s in st:
                s["noise"] = rng.standard_normal((2, runs)) * sigma_m
        for s in st:
            v1, p1, r, th = vel(s, t, s["x"], s["psi"])
            s["th"] = np.where(s["on"], th, s["th"])
            end = s["on"] & ((r <= s["R"]) | (t >= s["tr"]))
            s["hold"] = np.where(end, v1, s["hold"])
            s["on"] = s["on"] & ~end
            v1, p1, _, _ = vel(s, t, s["x"], s["psi"])
            v2, p2, _, _ = vel(s, t + dt / 2, s["x"] + dt / 2 * v1, s["psi"] + dt / 2 * p1)
            s["x"] = s["x"] + dt * v2
            s["psi"] = s["psi"] + dt * p2
        best = np.minimum(best, np.hypot(*(st[0]["x"] - st[1]["x"])))
    return int(np.sum(best < req)), runs


@pytest.mark.slow
def test_robust_design_meets_its_loss_probability_independently(tmp_path):
    from designer.files import dumps
    from designer.inputs.scenario import Scenario
    from designer.sweeps.dispersion.campaign import clopper_pearson
    from designer.sweeps.dispersion.robust import robust_design
    from designer.sweeps.rules import design

    text = (EXAMPLES / "paper_table1.toml").read_text().replace(
        "[design]\n", "[design]\nloss_probability = 0.05\ndispersion_runs = 400\n")
    text += "\n[uncertainty]\nlag_s = 0.3\nposition_sigma_m = 20.0\nspeed_error = 0.02\n"
    p = tmp_path / "robust.toml"
    p.write_text(text)
    result = robust_design(Scenario.from_toml(p))
    assert result.success and result.margin["margin"] > 0
    data = json.loads(dumps(result.to_dict()))
    assert data["uavs"][0]["radius_m"] == 1500.0  # the scenario's radii, relabelled
    assert data["validation"]["required_separation_m"] == 3000.0
    assert data["validation"]["tangency_error"] > 0.005  # the margin shows
    k, n = independent_loss(data, runs=1000, seed=12345, lag_s=0.3, sigma_m=20.0,
                            speed_error=0.02)
    low, high = clopper_pearson(k, n)
    assert low <= 0.05, (k, n, low, high)  # the independent flight does not refute p
    # and the design without margin is refuted by the same independent flight
    plain = Scenario.from_toml(EXAMPLES / "paper_table1.toml")
    d0 = json.loads(dumps(design(plain).to_dict()))
    k0, n0 = independent_loss(d0, runs=400, seed=12345, lag_s=0.3, sigma_m=20.0,
                              speed_error=0.02)
    assert clopper_pearson(k0, n0)[0] > 0.05, (k0, n0)
    # `designer validate` judges the robust result by its margin's band, as the design did
    # (review: it judged the nominal band and failed it at +1.65 %)
    from designer.cli import main

    rj = tmp_path / "robust.json"
    rj.write_text(dumps(result.to_dict()))
    assert main(["validate", str(rj)]) == 0


@pytest.mark.slow  # many minutes: 8 UAVs, a campaign per margin
def test_circle_swap_eight_is_safe_or_honestly_infeasible(tmp_path):
    """The 8-UAV circle swap under 20 m noise (lag 0.1 s) and +-2 % speed error, p = 1 %:
    either a margin whose upper bound is within 1 %, or infeasible with the reason."""
    from designer.gains.result import Status
    from designer.inputs.scenario import Scenario
    from designer.sweeps.dispersion.robust import robust_design

    text = (EXAMPLES / "fleet_circle_swap_eight.toml").read_text().replace(
        "[design]\n", "[design]\nloss_probability = 0.01\n", 1)
    text += "\n[uncertainty]\nposition_sigma_m = 20.0\nspeed_error = 0.02\nlag_s = 0.1\n"
    p = tmp_path / "swap.toml"
    p.write_text(text)
    result = robust_design(Scenario.from_toml(p))
    if result.success:
        assert result.dispersion["loss_probability"]["high"] <= 0.01
    else:
        assert result.status is Status.INFEASIBLE
        assert result.margin["reason"] and "robust design infeasible" in result.message
        assert result.margin["tried"] and all(
            t["high"] > 0.01 for t in result.margin["tried"] if t.get("designed"))
