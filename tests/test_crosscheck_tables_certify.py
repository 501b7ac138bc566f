"""Certification at build: ``designer table --certify`` (issue 20 part 1, CONTRACT section 7).

grid_small has two cells (bearing offsets 0-1 and 1-2; the other axes have two values, one
cell each). Row 6 (25 km, 120 deg, offset 0, share 0.3) is infeasible (B would need 6.48 g),
so the first cell cannot be answered everywhere: uncertified, with that reason. The second
is probed at 13 points (centre, 8 face centres, 4 seeded points), each an answer flown; the
recorded worst errors are checked here against the contract's independent re-flyer
(tests/contract_flight.py) flying the same answers. (These are built with ``--max-rounds 0``:
no refinement; refinement is tests/test_crosscheck_tables_refine.py.)
"""

import json
from pathlib import Path

import pytest
from contract_flight import fly_result

from designer import GainTable, Grid
from designer.cli import main
from designer.inputs.grid import row_scenario
from designer.sweeps.tables.certify import cell_bounds, certify_cell, probe_points

ROOT = Path(__file__).resolve().parents[1]
SMALL = ROOT / "examples" / "grid_small.toml"


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    out = tmp_path_factory.mktemp("cert") / "table.csv"
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(["table", str(SMALL), "--out", str(out), "--workers", "1",
                     "--certify", "--max-rounds", "0"]) == 0
    return out, buf.getvalue().splitlines()


def test_metadata_and_last_line_say_what_is_certified(built):
    out, lines = built
    cert = json.loads(Path(f"{out}.meta.json").read_text())["certification"]
    assert cert["cells_total"] == 2 and cert["certified_cells"] == 1
    bad, good = cert["cells"]["0,0,0,0"], cert["cells"]["0,0,1,0"]
    assert not bad["certified"] and "did not design" in bad["reason"]
    assert good["certified"] and good["probes"] == 13 and good["reason"] is None
    assert good["cell"]["bearing_offset_deg"] == [1.0, 2.0]
    lo, hi = good["tangency_error_range"]
    assert -0.001 <= lo <= good["worst_tangency_error"] <= hi <= 0.005
    assert cert["worst_tangency_error"] == good["worst_tangency_error"]
    assert 0.0 < good["worst_overload_ratio"] <= 1.0
    assert lines[-1] == (f"certified 1 of 2 cells ({cert['probes']} probes flown); worst probe "
                         f"over the certified cells: tangency error "
                         f"{100 * good['worst_tangency_error']:+.3f}%, peak overload "
                         f"{good['worst_overload_ratio']:.3f} of the limit")


def test_recorded_probes_are_what_an_independent_flight_finds(built):
    out, _ = built
    table = GainTable.load(out)
    rec = table.meta["certification"]["cells"]["0,0,1,0"]
    grid = Grid.from_toml(SMALL)
    fixed = dict(grid.fixed)
    bounds = cell_bounds(table.axes, (0, 0, 1, 0))
    errs, ratios = [], []
    for q in probe_points(bounds, (0, 0, 1, 0), random_probes=4, seed=0):
        sc = row_scenario(grid, {k: q.get(k, fixed.get(k)) for k in grid.params})
        a = table.answer(sc)
        flown = fly_result(_as_result(sc, a))
        errs.append(flown["min_separation_m"] / 3000.0 - 1.0)
        ratios.append(max(flown["peak_overload_g"]) / 6.0)
    # the re-flyer's 5 ms RK4 against the designer's flight: 1e-5 of r_A + r_B, 1e-3 in g
    assert min(errs) == pytest.approx(rec["tangency_error_range"][0], abs=1e-5)
    assert max(errs) == pytest.approx(rec["tangency_error_range"][1], abs=1e-5)
    assert max(ratios) == pytest.approx(rec["worst_overload_ratio"], rel=1e-3)


def test_probes_are_seeded_and_inside_their_cell():
    bounds = {"range_m": (25000.0, 30000.0), "share": (0.3, 0.5), "speed": (700.0, 700.0)}
    a = probe_points(bounds, (0, 0, 0), random_probes=5, seed=3)
    assert a == probe_points(bounds, (0, 0, 0), random_probes=5, seed=3)
    assert a[-5:] != probe_points(bounds, (0, 0, 0), random_probes=5, seed=4)[-5:]
    assert len(a) == 1 + 4 + 5
    for q in a:
        assert all(lo <= q[k] <= hi for k, (lo, hi) in bounds.items())


def test_lookups_in_an_uncertified_cell_are_refused(built, tmp_path):
    out, _ = built
    table = GainTable.load(out)
    grid = Grid.from_toml(SMALL)
    # share 0.5: the cell's failed row (share 0.3) has no weight, the answer exists
    p = dict(dict(grid.points())[0], crossing_angle_deg=105.0, bearing_offset_deg=0.5,
             share=0.5)
    with pytest.raises(ValueError, match="is not certified: probe at"):
        table.answer(row_scenario(grid, p))
    q = dict(p, bearing_offset_deg=1.5)
    result, rec = table.lookup(row_scenario(grid, q), record=True)
    assert result.success and rec["certified"] is True
    good = table.meta["certification"]["cells"]["0,0,1,0"]
    assert rec["cell_worst_tangency_error"] == good["worst_tangency_error"]


def test_a_cell_whose_answers_fail_is_uncertified(built):
    # rows whose aim correction is 5 mrad too wide: every answer passes ~4 % wide (9 per rad
    # of correction at 27 km), so the certified cell fails its probes on the band
    out, _ = built
    small = GainTable.load(out)
    rows = [dict(r) for r in small.rows]
    for r in rows:
        if r["aim_correction_rad"]:
            r["aim_correction_rad"] = str(float(r["aim_correction_rad"]) + 0.005)
    meta = {k: v for k, v in small.meta.items() if k != "certification"}
    rec = certify_cell(GainTable(rows, meta), Grid.from_toml(SMALL), (0, 0, 1, 0),
                       random_probes=1)
    assert not rec["certified"] and "band" in rec["reason"]
    assert rec["tangency_error_range"][0] > 0.02


def _as_result(sc, answer):
    uavs = []
    for u, tag in zip(sc.uavs, "AB", strict=True):
        a = answer.uavs[tag]
        uavs.append({"name": tag, "initial_position_m": list(u.position_m),
                     "initial_velocity_mps": list(u.velocity_mps),
                     "gains": {k: float(v) for k, v in a["gains"].items()},
                     "theta0_rad": a["theta0_rad"], "aim_point_m": list(a["aim_point_m"]),
                     "frame_velocity_mps": list(a["frame_velocity_mps"]),
                     "relative_speed_mps": a["relative_speed_mps"], "t_reach_s": a["t_reach_s"]})
    return {"uavs": uavs}
