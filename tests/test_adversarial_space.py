"""3D resolutions from the adversarial campaign of issue 22, part 4: each reproduced, fixed,
kept. Expectations are computed here from the scenario's numbers (numpy), tolerances stated.
"""

import math
from pathlib import Path

import numpy as np
import pytest

from designer.gains.fleet import design_fleet
from designer.inputs.scenario import Scenario
from models.space import ResolutionError, judge_conflict, resolve

ROOT = Path(__file__).resolve().parents[1]


def steep():
    """A climbs at 88 deg toward B, seen 86 deg up at 10 km, r_A + r_B = 1 km: the cone's
    upper edge (86 + 5.74 deg) is beyond the vertical."""
    pb = 10000 * np.array([math.cos(math.radians(86)), 0.0, math.sin(math.radians(86))])
    va = 200 * np.array([math.cos(math.radians(88)), 0.0, math.sin(math.radians(88))])
    return judge_conflict(np.zeros(3), va, pb, np.zeros(3), 500.0, 500.0)


def test_vertical_up_beyond_90_deg_is_refused_not_turned_down():
    c = steep()
    assert c.in_conflict
    with pytest.raises(ResolutionError, match="cannot clear the cone on side 'up'"):
        resolve(c, "vertical", "up")  # before: silently the "down" answer
    dv, side = resolve(c, "vertical", "down")
    assert side == "down"
    u = np.asarray(c.relative_velocity_mps) + dv
    los = np.asarray(c.line_of_sight)
    # on the cone: the angle to the line of sight is asin(1000/10000) (1e-9 rad)
    assert math.acos(u @ los / np.linalg.norm(u)) == pytest.approx(math.asin(0.1), abs=1e-9)
    assert abs(u[1]) < 1e-9 * np.linalg.norm(u)  # in the vertical plane of v_AB (x-z)


def fleet_space_four(resolution):
    text = (ROOT / "examples" / "fleet_space_four.toml").read_text()
    text = text.replace("b1 = 0.4", f'b1 = 0.4\nresolution = "{resolution}"')
    import tomllib

    return Scenario.from_dict(tomllib.loads(text))


@pytest.mark.parametrize("resolution", ["horizontal", "vertical"])
def test_a_3d_fleet_applies_its_resolution(resolution):
    # before: "horizontal" (and "vertical") were ignored by fleets: climbs changed anyway
    res = design_fleet(fleet_space_four(resolution))
    assert res.success, res.message
    assert res.allocation["resolution"] == resolution
    turned = [u for u in res.uavs if u.gains is not None]
    assert turned
    for u in turned:
        v0, v1 = np.asarray(u.initial_velocity_mps), np.asarray(u.new_velocity_mps)
        # each keeps its speed (1e-9 relative, IPOPT's tol on the scaled equality)
        assert np.linalg.norm(v1) == pytest.approx(np.linalg.norm(v0), rel=1e-9)
        if resolution == "horizontal":  # its vertical speed (1e-9 of the speed)
            assert abs(v1[2] - v0[2]) < 1e-9 * np.linalg.norm(v0)
        else:  # its vertical plane: no horizontal component across it
            n_h = np.array([-v0[1], v0[0], 0.0]) / np.hypot(v0[0], v0[1])
            assert abs(v1 @ n_h) < 1e-9 * np.linalg.norm(v0)
