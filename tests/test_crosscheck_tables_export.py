"""``designer export TABLE --c DIR`` compiled and compared with Python (issue 20 part 6).

The exported C is compiled with the system compiler (skipped, saying so, when there is none)
into a small driver that reads points (C99 hexadecimal floats, exact) and prints
designer_lookup's return code and outputs (%a, exact). Compared with
GainTable.interpolate: at every grid point (the rows' own values) and at 1200 seeded random
points of each table's domain, to 1e-12 relative (CONTRACT section 7; measured: equal to the
last bit); refusals where Python refuses or the cell is not certified. One closed loop flies
C-answered gains through the designer's validation. A refined table (non-uniform breakpoints
added by --certify's refinement) is compared the same way, and designer_law_active (the
law's end, CONTRACT section 8) against the rule's own arithmetic.
"""

import math
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from tables_common import tiny_grid

from designer import GainTable, Grid
from designer.cli import main
from designer.inputs.grid import encounter_parameters, row_scenario
from designer.sweeps.tables import build_table, write_table
from designer.sweeps.tables.certify import certify
from designer.sweeps.tables.export import OUTPUTS
from models.law import OffsetGains

ROOT = Path(__file__).resolve().parents[1]
SMALL = ROOT / "examples" / "grid_small.toml"
SPACE = ROOT / "examples" / "grid_space_small.toml"
CC = shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")
pytestmark = pytest.mark.skipif(CC is None, reason="no C compiler (cc, gcc, clang) on PATH")

DRIVER = r"""
#include <stdio.h>
#include <stdlib.h>
#include "designer_table.h"

int main(int argc, char **argv)
{
    char word[64];
    double p[DESIGNER_AXES], out[DESIGNER_OUTPUTS];
    int i;
    if (argc == 6) { /* active t range R t_reach */
        double a[4];
        for (i = 0; i < 4; ++i) a[i] = strtod(argv[i + 2], NULL);
        printf("%d %a\n", designer_law_active(a[0], a[1], a[2], a[3]),
               DESIGNER_TERMINAL_FRACTION);
        return 0;
    }
    if (argc > 1) { /* heading t theta N b0 b1 c */
        double a[6];
        for (i = 0; i < 6; ++i) a[i] = strtod(argv[i + 1], NULL);
        printf("%a\n", designer_heading(a[0], a[1], a[2], a[3], a[4], a[5]));
        return 0;
    }
    for (;;) {
        int rc;
        for (i = 0; i < DESIGNER_AXES; ++i) {
            if (scanf("%63s", word) != 1) return 0;
            p[i] = strtod(word, NULL);
        }
        for (i = 0; i < DESIGNER_OUTPUTS; ++i) out[i] = -1.0;
        rc = designer_lookup(p, out);
        printf("%d", rc);
        for (i = 0; i < DESIGNER_OUTPUTS; ++i) printf(" %a", out[i]);
        printf("\n");
    }
}
"""


def compile_table(table_path, folder, *extra):
    assert main(["export", str(table_path), "--c", str(folder), "--quiet", *extra]) == 0
    (folder / "driver.c").write_text(DRIVER)
    exe = folder / "driver"
    subprocess.run([CC, "-std=c99", "-O2", "-Wall", "-Wextra", "-pedantic", "-Werror",
                    "-o", str(exe), str(folder / "driver.c"), str(folder / "designer_table.c"),
                    "-lm"], check=True, cwd=folder, timeout=120)
    return exe


def run_points(exe, points):
    text = "\n".join(" ".join(float(x).hex() for x in p) for p in points) + "\n"
    done = subprocess.run([str(exe)], input=text, capture_output=True, text=True, check=True,
                          timeout=120)
    out = []
    for line in done.stdout.splitlines():
        rc, *vals = line.split()
        out.append((int(rc), [float.fromhex(v) for v in vals]))
    assert len(out) == len(points)
    return out


def _close(a, b):
    if math.isnan(a) and math.isnan(b):
        return True
    return abs(a - b) <= 1e-12 * max(abs(a), abs(b), 1e-300)


def compare(table, exe, points):
    """C against Python at ``points`` (lists in axis order); counts of each outcome."""
    axes = list(table.axes)
    counts = {"answered": 0, "refused": 0, "uncertified": 0, "exact": 0}
    for p, (rc, vals) in zip(points, run_points(exe, points), strict=True):
        point = dict(zip(axes, p, strict=True))
        try:
            values, _, cell = table._locate(point)
        except ValueError:
            assert rc != 0, point
            counts["refused"] += 1
            continue
        if not table.certification(cell).get("certified", not table.certified):
            assert rc == 3, point
            counts["uncertified"] += 1
            continue
        assert rc == 0, (point, rc)
        py = table.interpolate(**point)
        for name, v in zip(OUTPUTS, vals, strict=True):
            assert _close(v, py[name]), (point, name, v, py[name])
        counts["answered"] += 1
        counts["exact"] += all(v == py[n] or (math.isnan(v) and math.isnan(py[n]))
                               for n, v in zip(OUTPUTS, vals, strict=True))
    return counts


