"""Issue 22, parts 1-3: whole missions (phase 2 included) judged honestly.

Every design with targets is re-flown here by tests/contract_mission.py, an independent
re-flyer of CONTRACT.md sections 3, 3b and 6 from the result's JSON alone (a hand-written
RK4, no import of the package). Tolerances:

- the designer's whole-flight least separation against the re-flight: 1e-4 of r_A + r_B
  (measured: 5e-6 on the examples and on the cases below; the re-flyer's RK4 at 0.01 s and
  its Hermite interpolation between nodes are the larger part);
- a PASS must be confirmed: the re-flown least separation over the whole flight at least
  (1 - 0.001 - 1e-4) r_A + r_B (the band's lower edge, less the comparison's tolerance).

The case of the issue (2D pair, 335 m/s and a second UAV, radii 931 m + 430 m, targets
converging after the pass) was found by a random search (seeded construction: both UAVs
sent to targets near one point beyond their pass, at the same speed): switching at the
closest approach as before, the re-flight finds 1025.95 m for 1361 m (-24.62 %) in phase 2.
"""

import copy
import json
import math
from dataclasses import replace

import numpy as np
import pytest
from contract_mission import fly_mission
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from designer.cli import main
from designer.gains import whole_flight
from designer.gains.phase2 import add_phase2
from designer.gains.result import Status, mission_exit_code
from designer.inputs.scenario import Scenario
from designer.sweeps.rules import design

#: Comparison tolerance of the designer's and the re-flyer's separations (of r_A + r_B).
REFLY_TOL = 1e-4
BAND_LOW = -0.001

#: The issue's case (found by the random search of the module notes).
CONVERGING = {"name": "converging-returns", "uav": [
    {"name": "A", "position_m": [0.0, 0.0], "speed_mps": 335.0,
     "heading_rad": 1.6669938338924757, "radius_m": 931.0, "max_overload_g": 6.0,
     "target_m": [12171.626328462718, 22581.57048882227]},
    {"name": "B", "position_m": [1527.8063043106195, 136.2207155203478],
     "speed_mps": 332.42480707911074, "heading_rad": 1.7839129306284027, "radius_m": 430.0,
     "max_overload_g": 6.0, "target_m": [1768.0508358003756, 21461.17393062725]}],
    "allocation": {"share": 0.5}}


def rotated(data, angle):
    """The scenario rotated by ``angle`` about the origin (positions, targets, headings)."""
    out = copy.deepcopy(data)
    c, s = math.cos(angle), math.sin(angle)
    for u in out["uav"]:
        for key in ("position_m", "target_m"):
            x, y = u[key][:2]
            u[key][:2] = [c * x - s * y, s * x + c * y]
        u["heading_rad"] += angle
    return out


def lifted(data, z=3000.0):
    """The scenario in 3D, in the horizontal plane z = ``z``."""
    out = copy.deepcopy(data)
    for u in out["uav"]:
        u["position_m"] = list(u["position_m"]) + [z]
        u["target_m"] = list(u["target_m"]) + [z]
    return out


def confirmed(result):
    """Re-fly a result's whole mission; assert it against the result's claims; the least
    separation ratio - 1 of every pair."""
    data = result.to_dict()
    flown = fly_mission(data)
    errors = []
    for p in flown["pairs"]:
        i, j = p["uavs"]
        req = data["uavs"][i]["radius_m"] + data["uavs"][j]["radius_m"]
        errors.append(p["min_separation_m"] / req - 1.0)
    w = data.get("whole_flight")
    if w is not None:  # a pair: the designer's whole flight is the re-flight's
        assert abs(w["tangency_error"] - errors[0]) <= REFLY_TOL
    if mission_exit_code(result) == 0:  # a PASS (designed, or no conflict): confirmed
        assert errors and min(errors) >= BAND_LOW - REFLY_TOL, errors
    return errors


@pytest.fixture(scope="module")
def converging():
    return design(Scenario.from_dict(CONVERGING))


