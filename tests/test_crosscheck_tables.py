"""designer table: grid files, rows, exports, resume, GainTable, Dask (issue 3, sections 3-4)."""

import contextlib
import csv
import errno
import json
import math
import os
import socket
import warnings
from pathlib import Path

import numpy as np
import pytest

from designer import Scenario, ScenarioError, design
from designer.cli import main
from designer.flight import FlownUav, fly
from designer.gains.pair import REFINE_WINDOW
from designer.inputs.grid import Grid, row_scenario
from designer.sweeps.tables import CHUNK, COLUMNS, GainTable, build_table, journal_path
from models.cone import judge_conflict

ROOT = Path(__file__).resolve().parents[1]
SMALL = ROOT / "examples" / "grid_small.toml"

FIXED = {"speed_A_mps": 700.0, "speed_B_mps": 700.0, "radius_A_m": 1500.0, "radius_B_m": 1500.0,
         "max_overload_A_g": 6.0, "max_overload_B_g": 6.0}


def grid_dict(axes, **fixed):
    f = {**FIXED, "crossing_angle_deg": 90.0, "bearing_offset_deg": 0.0, "share": 0.5,
         "range_m": 30000.0, **fixed}
    for k in axes:
        f.pop(k, None)
    return {"name": "t", "axes": axes, "fixed": f, "design": {"N": 4.0, "b1": 0.4}}


