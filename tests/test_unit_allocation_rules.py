"""[allocation] rule = "share" | "importance" | "optimal" (issue 3, section 2).

Encounter: the paper's section 4 example, N = 4 and b1 = 0.4 fixed, A limited to 3 g and B to
6 g (examples/feasibility_paper.toml): feasible shares are about [0, 0.54].
"""

import tomllib
from pathlib import Path

import pytest

from designer import Scenario, design
from designer.sweeps.rules import choose_share, comprehensive_index

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "examples" / "feasibility_paper.toml"


def scenario(rule, *, importance=(1.0, 1.0), weights=None, limits=(3.0, 6.0)):
    d = tomllib.loads(PAPER.read_text())
    d["allocation"]["rule"] = rule
    if weights is not None:
        d["allocation"]["index_weights"] = weights
    for u, w, lim in zip(d["uav"], importance, limits, strict=True):
        u["importance"] = w
        u["max_overload_g"] = lim
    return Scenario.from_dict(d)


def test_share_rule_is_as_given():
    r = design(scenario("share"))
    assert r.success
    assert r.allocation.rule == "share" and r.allocation.share == 0.5


def test_importance_rule_the_more_important_manoeuvres_less():
    sc = scenario("importance", importance=(3.0, 1.0))
    r = design(sc)
    assert r.success, r.message
    a = r.to_dict()["allocation"]
    assert a["rule"] == "importance"
    assert a["chosen_share"] == pytest.approx(0.25) and a["share"] == pytest.approx(0.25)
    assert a["importance"] == [3.0, 1.0]
    # the same design as the share given directly (same solver, same numbers)
    direct = design(sc, share=0.25)
    assert [u.gains for u in r.uavs] == [u.gains for u in direct.uavs]
    # and A, the important one, pulls about a quarter of the 5.53 g of the whole change
    pa, pb = (u["peak_overload_g"] for u in r.to_dict()["uavs"])
    assert pa < pb
    assert pa == pytest.approx(0.25 / 0.75 * pb, rel=0.02)


def test_importance_rule_infeasible_share_is_refused_with_reason():
    sc = scenario("importance", importance=(0.5, 1.0))  # share 2/3 > 0.54
    r = design(sc)
    assert not r.success and r.exit_code == 1
    assert r.status == "infeasible"
    assert "importance share 0.6667" in r.message and "UAV A needs" in r.message
    a = r.to_dict()["allocation"]
    assert a["chosen_share"] is None
    (lo, hi), = a["feasible_intervals"]
    assert lo == 0.0 and 0.53 <= hi <= 0.55


def test_optimal_default_index_prefers_the_uav_far_from_its_limit():
    # index = peak_A/3 + peak_B/6 with peaks ~ 5.53*s and 5.53*(1 - s): smallest at s = 0
    sc = scenario("optimal")
    r = design(sc)
    assert r.success, r.message
    a = r.to_dict()["allocation"]
    assert a["rule"] == "optimal" and a["chosen_share"] == pytest.approx(0.0, abs=2e-3)
    weights = {"peak": 1.0, "energy": 0.0, "time": 0.0}
    assert a["index_value"] == pytest.approx(comprehensive_index(r, weights), rel=1e-6)
    for s in (0.1, 0.3, 0.5):  # independently: every other feasible share scores worse
        assert comprehensive_index(design(sc, share=s), weights) > a["index_value"]
    (lo, hi), = a["feasible_intervals"]
    assert lo == 0.0 and 0.53 <= hi <= 0.55


def test_optimal_energy_index_finds_an_interior_minimum():
    # energy ~ n^2 ~ share^2: sum of both UAVs' energies is smallest at an even split
    w = {"peak": 0.0, "energy": 1.0, "time": 0.0}
    sc = scenario("optimal", weights=w)
    r = design(sc)
    assert r.success, r.message
    a = r.to_dict()["allocation"]
    s = a["chosen_share"]
    assert s == pytest.approx(0.5, abs=0.02)
    v = a["index_value"]
    for other in (s - 0.03, s + 0.03):
        assert comprehensive_index(design(sc, share=other), w) > v


def test_optimal_with_nothing_feasible_says_so():
    sc = scenario("optimal", limits=(1.0, 1.0))
    share, info = choose_share(sc)
    assert share is None
    assert info.feasible_intervals == [] and "no feasible share" in info.message
    r = design(sc)
    assert not r.success and "no feasible share" in r.message


def test_index_of_failed_design_is_infinite():
    r = design(scenario("share", limits=(1.0, 1.0)))
    assert not r.success
    assert comprehensive_index(r, {"peak": 1.0, "energy": 0.0, "time": 0.0}) == float("inf")