def test_the_issues_case_lost_separation_with_the_old_switch(converging):
    # the old behaviour: phase 2 switched at the closest approach (delay 1), not checked
    base = converging
    old = replace(add_phase2(base, Scenario.from_dict(CONVERGING), delay=1.0),
                  whole_flight=None)
    assert old.success  # what the design said before (824042e): PASSED, exit 0
    err = fly_mission(old.to_dict())["pairs"][0]["min_separation_m"] / 1361.0 - 1.0
    assert err == pytest.approx(-0.2462, abs=5e-4)  # the re-flight, measured
    w = whole_flight.fly_whole(old.uavs, [u.phase2 for u in old.uavs], [931.0, 430.0])
    assert w.phase == 2 and not w.passed
    assert w.tangency_error == pytest.approx(err, abs=REFLY_TOL)


def test_the_issues_case_is_redesigned_with_a_later_switch_and_holds(converging):
    r = converging
    assert r.status is Status.DESIGNED and mission_exit_code(r) == 0
    assert r.whole_flight.passed and r.whole_flight.switch_delay > 1.0
    assert "switched" in r.message and "-24.62%" in r.message
    errs = confirmed(r)
    assert errs[0] >= BAND_LOW
    assert r.mission.success and r.mission.all_arrived


def test_no_later_switch_left_fails_with_the_phase_and_the_reason(monkeypatch, capsys,
                                                                  tmp_path):
    monkeypatch.setattr(whole_flight, "SWITCH_DELAYS", ())
    r = design(Scenario.from_dict(CONVERGING))
    assert r.status is Status.VALIDATION_FAILED and not r.validation.passed
    assert "phase 2" in r.message and "-24.62%" in r.message
    assert r.whole_flight.phase == 2 and r.mission.success is False
    assert mission_exit_code(r) == 1
    confirmed(r)
    path = tmp_path / "c.toml"
    path.write_text(toml_of(CONVERGING))
    assert main(["design", str(path)]) == 1
    first = capsys.readouterr().out.splitlines()[0]
    assert "validation failed over the whole flight" in first and "phase 2" in first


def test_a_fleet_whose_return_legs_meet_is_redesigned_with_a_later_switch():
    # the campaign's fleet of seed 63 (below): its first switch brings A and B to -18.48 %
    # of their separation in phase 2; the fleet switches 1.25 times as late, as a pair does,
    # and the independent re-flight of the whole mission confirms every pair (measured: 11
    # of the 23 campaign fleets of seeds 60-165 that lost separation in phase 2 are so
    # rescued, the other 12 fail with the reason)
    r = design(Scenario.from_dict(_fleet(63)))
    assert r.status is Status.DESIGNED and r.exit_code == 0, r.message
    assert "switched 1.25 times as late" in r.message and "A and B to -18.48%" in r.message
    errs = confirmed(r)
    assert min(errs) >= BAND_LOW - REFLY_TOL
    assert r.mission.success and r.mission.all_arrived


def test_a_fleet_with_no_later_switch_left_fails_and_its_exit_code_says_so():
    r = design(Scenario.from_dict(_fleet(60)))
    assert r.status is Status.VALIDATION_FAILED and "phase 2" in r.message
    assert "no later switch (up to 3 times as late) keeps every pair" in r.message
    assert r.exit_code == 1 and mission_exit_code(r) == 1
    confirmed(r)


@pytest.mark.parametrize("variant", [pytest.param("rotated", marks=pytest.mark.slow), "lifted"])
def test_rotated_and_3d_versions_hold_over_the_whole_flight(variant):
    data = rotated(CONVERGING, 1.1) if variant == "rotated" else lifted(CONVERGING)
    r = design(Scenario.from_dict(data))
    assert r.status is Status.DESIGNED
    assert r.whole_flight is not None and r.whole_flight.passed
    assert r.whole_flight.switch_delay > 1.0  # the first switch re-converges here too
    confirmed(r)
    if variant == "lifted":  # validation.pairs over the whole flight (CONTRACT.md section 6)
        pair = r.to_dict()["validation"]["pairs"][0]
        assert pair["min_separation_m"] <= r.whole_flight.min_separation_m + 1e-9


