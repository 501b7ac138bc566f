"""Phase 2, back to the target (issue 5; CONTRACT.md section 3b; paper section 4, Fig. 10)."""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from designer import Scenario, design
from designer.gains.mission import fly_mission
from designer.gains.phase2 import add_phase2
from designer.gains.result import DesignResult
from models.law import G0

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
CONTRACT_KEYS = ("gains", "switch_time_s", "theta0_rad", "psi0_rad", "speed_mps",
                 "arrival_time_s", "miss_at_target_m", "peak_overload_g")


@pytest.fixture(scope="module")
def paper():
    scenario = Scenario.from_toml(EXAMPLES / "paper_table1.toml")
    result = design(scenario)
    assert result.success, result.message
    return scenario, result.to_dict()


def test_schema_and_keys(paper):
    _, data = paper
    assert data["schema"] == "designer.design/2"
    for u in data["uavs"]:
        p2 = u["phase2"]
        assert "error" not in p2, p2.get("error")
        assert list(p2)[: len(CONTRACT_KEYS)] == list(CONTRACT_KEYS)
        assert set(p2["gains"]) == {"N", "b0", "b1", "c"}
    assert data["mission"]["all_arrived"] is True


def test_both_reach_their_targets_within_limits(paper):
    """Issue 5's test: miss under 1 % of the initial range, overloads within the limits."""
    _, data = paper
    initial_range = data["conflict"]["range_m"]  # 30 km
    for u, peak1, m in zip(data["uavs"], data["validation"]["peak_overload_g"],
                           data["mission"]["uavs"], strict=True):
        p2 = u["phase2"]
        assert p2["miss_at_target_m"] < 0.01 * initial_range
        assert m["arrived"] and m["miss_at_target_m"] == p2["miss_at_target_m"]
        assert p2["peak_overload_g"] <= u["max_overload_g"]
        assert peak1 <= u["max_overload_g"]
        # the scenario fixes N = 4, b1 = 0.4: phase 2 uses them too
        assert p2["gains"]["N"] == pytest.approx(4.0) and p2["gains"]["b1"] == pytest.approx(0.4)
        # the flown peak is the designed one (60 RK4 steps in the NLP: 0.1 % is ample)
        assert p2["peak_overload_g"] == pytest.approx(p2["design_peak_overload_g"], rel=1e-3)
        # a detour costs path: more than straight, by under 1 %
        assert 0.0 < m["extra_path_m"] < 0.01 * m["straight_length_m"]


def test_switch_after_reach_and_closest_approach(paper):
    _, data = paper
    t_ca = data["validation"]["time_of_closest_approach_s"]
    for u in data["uavs"]:
        t_sw = u["phase2"]["switch_time_s"]
        assert t_sw >= u["t_reach_s"] and t_sw >= t_ca
        assert u["phase2"]["arrival_time_s"] > t_sw


def test_branch_and_eq5(paper):
    """psi0 in [0, 2 pi), theta0 within pi of it (CONTRACT.md 2); eq. (5) at the switch."""
    _, data = paper
    for u in data["uavs"]:
        p2 = u["phase2"]
        g = p2["gains"]
        assert 0.0 <= p2["psi0_rad"] < 2 * np.pi
        assert abs(p2["theta0_rad"] - p2["psi0_rad"]) <= np.pi
        assert g["N"] * p2["theta0_rad"] + g["c"] + g["b0"] == pytest.approx(p2["psi0_rad"],
                                                                              abs=1e-8)


def test_paper_phase2_gains_sanity(paper):
    """Paper section 4 prints c_A = -16.4934, c'_B = -11.781 (N = 4, b1 = 0.4).

    c is dominated by (1 - N)*theta0, theta0 the bearing to the target at the switch; the
    paper does not say when it switches, so only a 2 % agreement is asked of c (b0, a few
    hundredths of a radian of heading error at the switch, is not comparable).
    """
    _, data = paper
    assert data["uavs"][0]["phase2"]["gains"]["c"] == pytest.approx(-16.4934, rel=0.02)
    assert data["uavs"][1]["phase2"]["gains"]["c"] == pytest.approx(-11.781, rel=0.02)


def _fly_contract_3b(p2):
    """An independent flight of CONTRACT.md 3b from the switch to arrival_time_s."""
    g = p2["gains"]
    s = p2["speed_mps"]
    T = np.asarray(p2["target_m"])

    def rhs(tau, y):
        chi = g["N"] * y[2] + g["c"] + g["b0"] * np.exp(-g["b1"] * tau)
        v = s * np.array([np.cos(chi), np.sin(chi)])
        d = T - y[:2]
        r2 = d @ d
        return [v[0], v[1], (d[0] * -v[1] - d[1] * -v[0]) / r2]

    y0 = np.r_[p2["position_at_switch_m"], p2["theta0_rad"]]
    dur = p2["arrival_time_s"] - p2["switch_time_s"]
    sol = solve_ivp(rhs, (0.0, dur), y0, method="RK45", rtol=1e-9, atol=1e-6,
                    t_eval=np.linspace(0.0, dur, 2001))
    chi = g["N"] * sol.y[2] + g["c"] + g["b0"] * np.exp(-g["b1"] * sol.t)
    n = s * np.abs(np.gradient(chi, sol.t)) / G0
    return sol, n


def test_independent_flight_lands_where_the_result_says(paper):
    """Cross-check: a separate integrator (RK45, finite-difference overload) flying the
    published lines from the switch reaches the terminal radius at arrival_time_s and
    sees the same peak (1 % for the finite differences)."""
    _, data = paper
    for u in data["uavs"]:
        p2 = u["phase2"]
        sol, n = _fly_contract_3b(p2)
        r_end = np.hypot(*(np.asarray(p2["target_m"]) - sol.y[:2, -1]))
        assert r_end == pytest.approx(p2["terminal_radius_m"], rel=1e-3)
        assert n.max() == pytest.approx(p2["peak_overload_g"], rel=0.01)


def test_fly_mission_from_json_only(paper):
    _, data = paper
    tracks = fly_mission(data)
    for u in data["uavs"]:
        tr = tracks[u["name"]]
        end = tr.position_m[:, -1]
        assert np.hypot(*(end - np.asarray(u["phase2"]["target_m"]))) < 1.0
        assert tr.t_s[-1] == pytest.approx(u["phase2"]["closest_time_s"])
        assert set(np.unique(tr.phase)) <= {0, 1, 2, 3}
        assert np.all(np.diff(tr.t_s) > 0)


def test_phase2_failure_is_recorded_not_raised(paper):
    """An overload limit too low to turn back: phase2 carries the reason, nothing raises."""
    scenario, data = paper
    typed = DesignResult.from_dict(data)
    typed = replace(typed, uavs=tuple(replace(u, phase2=None) for u in typed.uavs), mission=None)
    weak = replace(scenario, uavs=(replace(scenario.uavs[0], max_overload_g=0.05),
                                   scenario.uavs[1]))
    base = add_phase2(typed, weak).to_dict()
    assert "error" in base["uavs"][0]["phase2"]
    assert "needs" in base["uavs"][0]["phase2"]["error"]
    assert "gains" in base["uavs"][1]["phase2"]
    assert base["mission"]["all_arrived"] is False
    assert base["schema"] == "designer.design/2"
