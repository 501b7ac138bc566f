"""Table throughput: rows per second per core on a 500-row grid, 1 worker against 2.

    python benchmarks/bench_table.py [--workers 1 2] [--free] [--dask] [--runs 3]
                                     [--process-runs 7] [--dask-larger 4]

Prints what it measured; not a test. Targets: (issue 3) >= 17 rows/s on this 2-core machine;
(issue 11) the 500-row table on 2 workers, whole process (``python -m designer table
examples/grid_500.toml --workers 2``: interpreter, imports, worker start and exit included),
within 60 bare IPOPT solves (the paper's UAV A, as in bench_design.py, measured just before and
after each run in the same run), 100 000 rows in minutes; and the Dask path scaling the same
way (``--dask``: rows/s per worker flat from 1 to 2 workers, on the 500-row table and on
one 4 times larger, with the CPU share the client and scheduler take and what independent
processes side by side reach on this machine). The in-process ``build_table`` figures are
printed too (the command's process without its start).
"""

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench_design import reference  # the reference of every issue-11 ratio

from designer import GainProgram
from designer.inputs.checks import read_toml
from designer.inputs.grid import Grid
from designer.sweeps.tables import build_table
from designer.sweeps.tables.writers import columns_of, table_csv

ROOT = Path(__file__).resolve().parents[1]
GRID_500 = ROOT / "examples" / "grid_500.toml"


def load():
    return " ".join(Path("/proc/loadavg").read_text().split()[:3])


def parse_args():
    """The command line of this benchmark."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--free", action="store_true", help="N and b1 free instead of fixed")
    ap.add_argument("--runs", type=int, default=3,
                    help="in-process (and Dask) build_table runs per worker count (the median "
                         "is printed)")
    ap.add_argument("--process-runs", type=int, default=7,
                    help="runs of the whole `designer table` process per worker count "
                         "(0: none; the median is printed)")
    ap.add_argument("--dask", action="store_true",
                    help="also through a Dask LocalCluster of 1 and 2 single-threaded workers "
                         "(the cluster's start is not timed; rows/s per worker should stay flat)")
    ap.add_argument("--dask-larger", type=int, default=4, metavar="K",
                    help="with --dask, also a table K times larger (K * 5 ranges: the fixed "
                         "costs of a build, its connection and its last task, amortised); "
                         "1: none")
    args = ap.parse_args()
    if args.runs < 1:
        ap.error("--runs must be at least 1")
    return args


def main():
    args = parse_args()
    spec = read_toml(GRID_500)
    if args.free:
        spec["design"] = {}
    grid = Grid.from_dict(spec)
    print(f"load: {load()}")
    print(f"grid: {grid.n_rows} rows, design {spec['design'] or 'N, b1 free'}; "
          f"{os.cpu_count()} cores; workers n = this process and n - 1 spawned ones")
    bare = bare_timer(GainProgram.shared())
    bare()
    texts, base = in_process_runs(grid, args.workers, args.runs, bare)
    if args.process_runs and not args.free:
        texts.update(process_runs(args.workers, args.process_runs, bare))
    if args.dask:
        texts.update(dask_runs(grid, args.workers, base, args.runs))
        if args.dask_larger > 1:
            big = dict(spec, axes=dict(spec["axes"]))
            big["axes"]["range_m"] = dict(spec["axes"]["range_m"],
                                          num=spec["axes"]["range_m"]["num"] * args.dask_larger)
            print(f"the same through Dask on a table {args.dask_larger} times larger:")
            dask_runs(Grid.from_dict(big), args.workers, base, args.runs)
        side_by_side(max(args.workers), args.runs, args.free)
    if len(texts) > 1:
        same = len(set(texts.values())) == 1
        print(f"tables identical across worker counts, in and out of process"
              f"{' and Dask' if args.dask else ''}: {same}")
    print(f"load: {load()}")


def bare_timer(program):
    """A function timing the bare IPOPT solve of bench_design.py: the median of 7, in s."""
    solve = reference(program)

    def bare():
        ts = []
        for _ in range(7):
            t = time.perf_counter()
            solve()
            ts.append(time.perf_counter() - t)
        return statistics.median(ts)

    return bare


def in_process_runs(grid, workers, runs, bare):
    """``build_table`` in this process, ``runs`` times per worker count (round-robin over
    the counts, the bare solve measured after each); prints the medians. Returns the CSV
    text of each count's table and the rows/s of the first count."""
    texts, base = {}, None
    times = {n: [] for n in workers}
    refs = [bare()]
    for _ in range(runs):
        for n in workers:
            with tempfile.TemporaryDirectory() as tmp:
                t0 = time.perf_counter()
                rows = build_table(grid, workers=n, journal=os.path.join(tmp, "j.jsonl"))
                times[n].append(time.perf_counter() - t0)
            texts[n] = table_csv(rows, columns=columns_of(grid))  # the CLI's columns
            n_ok = sum(r["success"] for r in rows)
            refs.append(bare())
    ref = statistics.median(refs)
    for n in workers:
        dt = statistics.median(times[n])
        rate = len(rows) / dt
        base = base or rate
        print(f"build_table, workers {n}: {len(rows)} rows ({n_ok} succeeded) in {dt:.2f} s "
              f"(median of {runs}; {min(times[n]):.2f}-{max(times[n]):.2f}) = "
              f"{rate:.2f} rows/s, {rate / n:.2f} rows/s per worker, speed-up "
              f"{rate / base:.2f}x; 10 000 rows would take {10000 / rate / 60:.1f} min, 100 000 "
              f"{100000 / rate / 60:.0f} min; = {dt / ref:.0f} bare solves ({1e3 * ref:.2f} ms)")
    return texts, base


