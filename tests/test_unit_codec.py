"""The result codec (designer.gains.codec, docs/results.md "How a result is written and read").

What a result file says is what is loaded: for every example the round trip JSON -> typed
result -> JSON gives the same bytes, the loaded numbers are the written ones exactly (JSON
floats are written with Python's shortest round-trip repr, so equality is exact, not to a
tolerance), and the verdicts are read as stored, never recomputed: the case below is one
where recomputing them from the numbers, as the loader did before issue 19, flips
``tangency_ok``. The file's ``kind`` chooses the typed result; the keys present do not.
"""

import json
import math
from dataclasses import replace

import numpy as np
import pytest
from example_results import DESIGN_EXAMPLES, design_json, design_text, feasibility_text

from designer.files import dumps
from designer.flight.validate import BAND
from designer.gains.fleet_result import FleetResult
from designer.gains.loading import kind_of, result_of
from designer.gains.result import DesignResult, Kind, Status
from designer.inputs.checks import ScenarioError
from designer.sweeps.feasibility import FeasibilityStatus


def reloaded(text):
    """The JSON text of the result loaded from ``text``, written again."""
    return dumps(result_of(json.loads(text)).to_dict(reproducible=True))


@pytest.mark.parametrize("name", DESIGN_EXAMPLES)
def test_round_trip_gives_the_same_bytes(name):
    text = design_text(name)
    assert reloaded(text) == text
    assert reloaded(reloaded(text)) == text


@pytest.mark.parametrize("name", DESIGN_EXAMPLES)
def test_every_result_names_its_kind_and_loads_as_it(name):
    data = design_json(name)
    dim = len(data["uavs"][0]["initial_position_m"])
    fleet = "conflict" not in data  # how the examples differ (the loader does not look)
    expected = Kind.FLEET if fleet else (Kind.SPACE_PAIR if dim == 3 else Kind.PAIR)
    assert data["kind"] == expected.value and kind_of(data) is expected
    typed = result_of(data)
    assert isinstance(typed, FleetResult if fleet else DesignResult)
    assert typed.kind is expected and typed.status is Status(data["status"])


@pytest.mark.parametrize("name", DESIGN_EXAMPLES)
def test_loaded_numbers_are_the_written_ones(name):
    data = design_json(name)
    typed = result_of(data)
    for u, d in zip(typed.uavs, data["uavs"], strict=True):
        assert isinstance(u.initial_position_m, np.ndarray)
        assert u.initial_position_m.tolist() == d["initial_position_m"]
        if d["gains"] is None:
            assert u.gains is None
        else:
            assert u.gains.as_dict() == d["gains"]
            assert u.aim_point_m.tolist() == d["aim_point_m"] and u.t_reach_s == d["t_reach_s"]
        if "phase2" in d and "gains" in d["phase2"]:
            assert u.phase2.gains.as_dict() == d["phase2"]["gains"]
            assert u.phase2.switch_time_s == d["phase2"]["switch_time_s"]


def test_a_fleet_with_a_conflict_key_is_still_a_fleet():
    # before issue 19 a designer.design/3 file with a `conflict` key was taken for a 3D pair
    data = design_json("fleet_intruder")
    data["conflict"] = {"note": "an extra key: the contract allows them"}
    assert isinstance(result_of(data), FleetResult)
    data = design_json("space_climb_through")
    del data["conflict"]
    data["validation"] = None
    assert type(result_of(data)) is DesignResult


def test_a_file_without_kind_is_read_by_the_old_rule():
    fleet, pair = design_json("fleet_space_four"), design_json("space_climb_through")
    del fleet["kind"], pair["kind"]
    assert kind_of(fleet) is Kind.FLEET and kind_of(pair) is Kind.SPACE_PAIR
    assert kind_of({"schema": "designer.design/2"}) is Kind.PAIR
    assert isinstance(result_of(fleet), FleetResult)


def test_an_unknown_kind_is_refused_naming_it():
    data = design_json("paper_table1")
    data["kind"] = "swarm"
    with pytest.raises(ScenarioError, match="kind: unknown kind 'swarm'"):
        result_of(data)


def _near_band_edge():
    """paper_table1's result with a pass in the band but not by its uncertainty: the
    validation's rule (designer.flight.validate) gives tangency_ok False there."""
    result = result_of(design_json("paper_table1"))
    unc = 2e-4
    err = BAND[1] - 0.5 * unc  # inside the band; within the uncertainty of its edge
    v = replace(result.validation, tangency_error=err, tangency_uncertainty=unc,
                tangency_ok=False, passed=False)
    return replace(result, validation=v, status=Status.VALIDATION_FAILED), err


def test_verdicts_are_loaded_as_written_where_recomputing_flips_them():
    result, err = _near_band_edge()
    text = dumps(result.to_dict(reproducible=True))
    data = json.loads(text)
    # the old loader's rule (the band alone) on the written numbers says the opposite
    assert BAND[0] <= data["validation"]["tangency_error"] <= BAND[1]
    assert data["validation"]["tangency_ok"] is False
    loaded = result_of(data)
    assert loaded.validation.tangency_ok is False and loaded.validation.passed is False
    assert loaded.validation.tangency_error == err
    assert loaded.validation.tangency_uncertainty == 2e-4
    assert dumps(loaded.to_dict(reproducible=True)) == text


def test_a_file_without_stored_verdicts_gets_the_old_rule_and_says_nothing_else():
    result, _ = _near_band_edge()
    data = json.loads(dumps(result.to_dict(reproducible=True)))
    for key in ("tangency_ok", "overload_ok", "tangency_uncertainty"):
        del data["validation"][key]
    v = result_of(data).validation
    assert v.tangency_ok is True and v.overload_ok is True  # the old rule (docs/results.md)
    assert v.passed is False  # passed is always read as written


def test_solve_times_survive_a_round_trip_unless_reproducible():
    result = result_of(design_json("paper_table1"))
    u = result.uavs[0]
    timed = replace(result, uavs=(replace(u, solver=replace(u.solver, solve_time_s=0.0125)),
                                  result.uavs[1]))
    data = json.loads(dumps(timed.to_dict()))
    assert data["uavs"][0]["solver"]["solve_time_s"] == 0.0125 and "reproducible" not in data
    assert result_of(data).uavs[0].solver.solve_time_s == 0.0125
    assert json.loads(dumps(timed.to_dict(reproducible=True)))["uavs"][0]["solver"][
        "solve_time_s"] is None


def test_flown_numbers_written_null_load_as_nan():
    data = design_json("paper_table1")
    data["validation"]["min_separation_m"] = None
    v = result_of(data).validation
    assert math.isnan(v.min_separation_m)
    assert v.tangency_error == data["validation"]["tangency_error"]


def test_feasibility_status_is_an_enum_with_the_same_json():
    data = json.loads(feasibility_text())
    assert data["status"] == FeasibilityStatus.FEASIBLE.value == "feasible"
    assert data["success"] is True and data["schema"] == "designer.feasibility/1"
    statuses = {Status(r["status"]) for r in data["rows"]}  # each row's: a design status
    assert {Status.DESIGNED, Status.INFEASIBLE} <= statuses  # A limited to 3 g: both occur
