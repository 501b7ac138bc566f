"""Gain tables over 3D encounters (issue 12 part 6): 3D grids, rows, GainTable.gains_for."""

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

from designer import Scenario, ScenarioError
from designer.cli import main
from designer.flight.space import SpaceUav, fly
from designer.gains.pair import REFINE_WINDOW
from designer.gains.space import design_space
from designer.inputs.grid import PARAMS, SPACE_ORDER, Grid, row_scenario, scenario_dict
from designer.sweeps.tables import COLUMNS, GainTable, build_table, write_table
from designer.sweeps.tables.rows import OUTPUT, columns_of
from models.angles import shift_branch
from models.space import judge_conflict, plane_basis

ROOT = Path(__file__).resolve().parents[1]
SPACE = ROOT / "examples" / "grid_space_small.toml"
#: The contract band of the flown tangency error (docs/results.md).
BAND = (-0.001, 0.005)

FIXED = {"range_m": 30000.0, "crossing_angle_deg": 90.0, "bearing_offset_deg": 0.5,
         "speed_A_mps": 250.0, "speed_B_mps": 250.0, "radius_A_m": 500.0, "radius_B_m": 500.0,
         "max_overload_A_g": 3.0, "max_overload_B_g": 3.0, "share": 0.5}


def grid_dict(axes, *, design=None, side=None, **fixed):
    f = {**FIXED, **fixed}
    for k in axes:
        f.pop(k, None)
    if side is not None:
        f["side"] = side
    return {"name": "s", "axes": axes, "fixed": f,
            "design": {"N": 4.0, "b1": 0.4, "resolution": "minimal", **(design or {})}}


def rz(angle):
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def moved(grid, p, angle, shift):
    """The canonical encounter of grid point p, rotated about z by angle and translated."""
    sd = scenario_dict(grid, p)
    for u in sd["uav"]:
        u["position_m"] = list(rz(angle) @ np.array(u["position_m"]) + shift)
        u["heading_rad"] = u["heading_rad"] + angle
    return Scenario.from_dict(sd)


def fly_table(table, sc):
    """Fly ``sc`` in 3D with the gains the table gives it."""
    gs = table.gains_for(sc)
    flown = [SpaceUav(position_m=u.position_m, initial_velocity_mps=u.velocity_mps,
                      max_overload_g=u.max_overload_g,
                      gains=tuple(gs[tag]["gains"][k] for k in ("N", "b0", "b1", "c")),
                      aim_point_m=gs[tag]["aim_point_m"],
                      frame_velocity_mps=gs[tag]["frame_velocity_mps"],
                      relative_speed_mps=gs[tag]["relative_speed_mps"],
                      theta0_rad=gs[tag]["theta0_rad"], t_reach_s=gs[tag]["t_reach_s"],
                      plane_basis=gs[tag]["plane_basis"])
             for tag, u in zip("AB", sc.uavs, strict=True)]
    return fly(flown, sum(u.radius_m for u in sc.uavs)), gs


@pytest.fixture(scope="module")
def space_csv(tmp_path_factory):
    out = tmp_path_factory.mktemp("s") / "space.csv"
    assert main(["table", str(SPACE), "--out", str(out), "--workers", "1", "--quiet"]) == 0
    return out


@pytest.fixture(scope="module")
def space_table(space_csv):
    return GainTable.load(space_csv)