def random_points(table, n, seed):
    rng = np.random.default_rng(seed)
    return [[float(rng.uniform(v[0], v[-1])) for v in table.axes.values()] for _ in range(n)]


@pytest.fixture(scope="module")
def across(tmp_path_factory):
    """side auto across offset 0 (both tangents stored), certified, and its C driver."""
    folder = tmp_path_factory.mktemp("export")
    f = {"speed_A_mps": 700.0, "speed_B_mps": 700.0, "radius_A_m": 1500.0,
         "radius_B_m": 1500.0, "max_overload_A_g": 6.0, "max_overload_B_g": 6.0,
         "crossing_angle_deg": 90.0}
    g = Grid.from_dict({"name": "across", "axes": {"range_m": [25000.0, 30000.0],
                                                   "bearing_offset_deg": [-1.0, 0.0, 1.0],
                                                   "share": [0.4, 0.5]},
                        "fixed": f, "design": {"N": 4.0, "b1": 0.4}})
    rows = build_table(g, workers=1)
    from designer.sweeps.tables.writers import metadata

    cert = certify(GainTable(rows, metadata(g, rows)), g, random_probes=2)
    out = folder / "t.csv"
    write_table(str(out), g, rows, "csv", certification=cert)
    table = GainTable.load(out)
    return table, compile_table(out, folder / "c")


def test_rows_and_1200_interior_points_equal_python(across):
    table, exe = across
    axes = list(table.axes.values())
    grid_points = [list(p) for p in np.array(np.meshgrid(*axes, indexing="ij")).reshape(
        len(axes), -1).T]
    c = compare(table, exe, grid_points)
    assert c["answered"] == len(grid_points) == c["exact"]
    # at a grid point C gives the row's own numbers (the tangent the design takes there)
    for p, (rc, vals) in zip(grid_points, run_points(exe, grid_points), strict=True):
        assert rc == 0
        row = next(r for r in table.rows
                   if all(float(r[k]) == x for k, x in zip(table.axes, p, strict=True)))
        for name, v in zip(OUTPUTS, vals, strict=True):
            if name in row:
                assert v == float(row[name]), (p, name)
    c = compare(table, exe, random_points(table, 1200, seed=7))
    assert c["answered"] + c["uncertified"] == 1200 and c["answered"] >= 1000, c
    assert c["exact"] == c["answered"]


def test_outside_and_boundary(across):
    table, exe = across
    edge = [30000.0 * (1 + 4e-15), -1.0, 0.5]
    (rc_edge, v_edge), (rc_in, v_in), (rc_out, _) = run_points(
        exe, [edge, [30000.0, -1.0, 0.5], [30000.0 * (1 + 1e-8), -1.0, 0.5]])
    assert rc_edge == 0 and v_edge == v_in and rc_out == 1


def test_refusals_in_a_table_with_an_uncertified_cell(tmp_path):
    out = tmp_path / "t.csv"
    assert main(["table", str(SMALL), "--out", str(out), "--workers", "1", "--certify",
                 "--max-rounds", "0", "--quiet"]) == 0
    table = GainTable.load(out)
    exe = compile_table(out, tmp_path / "c")
    c = compare(table, exe, random_points(table, 1000, seed=11))
    # grid_small: the cell of offsets 0..1 is uncertified, and every interior point of it
    # leans on its corner that did not design (25 km, 120 deg, offset 0, share 0.3): refused
    # there like Python (measured 531 of 1000), answered in the other cell
    assert c["refused"] > 300 and c["answered"] > 300 and c["exact"] == c["answered"], c
    # at share 0.5 that corner has no weight: Python interpolates, the C refuses the cell
    points = [[26000.0 + 500.0 * i, 95.0 + i, 0.2 + 0.05 * i, 0.5] for i in range(5)]
    c = compare(table, exe, points)
    assert c["uncertified"] == 5, c
    (rc, _), = run_points(exe, [[25000.0, 120.0, 0.0, 0.3]])
    assert rc == 2  # the failed row itself


