"""Unit: reading inputs (issue 10): a UTF-8 byte-order mark is accepted, and an angle in
radians outside one turn is refused with a hint about the degrees key."""

import math
from pathlib import Path

import pytest

from designer.inputs.checks import ScenarioError, angle_rad, read_toml

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "examples" / "paper_table1.toml"


def test_a_byte_order_mark_is_accepted(tmp_path):
    from designer import Scenario

    bom = tmp_path / "bom.toml"
    bom.write_bytes(b"\xef\xbb\xbf" + PAPER.read_bytes())
    assert read_toml(bom) == read_toml(PAPER)
    a, b = Scenario.from_toml(bom), Scenario.from_toml(PAPER)
    assert [u.heading_rad for u in a.uavs] == [u.heading_rad for u in b.uavs]
    assert a.name == b.name


def test_a_byte_order_mark_in_a_grid_is_accepted(tmp_path):
    from designer import Grid

    small = ROOT / "examples" / "grid_small.toml"
    bom = tmp_path / "grid.toml"
    bom.write_bytes(b"\xef\xbb\xbf" + small.read_bytes())
    assert Grid.from_toml(bom).digest() == Grid.from_toml(small).digest()


def test_a_bom_alone_is_not_a_way_around_utf8(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_bytes(b"\xef\xbb\xbfname = \"\xff\"\n")
    with pytest.raises(ScenarioError, match="not UTF-8"):
        read_toml(bad)


@pytest.mark.parametrize("v", [0.0, -math.pi / 4, 3.9269908169872414, 2 * math.pi,
                               -2 * math.pi, 6.3, -7.0, 360.0, -45.0, 1e6])
def test_any_finite_radians_pass(v):
    # docs/scenario.md: heading_rad takes any finite value (a direction is periodic)
    assert angle_rad({"heading_rad": v}, "heading_rad", "uav[1].") == v


def test_angle_rad_keeps_the_number_checks():
    with pytest.raises(ScenarioError, match="must be a number"):
        angle_rad({"heading_rad": "east"}, "heading_rad", "p.")
    with pytest.raises(ScenarioError, match="required key is missing"):
        angle_rad({}, "heading_rad", "p.", required=True)
    assert angle_rad({}, "heading_rad", "p.", default=1.0) == 1.0


def test_scenario_takes_any_finite_heading_rad():
    # docs/scenario.md: any finite value (issue 22: -45.0 was refused as "degrees?"); the
    # velocity is that of the same direction, -45 + 8 pi (computed here, 1e-9 m/s)
    from designer import Scenario

    data = read_toml(PAPER)
    data["uav"][0].pop("heading_deg", None)
    data["uav"][0]["heading_rad"] = -45.0
    u = Scenario.from_dict(data).uavs[0]
    a = -45.0 + 8 * math.pi
    assert u.velocity_mps == pytest.approx([u.speed_mps * math.cos(a),
                                            u.speed_mps * math.sin(a)], abs=1e-9)


@pytest.mark.parametrize("value", [[], {}, 3, True])
def test_a_3d_resolution_that_is_not_a_string_is_refused(value):
    """Found by the slow fuzzing campaign (tests/test_property_inputs.py): ``resolution = []``
    in a 3D scenario raised a TypeError (an unhashable key) instead of the one-line refusal
    every bad input gets (exit 2)."""
    from designer import Scenario

    data = read_toml(ROOT / "examples" / "space_climb_through.toml")
    data["design"]["resolution"] = value
    with pytest.raises(ScenarioError, match="resolution"):
        Scenario.from_dict(data)


def test_a_grid_axis_value_too_large_for_a_float_is_refused(tmp_path):
    """TOML allows integers beyond a float's range; a grid axis with one gave an OverflowError
    traceback instead of the one-line refusal (found in review)."""
    from designer.inputs.grid import Grid

    path = tmp_path / "g.toml"
    path.write_text('name = "x"\n[axes]\nrange_m = [1' + "0" * 400 + "]\n")
    with pytest.raises(ScenarioError, match="axes.range_m: must be a finite number"):
        Grid.from_toml(path)