# ---------------------------------------------------------------- grid
def test_space_grid_order_and_defaults():
    g = Grid.from_toml(SPACE)
    assert g.dimension == 3 and g.params == SPACE_ORDER and g.n_rows == 8
    assert SPACE_ORDER[-4:] == ("altitude_difference_m", "flight_path_deg_A",
                                "flight_path_deg_B", "share")
    pts = [p for _, p in g.points()]
    assert list(pts[0]) == list(SPACE_ORDER)
    # share fastest, then the climb of A, then the altitude difference
    assert [p["share"] for p in pts[:4]] == [0.4, 0.6, 0.4, 0.6]
    assert [p["flight_path_deg_A"] for p in pts[:4]] == [0.0, 0.0, 0.5, 0.5]
    assert [p["altitude_difference_m"] for p in pts] == [0.0] * 4 + [300.0] * 4
    # one 3D parameter makes the grid 3D; the absent ones are fixed at 0
    g1 = Grid.from_dict(grid_dict({}, flight_path_deg_B=0.2))
    assert g1.dimension == 3
    assert dict(g1.fixed)["altitude_difference_m"] == 0.0
    assert dict(g1.fixed)["flight_path_deg_A"] == 0.0
    # without them: the 2D grid
    g2 = Grid.from_dict({**grid_dict({}), "design": {"N": 4.0, "b1": 0.4}})
    assert g2.dimension == 2 and g2.params == PARAMS and columns_of(g2) == COLUMNS


@pytest.mark.parametrize("dz, gam_a, gam_b, offset, crossing", [
    (0.0, 0.0, 0.0, 0.5, 90.0), (300.0, 2.0, -1.0, -1.5, 120.0), (-500.0, -3.0, 4.0, 0.0, 180.0)])
def test_canonical_3d_encounter_has_the_named_geometry(dz, gam_a, gam_b, offset, crossing):
    g = Grid.from_dict(grid_dict({}, altitude_difference_m=dz, flight_path_deg_A=gam_a,
                                 flight_path_deg_B=gam_b, bearing_offset_deg=offset,
                                 crossing_angle_deg=crossing, speed_B_mps=230.0))
    (_, p), = g.points()
    ua, ub = row_scenario(g, p).uavs
    assert list(ua.position_m) == [0.0, 0.0, 0.0]
    assert list(ub.position_m) == [30000.0, 0.0, dz]
    assert math.degrees(ua.flight_path_rad) == pytest.approx(gam_a, abs=1e-12)
    assert math.degrees(ub.flight_path_rad) == pytest.approx(gam_b, abs=1e-12)
    assert math.degrees(ub.heading_rad - ua.heading_rad) == pytest.approx(crossing, abs=1e-9)
    v = ua.velocity_mps - ub.velocity_mps  # its horizontal part at the bearing offset from +x
    assert math.degrees(math.atan2(v[1], v[0])) == pytest.approx(offset, abs=1e-9)


@pytest.mark.parametrize("change, match", [
    ({"flight_path_deg_A": 90.0}, r"grid row 0 \(.*\): uav\[1\]\.flight_path_deg: must be"),
    ({"flight_path_deg_B": -95.0}, r"uav\[2\]\.flight_path_deg: must be"),
    ({"side": "up", "altitude_difference_m": 0.0},
     r"grid row 0 .*allocation.side: with resolution 'minimal' the side is one of 'auto'"),
])
def test_space_grid_errors_name_the_key(change, match):
    change = dict(change)
    side = change.pop("side", None)
    with pytest.raises(ScenarioError, match=match):
        Grid.from_dict(grid_dict({}, side=side, **change))


def test_up_is_refused_in_a_2d_grid():
    d = grid_dict({}, side="up")
    d["design"] = {"N": 4.0}
    with pytest.raises(ScenarioError, match=r"fixed.side: must be one of 'auto', 'left', 'right'"):
        Grid.from_dict(d)


# ---------------------------------------------------------------- rows
def test_cli_writes_the_3d_columns(space_csv):
    with open(space_csv, newline="") as fh:
        header = next(csv.reader(fh))
    assert header == ["index", *SPACE_ORDER, *OUTPUT]
    meta = json.loads(Path(f"{space_csv}.meta.json").read_text())
    units = {c["name"]: c["unit"] for c in meta["columns"]}
    assert units["altitude_difference_m"] == "m" and units["flight_path_deg_A"] == "deg"
    assert "altitude_difference_m" in meta["frame"] and "3D" in meta["angle_convention"]
    assert meta["grid"]["design"]["resolution"] == "minimal"


