"""Non-compliance (issue 21, part 6): the separation each UAV of a pair keeps alone when its
partner flies straight (``alone`` of a pair's result, written by ``designer design``).

Checked against two independent flights: tests/contract_mission.py (the contract re-flyer,
a hand-written RK4 that imports nothing of the package) given the result with the partner's
gains removed, and the dispersion's vectorised Monte Carlo flight with every error zero and
the partner non-compliant (designer.sweeps.dispersion.campaign.alone, a fixed 0.01 s step
whose law ends on range: agrees to 3e-4 of the ratio, measured 1.5e-4). The issue measured
0.502 on the paper's pair with an independent Monte Carlo.
"""

import copy
import json

import pytest
from contract_mission import fly_mission

from designer.cli import main
from designer.gains.alone import alone
from designer.gains.result import DesignResult
from designer.inputs.scenario import Scenario
from designer.sweeps.dispersion.campaign import alone as monte_carlo_alone
from designer.sweeps.rules import design

EXAMPLES = ("paper_table1", "crossing_unequal", "space_climb_through")


@pytest.fixture(scope="module", params=EXAMPLES)
def designed(request):
    r = design(Scenario.from_toml(f"examples/{request.param}.toml"))
    return request.param, r, alone(r)


def _partner_straight(result, me):
    """The result's JSON with phase 2 gone and the partner of UAV ``me`` flying straight."""
    data = copy.deepcopy(result.to_dict())
    data.pop("mission", None)
    data.pop("whole_flight", None)
    for k, u in enumerate(data["uavs"]):
        u.pop("phase2", None)
        if k != me:
            u["gains"], u["t_reach_s"] = None, None
    return data


def test_alone_is_what_the_contract_reflyer_finds(designed):
    name, r, records = designed
    required = sum(u.radius_m for u in r.uavs)
    assert [a.uav for a in records] == [u.name for u in r.uavs]
    for me, a in enumerate(records):
        flown = fly_mission(_partner_straight(r, me))["pairs"][0]["min_separation_m"]
        assert a.min_separation_m == pytest.approx(flown, abs=1e-6 * required), name
        assert a.separation_ratio == pytest.approx(a.min_separation_m / required, rel=1e-15)


def test_alone_is_what_the_monte_carlo_flight_finds(designed):
    name, r, records = designed
    mc = {m["uav"]: m["separation_ratio"] for m in monte_carlo_alone(r, update_s=0.01)}
    for a in records:
        assert a.separation_ratio == pytest.approx(mc[a.uav], abs=3e-4), name


def test_the_paper_pair_keeps_half_alone_and_the_unequal_split_its_shares(designed):
    name, r, records = designed
    ratios = [a.separation_ratio for a in records]
    if name == "paper_table1":  # share 1/2: half the change, about half the miss
        assert ratios == pytest.approx([0.502, 0.502], abs=5e-4)
    if name == "crossing_unequal":  # A takes 0.7 of the change, B 0.3
        assert ratios == pytest.approx([0.701, 0.3005], abs=5e-4)


def test_design_writes_and_reads_back_alone(tmp_path, capsys):
    out = tmp_path / "r.json"
    assert main(["design", "examples/paper_table1.toml", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "A alone keeps 0.502 of the required separation (1506.0 m, B straight)" in printed
    data = json.loads(out.read_text())
    assert [a["uav"] for a in data["alone"]] == ["A", "B"]
    back = DesignResult.from_dict(data)
    assert back.alone[0].separation_ratio == data["alone"][0]["separation_ratio"]
