"""Swarms (issue 23): the screening of reachable pairs, clusters designed apart, > 64 UAVs.

- screening: the k-d tree finds exactly the pairs a brute-force loop over all pairs finds
  (each pair's reach bound |d| <= (s_i + s_j) T + r_i + r_j, checked here by flying the two
  UAVs straight at each other: the fastest way to meet, which meets within T exactly when the
  bound holds);
- decomposition: a fleet of two far-apart groups is designed cluster by cluster, and each
  UAV's gains and aim are those of its group designed alone, bit for bit, with 1 or 2
  workers, no worker process left behind;
- a fleet of more than 64 UAVs designs and validates, its validation listing the reachable
  pairs and every UAV's peak; the independent re-flight (tests/contract_mission.py) of a
  random 128-UAV airspace checks every pair (slow).
"""

import math
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from processes import children, left_after

from designer.flight.screening import HORIZON_S, clusters, reachable_pairs
from designer.inputs.scenario import Scenario

ROOT = Path(__file__).resolve().parents[1]


def _brute(p, s, r, horizon):
    """Every pair flown straight at each other (each at its speed, on the line of sight):
    do they come within r_i + r_j by the horizon?"""
    out = []
    for i in range(len(p)):
        for j in range(i + 1, len(p)):
            gap = math.dist(p[i], p[j]) - (r[i] + r[j])
            if gap <= (s[i] + s[j]) * horizon:  # the closing speed is s_i + s_j at most
                out.append((i, j))
    return out


@pytest.mark.parametrize("seed", range(6))
def test_screening_finds_the_pairs_of_a_brute_force_check(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(20, 200))
    dim = 2 if seed % 2 == 0 else 3
    p = rng.uniform(0.0, 200e3, (n, dim))
    s = rng.uniform(50.0, 300.0, n)
    r = rng.uniform(100.0, 2000.0, n)
    horizon = float(rng.uniform(5.0, 150.0))
    found = reachable_pairs(p, s, r, horizon)
    assert found == _brute(p, s, r, horizon)
    assert 0 < len(found) < n * (n - 1) // 2  # neither nothing nor everything: a real test


def test_a_pair_beyond_reach_cannot_meet_within_the_horizon():
    # two UAVs head-on, 100 m beyond the reach bound: straight at each other they are
    # still 100 m beyond r_a + r_b at the horizon; 100 m inside it, they meet before
    s, r, T = np.array([200.0, 250.0]), np.array([500.0, 700.0]), 60.0
    for extra, meets in ((100.0, False), (-100.0, True)):
        d = (s.sum()) * T + r.sum() + extra
        p = np.array([[0.0, 0.0], [d, 0.0]])
        assert (reachable_pairs(p, s, r, T) == [(0, 1)]) is meets
        t = np.linspace(0.0, T, 10001)
        gap = d - s.sum() * t  # flown straight at each other
        assert bool(np.any(gap <= r.sum())) is meets


def test_clusters_are_the_connected_components():
    assert clusters(6, [(0, 2), (2, 4), (1, 3)]) == [[0, 2, 4], [1, 3], [5]]
    assert clusters(3, []) == [[0], [1], [2]]


def _three(dx, prefix):
    """examples/fleet_three_converging.toml moved by dx, names prefixed."""
    sc = Scenario.from_toml(ROOT / "examples" / "fleet_three_converging.toml")
    return tuple(replace(u, name=prefix + u.name,
                         position_m=np.asarray(u.position_m) + np.array([dx, 0.0]))
                 for u in sc.uavs), sc


def _two_groups():
    a, sc = _three(0.0, "a")
    # the second group: 3 converging UAVs far away (beyond any reach in the horizon), their
    # speeds a little different so that it is not a copy of the first
    b, _ = _three(2.0 * (250.0 * HORIZON_S + 500.0) + 80e3, "b")
    b = tuple(replace(u, speed_mps=230.0) for u in b)
    return replace(sc, name="two-groups", uavs=a + b), replace(sc, uavs=a), replace(sc, uavs=b)


def _same_uav(x, y):
    assert x.gains == y.gains
    for key in ("theta0_rad", "psi0_rad", "t_reach_s", "aim_distance_m"):
        assert getattr(x, key) == getattr(y, key), key
    assert np.array_equal(x.aim_point_m, y.aim_point_m)
    assert np.array_equal(x.new_velocity_mps, y.new_velocity_mps)


