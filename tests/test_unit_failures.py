"""Solver and simulation failures (issue 4, section 3): each is a failure that says so.

IPOPT's non-success statuses are produced for real here (an iteration limit, an infeasible
overload bound, numbers that are not finite), and the forward simulation's refusal to fly
what cannot be flown. Every one gives ``success = false``, the status, a sentence, and no
gains presented as usable; none raises.
"""

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from designer import Scenario, design
from designer.files import dumps
from designer.flight import FlownUav, fly
from designer.gains.codec import to_dict
from designer.solver.problem import MESSAGES, GainProblem, explain
from designer.solver.program import GainProgram

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"

# UAV A's problem of the paper's Table 1 (CONTRACT.md section 2), N = 4 and b1 = 0.4
PAPER_A = GainProblem(speed_mps=989.95, aim_distance_m=27000.0, theta0_rad=0.0501,
                      psi0_rad=0.0, max_overload_g=6.0, N_bounds=(4.0, 4.0),
                      b1_bounds=(0.4, 0.4))


def failed_cleanly(sol, status):
    assert sol.success is False and sol.status == status
    assert sol.gains is None and sol.t_reach_s is None
    assert isinstance(sol.message, str) and len(sol.message) > 20


def test_paper_problem_solves():  # the reference the failures below are variations of
    sol = GainProgram.shared().solve(PAPER_A)
    assert sol.success and sol.peak_overload_g == pytest.approx(2.76, abs=0.015)


def test_iteration_limit_is_solver_failed():
    program = GainProgram(ipopt_options={"max_iter": 2})
    sol = program.solve(replace(PAPER_A, N_bounds=(1.5, 10.0), b1_bounds=(0.01, 5.0)))
    failed_cleanly(sol, "Maximum_Iterations_Exceeded")
    assert sol.message == "IPOPT stopped at its iteration limit without converging"
    # through the pipeline: status solver_failed, the sentence and IPOPT's status named
    r = design(Scenario.from_toml(EXAMPLES / "paper_free_gains.toml"), program=program,
               phase2=False)
    d = json.loads(dumps(r.to_dict()))
    assert not r.success and r.status == "solver_failed" and r.exit_code == 1
    assert "iteration limit" in r.message and "Maximum_Iterations_Exceeded" in r.message
    assert all(u["gains"] is None for u in d["uavs"])
    assert {u["solver"]["status"] for u in d["uavs"]} == {"Maximum_Iterations_Exceeded"}
    assert d["validation"] is None


def test_overload_bound_infeasible():
    # min energy keeps the limit as a hard bound: 0.01 g cannot turn 0.05 rad in 27 s
    sol = GainProgram.shared().solve(replace(PAPER_A, max_overload_g=0.01, objective="min_energy"))
    failed_cleanly(sol, "Infeasible_Problem_Detected")
    assert sol.message == "IPOPT found the constraints infeasible"


def test_infeasible_design_names_the_binding_limit(tmp_path):
    text = (EXAMPLES / "paper_table1.toml").read_text()
    text = text.replace("max_overload_g = 6.0", "max_overload_g = 0.5")
    text = text.replace('objective = "min_peak_overload"', 'objective = "min_energy"')
    assert 'objective = "min_energy"' in text
    src = tmp_path / "s.toml"
    src.write_text(text)
    r = design(Scenario.from_toml(src), phase2=False)
    assert not r.success and r.status == "infeasible"
    # the paper's 2.76 g is what each UAV needs for half the change
    for u in r.to_dict()["uavs"]:
        assert u["gains"] is None
        assert u["needed_overload_g"] == pytest.approx(2.76, abs=0.02)
        assert f"UAV {u['name']} needs" in u["message"]


@pytest.mark.parametrize("change", [{"psi0_rad": float("nan")}, {"speed_mps": float("inf")},
                                    {"aim_distance_m": 0.0}])
def test_numbers_that_cannot_be_solved_for(change):
    sol = GainProgram.shared().solve(replace(PAPER_A, **change))
    failed_cleanly(sol, "Invalid_Number_Detected")
    assert "cannot be solved for" in sol.message


def test_every_known_status_has_a_sentence():
    for status, sentence in MESSAGES.items():
        assert explain(status) == sentence and status not in sentence
    assert explain("Some_New_Status") == "IPOPT did not converge (Some_New_Status)"


def test_flight_of_numbers_that_are_not_finite():
    a = FlownUav(position_m=np.array([0.0, 0.0]), aim_point_m=np.array([1e4, 0.0]),
                 frame_velocity_mps=np.zeros(2), relative_speed_mps=100.0, theta0_rad=0.0,
                 gains=(4.0, float("nan"), 0.4, 0.0), t_reach_s=50.0, max_overload_g=6.0,
                 initial_velocity_mps=np.array([100.0, 0.0]))
    b = FlownUav.straight(np.array([3e4, 0.0]), np.array([-100.0, 0.0]), 6.0)
    v = fly([a, b], 3000.0)
    assert v.success is False and v.passed is False
    assert "cannot fly UAV A" in v.message
    assert json.loads(dumps(to_dict(v)))["min_separation_m"] is None


def test_unrefined_wide_cone_fails_validation(tmp_path):
    # radii 5980 m at 30 km (cone half-angle 0.41): the paper's construction, not re-aimed,
    # penetrates by about 1.7 %; the result says so and is not a success
    text = (EXAMPLES / "paper_free_gains.toml").read_text().replace("radius_m = 1500.0",
                                                                    "radius_m = 5980.0")
    assert text.count("radius_m = 5980.0") == 2
    src = tmp_path / "wide.toml"
    src.write_text(text.replace("refine_aim = true", "refine_aim = false"))
    r = design(Scenario.from_toml(src), phase2=False)
    v = r.to_dict()["validation"]
    assert not r.success and r.status == "validation_failed" and r.exit_code == 1
    assert v["passed"] is False and v["tangency_error"] < -0.001
    assert "validation failed" in r.message and "band" in r.message