def test_3d_table_in_plane_values(tmp_path):
    out = tmp_path / "t3.csv"
    assert main(["table", str(SPACE), "--out", str(out), "--workers", "1", "--certify",
                 "--probes", "1", "--max-rounds", "0", "--quiet"]) == 0
    table = GainTable.load(out)
    exe = compile_table(out, tmp_path / "c")
    c = compare(table, exe, random_points(table, 1000, seed=5))
    assert c["answered"] + c["uncertified"] == 1000 and c["exact"] == c["answered"], c


def test_heading_is_the_law(across):
    _, exe = across
    for args in [(3.0, 0.05, 4.0, -0.05, 0.4, -0.15), (27.0, 3.19, 3.5, 0.1, 0.25, -9.5)]:
        done = subprocess.run([str(exe), *map(repr, args)], capture_output=True, text=True,
                              check=True, timeout=30)
        t, theta, N, b0, b1, c = args
        assert float.fromhex(done.stdout.strip()) == pytest.approx(
            OffsetGains(N, b0, b1, c).heading(theta, t), rel=1e-15)


def test_closed_loop_flies_c_answered_gains(across):
    # a rotated encounter inside the table: its canonical point answered by the C, the
    # host's reconstruction (GainTable.answer with those values) flown by the validation
    table, exe = across
    g = Grid.from_dict({**{"name": "x"}, "axes": {}, "fixed": {
        **{k: v for k, v in table.fixed.items() if k != "side"}, "range_m": 27300.0,
        "bearing_offset_deg": -0.6, "share": 0.45}, "design": {"N": 4.0, "b1": 0.4}})
    (_, p), = g.points()
    sc = row_scenario(g, p)
    q, _ = encounter_parameters(sc)
    (rc, vals), = run_points(exe, [[q[k] for k in table.axes]])
    assert rc == 0
    from_c = table.answer(sc, values=dict(zip(OUTPUTS, vals, strict=True)))
    from_py = table.answer(sc)
    assert from_c.validation.passed and from_c.side == "right"
    assert from_c.validation.tangency_error == pytest.approx(
        from_py.validation.tangency_error, abs=1e-12)


REFINED = tiny_grid(certify="random_probes = 2\nmax_rounds = 4\nmax_breakpoints = 4\n",
                    design_extra="terminal_fraction = 0.02\n")


def test_refined_non_uniform_table_equals_python(tmp_path):
    grid = tmp_path / "tiny.toml"
    grid.write_text(REFINED)
    out = tmp_path / "t.csv"
    assert main(["table", str(grid), "--out", str(out), "--workers", "1", "--certify",
                 "--quiet"]) == 0
    table = GainTable.load(out)
    ranges = table.axes["range_m"]
    steps = {round(b - a, 6) for a, b in zip(ranges, ranges[1:], strict=False)}
    assert len(steps) > 1, ranges  # refinement made the range axis non-uniform
    assert table.meta["certification"]["refinement"]["rounds"] >= 2
    exe = compile_table(out, tmp_path / "c")
    axes = list(table.axes.values())
    grid_points = [list(p) for p in np.array(np.meshgrid(*axes, indexing="ij")).reshape(
        len(axes), -1).T]
    c = compare(table, exe, grid_points)
    assert c["answered"] + c["uncertified"] + c["refused"] == len(grid_points)
    assert c["answered"] >= len(grid_points) // 2 and c["exact"] == c["answered"], c
    # the uncertified cells lean on corners that did not design: refused like Python (measured
    # 222 of 1200 points); 1500 points give over 1000 answered, each equal to Python's
    c = compare(table, exe, random_points(table, 1500, seed=3))
    assert c["answered"] >= 1000 and c["exact"] == c["answered"], c
    assert c["answered"] + c["refused"] + c["uncertified"] == 1500
    # the law's end: terminal_fraction 0.02 of R, or t_reach, whichever first
    assert table.meta["law_end"]["terminal_fraction"] == 0.02
    for (t, rng, R, t_reach), want in [((0.0, 20000.0, 20000.0, 19.0), 1),
                                       ((18.99, 401.0, 20000.0, 19.0), 1),
                                       ((19.0, 5000.0, 20000.0, 19.0), 0),
                                       ((10.0, 400.0, 20000.0, 19.0), 0),
                                       ((10.0, 399.0, 20000.0, 19.0), 0)]:
        done = subprocess.run([str(exe), "active", *map(repr, (t, rng, R, t_reach))],
                              capture_output=True, text=True, check=True, timeout=30)
        got, frac = done.stdout.split()
        assert (int(got), float.fromhex(frac)) == (want, 0.02), (t, rng, R, t_reach)
