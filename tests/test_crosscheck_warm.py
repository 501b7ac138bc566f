"""Warm starts (issue 3, throughput): a design started from a neighbour's is the same design.

``design(..., warm=result.warm)`` starts IPOPT from the neighbour's primal and dual values
(with N or b1 free) and re-aiming from its aim correction. The optimum does not depend on the
start: the reference values here are the cold designs of the same encounters.
"""

from dataclasses import replace
from pathlib import Path

import pytest

from designer import Scenario, design
from designer.gains.pair import REFINE_WINDOW

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _iterations(result):
    return sum(it for _, it in result.timings["solves"])


@pytest.fixture(scope="module")
def free():
    return Scenario.from_toml(EXAMPLES / "paper_free_gains.toml")


def test_free_gains_from_a_neighbour_share(free):
    near = design(free, share=0.45, phase2=False)
    cold = design(free, share=0.5, phase2=False)
    # re-aiming from zero as the cold design does, so that only the IPOPT start differs
    warm = design(free, share=0.5, phase2=False, warm=replace(near.warm, aim_correction_rad=0.0))
    assert near.success and cold.success and warm.success
    for k in (0, 1):
        a, b = cold.to_dict()["uavs"][k], warm.to_dict()["uavs"][k]
        # the same optimum (measured: equal to 1e-12 g); fewer IPOPT iterations (no continuation)
        assert b["peak_overload_g"] == pytest.approx(a["peak_overload_g"], rel=1e-6)
        assert b["gains"]["N"] == pytest.approx(a["gains"]["N"], rel=1e-4)
    # fewer iterations than cold (measured: 28 against 38; the cold design starts next to
    # the optimum since issue 11 -- b1 at its bound -- and no longer takes ~170)
    assert _iterations(warm) < _iterations(cold)
    assert REFINE_WINDOW[0] <= warm.to_dict()["validation"]["tangency_error"] <= REFINE_WINDOW[1]


def test_fixed_gains_take_only_the_aim_correction():
    sc = Scenario.from_toml(EXAMPLES / "paper_table1.toml")
    cold = design(sc, phase2=False)
    assert cold.timings["rounds"] == 2 and cold.warm is not None
    # started where the cold design's re-aiming ended, one round is enough
    again = design(sc, phase2=False, warm=cold.warm)
    assert again.timings["rounds"] == 1
    assert again.to_dict()["allocation"]["aim_correction_rad"] == cold.warm.aim_correction_rad
    assert again.to_dict()["validation"]["min_separation_m"] == pytest.approx(
        cold.to_dict()["validation"]["min_separation_m"], abs=1e-6)


def test_a_bad_warm_start_still_designs(free, tmp_path):
    # solutions of the other tangent ("right"; auto picks "left" here) are a poor start
    text = (EXAMPLES / "paper_free_gains.toml").read_text().replace('side = "auto"',
                                                                    'side = "right"')
    right = tmp_path / "right.toml"
    right.write_text(text)
    w = design(Scenario.from_toml(right), phase2=False).warm
    cold = design(free, phase2=False)
    assert w.side == "right"
    for start in (replace(w, aim_correction_rad=0.0),  # ignored: the other tangent
                  replace(w, aim_correction_rad=0.0, side=None)):  # used: a poor start
        r = design(free, phase2=False, warm=start)
        assert r.success and r.to_dict()["allocation"]["side"] == "left"
        assert r.to_dict()["uavs"][0]["peak_overload_g"] == pytest.approx(
            cold.to_dict()["uavs"][0]["peak_overload_g"], rel=1e-6)


def test_failed_designs_carry_no_warm_start():
    sc = Scenario.from_toml(EXAMPLES / "feasibility_paper.toml")
    r = design(sc, share=0.9, phase2=False)
    assert not r.success and r.warm is None


def test_warm_solutions_only_free_and_same_side():
    """A neighbour lends its IPOPT solutions only with N or b1 free and only when it turned to
    the side this encounter turns to; now one rule for planar and 3D pairs (the 3D pair had
    lost the side check)."""
    from types import SimpleNamespace

    from designer.gains.pair import warm_solutions
    from designer.gains.result import WarmStart

    free = SimpleNamespace(N_range=(1.5, 10.0), b1_range=(0.01, 5.0))
    fixed = SimpleNamespace(N_range=(4.0, 4.0), b1_range=(0.4, 0.4))
    warm = WarmStart(1e-4, ("a", "b"), side="left")
    assert warm_solutions(free, warm, lambda: "left") == ("a", "b")
    assert warm_solutions(free, warm, lambda: "right") == (None, None)
    assert warm_solutions(fixed, warm, lambda: "left") == (None, None)
    assert warm_solutions(free, None, lambda: "left") == (None, None)
