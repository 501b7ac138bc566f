"""Refinement at build: ``designer table --certify`` splits failing cells (issue 20 part 1).

grid_small's cell of bearing offsets 0-1 leans on row 6 (25 km, 120 deg, offset 0, share
0.3), infeasible (B would need 6.48 g), and midway along its range axis the looked-up gains
flew +1.015 % (outside the band) where the direct design flies +0.149 % (the issue's
measurements, on the unrefined table). Refined (the default caps), the breakpoints added
make those midpoints grid points: the refined table's answer there is checked against a
fresh direct design of the same encounter. The refinement rows are built like the first
rows: the same bytes with 1 or 2 workers (and Dask, slow), and, on a tiny grid (8 rows,
share fixed), after an interruption in a refinement round, resumed.
"""

import json
from pathlib import Path

import pytest
from tables_common import run_table, tiny_grid

from designer import GainTable, Grid
from designer.cli import main
from designer.inputs.grid import row_scenario
from designer.sweeps.rules import design
from designer.sweeps.tables.journal import journal_path

ROOT = Path(__file__).resolve().parents[1]
SMALL = ROOT / "examples" / "grid_small.toml"

TINY = tiny_grid(certify="random_probes = 2\nmax_rounds = 2\nmax_breakpoints = 2\n")


_table = run_table


@pytest.fixture(scope="module")
def refined(tmp_path_factory):
    out = tmp_path_factory.mktemp("refine") / "table.csv"
    lines = _table([SMALL, "--out", out, "--workers", "1", "--certify"])
    return out, lines


def test_refined_metadata_and_summary(refined):
    out, lines = refined
    meta = json.loads(Path(f"{out}.meta.json").read_text())
    cert = meta["certification"]
    ref = cert["refinement"]
    assert ref["base_axes"] == Grid.from_toml(SMALL).definition()["axes"]
    assert 1 <= ref["rounds"] <= ref["max_rounds"] == 3
    n_added = sum(len(v) for v in ref["breakpoints_added"].values())
    assert 1 <= n_added <= ref["max_breakpoints"] == 6
    axes = meta["grid"]["axes"]
    for k, vals in ref["breakpoints_added"].items():
        assert set(vals) <= set(axes[k]) and axes[k] == sorted(axes[k])
    rows = 1
    for v in axes.values():
        rows *= len(v)
    assert meta["rows"] == rows == 24 + ref["rows_added"]
    cells = 1
    for v in axes.values():
        cells *= len(v) - 1
    assert cert["cells_total"] == cells == len(cert["cells"])
    ok = [c for c in cert["cells"].values() if c["certified"]]
    assert cert["certified_cells"] == len(ok) > 1  # more than the unrefined table's 1
    # the worst probe over the certified cells is the worst of their records
    worst = min(ok, key=lambda c: min(c["worst_tangency_error"] + 0.001,
                                      0.005 - c["worst_tangency_error"]))
    assert cert["worst_tangency_error"] == worst["worst_tangency_error"]
    assert cert["worst_overload_ratio"] == max(c["worst_overload_ratio"] for c in ok) <= 1.0
    assert lines[-1].startswith(f"certified {len(ok)} of {cells} cells (")
    assert lines[-2].startswith(f"refined in {ref['rounds']} round")
    for c in cert["cells"].values():  # an uncertified cell says why
        assert c["certified"] == (c["reason"] is None)


def test_refined_answers_match_direct_designs_at_the_issues_points(refined):
    out, _ = refined
    table = GainTable.load(out)
    grid = Grid.from_toml(SMALL)
    base = dict(dict(grid.points())[0])
    # the issue: midway in range (27.5 km, 90 deg, offset 0, share 0.5) the unrefined table
    # answered +1.015 % (the direct design +0.149 %), midway in crossing (25 km, 105 deg)
    # 8.5 g for a 6 g limit; refined, both are rows: the answer is the row's own design
    # (warm-started in its slab: a peak at most the cold direct design's, measured 3.1067 g
    # against 3.1074 g), and a point inside a refined cell flies like the direct design
    for p, on_row in ((dict(base, range_m=27500.0, crossing_angle_deg=90.0, share=0.5), True),
                      (dict(base, range_m=25000.0, crossing_angle_deg=105.0, share=0.5), True),
                      (dict(base, range_m=26250.0, crossing_angle_deg=97.5,
                            bearing_offset_deg=0.5, share=0.45), False)):
        sc = row_scenario(grid, p)
        answer = table.answer(sc)
        direct = design(sc, phase2=False)
        assert answer.validation.passed and direct.validation.passed, p
        peak, best = max(answer.validation.peak_overload_g), max(direct.validation.peak_overload_g)
        if on_row:
            row = next(r for r in table.rows if all(float(r[k]) == p[k] for k in table.axes))
            assert answer.validation.tangency_error == pytest.approx(
                float(row["tangency_error"]), abs=1e-9)
            assert peak <= best * (1 + 1e-6)
        else:
            assert answer.validation.tangency_error == pytest.approx(
                direct.validation.tangency_error, abs=3e-4)
            assert peak == pytest.approx(best, rel=1e-3)
        assert peak <= 6.0


def _tiny(tmp_path):
    grid = tmp_path / "tiny.toml"
    grid.write_text(TINY)
    return grid


