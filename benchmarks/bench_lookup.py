"""Certified tables over grid_small's domain, and lookups per second (issue 20 part 7).

    python benchmarks/bench_lookup.py [--levels 2 3 5] [--probes 4] [--lookups 2000]

For each level n, a uniform grid over grid_small's domain (range 25-30 km, crossing 90-120
deg, bearing offset 0-2 deg, share 0.3-0.5) with n values on the range, crossing and offset
axes and 2 shares is built and certified (``--certify``'s probes): its rows, build and
certification times, certified cells, and the worst probe over the certified domain. Then,
on the densest table, lookups per second: ``GainTable.interpolate`` (the C's counterpart),
``GainTable.answer`` (interpolate, rebuild on the encounter's own geometry, fly: what
``designer lookup`` does) and the exported C's ``designer_lookup`` (compiled with the system
compiler, timed inside one C process). Prints what it measured; not a test.

Every table here is a uniform one, certified without refinement; the refined table against
the uniform grid reaching the same worst error is benchmarks/bench_table_certify.py.
"""

import argparse
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from designer.inputs.grid import Grid, row_scenario
from designer.sweeps.tables import GainTable, build_table
from designer.sweeps.tables.certify import certify
from designer.sweeps.tables.export import c_files
from designer.sweeps.tables.writers import metadata

ROOT = Path(__file__).resolve().parents[1]
FIXED = {"speed_A_mps": 700.0, "speed_B_mps": 700.0, "radius_A_m": 1500.0,
         "radius_B_m": 1500.0, "max_overload_A_g": 6.0, "max_overload_B_g": 6.0, "side": "auto"}

BENCH_C = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <time.h>
#include "designer_table.h"
int main(void)
{
    static double pts[%(n)d][DESIGNER_AXES] = {%(pts)s};
    double out[DESIGNER_OUTPUTS], sink = 0.0;
    int i, k, ok = 0;
    struct timespec a, b;
    clock_gettime(CLOCK_MONOTONIC, &a);
    for (k = 0; k < %(reps)d; ++k)
        for (i = 0; i < %(n)d; ++i)
            if (designer_lookup(pts[i], out) == 0) { ++ok; sink += out[0]; }
    clock_gettime(CLOCK_MONOTONIC, &b);
    printf("%%.9f %%d %%g\n", (b.tv_sec - a.tv_sec) + 1e-9 * (b.tv_nsec - a.tv_nsec), ok, sink);
    return 0;
}
"""


def grid(n):
    return Grid.from_dict({"name": f"uniform-{n}", "axes": {
        "range_m": {"start": 25000.0, "stop": 30000.0, "num": n},
        "crossing_angle_deg": {"start": 90.0, "stop": 120.0, "num": n},
        "bearing_offset_deg": {"start": 0.0, "stop": 2.0, "num": n},
        "share": [0.3, 0.5]}, "fixed": FIXED, "design": {"N": 4.0, "b1": 0.4}})


def build(n, probes):
    g = grid(n)
    t0 = time.perf_counter()
    rows = build_table(g, workers=1)
    t1 = time.perf_counter()
    table = GainTable(rows, metadata(g, rows))
    cert = certify(table, g, random_probes=probes)  # no refinement: uniform tables
    t2 = time.perf_counter()
    meta = metadata(g, rows)
    meta["certification"] = cert
    return g, GainTable(rows, meta), t1 - t0, t2 - t1


def points(table, k, seed=1):
    rng = np.random.default_rng(seed)
    return [{a: float(rng.uniform(v[0], v[-1])) for a, v in table.axes.items()}
            for _ in range(k)]


def bench_python(g, table, pts):
    fixed = dict(g.fixed)
    t0 = time.perf_counter()
    n_ok = 0
    for p in pts:
        try:
            table.interpolate(**p)
            n_ok += 1
        except ValueError:
            pass
    t_int = time.perf_counter() - t0
    scen = [row_scenario(g, {k: p.get(k, fixed.get(k)) for k in g.params}) for p in pts]
    t0 = time.perf_counter()
    n_ans = 0
    for sc in scen:
        try:
            n_ans += table.answer(sc).validation.passed
        except ValueError:
            pass
    t_ans = time.perf_counter() - t0
    return len(pts) / t_int, n_ok, len(pts) / t_ans, n_ans


def bench_c(table, pts, reps=200):
    cc = shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")
    if cc is None:
        return None
    h, c = c_files(table)
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        (d / "designer_table.h").write_text(h)
        (d / "designer_table.c").write_text(c)
        body = ", ".join("{" + ", ".join(float(p[a]).hex() for a in table.axes) + "}"
                         for p in pts)
        (d / "bench.c").write_text(BENCH_C % {"n": len(pts), "pts": body, "reps": reps})
        subprocess.run([cc, "-std=c99", "-O2", "-o", str(d / "bench"), str(d / "bench.c"),
                        str(d / "designer_table.c"), "-lm"], check=True)
        out = subprocess.run([str(d / "bench")], capture_output=True, text=True, check=True)
    secs, ok, _ = out.stdout.split()
    return reps * len(pts) / float(secs), int(ok) // reps


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--levels", type=int, nargs="+", default=[2, 3, 5])
    ap.add_argument("--probes", type=int, default=4)
    ap.add_argument("--lookups", type=int, default=2000)
    args = ap.parse_args()
    print("values/axis  rows  cells  certified  build (s)  certify (s)  worst probe  "
          "worst peak/limit")
    last = None
    for n in args.levels:
        g, table, tb, tc = build(n, args.probes)
        cert = table.meta["certification"]
        worst = cert["worst_tangency_error"]
        ratio = cert["worst_overload_ratio"]
        print(f"{n:11d} {len(table.rows):5d} {cert['cells_total']:6d} "
              f"{cert['certified_cells']:10d} {tb:10.1f} {tc:12.1f}  "
              f"{'-' if worst is None else f'{100 * worst:+.3f}%':>11}  "
              f"{'-' if ratio is None else f'{ratio:.3f}':>8}")
        last = (g, table)
    g, table = last
    pts = points(table, args.lookups)
    ips, n_ok, aps, n_ans = bench_python(g, table, pts)
    print(f"Python GainTable.interpolate: {ips:,.0f} lookups/s ({n_ok} of {len(pts)} inside "
          f"designed cells)")
    print(f"Python GainTable.answer (interpolate + geometry + validation flight): {aps:,.0f} "
          f"lookups/s ({n_ans} passed)")
    c = bench_c(table, pts)
    if c is None:
        print("C designer_lookup: no C compiler")
    else:
        print(f"C designer_lookup: {c[0]:,.0f} lookups/s ({c[1]} of {len(pts)} answered: "
              "certified cells only)")


if __name__ == "__main__":
    main()