def _same(row, r, rel=0.0):
    """A table row against a direct 3D design (in-plane angles as designed, lambda0 = 0)."""
    assert row["status"] == r.status and r.success
    for tag, u, ref in (("A", r.uavs[0], 0.0), ("B", r.uavs[1], math.pi)):
        g = u.gains
        theta0, psi0, c = shift_branch(u.theta0_rad, u.psi0_rad, g.c, g.N, ref)
        assert float(row[f"N_{tag}"]) == g.N
        for col, want in ((f"b0_{tag}", g.b0), (f"c_{tag}", c), (f"theta0_{tag}_rad", theta0),
                          (f"psi0_{tag}_rad", psi0), (f"t_reach_{tag}_s", u.t_reach_s),
                          (f"peak_{tag}_g", u.peak_overload_g)):
            assert float(row[col]) == pytest.approx(want, rel=rel, abs=1e-12), col
    assert REFINE_WINDOW[0] <= float(row["tangency_error"]) <= REFINE_WINDOW[1]


def test_rows_are_the_direct_3d_designs(space_csv):
    with open(space_csv, newline="") as fh:
        rows = list(csv.DictReader(fh))
    g = Grid.from_toml(SPACE)
    pts = dict(g.points())
    assert len(rows) == 8 and all(r["status"] == "designed" for r in rows)
    # the first row of the chunk starts cold: bit for bit the direct design
    first = design_space(row_scenario(g, pts[0]), phase2=False)
    _same(rows[0], first)
    # row 1 starts from row 0, its nearest solved neighbour: the same warm start, directly
    _same(rows[1], design_space(row_scenario(g, pts[1]), phase2=False, warm=first.warm))
    # others: the same design problem re-aimed from another start (N and b1 fixed: b0 and
    # the peak move with the aim correction only, well under 1 %)
    for i in (5, 7):
        _same(rows[i], design_space(row_scenario(g, pts[i]), phase2=False), rel=0.01)


# ---------------------------------------------------------------- GainTable in 3D
@pytest.mark.parametrize("i", [0, 3, 6])
@pytest.mark.parametrize("angle", [0.0, 0.9, -2.4, 3.1])
def test_grid_point_gains_fly_like_the_design(space_table, i, angle):
    g = Grid.from_toml(SPACE)
    sc = moved(g, dict(g.points())[i], angle, np.array([1234.0, -567.0, 4321.0]))
    val, gs = fly_table(space_table, sc)
    row = space_table.rows[i]
    # the design's own pass, rebuilt in the rotated frame: to 1e-5 (the 2D test's tolerance)
    assert val.tangency_error == pytest.approx(float(row["tangency_error"]), abs=1e-5)
    assert BAND[0] <= val.tangency_error <= BAND[1] and val.passed
    e1, e2 = gs["A"]["plane_basis"]
    assert abs(e1 @ e2) < 1e-12 and abs(np.linalg.norm(e1) - 1.0) < 1e-12


def test_interpolated_gains_fly_near_the_band(space_table):
    # mid-cell in all three axes, rotated and translated, against a direct design
    g = Grid.from_toml(SPACE)
    p = {**dict(g.points())[0], "altitude_difference_m": 150.0, "flight_path_deg_A": 0.25,
         "share": 0.5}
    sc = moved(g, p, 1.1, np.array([5e4, 3e3, 100.0]))
    val, _ = fly_table(space_table, sc)
    direct = design_space(sc, phase2=False)
    assert direct.success
    # measured: +0.1489 % from the table against +0.1500 % designed (a 300 m x 0.5 deg x 0.2
    # share cell; other mid-cell points and rotations -0.3e-5 ... -1.1e-5 from the direct
    # design); inside the band, within 1e-4 of the direct design (about 10 x the measured)
    assert BAND[0] <= val.tangency_error <= BAND[1]
    assert abs(val.tangency_error - direct.validation.tangency_error) < 1e-4
    assert max(val.peak_overload_g) <= 3.0