def process_runs(workers, runs, bare):
    """The whole ``designer table`` process on grid_500.toml per worker count, ``runs`` times,
    round-robin over the worker counts, each run followed by a measurement of the bare solve;
    prints the medians as bare solves.

    Twice, as bench_design.py times ``designer design``: with bytecode cached (Python's default,
    and what ``pip install .`` leaves), and as this shell runs it (this machine sets
    PYTHONDONTWRITEBYTECODE=1: a module edited since its bytecode was written is compiled
    from source by every process, each spawned worker included).
    """
    texts = {}
    env_cached = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    envs = {"bytecode cached": env_cached}
    if os.environ.get("PYTHONDONTWRITEBYTECODE"):
        envs["as this shell runs it"] = None
    with tempfile.TemporaryDirectory() as tmp:  # the warm-up writes the bytecode
        subprocess.run(command(1, os.path.join(tmp, "t.csv")), check=True, cwd=ROOT,
                       env=env_cached)
    times = {(label, n): [] for label in envs for n in workers}
    refs = [bare()]
    for _ in range(runs):
        for label, n in times:
            with tempfile.TemporaryDirectory() as tmp:
                out = os.path.join(tmp, "t.csv")
                t0 = time.perf_counter()
                subprocess.run(command(n, out), check=True, cwd=ROOT, env=envs[label])
                times[label, n].append(time.perf_counter() - t0)
                texts[f"process{n}"] = Path(out).read_text()
            refs.append(bare())
    ref = statistics.median(refs)
    print(f"bare solve between the process runs: {1e3 * ref:.2f} ms (median of {len(refs)}, "
          f"{1e3 * min(refs):.2f}-{1e3 * max(refs):.2f})")
    for (label, n), ts in times.items():
        flag = (envs[label] or os.environ).get("PYTHONDONTWRITEBYTECODE")
        dt = statistics.median(ts)
        print(f"process `designer table grid_500.toml --workers {n}`, {label} "
              f"(PYTHONDONTWRITEBYTECODE={flag}): {dt:.2f} s (median of {runs}; "
              f"{min(ts):.2f}-{max(ts):.2f}) = {dt / ref:.0f} bare solves"
              f"{'   target <= 60' if n == 2 else ''}")
    return texts


def command(n, out):
    return [sys.executable, "-m", "designer", "table", str(GRID_500), "--workers", str(n),
            "--out", out, "--quiet"]


def dask_runs(grid, workers, base, runs):
    """The same table through a Dask scheduler, per worker count (one cluster at a time: an
    idle cluster's processes take CPU too), ``runs`` builds each (medians); prints rows/s per
    worker, and the CPU the client and scheduler (this process) took of the build: on a
    2-core machine that share comes out of the workers' cores."""
    from designer.sweeps.tables.build import local_cluster  # free ports, no dashboard

    texts, per_worker, shares = {}, {}, {}
    print(f"dask: {grid.n_rows} rows")
    for n in workers:
        rates, cpu = [], []
        with local_cluster(n) as cluster:
            build_table(grid, dask_address=cluster.scheduler_address)  # warm the workers
            for _ in range(runs):
                t0, c0 = time.perf_counter(), time.process_time()
                rows = build_table(grid, dask_address=cluster.scheduler_address)
                dt = time.perf_counter() - t0
                rates.append(len(rows) / dt)
                cpu.append((time.process_time() - c0) / dt)
        texts[f"dask{n}"] = table_csv(rows, columns=columns_of(grid))
        rate = statistics.median(rates)
        per_worker[n], shares[n] = rate / n, statistics.median(cpu)
        print(f"dask {n} worker(s): {rate:.2f} rows/s (median of {runs}; "
              f"{min(rates):.0f}-{max(rates):.0f}), {rate / n:.2f} rows/s per worker "
              f"({rate / base:.2f}x the local single worker); client and scheduler took "
              f"{100 * shares[n]:.0f} % of a core")
    if len(per_worker) > 1:
        lo, hi = min(per_worker), max(per_worker)
        print(f"dask rows/s per worker, {hi} workers against {lo}: "
              f"{per_worker[hi] / per_worker[lo]:.2f}   target: flat (1.0); on "
              f"{os.cpu_count()} cores the {hi} workers share them with the client and "
              f"scheduler ({100 * shares[hi]:.0f} % of a core)")
    return texts


#: One process building the 500-row table on one worker (argv[3]: "free" for N and b1 free),
#: its rows/s printed (median of argv[1]).
_ALONE = """
import statistics, sys, time
from designer.inputs.checks import read_toml
from designer.inputs.grid import Grid
from designer.sweeps.tables import build_table
spec = read_toml(sys.argv[2])
if sys.argv[3] == "free":
    spec["design"] = {}
grid = Grid.from_dict(spec)
build_table(grid, workers=1)
rates = []
for _ in range(int(sys.argv[1])):
    t = time.perf_counter()
    rows = build_table(grid, workers=1)
    rates.append(len(rows) / (time.perf_counter() - t))
print(statistics.median(rates))
"""


def side_by_side(n, runs, free):
    """What the machine allows: n independent processes building the table at once, each on
    one worker, against one alone (rows/s per process): the bound of any scaling here."""
    cmd = [sys.executable, "-c", _ALONE, str(max(runs, 3)), str(GRID_500),
           "free" if free else "fixed"]
    alone = float(subprocess.run(cmd, capture_output=True, text=True, check=True).stdout)
    procs = [subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True) for _ in range(n)]
    together = [float(p.communicate()[0]) for p in procs]
    print(f"independent processes, {n} at once against 1 alone: {alone:.0f} rows/s alone, "
          f"{', '.join(f'{r:.0f}' for r in together)} together: per process "
          f"{statistics.mean(together) / alone:.2f} (what {n} workers could reach here)")


if __name__ == "__main__":
    main()
