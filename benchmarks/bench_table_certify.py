"""A refined certified table against uniform grids over grid_small's domain (issue 20 part 7).

    python benchmarks/bench_table_certify.py [--levels 2 3 4 5] [--max-rounds 6]
                                             [--max-breakpoints 10] [--lookups 2000]
                                             [--workers 1 2] [--repeat 3]

The refined table: examples/grid_small.toml built with ``--certify`` as the command does it
(:func:`designer.sweeps.tables.refine.build_certified` on one
:class:`~designer.sweeps.tables.build.Workers` for the whole build: its first rows, every
round's probes and every slab), the caps given here, with each ``--workers`` count
``--repeat`` times (the least and the median time printed, and whether the rows and the
certification are those of the first count's build, bit for bit).
The uniform tables: n values on each of its four axes (range 25-30 km, crossing 90-120 deg,
bearing offset 0-2 deg, share 0.3-0.5), certified with the same probes and no refinement.
For each: rows, cells, certified cells, the certified share of the domain's volume, the
worst probe over the certified cells (the tangency error nearest an end of the band) and the
worst peak / limit, and the whole build's time (rows + probes + refinement).

"Reaches the same worst error": a uniform table whose certified volume is at least the
refined one's and whose worst probe is no nearer an end of the band (the worst peak / limit
is printed beside, not matched); the first such level is compared (rows and build time
ratios), or it says none of the levels tried does. Then lookups per second on the refined
table: Python's ``GainTable.interpolate`` and ``GainTable.answer`` (with the validation
flight) and the exported C's ``designer_lookup`` (benchmarks/bench_lookup.py's harness).
Prints what it measured and ``uptime`` (the machine is shared); not a test.
"""

import argparse
import json
import math
import statistics
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_lookup  # noqa: E402

from designer.inputs.grid import CERTIFY_DEFAULTS, Grid  # noqa: E402
from designer.sweeps.tables import GainTable, build_table  # noqa: E402
from designer.sweeps.tables.build import Workers  # noqa: E402
from designer.sweeps.tables.certify import certify  # noqa: E402
from designer.sweeps.tables.refine import build_certified  # noqa: E402
from designer.sweeps.tables.writers import metadata  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SMALL = ROOT / "examples" / "grid_small.toml"


def uniform(n, base):
    """grid_small with n values on each of its axes."""
    axes = {k: {"start": v[0], "stop": v[-1], "num": n} for k, v in base.axes}
    return Grid.from_dict({"name": f"uniform-{n}", "axes": axes, "fixed": {
        **dict(base.fixed), "side": base.side}, "design": base.design})


def margin(err):
    return None if err is None else min(err + 0.001, 0.005 - err)


def volume(cert, axes):
    """The certified cells' share of the domain's volume."""
    span = {k: v[-1] - v[0] for k, v in axes.items() if len(v) > 1}
    total = 0.0
    for c in cert["cells"].values():
        if c["certified"]:
            total += math.prod((b - a) / span[k] for k, (a, b) in c["cell"].items() if k in span)
    return total


def summary(name, table, cert, secs):
    v = volume(cert, table.axes)
    worst, ratio = cert["worst_tangency_error"], cert["worst_overload_ratio"]
    print(f"{name:>14} {len(table.rows):6d} {cert['cells_total']:6d} "
          f"{cert['certified_cells']:10d} {100 * v:9.1f}% {secs:9.2f}  "
          f"{'-' if worst is None else f'{100 * worst:+.3f}%':>11}  "
          f"{'-' if ratio is None else f'{ratio:.3f}':>8}")
    return {"rows": len(table.rows), "volume": v, "margin": margin(worst), "ratio": ratio,
            "secs": secs}


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--levels", type=int, nargs="+", default=[2, 3, 4, 5])
    ap.add_argument("--max-rounds", type=int, default=6)
    ap.add_argument("--max-breakpoints", type=int, default=10)
    ap.add_argument("--lookups", type=int, default=2000)
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    base = Grid.from_toml(SMALL)
    settings = {**CERTIFY_DEFAULTS, "max_rounds": args.max_rounds,
                "max_breakpoints": args.max_breakpoints}
    probes = {k: settings[k] for k in ("random_probes", "seed", "extra_probes")}
    print("         table   rows  cells  certified  volume  build (s)  worst probe  "
          "worst peak/limit")
    first, times, same_bits = None, {}, {}
    for n in args.workers:
        times[n], same_bits[n] = [], True
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            with Workers(n) as pool:
                g, rows, cert, _ = build_certified(
                    base, build=lambda gr, _path, pool=pool: build_table(gr, pool=pool),
                    settings=settings, pool=pool)
            times[n].append(time.perf_counter() - t0)
            same = json.dumps([rows, cert])
            if first is None:
                first = same
            else:
                same_bits[n] = same_bits[n] and same == first
    for n, ts in times.items():
        ts = sorted(ts)
        print(f"    refined build, {n} worker{'s' if n > 1 else ''}: least {ts[0]:.2f} s, "
              f"median {statistics.median(ts):.2f} s of {len(ts)} (the same bits as the first "
              f"build: {'yes' if same_bits[n] else 'NO'}; {cert['probes']} probes)")
    secs = min(times[args.workers[0]])
    meta = metadata(g, rows)
    meta["certification"] = cert
    refined = GainTable(rows, meta)
    ref = summary("refined", refined, cert, secs)
    print("    refined axes: " + "; ".join(f"{k} {list(v)}" for k, v in g.axes))
    match = None
    for n in args.levels:
        gu = uniform(n, base)
        t0 = time.perf_counter()
        urows = build_table(gu, workers=1)
        ucert = certify(GainTable(urows, metadata(gu, urows)), gu, **probes)
        secs = time.perf_counter() - t0
        umeta = metadata(gu, urows)
        umeta["certification"] = ucert
        u = summary(f"uniform n={n}", GainTable(urows, umeta), ucert, secs)
        if (match is None and u["margin"] is not None and ref["margin"] is not None
                and u["volume"] >= ref["volume"] - 1e-12 and u["margin"] >= ref["margin"]):
            match = (n, u)
    if match is None:
        print("no uniform level tried reaches the refined table's certified volume and worst "
              "probe together")
    else:
        n, u = match
        print(f"first uniform grid as good: n={n}: {u['rows']} rows = "
              f"{u['rows'] / ref['rows']:.2f} x the refined table's {ref['rows']}; build "
              f"{u['secs']:.2f} s = {u['secs'] / ref['secs']:.2f} x the refined "
              f"{ref['secs']:.2f} s")
        if u["ratio"] > ref["ratio"]:
            print(f"(its worst peak / limit {u['ratio']:.3f} is above the refined "
                  f"{ref['ratio']:.3f})")
    pts = bench_lookup.points(refined, args.lookups)
    ips, n_ok, aps, n_ans = bench_lookup.bench_python(g, refined, pts)
    print(f"refined table, Python GainTable.interpolate: {ips:,.0f} lookups/s ({n_ok} of "
          f"{len(pts)} inside designed cells)")
    print(f"refined table, Python GainTable.answer (+ geometry + validation flight): "
          f"{aps:,.0f} lookups/s ({n_ans} passed)")
    c = bench_lookup.bench_c(refined, pts)
    if c is None:
        print("C designer_lookup: no C compiler")
    else:
        print(f"refined table, C designer_lookup: {c[0]:,.0f} lookups/s ({c[1]} of {len(pts)} "
              f"answered: certified cells only) = {c[0] / ips:,.0f} x Python's interpolate")
    print("uptime:", subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip())


if __name__ == "__main__":
    main()
