"""Table throughput: rows per second per core on a 500-row grid, 1 worker against 2.

    python benchmarks/bench_table.py [--workers 1 2] [--free] [--dask]

Prints what it measured; not a test. Targets: (issue 3) >= 17 rows/s on this 2-core machine;
(issue 11) the 500-row table on 2 workers within 60 bare IPOPT solves (the paper's UAV A, as in
bench_design.py, measured before and after in the same run), 100 000 rows in minutes.
"""

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

from bench_design import reference  # the reference of every issue-11 ratio

from designer import GainProgram
from designer.inputs.checks import read_toml
from designer.inputs.grid import Grid
from designer.sweeps.tables import build_table
from designer.sweeps.tables.writers import table_csv

GRID_500 = Path(__file__).resolve().parents[1] / "examples" / "grid_500.toml"


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--free", action="store_true", help="N and b1 free instead of fixed")
    ap.add_argument("--dask", action="store_true",
                    help="also through a Dask LocalCluster of 1 and 2 single-threaded workers "
                         "(the cluster's start is not timed; rows/s per worker should stay flat)")
    args = ap.parse_args()
    spec = read_toml(GRID_500)
    if args.free:
        spec["design"] = {}
    grid = Grid.from_dict(spec)
    print(f"grid: {grid.n_rows} rows, design {spec['design'] or 'N, b1 free'}; "
          f"{os.cpu_count()} cores")
    texts = {}
    base = None
    program = GainProgram.shared()
    solve = reference(program)

    def bare():
        ts = []
        for _ in range(7):
            t = time.perf_counter()
            solve()
            ts.append(time.perf_counter() - t)
        return statistics.median(ts)

    bare()
    for n in args.workers:
        ref_before = bare()
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            rows = build_table(grid, workers=n, journal=os.path.join(tmp, "j.jsonl"))
            dt = time.perf_counter() - t0
        ref = (ref_before + bare()) / 2  # the reference just before and just after
        ok = sum(r["success"] for r in rows)
        rate = len(rows) / dt
        base = base or rate
        texts[n] = table_csv(rows)
        print(f"workers {n}: {len(rows)} rows ({ok} succeeded) in {dt:.1f} s = {rate:.2f} rows/s, "
              f"{rate / n:.2f} rows/s per worker, speed-up {rate / base:.2f}x; "
              f"10 000 rows would take {10000 / rate / 60:.1f} min, 100 000 "
              f"{100000 / rate / 60:.0f} min; = {dt / ref:.0f} bare solves "
              f"({1e3 * ref:.2f} ms){'   target <= 60' if n == 2 else ''}")
    if args.dask:
        texts.update(dask_runs(grid, args.workers, base))
    if len(texts) > 1:
        same = len(set(texts.values())) == 1
        print(f"tables identical across worker counts{' and Dask' if args.dask else ''}: {same}")


def dask_runs(grid, workers, base):
    """The same table through a Dask scheduler, per worker count; prints rows/s per worker."""
    from distributed import LocalCluster

    texts = {}
    for n in workers:
        with LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                          dashboard_address=None, host="127.0.0.1") as cluster:
            build_table(grid, dask_address=cluster.scheduler_address)  # warm the workers
            t0 = time.perf_counter()
            rows = build_table(grid, dask_address=cluster.scheduler_address)
            dt = time.perf_counter() - t0
        rate = len(rows) / dt
        texts[f"dask{n}"] = table_csv(rows)
        print(f"dask {n} worker(s): {rate:.2f} rows/s, {rate / n:.2f} rows/s per worker "
              f"({rate / base:.2f}x the local single worker)")
    return texts


if __name__ == "__main__":
    main()
