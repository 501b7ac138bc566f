"""The compiled Monte Carlo flight (designer/flight/dispersion.py, docs/speed.md): a chunk
flown under every kind of error gives the same bits compiled and in CasADi's virtual machine
(the one function, two ways), and a campaign's summary gathered chunk by chunk, in any order,
is that of the chunks listed, and what the runs' own numbers give."""

import json
import os

import numpy as np
import pytest
from example_results import design_json

from designer import calls
from designer.flight import dispersion
from designer.gains.loading import result_of
from designer.inputs.uncertainty import Errors, Uncertainty
from designer.sweeps.dispersion import campaign

REQUIRED = os.environ.get("DESIGNER_REQUIRE_COMPILED") == "1"
needs_library = pytest.mark.skipif(
    not REQUIRED and (not calls.enabled() or calls.library() is None),
    reason="no compiled library (DESIGNER_COMPILED=0, or no C compiler)")

#: Every error of CONTRACT section 8 at once, at a 0.05 s guidance step.
EVERYTHING = Uncertainty(
    default=Errors(lag_s=0.3, start_delay_s=0.2, position_sigma_m=20.0,
                   position_bias_sigma_m=5.0, los_sigma_deg=0.1, los_bias_sigma_deg=0.05,
                   speed_error=0.02, noncompliance=0.1),
    wind_mps=5.0, update_s=0.05)


def _pair():
    return result_of(design_json("paper_table1"))


@needs_library
def test_a_chunk_is_the_same_bits_compiled_and_in_the_virtual_machine():
    job = campaign.job_of(_pair(), EVERYTHING, seed=3)
    here = campaign.run_chunk(job, 0, 6)
    assert dispersion._block(2).kind == "compiled"
    dispersion._BLOCKS.clear()
    before = calls.set_library(None)
    try:
        assert dispersion._block(2).kind == "vm"
        vm = campaign.run_chunk(job, 0, 6)
    finally:
        calls.set_library(before)
        dispersion._BLOCKS.clear()
    for key in ("min_sep", "t_min", "peak", "miss", "range_end", "comply"):
        if key in here:
            assert np.array_equal(here[key], vm[key], equal_nan=True), key
    # the branches were flown: laws ended on range, and someone did not comply or started late
    assert here["range_end"].any()
    assert np.all(here["peak"][here["comply"]] > 0)


def test_the_summary_gathered_in_any_order_is_that_of_the_listed_chunks(monkeypatch):
    monkeypatch.setattr(campaign, "CHUNK", 3)
    result = _pair()
    unc = Uncertainty(default=Errors(lag_s=0.3, position_sigma_m=20.0, speed_error=0.02),
                      update_s=0.05)
    job = campaign.job_of(result, unc, seed=0)
    answers = campaign.fly_campaign(job, 5, keep_paths=2)  # chunks of 3 and 2 runs
    listed, _, r_listed = campaign.summarise(result, unc, job, answers, 5, 0)
    tally = campaign.Tally(job, 5)
    for a in reversed(answers):
        tally.add(a)
    streamed, fan, r_streamed = tally.summary(result, unc, 0)
    assert json.dumps(listed) == json.dumps(streamed)
    assert np.array_equal(r_listed, r_streamed) and fan["x"].shape[-1] == 2
    # the command's path: each answer handed to the tally as it comes, none kept
    direct, _, _ = campaign.dispersion(result, unc, runs=5, seed=0, keep_paths=2)
    assert json.dumps(direct) == json.dumps(listed)
    # against the runs' own numbers
    sep = np.concatenate([a["min_sep"] for a in answers], axis=1)[0]
    req = sum(u.radius_m for u in result.uavs)
    assert streamed["loss_probability"]["losses"] == int(np.sum(sep < req))
    assert streamed["pairs"][0]["separation_ratio_quantiles"]["0.5"] == np.quantile(sep / req, 0.5)
    assert streamed["pairs"][0]["worst_run"] == int(np.argmin(sep))
