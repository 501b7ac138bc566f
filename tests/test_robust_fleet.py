"""Robust design (issue 21, items 4 and 6): every pair of a fleet protected against the
declared timing errors, the "alone" guarantee, and the robust result's scenario figures."""

import math

import numpy as np
import pytest
from example_results import EXAMPLES


def test_robust_pair_result_keeps_the_scenarios_conflict():
    """CONTRACT section 8: a robust result's radius_m and required_separation_m stay the
    scenario's -- the t0 judgement (``conflict``) included (review: it carried the margin)."""
    import tomllib

    from designer.inputs.scenario import Scenario
    from designer.inputs.uncertainty import Errors, Uncertainty
    from designer.sweeps.dispersion.campaign import fly_campaign, job_of
    from designer.sweeps.dispersion.robust import SEED, _relabel, widened
    from designer.sweeps.rules import design

    data = tomllib.loads((EXAMPLES / "paper_table1.toml").read_text())
    for u in data["uav"]:
        u.pop("target_m")  # the avoidance alone: half the Monte Carlo flight's steps
    sc = Scenario.from_dict(data)
    unc = Uncertainty(default=Errors(position_sigma_m=20.0), loss_probability=0.05,
                      dispersion_runs=20, declared=True)
    nominal = design(widened(sc, 0.0))
    wide = design(widened(sc, 0.03))
    assert wide.conflict.required_separation_m == pytest.approx(3090.0)  # the widened one
    job = job_of(wide, unc, SEED)
    out = _relabel(wide, nominal, sc, 0.03, unc, [], (job, fly_campaign(job, 20)))
    assert out.conflict.required_separation_m == 3000.0
    assert out.conflict.cone_half_angle_rad == nominal.conflict.cone_half_angle_rad
    assert out.validation.required_separation_m == 3000.0
    d = out.to_dict()
    assert d["conflict"]["required_separation_m"] == 3000.0
    assert [u["radius_m"] for u in d["uavs"]] == [1500.0, 1500.0]
    assert out.margin["designed_radii_m"] == {"A": 1545.0, "B": 1545.0}


G0 = 9.80665


def corner_separations(data, eps, *, dt=0.01, t_end=None):
    """The least separation of every pair of a planar fleet result (its JSON dict) when UAV
    i flies (1 + eps[r, i]) times its velocity, for each row r of ``eps``: flown here in
    numpy from the CONTRACT's section 3 lines (ground frame: psi = N*theta + c +
    b0*exp(-b1*t), theta the bearing to the aim point; the law ended when the range to the
    aim point is down to terminal_fraction * R, or at t_reach; then the velocity held;
    explicit midpoint steps), no lag. Returns {(name_i, name_j): (runs,) array}."""
    uavs = data["uavs"]
    frac = data["design"]["terminal_fraction"]
    runs = len(eps)
    x = np.array([np.tile(np.array(u["initial_position_m"], float)[:, None], runs)
                  for u in uavs])  # (n, 2, runs)
    hold = np.array([np.tile(np.array(u["initial_velocity_mps"], float)[:, None], runs)
                     for u in uavs]) * (1.0 + eps.T[:, None, :])
    on = np.array([[u.get("gains") is not None] * runs for u in uavs])
    th = np.array([[u.get("theta0_rad", 0.0)] * runs for u in uavs])
    t_end = t_end or 1.5 * max(u.get("t_reach_s") or 0.0 for u in uavs) + 60.0

    def law(k, t, xk, thk):
        u = uavs[k]
        a = np.array(u["aim_point_m"], float)[:, None]
        d = a - xk
        b = np.arctan2(d[1], d[0])
        b = thk + (b - thk + math.pi) % (2 * math.pi) - math.pi
        g = u["gains"]
        psi = g["N"] * b + g["c"] + g["b0"] * math.exp(-g["b1"] * t)
        v = (1.0 + eps[:, k]) * u["relative_speed_mps"] * np.array([np.cos(psi), np.sin(psi)])
        return v, np.hypot(d[0], d[1]), b

    names = [u["name"] for u in uavs]
    pairs = [(i, j) for i in range(len(uavs)) for j in range(i + 1, len(uavs))]
    best = {k: np.full(runs, np.inf) for k in pairs}
    for s in range(int(t_end / dt)):
        t = s * dt
        v1 = hold.copy()
        for k, u in enumerate(uavs):
            if not on[k].any():
                continue
            v, rng, b = law(k, t, x[k], th[k])
            end = on[k] & ((rng <= frac * u["aim_distance_m"]) | (t >= u["t_reach_s"]))
            hold[k] = np.where(end, v, hold[k])
            th[k] = np.where(on[k], b, th[k])
            on[k] &= ~end
            v1[k] = np.where(on[k], v, hold[k])
        xm = x + 0.5 * dt * v1
        v2 = hold.copy()
        for k, _u in enumerate(uavs):
            if on[k].any():
                v, _, _ = law(k, t + 0.5 * dt, xm[k], th[k])
                v2[k] = np.where(on[k], v, hold[k])
        x = x + dt * v2
        for i, j in pairs:
            best[i, j] = np.minimum(best[i, j], np.hypot(*(x[i] - x[j])))
    return {(names[i], names[j]): best[i, j] for i, j in pairs}