def toml_of(data):
    def val(v):
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, list):
            return "[" + ", ".join(repr(float(x)) for x in v) + "]"
        return repr(v)

    lines = [f"name = {json.dumps(data['name'])}"]
    for u in data["uav"]:
        lines.append("[[uav]]")
        lines += [f"{k} = {val(v)}" for k, v in u.items()]
    for table in ("allocation", "design"):
        if table in data:
            lines.append(f"[{table}]")
            lines += [f"{k} = {val(v)}" for k, v in data[table].items()]
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------ part 2: the verdict
def test_feasibility_paper_mission_fails_and_says_so(capsys, tmp_path):
    # before (824042e): exit 0, "designed and validated", "A - g (limit - g)"
    out = tmp_path / "r.json"
    assert main(["design", "examples/feasibility_paper.toml", "--out", str(out)]) == 1
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("scenario feasibility-paper: MISSION FAILED: UAV A")
    assert "3.42 g" in lines[0] and "3 g" in lines[0]
    assert not any("- g (limit - g)" in line for line in lines)
    data = json.loads(out.read_text())
    assert data["mission"]["success"] is False and "UAV A" in data["mission"]["message"]
    assert data["success"] is True  # the avoidance itself is designed and validated
    assert main(["design", "examples/feasibility_paper.toml", "--avoidance-only",
                 "--out", str(out)]) == 0
    data = json.loads(out.read_text())
    assert "mission" not in data and all("phase2" not in u for u in data["uavs"])


def test_report_banner_follows_the_mission_verdict():
    from designer.output.report import verdict

    r = design(Scenario.from_toml("examples/feasibility_paper.toml"))
    passed, line = verdict(r)
    assert not passed and line.startswith("FAIL") and "mission failed" in line
    r = design(Scenario.from_toml("examples/paper_table1.toml"))
    assert verdict(r)[0] and mission_exit_code(r) == 0


# ------------------------------------------------------------------ part 3: every rule
@pytest.mark.parametrize("dim", [2, 3])
def test_too_close_is_too_late_whatever_the_rule(dim):
    statuses = set()
    for rule in ("share", "importance", "optimal"):
        data = {"name": "close", "allocation": {"rule": rule}, "uav": [
            {"name": "A", "position_m": [0.0, 0.0] + [0.0] * (dim - 2), "speed_mps": 300.0,
             "heading_deg": 0.0, "radius_m": 500.0, "max_overload_g": 6.0},
            {"name": "B", "position_m": [800.0, 0.0] + [0.0] * (dim - 2), "speed_mps": 300.0,
             "heading_deg": 180.0, "radius_m": 500.0, "max_overload_g": 6.0}]}
        r = design(Scenario.from_dict(data))
        assert r.conflict is not None and r.allocation.rule == rule
        statuses.add(r.status)
    assert statuses == {Status.TOO_LATE}


# ------------------------------------------------------------------ property campaign
def _encounter(seed, dim=2):
    """A random pair on a collision course whose targets lie near one point ahead of both,
    beyond the pass (the construction that finds return legs that meet)."""
    rng = np.random.default_rng(seed)
    vA, vB = rng.uniform(200.0, 500.0), 0.0
    vB = vA * rng.uniform(0.9, 1.1)
    hA, hB = rng.uniform(-math.pi, math.pi, 2)
    t_c = rng.uniform(15.0, 50.0)
    meet = vA * t_c * np.array([math.cos(hA), math.sin(hA)])
    pB = meet - vB * t_c * np.array([math.cos(hB), math.sin(hB)]) + rng.uniform(-300, 300, 2)
    # ahead of both (about their mean heading), where the return legs may meet again
    ang = math.atan2(math.sin(hA) + math.sin(hB), math.cos(hA) + math.cos(hB))
    ang, D = ang + rng.uniform(-0.5, 0.5), rng.uniform(8000.0, 25000.0)
    X = meet + D * np.array([math.cos(ang), math.sin(ang)])
    tg = [X + rng.uniform(1000.0, 8000.0) * np.array([math.cos(a), math.sin(a)])
          for a in ang + rng.uniform(-0.8, 0.8, 2)]
    ra, rb = rng.uniform(300.0, 1000.0, 2)
    data = {"name": f"random-{seed}", "allocation": {"share": float(rng.uniform(0.2, 0.8))},
            "uav": [
                {"name": "A", "position_m": [0.0, 0.0], "speed_mps": float(vA),
                 "heading_rad": float(hA), "radius_m": float(ra), "max_overload_g": 6.0,
                 "target_m": [float(x) for x in tg[0]]},
                {"name": "B", "position_m": [float(x) for x in pB], "speed_mps": float(vB),
                 "heading_rad": float(hB), "radius_m": float(rb), "max_overload_g": 6.0,
                 "target_m": [float(x) for x in tg[1]]}]}
    return lifted(data) if dim == 3 else data


