"""Fleets from the adversarial campaign of issue 22, part 4: each reproduced, fixed, kept.

Every expectation is computed here independently of the designer (numpy on the scenario's
own numbers), with the tolerance stated beside it.
"""

import math
import re

import numpy as np
import pytest

import designer.solver.allocation as allocation
from designer.gains.fleet import design_fleet
from designer.inputs.checks import ScenarioError
from designer.inputs.scenario import Scenario
from designer.output.fleet_summary import fleet_summary
from designer.solver.allocation import Allocator, pairs_of

# one of 14 random fleets (of 300, seeded) that IPOPT called infeasible from its three
# starts although a random search finds velocities outside every cone (the second is not
# cooperative)
P = [[-7862.740261549563, -1887.800081677433], [-5815.334870373352, 19.658321856440125],
     [5195.694664849811, -2036.1616978978673], [-6002.1529580613515, 3196.7757224672987],
     [6166.342010254648, 119.68045403176438], [-1056.5282880324676, 3898.688030143492]]
V = [[131.03550585049916, 19.825573340394534], [343.89044141392606, 202.22944893097892],
     [-208.61967136334596, 194.78560451287552], [237.61137143244179, -21.457792482136345],
     [-299.7969518481362, 138.11943092092238], [4.663279076114717, -112.63031186232756]]
R = [640.4184627736486, 873.1149712116438, 202.91304728739448, 524.8274592883781,
     705.477592001381, 286.4132661288516]
W = [5.210295713964789, 35.48015325357922, 6.903577065590054, 3.165920710908373,
     1.7641420687407299, 1.0236228975208008]
COOP = [True, False, True, True, True, True]


def restart_scenario():
    uavs = [dict(position_m=P[i], speed_mps=math.hypot(*V[i]),
                 heading_rad=math.atan2(V[i][1], V[i][0]), radius_m=R[i], max_overload_g=9.0,
                 importance=W[i], cooperative=COOP[i]) for i in range(6)]
    return Scenario.from_dict({"name": "alloc-restart", "uav": uavs})


def outside_every_cone(p, v, r, tol, coop=None):
    """Every pair's relative velocity at least its cone half-angle (less ``tol`` rad) away
    from the line of sight (the paper's cone, computed here); with ``coop``, the pairs of
    two non-cooperative UAVs aside (nobody can change them: design_fleet says so)."""
    for i, j in pairs_of(len(p)):
        if coop is not None and not (coop[i] or coop[j]):
            continue
        d = p[j] - p[i]
        u = v[i] - v[j]
        alpha = math.asin((r[i] + r[j]) / np.linalg.norm(d))
        ang = math.acos(np.clip(u @ d / np.linalg.norm(u) / np.linalg.norm(d), -1, 1))
        if ang < alpha - tol:
            return False
    return True


def test_a_feasible_fleet_ipopt_calls_infeasible_is_allocated(monkeypatch):
    p, v, r = np.array(P), np.array(V), np.array(R)
    # before: without the fallback, the three starts end "Infeasible_Problem_Detected"
    monkeypatch.setattr(allocation, "FALLBACK_DRAWS", 0)
    a = Allocator(p, v, r, weights=W, cooperative=COOP).solve()
    assert not a.success and "Infeasible" in a.status
    monkeypatch.undo()
    a = Allocator(p, v, r, weights=W, cooperative=COOP).solve()
    assert a.success, a.message
    new = a.velocities_mps
    # each UAV keeps its speed (1e-9 relative: IPOPT's tol 1e-12 on the scaled equality)
    np.testing.assert_allclose(np.linalg.norm(new, axis=1), np.linalg.norm(v, axis=1),
                               rtol=1e-9)
    np.testing.assert_array_equal(new[1], v[1])  # the intruder keeps its velocity
    assert outside_every_cone(p, new, r, tol=1e-6)  # 1e-6 rad: the active-set tolerance


def test_the_fleet_designs_and_a_failed_allocation_still_lists_its_uavs(monkeypatch):
    res = design_fleet(restart_scenario())
    assert res.success, res.message
    monkeypatch.setattr(allocation, "FALLBACK_DRAWS", 0)  # the failure of before
    failed = design_fleet(restart_scenario())
    assert not failed.success and "joint allocation failed" in failed.message
    text = fleet_summary(failed)
    assert "fleet of 6 UAVs, 15 pairs" in text  # was "fleet of 0 UAVs"


def three(changes=None):
    """examples/fleet_three_converging.toml's fleet (120 degrees apart, 20 km, 250 m/s)."""
    uavs = []
    for k, (name, ang) in enumerate((("A", 0.0), ("B", 120.0), ("C", 240.0))):
        a = math.radians(ang)
        u = dict(name=name, position_m=[20000 * math.cos(a), 20000 * math.sin(a)],
                 speed_mps=250.0, heading_deg=ang + 180.0, radius_m=500.0, max_overload_g=3.0)
        u.update((changes or {}).get(k, {}))
        uavs.append(u)
    return Scenario.from_dict({"name": "three", "uav": uavs, "design": {"N": 4.0, "b1": 0.4}})


@pytest.mark.parametrize("importance", [1e-9, 1e9])
def test_extreme_importances_design(importance):
    res = design_fleet(three({0: {"importance": importance}}))
    assert res.success, res.message
    assert "no binding pair" not in res.message


def test_a_nearly_still_uav_does_not_manoeuvre_by_rounding():
    # before: "UAV A manoeuvres but is in no binding pair" at 1e-6 m/s (1 m/s designed)
    for speed in (1e-6, 1.0):
        res = design_fleet(three({0: {"speed_mps": speed}}))
        assert res.success, (speed, res.message)
        assert res.uavs[0].gains is None