def test_a_pair_wide_only_by_timing_stays_clear_over_the_speed_spread():
    """examples/fleet_timing_three.toml: A and C pass 29 % wide after A's turn for B, only
    by timing. Flown here (independently) with every UAV at +-2 % of its speed (the 8
    corners), the plain design brings A and C to ~0.8 of their separation; the robust design
    (the timing rows of the joint allocation) keeps every pair clear at every corner."""
    import itertools
    import json

    from designer.files import dumps
    from designer.inputs.scenario import Scenario
    from designer.sweeps.rules import design

    sc = Scenario.from_toml(EXAMPLES / "fleet_timing_three.toml")
    eps = 0.02 * np.array(list(itertools.product((-1.0, 1.0), repeat=3)))
    robust = design(sc)  # the scenario asks a robust design: the timing rows apply
    assert robust.success, robust.message
    assert robust.allocation["timing_spread"] == {"A": 0.02, "B": 0.02, "C": 0.02}
    assert ["A", "C"] in robust.allocation["binding_pairs"]
    plain = design(replace_uncertainty(sc))
    assert plain.success and "timing_spread" not in plain.allocation
    sep_plain = corner_separations(json.loads(dumps(plain.to_dict())), eps)
    sep_robust = corner_separations(json.loads(dumps(robust.to_dict())), eps)
    # nominally both pass A and C wide (+29 %, +49 %)
    assert {p.uavs: p.tangency_error for p in plain.pairs}[("A", "C")] > 0.2
    assert sep_plain["A", "C"].min() / 1500.0 < 0.9, sep_plain["A", "C"].min()
    for k, s in sep_robust.items():
        assert s.min() / 1500.0 >= 0.999, (k, s.min())  # every corner, every pair


def replace_uncertainty(sc):
    """The scenario designed plain (no uncertainty: no robust design asked)."""
    from dataclasses import replace

    return replace(sc, uncertainty=None)


def _paper(tmp_path, allocation):
    text = (EXAMPLES / "paper_table1.toml").read_text().replace(
        '[allocation]\nshare = 0.5\nside = "auto"\n', f"[allocation]\n{allocation}\n")
    p = tmp_path / "paper.toml"
    p.write_text(text)
    return p


def test_guarantee_alone_each_uav_clears_the_pair_by_itself(tmp_path):
    """``[allocation] guarantee = "alone"`` on the paper pair: each UAV takes the whole change
    (share 1 each), so that with its partner flying straight it still keeps the required
    separation -- measured by the independent dense flight of designer.gains.alone (the
    cooperative design keeps 0.502 alone, issue 21) -- and both manoeuvring pass about
    twice as wide; the cost against the cooperative design is reported."""
    from designer.gains.alone import alone
    from designer.inputs.scenario import Scenario
    from designer.sweeps.rules import design

    sc = Scenario.from_toml(_paper(tmp_path, 'guarantee = "alone"'))
    assert sc.allocation.guarantee == "alone"
    res = design(sc, phase2=False)
    assert res.success and res.validation.passed, res.message
    solo = {a.uav: a.separation_ratio for a in alone(res)}
    for name in ("A", "B"):
        assert 1.0 <= solo[name] <= 1.005, solo  # alone, in the band
    assert res.guarantee["shares"] == {"A": 1.0, "B": 1.0}
    assert res.guarantee["alone_separation_ratio"] == pytest.approx(solo, abs=1e-6)
    assert 1.9 < res.guarantee["cooperative_separation_ratio"] < 2.1
    cost = res.guarantee["cost"]
    assert all(cost[n]["peak_overload_increase_g"] > 0.5 for n in ("A", "B"))  # 2.77 -> 5.5 g
    coop = design(Scenario.from_toml(EXAMPLES / "paper_table1.toml"), phase2=False)
    assert [a.separation_ratio for a in alone(coop)] == pytest.approx([0.502, 0.502],
                                                                      abs=0.002)
    assert coop.guarantee is None and "guarantee" not in coop.to_dict()