def test_mirror_image_is_answered(space_table):
    g = Grid.from_toml(SPACE)
    p = {**dict(g.points())[6], "crossing_angle_deg": -90.0, "bearing_offset_deg": -0.5}
    sd = scenario_dict(g, p)  # the reflection about the vertical plane of the line of sight
    sc = Scenario.from_dict(sd)
    val, gs = fly_table(space_table, sc)
    assert gs["A"]["mirrored"] and val.passed
    assert val.tangency_error == pytest.approx(float(space_table.rows[6]["tangency_error"]),
                                               abs=1e-5)


@pytest.fixture(scope="module")
def vertical_table(tmp_path_factory):
    # a head-on at 30 km, B 200 or 400 m above, resolved vertically: every manoeuvre plane is
    # vertical, where plane_basis orients the normal towards +y, so a rotation about z flips
    # the normal of the rotated canonical basis against the scenario's own
    g = Grid.from_dict(grid_dict({"altitude_difference_m": [200.0, 400.0]},
                                 design={"resolution": "vertical"}, crossing_angle_deg=180.0,
                                 bearing_offset_deg=0.0, speed_A_mps=200.0, speed_B_mps=200.0,
                                 radius_A_m=300.0, radius_B_m=300.0, max_overload_A_g=2.0,
                                 max_overload_B_g=2.0, share=0.4))
    out = tmp_path_factory.mktemp("v") / "v.csv"
    write_table(str(out), g, build_table(g, workers=1), "csv")
    return g, GainTable.load(out)


@pytest.mark.parametrize("angle", [0.4, 2.0, -1.9, 3.0])
def test_vertical_planes_whose_normal_flips(vertical_table, angle):
    g, table = vertical_table
    assert all(r["status"] == "designed" for r in table.rows)
    (_, p0), _ = g.points()
    sc = moved(g, p0, angle, np.array([-800.0, 2500.0, 6000.0]))
    val, gs = fly_table(table, sc)
    assert val.tangency_error == pytest.approx(float(table.rows[0]["tangency_error"]), abs=1e-5)
    assert val.passed
    # the case the sign rule is for: with |angle| > 90 deg the canonical normal, rotated,
    # points against the scenario's own (c and b0 change sign in that basis)
    ua, ub = row_scenario(g, p0).uavs
    conf = judge_conflict(ua.position_m, ua.velocity_mps, ub.position_m, ub.velocity_mps,
                          300.0, 300.0)
    assert conf.in_conflict
    n_scen = np.cross(*gs["A"]["plane_basis"])
    e1, e2 = plane_basis(np.array([1.0, 0.0, 0.0]), np.array([1.0, 0.0, 0.1]))
    flipped = (rz(angle) @ np.cross(e1, e2)) @ n_scen < 0
    assert flipped == (abs(angle) > math.pi / 2)
    assert abs(n_scen[2]) < 1e-12  # a vertical plane


def test_what_cannot_be_answered(space_table):
    g = Grid.from_toml(SPACE)
    p = dict(g.points())[0]
    with pytest.raises(ValueError, match=r"altitude_difference_m` must be in \[0, 300\]"):
        space_table.gains_for(moved(g, {**p, "altitude_difference_m": 500.0}, 0.3, np.zeros(3)))
    planar = Scenario.from_toml(ROOT / "examples" / "paper_table1.toml")
    with pytest.raises(ValueError, match="this table is 3D, the scenario .* is 2D"):
        space_table.gains_for(planar)
    with pytest.raises(ValueError, match="not a parameter of this 3D table"):
        space_table.interpolate(altitude=1.0)


def test_rows_without_a_conflict_have_no_gains_to_give(tmp_path):
    # B 3 km above a level A: the straight-line miss clears r_A + r_B, the row is no_conflict
    g = Grid.from_dict(grid_dict({}, altitude_difference_m=3000.0))
    rows = build_table(g, workers=1)
    assert rows[0]["status"] == "no_conflict" and rows[0]["N_A"] is None
    write_table(str(tmp_path / "n.csv"), g, rows, "csv")
    (_, p), = g.points()
    with pytest.raises(ValueError, match="no gains"):
        GainTable.load(tmp_path / "n.csv").gains_for(row_scenario(g, p))
