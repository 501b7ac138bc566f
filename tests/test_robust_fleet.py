"""Robust design (issue 21, items 4 and 6): every pair of a fleet protected against the
declared timing errors, the "alone" guarantee, and the robust result's scenario figures."""

import pytest
from example_results import EXAMPLES


def test_robust_pair_result_keeps_the_scenarios_conflict():
    """CONTRACT section 8: a robust result's radius_m and required_separation_m stay the
    scenario's -- the t0 judgement (``conflict``) included (review: it carried the margin)."""
    from designer.inputs.scenario import Scenario
    from designer.inputs.uncertainty import Errors, Uncertainty
    from designer.sweeps.dispersion.campaign import fly_campaign, job_of
    from designer.sweeps.dispersion.robust import SEED, _relabel, widened
    from designer.sweeps.rules import design

    sc = Scenario.from_toml(EXAMPLES / "paper_table1.toml")
    unc = Uncertainty(default=Errors(position_sigma_m=20.0), loss_probability=0.05,
                      dispersion_runs=20, declared=True)
    nominal = design(widened(sc, 0.0))
    wide = design(widened(sc, 0.03))
    assert wide.conflict.required_separation_m == pytest.approx(3090.0)  # the widened one
    job = job_of(wide, unc, SEED)
    out = _relabel(wide, nominal, sc, 0.03, unc, [], (job, fly_campaign(job, 20)))
    assert out.conflict.required_separation_m == 3000.0
    assert out.conflict.cone_half_angle_rad == nominal.conflict.cone_half_angle_rad
    assert out.validation.required_separation_m == 3000.0
    d = out.to_dict()
    assert d["conflict"]["required_separation_m"] == 3000.0
    assert [u["radius_m"] for u in d["uavs"]] == [1500.0, 1500.0]
    assert out.margin["designed_radii_m"] == {"A": 1545.0, "B": 1545.0}