@pytest.mark.parametrize("allocation, fleet, words", [
    ('guarantee = "alone"\nshare = 0.3', False, "remove allocation.share"),
    ('guarantee = "alone"\nrule = "optimal"', False, "remove allocation.rule"),
    ('guarantee = "always"', False, "one of 'cooperative', 'alone'"),
    ('guarantee = "alone"', True, "is for pair designs"),
])
def test_guarantee_refusals_name_the_key(tmp_path, allocation, fleet, words):
    from designer.inputs.checks import ScenarioError
    from designer.inputs.scenario import Scenario

    if fleet:
        text = ((EXAMPLES / "fleet_timing_three.toml").read_text()
                + f"\n[allocation]\n{allocation}\n")
        p = tmp_path / "fleet.toml"
        p.write_text(text)
    else:
        p = _paper(tmp_path, allocation)
    with pytest.raises(ScenarioError) as exc:
        Scenario.from_toml(p)
    assert str(exc.value).startswith("allocation.guarantee:") and words in str(exc.value)


@pytest.mark.slow  # minutes: 8 UAVs, 1000 + 1000 Monte Carlo runs, 256 corner flights
def test_circle_swap_eight_robust_meets_its_loss_probability():
    """examples/fleet_circle_swap_eight_robust.toml (20 m noise, lag 0.1 s, +-2 % speed,
    p = 1 %): the timing-robust design meets p on its own campaign, again on a campaign of
    other draws, and keeps every pair clear at every corner of the speed spread flown here
    independently (the plain design lost 97-99 % of such runs, issue 21)."""
    import itertools
    import json

    from designer.files import dumps
    from designer.inputs.scenario import Scenario
    from designer.sweeps.dispersion.campaign import dispersion
    from designer.sweeps.dispersion.robust import robust_design

    sc = Scenario.from_toml(EXAMPLES / "fleet_circle_swap_eight_robust.toml")
    res = robust_design(sc)
    assert res.success, res.message
    assert res.dispersion["loss_probability"]["high"] <= 0.01
    assert all(p.required_separation_m == 1500.0 for p in res.pairs)
    again, _, _ = dispersion(res, sc.uncertainty, runs=1000, seed=4321,
                             scenario_radii={u.name: u.radius_m for u in sc.uavs})
    assert again["loss_probability"]["high"] <= 0.01, again["loss_probability"]
    eps = 0.02 * np.array(list(itertools.product((-1.0, 1.0), repeat=8)))
    sep = corner_separations(json.loads(dumps(res.to_dict())), eps, dt=0.02)
    worst = min(s.min() for s in sep.values()) / 1500.0
    assert worst >= 0.995, worst


def test_a_timing_robust_fleet_beyond_its_g_limit_is_honestly_infeasible(tmp_path):
    """examples/fleet_timing_three.toml with A limited to 0.8 g: the plain design (0.765 g
    for A) can be made, the timing-robust one (0.836 g) cannot: the robust design is
    infeasible, says which UAV needs how many g for which pair, and flies no campaign."""
    from designer.gains.result import Status
    from designer.inputs.scenario import Scenario
    from designer.sweeps.dispersion.robust import robust_design

    text = (EXAMPLES / "fleet_timing_three.toml").read_text()
    text = text.replace('name = "A"\nposition_m = [0.0, 0.0]\nspeed_mps = 300.0\n'
                        'heading_deg = 0.0\nradius_m = 750.0\nmax_overload_g = 3.0',
                        'name = "A"\nposition_m = [0.0, 0.0]\nspeed_mps = 300.0\n'
                        'heading_deg = 0.0\nradius_m = 750.0\nmax_overload_g = 0.8')
    p = tmp_path / "three.toml"
    p.write_text(text)
    sc = Scenario.from_toml(p)
    assert sc.uavs[0].max_overload_g == 0.8
    # its plain design (no timing rows) is made first: it succeeds, or the result would be
    # that design's failure, without the words below
    res = robust_design(sc)
    assert res.status is Status.INFEASIBLE
    assert "speed and wind spread cannot be designed" in res.message
    assert "UAV A needs" in res.message and "limit 0.8 g" in res.message, res.message
    assert res.margin["tried"] == [{"margin": 0.0, "designed": False,
                                    "message": res.margin["tried"][0]["message"]}]
    a = next(u for u in res.uavs if u.name == "A")
    assert a.needed_overload_g == pytest.approx(0.836, abs=0.01)
