"""Unit: GainTable.gains_for answers the mirror image of a tabled encounter (issue 10).

The mirror image about the line of sight (crossing angle and bearing offset negated) was
refused ("crossing_angle_deg must be in [90, 120], got -90.0"). A reflection negates every
angle of the law (theta, psi, c, b0) and keeps N, b1, t_reach and R, so the table answers it
with the mirrored gains; they must be the gains `designer design` finds for the mirrored
encounter, to the 1e-4 rad that docs/results.md states for rotated encounters (where each
re-aiming stopped inside its window).
"""

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from designer import GainTable, Grid, design
from designer.cli import main
from designer.inputs.grid import row_scenario

ROOT = Path(__file__).resolve().parents[1]
SMALL = ROOT / "examples" / "grid_small.toml"


@pytest.fixture(scope="module")
def table(tmp_path_factory):
    out = tmp_path_factory.mktemp("mirror") / "t.csv"
    assert main(["table", str(SMALL), "--out", str(out), "--workers", "1", "--quiet"]) == 0
    return GainTable.load(out)


def mirrored(scenario, *, rotate=0.0, shift=(0.0, 0.0)):
    """The scenario reflected about the x axis, then rotated by ``rotate`` and shifted."""
    c, s = math.cos(rotate), math.sin(rotate)
    R = np.array([[c, -s], [s, c]])
    uavs = []
    for u in scenario.uavs:
        p = R @ np.array([u.position_m[0], -u.position_m[1]]) + np.asarray(shift)
        uavs.append(replace(u, position_m=p, heading_rad=-u.heading_rad + rotate))
    return replace(scenario, uavs=tuple(uavs))


@pytest.mark.parametrize("index", [5, 11, 17])
def test_mirror_image_is_answered_with_mirrored_gains(table, index):
    grid = Grid.from_toml(SMALL)
    p = dict(grid.points())[index]
    assert p["bearing_offset_deg"] > 0  # not the tie at 0 (auto then goes left both ways)
    scenario = mirrored(row_scenario(grid, p), rotate=2.0, shift=(1000.0, -500.0))
    answer = table.gains_for(scenario)
    direct = design(scenario, phase2=False)
    assert direct.success
    for tag, u in zip("AB", direct.uavs, strict=True):
        got = answer[tag]
        assert got["mirrored"] is True
        assert got["gains"]["N"] == pytest.approx(u.gains.N, abs=1e-12)
        assert got["gains"]["b1"] == pytest.approx(u.gains.b1, abs=1e-12)
        # angles on the same branch as the direct design's
        k = round((u.theta0_rad - got["theta0_rad"]) / (2 * math.pi))
        assert got["theta0_rad"] + 2 * math.pi * k == pytest.approx(u.theta0_rad, abs=1e-4)
        c = got["gains"]["c"] - (u.gains.N) * 2 * math.pi * k
        # c carries N times the difference of theta0 (N = 4 here)
        assert math.remainder(c - u.gains.c, 2 * math.pi) == pytest.approx(0.0, abs=5e-4)
        assert got["gains"]["b0"] == pytest.approx(u.gains.b0, abs=1e-4)
        assert got["t_reach_s"] == pytest.approx(u.t_reach_s, rel=1e-3)


def test_a_tabled_encounter_is_not_mirrored(table):
    grid = Grid.from_toml(SMALL)
    p = dict(grid.points())[5]
    assert all(not v["mirrored"] for v in table.gains_for(row_scenario(grid, p)).values())


def test_outside_both_ways_is_refused_naming_the_mirror(table):
    grid = Grid.from_toml(SMALL)
    p = dict(dict(grid.points())[5], crossing_angle_deg=60.0)
    both = r"crossing_angle_deg` must be in .*; its mirror image about the line of sight .*"
    with pytest.raises(ValueError, match=both + "crossing_angle_deg` must be in"):
        table.gains_for(row_scenario(grid, p))