def test_messages_name_uavs_and_pairs_by_the_scenarios_names():
    from designer.flight.fleet import FleetFlight, PairPass, verdict

    flight = FleetFlight(success=True, message="flown", peak_overload_g=(1.0, 4.0),
                         pairs=(PairPass(uavs=(0, 1), min_separation_m=900.0,
                                         required_separation_m=1000.0,
                                         time_of_closest_approach_s=3.0),))
    ok, reasons = verdict(flight, (), [0], [3.0, 3.0], names=["alpha", "bravo"])
    assert not ok
    assert reasons == ["pair (alpha, bravo) at -10.000% of its required separation",
                       "UAV alpha manoeuvres but is in no binding pair",
                       "UAV bravo flies 4.000 g, above its limit 3 g"]


def test_no_conflict_with_targets_designs_phase_2():
    uavs = [dict(name=n, position_m=[0.0, y], speed_mps=200.0, heading_deg=0.0, radius_m=300.0,
                 max_overload_g=3.0, **({"target_m": [30000.0, y + 8000.0]} if t else {}))
            for n, y, t in (("A", 0.0, True), ("B", 10000.0, True), ("C", -10000.0, False))]
    res = design_fleet(Scenario.from_dict({"name": "parallel", "uav": uavs}))
    assert res.success, res.message
    assert res.message.startswith("no conflict") and "phase 2" in res.message
    m = res.mission
    d = m.to_dict() if hasattr(m, "to_dict") else m
    arrived = {u["name"]: u for u in d["uavs"]}
    for name in ("A", "B"):
        # the straight line from the start to the target, computed here (1e-9 relative)
        assert arrived[name]["straight_length_m"] == pytest.approx(math.hypot(30000, 8000),
                                                                   rel=1e-9)
        assert arrived[name]["arrived"]
    assert res.uavs[2].phase2 is None


def test_an_empty_name_is_refused():
    uavs = [dict(name="", position_m=[0.0, 0.0], speed_mps=1.0, heading_rad=0.0,
                 radius_m=1.0, max_overload_g=1.0),
            dict(position_m=[10.0, 0.0], speed_mps=1.0, heading_rad=0.0, radius_m=1.0,
                 max_overload_g=1.0)]
    with pytest.raises(ScenarioError, match=re.escape("uav[1].name: must be a non-empty")):
        Scenario.from_dict({"uav": uavs})


def test_a_heading_beyond_a_turn_is_the_same_direction():
    # docs/scenario.md: heading_rad takes any finite value
    base = dict(position_m=[0.0, 0.0], speed_mps=100.0, radius_m=1.0, max_overload_g=1.0)
    s1 = Scenario.from_dict({"uav": [dict(base, heading_rad=0.5),
                                     dict(base, position_m=[1e4, 0.0], heading_rad=3.0)]})
    s2 = Scenario.from_dict({"uav": [dict(base, heading_rad=0.5 + 4 * math.pi),
                                     dict(base, position_m=[1e4, 0.0], heading_rad=3.0)]})
    np.testing.assert_allclose(s1.uavs[0].velocity_mps, s2.uavs[0].velocity_mps, atol=1e-9)


def _random_fleet(rng):
    """3-10 UAVs in a 16 km box heading for its centre (+- 0.3 rad), 100-400 m/s, radii
    200-1000 m, log-normal importances, 15 % non-cooperative (the first always cooperates)."""
    n = int(rng.integers(3, 11))
    while True:
        p = rng.uniform(-8000, 8000, (n, 2))
        s = rng.uniform(100, 400, n)
        c = p.mean(0)
        h = np.arctan2(c[1] - p[:, 1], c[0] - p[:, 0]) + rng.normal(0, 0.3, n)
        v = s[:, None] * np.c_[np.cos(h), np.sin(h)]
        r = rng.uniform(200, 1000, n)
        if all(np.linalg.norm(p[i] - p[j]) > r[i] + r[j] for i, j in pairs_of(n)):
            break
    w = np.exp(rng.normal(0, 1.5, n))
    coop = rng.random(n) > 0.15
    coop[0] = True
    return p, v, r, w, coop


def _brute_force_feasible(p, v, r, coop, rng, tries=20000):
    """Random turns (own speeds kept) until every pair is outside its cone."""
    ang = np.arctan2(v[:, 1], v[:, 0])
    s = np.linalg.norm(v, axis=1)
    for _ in range(tries):
        a = ang + rng.uniform(-np.pi, np.pi, len(p)) * rng.uniform(0, 1) * coop
        if outside_every_cone(p, s[:, None] * np.c_[np.cos(a), np.sin(a)], r, tol=0.0,
                              coop=coop):
            return True
    return False


@pytest.mark.slow
def test_campaign_no_fleet_a_brute_force_shows_feasible_is_called_failed():
    # before: 14 of 300 fleets of this generator (seed 2, the brute force drawing from the
    # same stream) ended "Infeasible_Problem_Detected" although the brute force found a
    # point outside every cone; after: none
    rng = np.random.default_rng(2)
    wrong = []
    for k in range(300):
        p, v, r, w, coop = _random_fleet(rng)
        a = Allocator(p, v, r, weights=w, cooperative=coop).solve()
        if a.success:
            assert outside_every_cone(p, a.velocities_mps, r, tol=1e-6, coop=coop), k
        elif _brute_force_feasible(p, v, r, coop, np.random.default_rng(k)):
            wrong.append(k)
    print(f"fleets called failed although feasible: {wrong}")
    assert not wrong