def _fleet(seed):
    """The random pair with a third UAV far off, with a target of its own: a fleet."""
    data = _encounter(seed)
    data.pop("allocation")
    far = {"name": "C", "position_m": [-60000.0, -60000.0], "speed_mps": 300.0,
           "heading_rad": 0.0, "radius_m": 300.0, "max_overload_g": 6.0,
           "target_m": [-40000.0, -70000.0]}
    data["uav"].append(far)
    return data


def _campaign(seed, kind):
    data = _fleet(seed) if kind == "fleet" else _encounter(seed, 3 if kind == "3d" else 2)
    try:
        s = Scenario.from_dict(data)
    except ValueError:  # an encounter the input refuses (e.g. already too close)
        return
    r = design(s)
    confirmed(r)  # every PASS confirmed by the re-flight of the whole flight


@settings(max_examples=3, deadline=None, suppress_health_check=[HealthCheck.too_slow],
          derandomize=True)
@given(seed=st.integers(0, 2**32 - 1), kind=st.sampled_from(["pair", "3d", "fleet"]))
def test_every_pass_is_confirmed_by_a_reflight_of_the_whole_flight(seed, kind):
    _campaign(seed, kind)


def test_the_whole_flight_flies_phase_2_to_its_arrival_time():
    """A random pair of the campaign below (seed 93595) whose phase 2 brings it back
    together (-72.7 %): the law flies until arrival_time_s (CONTRACT.md 3b), which is the
    flown range's end and was 0.73 ms before the NLP's t_reach_s for UAV B. The whole-flight
    check flew to t_reach_s, and the velocity held after it was 3.6e-5 rad off: 436.8 m at
    203.95 s against the re-flight's 435.9 m at 204.18 s (5.7e-4 of the separation, over the
    1e-4 the re-flight allows). Both now agree to the re-flight's tolerance."""
    _campaign(93595, "pair")


@pytest.mark.slow
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1), kind=st.sampled_from(["pair", "3d", "fleet"]))
def test_every_pass_is_confirmed_by_a_reflight_of_the_whole_flight_campaign(seed, kind):
    _campaign(seed, kind)


def test_cli_md_shows_the_summary_as_printed(capsys):
    """docs/cli.md's `designer design` blocks are the summary, line for line (the phase-2
    misses were stale: 0.000933 there, 1e-05 printed)."""
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "docs" / "cli.md").read_text()
    section = text.split("## `designer design`", 1)[1].split("\n## ", 1)[0]
    blocks = [b.split("```", 1)[0] for b in section.split("```text\n")[1:]]
    assert main(["design", "examples/paper_table1.toml"]) == 0
    printed = capsys.readouterr().out.splitlines()
    shown = [line for b in blocks[:2] for line in b.splitlines()
             if not line.startswith("$") and not line.startswith("result written")]
    assert shown and all(line in printed for line in shown), [
        line for line in shown if line not in printed]
    assert main(["design", "examples/feasibility_paper.toml"]) == 1
    first = capsys.readouterr().out.splitlines()[0]
    assert first in blocks[2]


def test_the_papers_phase2_switch_against_the_designers():
    """docs/law.md, "The paper's switch": Fig. 10's gains are those of a switch at
    (15 km, 15 km); the designer's switch is where the UAVs are (paper, section 4)."""
    paper = {"A": (0.2493, -16.4934, (30000.0, 0.0), -30.7),
             "B": (0.2808, -11.781, (0.0, 0.0), -118.9)}
    for b0, c, target, heading_deg in paper.values():
        theta_t = c / (1.0 - 4.0)  # c = (1 - N) theta_T, N = 4
        bearing = math.atan2(target[1] - 15000.0, target[0] - 15000.0)
        # the paper prints 4-5 digits: 1e-4 rad
        assert math.remainder(theta_t - bearing, 2 * math.pi) == pytest.approx(0.0, abs=1e-4)
        implied = math.degrees(math.remainder(theta_t + b0, 2 * math.pi))
        assert implied == pytest.approx(heading_deg, abs=0.05)
    r = design(Scenario.from_toml("examples/paper_table1.toml"))
    flown = {u.name: math.degrees(math.remainder(u.phase2.psi0_rad, 2 * math.pi))
             for u in r.uavs}
    assert flown["A"] == pytest.approx(-42.05, abs=0.01)
    assert flown["B"] == pytest.approx(-132.19, abs=0.01)