def read_csv(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


@pytest.fixture(scope="module")
def small_table(tmp_path_factory):
    out = tmp_path_factory.mktemp("t") / "table.csv"
    assert main(["table", str(SMALL), "--out", str(out), "--workers", "1", "--quiet"]) == 0
    return out


# ---------------------------------------------------------------- grid
def test_small_grid_shape_and_order():
    g = Grid.from_toml(SMALL)
    assert g.n_rows == 24 <= 50
    pts = list(g.points())
    assert [i for i, _ in pts] == list(range(24))
    # the last axis (share) varies fastest, the first (range) slowest
    assert [p["share"] for _, p in pts[:4]] == [0.3, 0.5, 0.3, 0.5]
    assert [p["range_m"] for _, p in pts[:12]] == [25000.0] * 12
    assert pts[12][1]["range_m"] == 30000.0
    assert [p["bearing_offset_deg"] for _, p in pts[:6]] == [0.0, 0.0, 1.0, 1.0, 2.0, 2.0]


@pytest.mark.parametrize("offset, crossing, vb", [(0.0, 90.0, 700.0), (1.5, 120.0, 600.0),
                                                  (-2.0, 60.0, 800.0)])
def test_canonical_encounter_has_the_named_geometry(offset, crossing, vb):
    g = Grid.from_dict(grid_dict({}, bearing_offset_deg=offset, crossing_angle_deg=crossing,
                                 speed_B_mps=vb))
    (_, p), = g.points()
    sc = row_scenario(g, p)
    ua, ub = sc.uavs
    assert math.degrees(ub.heading_rad - ua.heading_rad) == pytest.approx(crossing, abs=1e-9)
    v = ua.velocity_mps - ub.velocity_mps
    assert math.degrees(math.atan2(v[1], v[0])) == pytest.approx(offset, abs=1e-9)
    c = judge_conflict(ua.position_m, ua.velocity_mps, ub.position_m, ub.velocity_mps, 1500, 1500)
    assert c.unavoided_miss_m == pytest.approx(30000.0 * math.sin(math.radians(abs(offset))),
                                               abs=1e-6)


@pytest.mark.parametrize("change, match", [
    ({"axes": {"speed": [1.0]}}, r"axes.speed: unknown parameter"),
    ({"fixed": {"range_m": 1.0}, "axes": {"range_m": [1.0, 2.0]}}, "both"),
    ({"axes": {"share": [0.5, 0.3]}}, "strictly increasing"),
    ({"axes": {"share": {"start": 0, "stop": 1}}}, "start = ..., stop = ..., num"),
    ({"axes": {"share": [0.5, 1.5]}}, r"grid row 1 .*allocation.share: must be in \[0, 1\]"),
    ({"fixed": {"speed_A_mps": -1.0}}, r"uav\[1\].speed_mps: must be .*got -1.0"),
    ({"design": {"N": 0.5}}, r"N: must be > 1"),
])
def test_grid_errors_name_the_key(change, match):
    d = grid_dict({})
    for name in change.get("axes", {}):
        d["fixed"].pop(name, None)
    for k, v in change.items():
        d[k] = {**d[k], **v} if k != "design" else v
    with pytest.raises(ScenarioError, match=match):
        Grid.from_dict(d)


def test_missing_parameter_is_exit_2(tmp_path, capsys):
    text = SMALL.read_text().replace("speed_B_mps = 700.0\n", "")
    bad = tmp_path / "g.toml"
    bad.write_text(text)
    out = tmp_path / "t.csv"
    assert main(["table", str(bad), "--out", str(out)]) == 2
    assert not out.exists()
    assert "speed_B_mps: required" in capsys.readouterr().err


# ---------------------------------------------------------------- rows
def test_rows_are_the_direct_designs(small_table):
    rows = read_csv(small_table)
    assert len(rows) == 24 and list(rows[0]) == list(COLUMNS)
    g = Grid.from_toml(SMALL)
    pts = dict(g.points())

    def same(row, r, rel=0.0):
        ra = r.to_dict()["uavs"][0]
        assert row["status"] == r.status
        if r.success:
            assert float(row["N_A"]) == ra["gains"]["N"]
            assert float(row["b0_A"]) == pytest.approx(ra["gains"]["b0"], rel=rel, abs=1e-12)
            assert float(row["peak_A_g"]) == pytest.approx(ra["peak_overload_g"], rel=rel,
                                                           abs=1e-12)
            assert REFINE_WINDOW[0] <= float(row["tangency_error"]) <= REFINE_WINDOW[1]

    # the first row of each chunk starts cold: bit for bit the direct design
    for i in (0, CHUNK):
        same(rows[i], design(row_scenario(g, pts[i])))
    # row 1 starts from row 0, its nearest solved neighbour: the same warm start, directly
    first = design(row_scenario(g, pts[0]))
    assert first.success and first.warm is not None
    same(rows[1], design(row_scenario(g, pts[1]), warm=first.warm))
    # other warm-started rows: the same design problem, re-aimed from another start (N and
    # b1 fixed: b0 and the peak move with the aim correction only, well under 1 %)
    for i in (7, 23):
        same(rows[i], design(row_scenario(g, pts[i])), rel=0.01)
    meta = json.loads(Path(f"{small_table}.meta.json").read_text())
    assert meta["schema"] == "designer.table/1"
    assert meta["design_schema"].startswith("designer.design/")
    assert meta["rows"] == 24 and "line of sight" in meta["angle_convention"]
    assert {c["name"]: c["unit"] for c in meta["columns"]}["t_reach_A_s"] == "s"
    assert not os.path.exists(journal_path(str(small_table)))


def test_infeasible_rows_are_kept_with_their_reason(tmp_path):
    g = Grid.from_dict(grid_dict({"max_overload_A_g": [1.0, 6.0]}))
    rows = build_table(g, workers=1)
    assert [r["index"] for r in rows] == [0, 1]
    assert rows[0]["success"] is False and rows[0]["status"] == "infeasible"
    assert "UAV A needs" in rows[0]["message"] and rows[0]["N_A"] is None
    assert rows[1]["success"] is True


def test_local_workers_give_the_same_bytes(tmp_path, small_table):
    # (2 chunks: the command's process may design both before its worker is up; rows
    # designed by a worker are matched in test_unit_table_pool.py and test_cli_table_500.py)
    out = tmp_path / "t2.csv"
    assert main(["table", str(SMALL), "--out", str(out), "--workers", "2", "--quiet"]) == 0
    assert out.read_bytes() == small_table.read_bytes()
    assert Path(f"{out}.meta.json").read_bytes() == Path(f"{small_table}.meta.json").read_bytes()


def test_json_format(tmp_path, small_table):
    out = tmp_path / "t.json"
    g = Grid.from_dict(grid_dict({"share": [0.3, 0.5]}))
    from designer.sweeps.tables import write_table

    rows = build_table(g, workers=1)
    write_table(str(out), g, rows, "json")
    data = json.loads(out.read_text())
    assert [r["share"] for r in data["table"]] == [0.3, 0.5]
    t = GainTable.load(out)
    assert t.interpolate(share=0.3)["N_A"] == 4.0


def test_parquet_needs_pyarrow(tmp_path, capsys):
    try:
        import pyarrow  # noqa: F401
    except ImportError:
        assert main(["table", str(SMALL), "--out", str(tmp_path / "t.parquet")]) == 2
        assert "pyarrow" in capsys.readouterr().err
    else:
        out = tmp_path / "t.parquet"
        assert main(["table", str(SMALL), "--out", str(out), "--quiet", "--workers", "1"]) == 0
        assert len(GainTable.load(out).rows) == 24


# ---------------------------------------------------------------- resume
class _Killed(BaseException):
    """The process dying: nothing in the designer catches it (as nothing survives SIGKILL)."""


def test_resume_after_kill_half_way(tmp_path, small_table):
    """A build that dies in its second chunk (after 20 designs: the first chunk of 16 rows is
    journalled, the 4 rows of the second are lost) leaves no table and a journal of 16 rows;
    the resumed run designs only the 8 rows missing and equals an uninterrupted build byte
    for byte. (The real SIGKILL of a whole process is tests/test_cli_table_500.py's: the
    24-row table builds in well under a second now, too fast to kill half-way reliably.)"""
    from designer.sweeps.tables import chunks

    out = tmp_path / "t.csv"
    journal = Path(journal_path(str(out)))
    real = chunks.design
    calls = []

    def dying(*a, **k):
        calls.append(1)
        if len(calls) > 20:
            raise _Killed
        return real(*a, **k)

    chunks.design = dying
    try:
        with pytest.raises(_Killed):
            main(["table", str(SMALL), "--out", str(out), "--workers", "1", "--quiet"])
    finally:
        chunks.design = real
    assert not out.exists()  # no half table
    kept = journal.read_text().count("\n") - 1
    assert kept == 16  # one whole chunk; the torn second chunk is not in the journal
    calls.clear()

    def counting(*a, **k):
        calls.append(1)
        return real(*a, **k)

    chunks.design = counting
    try:
        assert main(["table", str(SMALL), "--out", str(out), "--workers", "1", "--resume",
                     "--quiet"]) == 0
    finally:
        chunks.design = real
    assert len(calls) == 24 - kept
    assert out.read_bytes() == small_table.read_bytes()
    assert not journal.exists()
    # resuming a finished table does nothing
    assert main(["table", str(SMALL), "--out", str(out), "--resume"]) == 0


def test_resume_refuses_another_grids_journal(tmp_path, capsys):
    out = tmp_path / "t.csv"
    Path(journal_path(str(out))).write_text(json.dumps({"grid_digest": "0" * 16}) + "\n")
    assert main(["table", str(SMALL), "--out", str(out), "--resume"]) == 2
    assert "belongs to another grid" in capsys.readouterr().err


# ---------------------------------------------------------------- GainTable
def _rotated(p, angle, shift, side="left"):
    """The canonical encounter of grid point p, rotated by angle and translated."""
    g = Grid.from_dict(grid_dict({}, side=side, **p))
    (_, q), = g.points()
    d = json.loads(json.dumps(g.definition()))  # plain copy
    from designer.inputs.grid import scenario_dict

    sd = scenario_dict(g, q)
    R = np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
    for u in sd["uav"]:
        u["position_m"] = list(R @ np.array(u["position_m"]) + shift)
        u["heading_rad"] += angle
    del d
    return Scenario.from_dict(sd)


def _fly_table(t, sc):
    gs = t.gains_for(sc)
    flown = [FlownUav(position_m=u.position_m, aim_point_m=gs[tag]["aim_point_m"],
                      frame_velocity_mps=gs[tag]["frame_velocity_mps"],
                      relative_speed_mps=gs[tag]["relative_speed_mps"],
                      theta0_rad=gs[tag]["theta0_rad"],
                      gains=tuple(gs[tag]["gains"][k] for k in ("N", "b0", "b1", "c")),
                      t_reach_s=gs[tag]["t_reach_s"], max_overload_g=u.max_overload_g,
                      initial_velocity_mps=u.velocity_mps)
             for tag, u in zip("AB", sc.uavs, strict=True)]
    return fly(flown, sum(u.radius_m for u in sc.uavs)), gs


@pytest.fixture(scope="module")
def interp_table(tmp_path_factory):
    # side fixed: with "auto" the tangent flips at offset 0 and a cell across it means nothing
    g = Grid.from_dict(grid_dict({"range_m": [25000.0, 30000.0],
                                  "bearing_offset_deg": [-1.0, 0.0, 1.0]}, side="left"))
    out = tmp_path_factory.mktemp("i") / "t.csv"
    from designer.sweeps.tables import write_table

    write_table(str(out), g, build_table(g, workers=1), "csv")
    return GainTable.load(out)


def test_grid_point_gains_fly_like_the_design(interp_table):
    # at a grid point the table must give back the design (rotation by 0.7 rad: invariance)
    sc = _rotated({"range_m": 30000.0, "bearing_offset_deg": 1.0}, 0.7, [1234.0, -567.0])
    val, gs = _fly_table(interp_table, sc)
    row, = (r for r in interp_table.rows
            if float(r["range_m"]) == 30000.0 and float(r["bearing_offset_deg"]) == 1.0)
    assert val.tangency_error == pytest.approx(float(row["tangency_error"]), abs=1e-5)
    assert gs["A"]["gains"]["N"] == 4.0


def test_interpolated_gains_fly_close_to_tangency(interp_table):
    # mid-cell, rotated and translated: flown from the table vs a direct design
    p = {"range_m": 27500.0, "bearing_offset_deg": -0.5}
    sc = _rotated(p, -2.1, [5e4, 3e3])
    val, _ = _fly_table(interp_table, sc)
    direct = design(sc)
    assert direct.success
    # measured: +0.99 % from the table against +0.15 % designed (a 5 km x 0.5 deg cell);
    # the pass stays outside r_A + r_B, within 1 % of the direct design
    assert abs(val.tangency_error - direct.to_dict()["validation"]["tangency_error"]) < 0.01
    assert val.min_separation_m > 0.99 * 3000.0
    assert max(val.peak_overload_g) <= 6.0


def test_interpolation_across_the_two_tangents_stays_on_one_side(tmp_path):
    # side auto across offset 0 (issue 20 part 3): each corner holds both tangents, a point
    # is interpolated within the one the design turns to there
    g = Grid.from_dict(grid_dict({"bearing_offset_deg": [-1.0, 1.0]}))  # side auto
    assert g.other_side_rows() == {0, 1}
    out = tmp_path / "t.csv"
    from designer.sweeps.tables import write_table

    write_table(str(out), g, build_table(g, workers=1), "csv")
    t = GainTable.load(out)
    rows = sorted(t.rows, key=lambda r: float(r["bearing_offset_deg"]))
    assert [r["side"] for r in rows] == ["right", "left"]
    assert [r["other_side"] for r in rows] == ["left", "right"]
    left = 0.5 * (float(rows[0]["other_theta0_A_rad"]) + float(rows[1]["theta0_A_rad"]))
    assert t.interpolate(bearing_offset_deg=0.0)["theta0_A_rad"] == pytest.approx(left,
                                                                                  abs=1e-15)
    right = 0.75 * float(rows[0]["theta0_A_rad"]) + 0.25 * float(rows[1]["other_theta0_A_rad"])
    assert t.interpolate(bearing_offset_deg=-0.5)["theta0_A_rad"] == pytest.approx(right,
                                                                                   abs=1e-15)


def test_interpolate_outside_the_grid_is_refused(interp_table):
    with pytest.raises(ValueError, match=r"range_m` must be in \[25000, 30000\]"):
        interp_table.interpolate(range_m=31000.0, bearing_offset_deg=0.0)
    with pytest.raises(ValueError, match="fixed at 0.5"):
        interp_table.interpolate(range_m=26000.0, bearing_offset_deg=0.0, share=0.4)


# ---------------------------------------------------------------- Dask
def test_dask_run_matches_the_local_run(tmp_path, small_table, dask_scheduler):
    out = tmp_path / "d.csv"
    assert main(["table", str(SMALL), "--out", str(out), "--dask", dask_scheduler,
                 "--quiet"]) == 0
    assert out.read_bytes() == small_table.read_bytes()


@contextlib.contextmanager
def port_taken(port):
    """Port ``port`` of 127.0.0.1 busy while inside: bound and listening here, or already
    taken by something else on the machine (a Dask dashboard: the case this is about)."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    try:
        try:
            sock.bind(("127.0.0.1", port))
            sock.listen()
        except OSError as exc:
            if exc.errno != errno.EADDRINUSE:
                raise
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
            with pytest.raises(OSError):  # nobody else can have it now
                probe.bind(("127.0.0.1", port))
        yield
    finally:
        sock.close()


def test_dask_build_with_the_dashboard_port_taken(tmp_path, small_table):
    """With 8787 busy (another Dask dashboard on the machine) a cluster of the designer's
    :func:`local_cluster` starts without a warning (distributed's default moves to another
    port and warns: an error under the suite's filterwarnings = error), the table it builds
    is the local build byte for byte, and the cluster leaves no process behind."""
    pytest.importorskip("distributed")
    from processes import children, left_after

    from designer.sweeps.tables.build import local_cluster

    out = tmp_path / "d.csv"
    before = children()
    with port_taken(8787), warnings.catch_warnings():
        warnings.simplefilter("error")
        with local_cluster(1) as cluster:
            assert main(["table", str(SMALL), "--out", str(out), "--dask",
                         cluster.scheduler_address, "--quiet"]) == 0
    assert out.read_bytes() == small_table.read_bytes()
    assert not left_after(before)
