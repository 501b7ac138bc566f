"""Benchmark of ``designer dispersion`` against bare IPOPT solves (issue 21; not a test).

The goal (issue 21, item 3): 10 000 runs of the paper pair (examples/paper_table1.toml) under
lag 0.3 s + 20 m white position noise + speed error U(-2 %, +2 %), the whole
``designer dispersion`` process on 2 workers, in at most the time of 400 bare IPOPT solves of
the pair's NLP (``GainProgram.solve_ipopt`` on the paper's UAV A problem, as
benchmarks/bench_design.py times one). Both are measured in this run and printed with their
ratio (goal <= 1), with the machine's load.

    python benchmarks/bench_dispersion.py [--runs 10000] [--workers 2] [--solves 400]
"""

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

UNCERTAINTY = """[uncertainty]
lag_s = 0.3
position_sigma_m = 20.0
speed_error = 0.02
"""


def bare_solves(n):
    from bench_design import PAPER_A

    from designer import GainProgram

    program = GainProgram.shared()
    solver = program.full_solver(program.ipopt_solver)
    program.solve_ipopt(PAPER_A, solver=solver)  # built and warm
    t = time.perf_counter()
    for _ in range(n):
        program.solve_ipopt(PAPER_A, solver=solver)
    return time.perf_counter() - t


def dispersion_process(runs, workers, folder):
    unc = Path(folder) / "uncertainty.toml"
    unc.write_text(UNCERTAINTY)
    out = Path(folder) / "dispersion.json"
    cmd = [sys.executable, "-m", "designer", "dispersion",
           str(ROOT / "examples" / "paper_table1.toml"), "--runs", str(runs), "--seed", "0",
           "--uncertainty", str(unc), "--workers", str(workers), "--out", str(out), "--quiet"]
    t = time.perf_counter()
    subprocess.run(cmd, check=True)
    dt = time.perf_counter() - t
    import json

    return dt, json.loads(out.read_text())


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=10_000)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--solves", type=int, default=400)
    a = ap.parse_args()
    print(f"load before: {os.getloadavg()}")
    ref = bare_solves(a.solves)
    with tempfile.TemporaryDirectory() as folder:
        dt, data = dispersion_process(a.runs, a.workers, folder)
    ref2 = bare_solves(a.solves)
    ref_mean = 0.5 * (ref + ref2)
    lp = data["loss_probability"]
    print(f"{a.solves} bare IPOPT solves: {ref:.2f} s and {ref2:.2f} s "
          f"({1e3 * ref_mean / a.solves:.2f} ms a solve)")
    print(f"designer dispersion, {a.runs} runs on {a.workers} workers (whole process): "
          f"{dt:.2f} s ({1e3 * dt / a.runs:.2f} ms a run, wall)")
    print(f"ratio dispersion / solves: {dt / ref_mean:.2f} (goal <= 1)")
    print(f"loss {100 * lp['estimate']:.2f}% (95% CI {100 * lp['low']:.2f}-"
          f"{100 * lp['high']:.2f}%), worst ratio {data['worst_separation_ratio']:.4f}")
    print(f"load after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