def test_refinement_is_the_same_with_two_workers(refined, tmp_path):
    # grid_small: its first rows and its largest slab are two chunks each, designed by this
    # process and a worker
    one, _ = refined
    two = tmp_path / "two.csv"
    _table([SMALL, "--out", two, "--workers", "2", "--certify", "--quiet"])
    assert two.read_bytes() == one.read_bytes()
    assert Path(f"{two}.meta.json").read_bytes() == Path(f"{one}.meta.json").read_bytes()


def test_refinement_is_the_same_after_an_interruption(tmp_path, monkeypatch):
    from designer.sweeps.tables import certify, chunks

    grid = _tiny(tmp_path)
    one, cut = tmp_path / "one.csv", tmp_path / "cut.csv"
    real_cell = certify.certify_cell
    probed = []

    def counted_cell(*a, **k):
        probed.append(1)
        return real_cell(*a, **k)

    monkeypatch.setattr(certify, "certify_cell", counted_cell)
    lines = _table([grid, "--out", one, "--workers", "1", "--certify"])
    assert "refined in 2 rounds" in lines[-2]
    all_cells = len(probed)
    ref = json.loads(Path(f"{one}.meta.json").read_text())["certification"]["refinement"]
    first, second = (entry["rows"] for entry in ref["log"])

    class Killed(BaseException):
        pass

    real = chunks.design
    calls = []

    def dying(*a, **k):
        calls.append(1)
        if len(calls) > 8 + first + 1:  # inside the second round's slab
            raise Killed
        return real(*a, **k)

    chunks.design = dying
    try:
        with pytest.raises(Killed):
            main(["table", str(grid), "--out", str(cut), "--workers", "1", "--certify",
                  "--quiet"])
    finally:
        chunks.design = real
    assert not cut.exists()
    left = sorted(p.name for p in tmp_path.iterdir() if p.name.startswith("cut.csv.partial"))
    # the first rows' journal, one per slab begun, and the probes'
    assert len(left) == 1 + 2 + 1 and "cut.csv.partial.probes.jsonl" in left
    journalled = len(Path(f"{cut}.partial.probes.jsonl").read_text().splitlines()) - 1
    assert 0 < journalled < all_cells  # the first two rounds' cells, not the last's
    calls.clear()
    probed.clear()

    def counting(*a, **k):
        calls.append(1)
        return real(*a, **k)

    chunks.design = counting
    try:
        _table([grid, "--out", cut, "--workers", "1", "--certify", "--resume", "--quiet"])
    finally:
        chunks.design = real
    assert len(calls) == second  # only the torn slab's rows (one chunk) designed again
    assert len(probed) == all_cells - journalled  # only the cells not journalled probed
    assert cut.read_bytes() == one.read_bytes()
    assert Path(f"{cut}.meta.json").read_bytes() == Path(f"{one}.meta.json").read_bytes()
    assert not any(p.name.startswith("cut.csv.partial") for p in tmp_path.iterdir())
    assert not Path(journal_path(str(cut))).exists()
    lines = _table([grid, "--out", cut, "--certify", "--resume"])
    assert lines == [f"{cut}: already complete; nothing to do"]


def test_max_rounds_zero_refines_nothing(tmp_path):
    out = tmp_path / "t.csv"
    lines = _table([_tiny(tmp_path), "--out", out, "--workers", "1", "--certify",
                    "--max-rounds", "0"])
    cert = json.loads(Path(f"{out}.meta.json").read_text())["certification"]
    assert cert["refinement"]["rounds"] == 0 and cert["cells_total"] == 1
    assert cert["certified_cells"] == 0 and lines[-1].startswith("certified 0 of 1 cells")


@pytest.mark.parametrize("text, match", [
    ("[certify]\nmax_rounds = -1\n", "certify.max_rounds: must be an integer >= 0"),
    ("[certify]\nrounds = 2\n", "certify.rounds: unknown key"),
    ("[certify]\nrandom_probes = 1.5\n", "certify.random_probes: must be an integer"),
])
def test_certify_keys_are_checked(tmp_path, capsys, text, match):
    grid = tmp_path / "g.toml"
    grid.write_text(TINY.split("[certify]")[0] + text)
    assert main(["table", str(grid), "--out", str(tmp_path / "t.csv"), "--certify"]) == 2
    assert match in capsys.readouterr().err


@pytest.mark.slow
def test_dask_refinement_matches_local(refined, tmp_path):
    pytest.importorskip("distributed")
    from designer.sweeps.tables.build import local_cluster

    one, _ = refined
    grid, dask = SMALL, tmp_path / "dask.csv"
    with local_cluster(2) as cluster:
        _table([grid, "--out", dask, "--dask", cluster.scheduler_address, "--certify",
                "--quiet"])
    assert dask.read_bytes() == one.read_bytes()
    assert Path(f"{dask}.meta.json").read_bytes() == Path(f"{one}.meta.json").read_bytes()


def test_the_refined_tables_uncertified_cells_are_refused(refined):
    out, _ = refined
    table = GainTable.load(out)
    grid = Grid.from_toml(SMALL)
    fixed = dict(grid.fixed)
    bad = [c for c in table.meta["certification"]["cells"].values() if not c["certified"]]
    assert bad
    for c in bad:
        centre = {k: 0.5 * (a + b) for k, (a, b) in c["cell"].items()}
        sc = row_scenario(grid, {k: centre.get(k, fixed.get(k)) for k in grid.params})
        with pytest.raises(ValueError):
            table.answer(sc)
        result, rec = table.lookup(sc, record=True)
        assert not result.success and rec["refused"]
