"""The Monte Carlo flight of ``designer dispersion`` (docs/dispersion.md): with every error
zero each run is the nominal flight (against the designer's validation and against the
independent re-flyer tests/contract_mission.py), the file is the same whatever the split in
chunks and workers, and the Clopper-Pearson interval covers known truths."""

import json

import numpy as np
import pytest
from contract_mission import fly_mission
from example_results import design_json

from designer.gains.result import DesignResult, as_result
from designer.inputs.uncertainty import Errors, Uncertainty
from designer.sweeps.dispersion import campaign
from designer.sweeps.dispersion.plan import nominal_of

#: A zero-error run against the nominal validation: the least separation to this relative
#: error, the phase-1 and phase-2 peaks to PEAK_RTOL (the RK4 at the step, events on the
#: step's split; measured with the compiled flight, the bearing integrated inside each step
#: as the validation carries it: 1e-11 and 9e-12 on the pair, 2e-12 and 9e-14 on the 3D
#: climb, at 0.01 and 0.05 s).
SEP_RTOL = 1e-6
PEAK_RTOL = 1e-4
#: Against the contract re-flyer (its own RK4 at 0.01 s and golden-section minima).
CONTRACT_RTOL = 1e-5


def _result(name):
    from designer.gains.loading import result_of

    return result_of(design_json(name))


def _zero_run(name, update_s):
    result = _result(name)
    unc = Uncertainty(update_s=update_s)
    data, _, ratio = campaign.dispersion(result, unc, runs=2, seed=0, keep_paths=0)
    return result, data, ratio


def _check_nominal(name, update_s):
    result, data, ratio = _zero_run(name, update_s)
    seps, peaks = nominal_of(result)
    contract = fly_mission(design_json(name))
    names = [u.name for u in result.uavs]
    for p, r in zip(data["pairs"], ratio, strict=True):
        key = tuple(p["uavs"])
        nominal = seps[key]
        flown = r * p["required_separation_m"]
        assert np.all(np.abs(flown / nominal - 1) < SEP_RTOL), (key, flown, nominal)
        i, j = names.index(key[0]), names.index(key[1])
        ref = next(q["min_separation_m"] for q in contract["pairs"]
                   if tuple(q["uavs"]) == (i, j))
        assert abs(flown[0] / ref - 1) < CONTRACT_RTOL, (key, flown[0], ref)
    for n, pk in data["peak_overload_g"].items():
        want = max(peaks[n])
        assert abs(pk["max"] / want - 1) < PEAK_RTOL and abs(pk["0.5"] / want - 1) < PEAK_RTOL
    assert data["loss_probability"]["losses"] == 0


def test_zero_errors_are_the_nominal_pair():
    """The paper pair, phase 2 included, at a 0.05 s guidance step."""
    _check_nominal("paper_table1", 0.05)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["paper_table1", "space_climb_through",
                                  "fleet_four_to_targets", "fleet_circle_swap_eight"])
def test_zero_errors_are_the_nominal_flight(name):
    _check_nominal(name, 0.01)


@pytest.mark.slow  # ~9 s: two spawned workers
def test_same_file_whatever_the_split(monkeypatch):
    """Chunks seeded by their index: one process or two workers write the same numbers."""
    result = _result("paper_table1")
    unc = Uncertainty(default=Errors(position_sigma_m=20.0, speed_error=0.02, lag_s=0.3),
                      update_s=0.05)
    monkeypatch.setattr(campaign, "CHUNK", 2)
    one, _, r1 = campaign.dispersion(result, unc, runs=4, seed=7, workers=1, keep_paths=0)
    two, _, r2 = campaign.dispersion(result, unc, runs=4, seed=7, workers=2, keep_paths=0)
    assert json.dumps(one) == json.dumps(two)
    assert np.array_equal(r1, r2)
    assert len(set(np.round(r1[0], 12))) == 4  # every run its own draws, chunks included


def test_a_lag_shorter_than_the_update_is_flown_stably():
    """An autopilot lag of 10 ms under a 0.05 s guidance update, no other error: the step is
    cut to a part of the lag (LAG_STEP_FRACTION), so that the heading follows its command;
    the pass is then the nominal one (to 1e-6: measured 3.9e-7) and the peaks the nominal
    validation's smoothed by the lag (measured 2.1 % below; within 3 %). Stepped at the
    update, RK4 diverged on the lag (h / lag = 5): the heading chattered at its g-limit, the
    peaks 6 g for 3.42 and 4.17, the pass 6.7e-4 short."""
    result = _result("paper_table1")
    seps, peaks = nominal_of(result)
    unc = Uncertainty(default=Errors(lag_s=0.01), update_s=0.05)
    data, _, ratio = campaign.dispersion(result, unc, runs=1, seed=0, keep_paths=0)
    p = data["pairs"][0]
    flown = ratio[0][0] * p["required_separation_m"]
    assert abs(flown / seps[tuple(p["uavs"])] - 1) < SEP_RTOL
    for n, pk in data["peak_overload_g"].items():
        assert 0.97 * max(peaks[n]) < pk["max"] <= max(peaks[n]), (n, pk, peaks[n])


def test_clopper_pearson_covers_bernoulli_truths():
    """2000 seeded campaigns of 200 Bernoulli(p) draws each: the 95 % interval covers p in
    at least 95 % of them (Clopper-Pearson is conservative), and not always at 1."""
    rng = np.random.default_rng(3)
    for p in (0.01, 0.2):
        k = rng.binomial(200, p, size=2000)
        cover = [lo <= p <= hi for lo, hi in (campaign.clopper_pearson(int(x), 200) for x in k)]
        frac = np.mean(cover)
        assert 0.95 <= frac < 0.999, (p, frac)
    assert campaign.clopper_pearson(0, 4000)[1] == pytest.approx(1 - 0.025 ** (1 / 4000))


def test_flown_loss_against_an_independent_truth():
    """Non-compliance q on both UAVs of the paper pair, no other error: a UAV flying straight
    loses the pass (its partner alone reaches about half the separation), so the loss is
    1 - (1 - q)^2 exactly; the flown estimate's interval covers it."""
    result = _result("paper_table1")
    q = 0.1
    unc = Uncertainty(default=Errors(noncompliance=q), update_s=0.05)
    data = campaign.dispersion(result, unc, runs=300, seed=1, keep_paths=0)[0]
    lp = data["loss_probability"]
    truth = 1 - (1 - q) ** 2
    assert lp["low"] <= truth <= lp["high"], (lp, truth)
    noncomp = sum(data["noncompliant_runs"].values())
    assert noncomp > 0 and lp["losses"] <= noncomp  # every loss is a straight-flying UAV
    assert data["pairs"][0]["worst_separation_ratio"] < 0.6


def test_result_types():
    assert isinstance(as_result(design_json("paper_table1")), DesignResult)


@pytest.mark.slow  # a Dask LocalCluster
def test_same_file_on_dask(monkeypatch):
    """The chunks flown on a Dask cluster give the numbers of one process."""
    from designer.sweeps.tables.build import local_cluster

    result = _result("paper_table1")
    unc = Uncertainty(default=Errors(position_sigma_m=20.0, lag_s=0.3), update_s=0.05)
    monkeypatch.setattr(campaign, "CHUNK", 2)
    here = campaign.dispersion(result, unc, runs=4, seed=5, keep_paths=0)[0]
    with local_cluster(1) as cluster:
        there = campaign.dispersion(result, unc, runs=4, seed=5, keep_paths=0,
                                    dask_address=cluster.scheduler_address)[0]
    assert json.dumps(here) == json.dumps(there)