def test_clusters_designed_apart_are_the_groups_designed_alone():
    from designer.gains.fleet import design_fleet

    whole, a, b = _two_groups()
    alone = {u.name: u for part in (a, b) for u in design_fleet(part).uavs}
    before = children()
    results = [design_fleet(whole, workers=w) for w in (1, 2)]
    assert not left_after(before)  # no worker outlives the design
    for res in results:
        assert res.success, res.message
        assert res.allocation["screening"]["clusters"] == 2
        assert res.counts()["clusters"] == 2
        # no pair across the groups is listed: none can meet in the horizon
        assert all(p.uavs[0][0] == p.uavs[1][0] for p in res.pairs)
        for u in res.uavs:
            _same_uav(u, alone[u.name])
    assert results[0].to_dict(reproducible=True) == results[1].to_dict(reproducible=True)


def test_more_than_64_uavs_design_and_validate():
    """70 UAVs: a converging trio among 67 UAVs spread on a wide grid, all flying north."""
    _seventy()


def _seventy():
    from designer.gains.fleet import design_fleet

    trio, sc = _three(0.0, "c")
    grid = []
    for k in range(67):
        x, y = 150e3 + 40e3 * (k % 10), 40e3 * (k // 10) - 120e3
        grid.append(replace(trio[0], name=f"g{k}", position_m=np.array([x, y]),
                            heading_rad=math.pi / 2, speed_mps=200.0 + k))
    fleet = replace(sc, name="seventy", uavs=trio + tuple(grid))
    Scenario.from_dict({"uav": [{"position_m": [40e3 * k, 0.0], "speed_mps": 100.0,
                                 "heading_deg": 90.0, "radius_m": 500.0,
                                 "max_overload_g": 3.0} for k in range(70)]})  # not refused
    res = design_fleet(fleet)
    assert res.success, res.message
    c = res.counts()
    assert c["uavs"] == 70 and c["manoeuvring"] == 3 and c["conflicts"] == 3
    assert c["reachable_pairs"] < 70 * 69 // 2  # screened
    assert c["least_ratio"] >= 0.999
    # the trio's gains are those of the trio designed alone (its cluster)
    alone = {u.name: u for u in design_fleet(replace(sc, uavs=trio)).uavs}
    for u in res.uavs[:3]:
        _same_uav(u, alone[u.name])
    # the summary leads with the counts, and lists the UAVs only when asked
    from designer.output.fleet_summary import fleet_summary

    short, full = fleet_summary(res), fleet_summary(res, list_uavs=True)
    assert short.splitlines()[1].startswith("swarm of 70 UAVs (3 manoeuvre): ")
    assert f"{c['reachable_pairs']} of 2415 pairs can meet within" in short
    assert "g17 " not in short and "\ng17 " in full
    return res


@pytest.mark.slow
def test_a_swarm_draws_its_figures(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    from designer.output.fleet_report import write_fleet_report

    res = _seventy()
    index = write_fleet_report(res, tmp_path)
    names = sorted(p.stem for p in (tmp_path / "figs").iterdir())
    assert names == ["fleet_overload", "fleet_separations", "fleet_trajectories"]
    html = index.read_text()
    assert "<h2>Counts</h2>" in html and "The 3 manoeuvring UAVs" in html


@pytest.mark.slow
def test_clusters_on_dask_are_the_clusters_here(dask_scheduler):
    from designer.gains.fleet import design_fleet

    whole, _, _ = _two_groups()
    here = design_fleet(whole)
    there = design_fleet(whole, dask_address=dask_scheduler)
    assert here.to_dict(reproducible=True) == there.to_dict(reproducible=True)


@pytest.mark.slow
def test_a_random_128_uav_airspace_reflown_independently():
    """The independent flyer (tests/contract_mission.py) flies every UAV from its own entry
    and measures every pair: over the horizon every pair, listed or not, keeps its required
    separation; a listed pair's least separation is the design's; a pair that meets only
    after the horizon is not listed (it could not meet within it: the look-ahead's limit,
    docs/fleets.md "Swarms" -- here U6-U7, 551 m at t = 1081 s on their straight lines)."""
    sys.path.insert(0, str(ROOT / "benchmarks"))
    sys.path.insert(0, str(ROOT / "tests"))
    from bench_swarm import random_airspace
    from contract_mission import fly_mission

    from designer.gains.fleet import design_fleet

    res = design_fleet(random_airspace(128))
    assert res.success, res.message
    flown = fly_mission(res.to_dict())
    tracks = flown["tracks"]
    names = [u.name for u in res.uavs]
    listed = {p.uavs: p for p in res.pairs}
    grid = np.r_[np.arange(0.0, HORIZON_S, 0.05), HORIZON_S]
    late = 0
    for p in flown["pairs"]:
        i, j = p["uavs"]
        k = (names[i], names[j])
        req = res.uavs[i].radius_m + res.uavs[j].radius_m
        # the re-flight's RK4 and golden search: 1e-3 of the required separation
        if p["time_s"] <= HORIZON_S:
            assert p["min_separation_m"] >= req * (1.0 - 1e-3), k
        elif p["min_separation_m"] < req:
            late += 1
            assert k not in listed, k  # it could not meet within the horizon
            a = np.array([tracks[i].at(t) for t in grid])
            b = np.array([tracks[j].at(t) for t in grid])
            # within the horizon (0.05 s grid, its ends included) it keeps its separation
            assert np.min(np.linalg.norm(a - b, axis=1)) >= req, k
        if k in listed:
            assert p["min_separation_m"] == pytest.approx(listed[k].min_separation_m,
                                                          rel=1e-5, abs=0.5)
    assert late >= 1  # the case the docstring names: the test sees a pair beyond the horizon


def test_a_swarm_not_flown_gives_no_peak_and_counts_its_clusters():
    # (review) a failed 60-UAV swarm printed "peak 0.000 g (U00, limit 3 g)" for a peak never
    # flown, and "1 clusters"
    from designer.gains.fleet import design_fleet
    from designer.output.fleet_summary import swarm_summary

    r = design_fleet(Scenario.from_toml(ROOT / "examples" / "fleet_three_converging.toml"))
    assert r.counts()["peak_overload_g"] == pytest.approx(max(r.phase1_peaks))
    unflown = replace(r, pairs=tuple(replace(p, min_separation_m=None, tangency_error=None)
                                     for p in r.pairs))
    assert unflown.counts()["peak_overload_g"] is None
    text = swarm_summary(unflown)
    assert "peak - g" in text and "limit" not in text.split("peak - g")[1].split("\n")[0]
    assert " 1 cluster" in text and " 1 clusters" not in text


def _two_missions(dx=400e3):
    """examples/fleet_four_to_targets.toml twice, the second group dx to the east: no UAV of
    one can meet one of the other before every law has ended (their speeds 200 m/s)."""
    sc = Scenario.from_toml(ROOT / "examples" / "fleet_four_to_targets.toml")
    b = tuple(replace(u, name="b" + u.name,
                      position_m=np.asarray(u.position_m) + np.array([dx, 0.0]),
                      target_m=np.asarray(u.target_m) + np.array([dx, 0.0])) for u in sc.uavs)
    return replace(sc, name="two-missions", uavs=sc.uavs + b)


def test_a_fleets_whole_mission_flies_the_pairs_that_can_meet_by_its_end(monkeypatch):
    """Phase 2 is flown for the pairs that can meet by the end of the last law (the reach
    bound of the screening, over the mission rather than the horizon), not every pair; the
    independent flyer (tests/contract_mission.py) then finds every pair of all 28, listed or
    not, at or beyond its separation until the last law ends."""
    sys.path.insert(0, str(ROOT / "tests"))
    from contract_mission import fly_mission

    import designer.gains.fleet as fleet

    flown = []
    real = fleet.fly_fleet
    monkeypatch.setattr(fleet, "fly_fleet", lambda *a, **k: flown.append(
        (k.get("legs2") is not None, k.get("pairs"))) or real(*a, **k))
    res = fleet.design_fleet(_two_missions())
    assert res.success, res.message
    assert res.mission is not None and res.mission.all_arrived
    whole = [pairs for with_legs, pairs in flown if with_legs]
    # the 6 + 6 pairs within each group, none across (400 km at 400 m/s closing: 1000 s)
    assert whole and all(p is not None and len(p) == 12 for p in whole)
    again = fly_mission(res.to_dict())
    t_end = max(tr.end for tr in again["tracks"])
    assert len(again["pairs"]) == 28
    for p in again["pairs"]:
        i, j = p["uavs"]
        if p["time_s"] <= t_end:
            req = res.uavs[i].radius_m + res.uavs[j].radius_m
            # the re-flight's RK4 and golden search: 1e-3 of the required separation
            assert p["min_separation_m"] >= req * (1.0 - 1e-3), (i, j)


@pytest.mark.slow
def test_a_conflict_resolved_by_a_later_ones_turn_is_designed_and_reflown():
    """random_airspace(52, seed=5) (benchmarks/bench_swarm.py): U50 is in conflict with U19
    at t0 (contact in 86 s) and with U52 (291 s). Its 2 deg turn for U52 also resolves U19
    in the plan, so (U19, U50) need not bind; timed by U52's contact alone, the turn was
    too late for U19 (-11.5 %), and bound again, timed by U19, it passed +5 % wide: it
    flipped between the two for ten rounds and failed ("binding pair (U19, U50) passes
    +5.181% wide"). A pair the flight has shown too close now times the turn: designed.
    Checked by the independent flyer (tests/contract_mission.py) over every pair: every
    pair at or beyond its required separation less 0.1 % within the horizon, every binding
    pair within the band [1 - 0.1 %, 1 + 0.5 %] of the validation (BAND), and every listed
    pair's least separation the design's (the re-flight's RK4 and golden search: 1e-5)."""
    sys.path.insert(0, str(ROOT / "benchmarks"))
    sys.path.insert(0, str(ROOT / "tests"))
    from bench_swarm import random_airspace
    from contract_mission import fly_mission

    from designer.flight.validate import BAND
    from designer.sweeps.rules import design

    res = design(random_airspace(52, seed=5), exact_needs=True)
    assert res.success, res.message
    names = [u.name for u in res.uavs]
    listed = {p.uavs: p for p in res.pairs}
    assert listed["U19", "U50"].in_conflict  # the pair of the docstring, still a conflict
    binding = {tuple(b) for b in res.allocation["binding_pairs"]}
    assert ("U50", "U52") in binding
    flown = fly_mission(res.to_dict())
    checked = set()
    for p in flown["pairs"]:
        i, j = p["uavs"]
        k = (names[i], names[j])
        ratio = p["min_separation_m"] / (res.uavs[i].radius_m + res.uavs[j].radius_m)
        if p["time_s"] <= HORIZON_S:
            assert ratio >= 1.0 + BAND[0], (k, ratio)
        if k in binding:
            assert 1.0 + BAND[0] <= ratio <= 1.0 + BAND[1], (k, ratio)
            checked.add(k)
        if k in listed:
            assert p["min_separation_m"] == pytest.approx(listed[k].min_separation_m,
                                                          rel=1e-5, abs=0.5), k
    assert checked == binding
    # U19 passes U50 at or beyond its separation, flown
    u19u50 = next(p for p in flown["pairs"] if p["uavs"] == (names.index("U19"),
                                                             names.index("U50")))
    assert u19u50["min_separation_m"] >= 1000.0 * (1.0 + BAND[0])


def test_when_the_rounds_run_out_a_round_that_passed_is_kept(monkeypatch):
    """The best round of a design whose rounds all run out: one that passed, before any
    round that did not, whatever their distances from the refine target (the badness
    alone preferred a later failing round). The three converging UAVs with an empty refine
    window (so that all ten rounds run) and a verdict that passes the first round only: the
    first round's result comes back, designed, its pairs those of its own flight."""
    import designer.gains.fleet as fleet

    verdict = fleet._verdict
    calls = []

    def first_only(*args):
        passed, reasons = verdict(*args)
        calls.append(passed)
        return (passed, reasons) if len(calls) == 1 else (False, ["failed by the test"])

    monkeypatch.setattr(fleet, "REFINE_WINDOW", (0.0, 0.0))
    monkeypatch.setattr(fleet, "_verdict", first_only)
    res = fleet.design_fleet(Scenario.from_toml(ROOT / "examples" /
                                                "fleet_three_converging.toml"))
    assert len(calls) == fleet.MAX_ROUNDS and calls[0]  # every round ran, the first passed
    assert res.success, res.message
    assert res.allocation["refine_rounds"] == 1
    assert all(p.widening_rad == 0.0 for p in res.pairs)  # round 1: nothing widened yet
