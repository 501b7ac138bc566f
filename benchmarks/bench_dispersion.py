"""Benchmark of ``designer dispersion`` against bare IPOPT solves (issue 21; not a test).

The goal (issue 21, item 3): 10 000 runs of the paper pair (examples/paper_table1.toml) under
lag 0.3 s + 20 m white position noise + speed error U(-2 %, +2 %), the whole
``designer dispersion`` process on 2 workers, in at most the time of 400 bare IPOPT solves of
the pair's NLP (``GainProgram.solve_ipopt`` on the paper's UAV A problem, as
benchmarks/bench_design.py times one). Both are measured in this run and printed with their
ratio (goal <= 1), with the machine's load. It then times one chunk of the same campaign in
this process, the compiled flight's calls apart: the column-steps a run takes, their cost, and
the ratio the compiled flight alone would give (the floor of this flight, whatever the rest).

    python benchmarks/bench_dispersion.py [--runs 10000] [--workers 2] [--solves 400]

``--dask N`` measures instead a campaign of N runs (10**6 for issue 21's "10^6 runs on Dask")
of the same pair flown by ``designer dispersion --dask`` on a local Dask cluster of
``--workers`` single-threaded workers (designer's ``local_cluster``: free ports, no
dashboard): its wall time, runs per second and the command's peak memory (its summary is
gathered chunk by chunk, so the memory grows by 8 bytes a pair and 16 a UAV per run, not
with the chunks' answers).

    python benchmarks/bench_dispersion.py --dask 1000000 [--workers 2]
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
update_s = {update_s}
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


def dispersion_process(runs, workers, folder, dask=None, update_s=0.01):
    unc = Path(folder) / "uncertainty.toml"
    unc.write_text(UNCERTAINTY.format(update_s=update_s))
    out = Path(folder) / "dispersion.json"
    cmd = [sys.executable, "-m", "designer", "dispersion",
           str(ROOT / "examples" / "paper_table1.toml"), "--runs", str(runs), "--seed", "0",
           "--uncertainty", str(unc), "--out", str(out), "--quiet"]
    cmd += ["--dask", dask] if dask else ["--workers", str(workers)]
    t = time.perf_counter()
    subprocess.run(cmd, check=True)
    dt = time.perf_counter() - t
    import json

    return dt, json.loads(out.read_text())


def kernel_floor(update_s, runs=500):
    """The compiled flight's own cost, in this process: one chunk of ``runs`` runs of the
    same campaign with the kernel's calls timed. Returns (the chunk's seconds, the kernel's
    seconds, the column-steps it flew (a column is one UAV of one run; the padding of the
    last call of a block counted, as it is paid))."""
    from designer.flight import dispersion as flight
    from designer.inputs.scenario import Scenario
    from designer.inputs.uncertainty import from_file
    from designer.sweeps.dispersion.campaign import job_of, run_chunk
    from designer.sweeps.rules import design

    sc = Scenario.from_toml(ROOT / "examples" / "paper_table1.toml")
    with tempfile.TemporaryDirectory() as folder:
        unc_file = Path(folder) / "uncertainty.toml"
        unc_file.write_text(UNCERTAINTY.format(update_s=update_s))
        unc = from_file(unc_file, [u.name for u in sc.uavs])
    job = job_of(design(sc, exact_needs=True), unc, 0)
    run_chunk(job, 0, 4)  # the kernel loaded
    block = flight._block(2)
    spent = [0.0, 0]

    class Timed:
        columns, kind = block.columns, block.kind

        def __call__(self, *args):
            t = time.perf_counter()
            out = block(*args)
            spent[0] += time.perf_counter() - t
            spent[1] += self.columns * flight.BLOCK_STEPS
            return out

    flight._BLOCKS[2] = Timed()
    try:
        t = time.perf_counter()
        run_chunk(job, 1, runs)
        chunk = time.perf_counter() - t
    finally:
        flight._BLOCKS[2] = block
    return chunk, spent[0], spent[1]


def on_dask(runs, workers, update_s):
    import resource

    from designer.sweeps.tables.build import local_cluster

    print(f"load before: {os.getloadavg()}")
    with local_cluster(workers) as cluster, tempfile.TemporaryDirectory() as folder:
        dt, data = dispersion_process(runs, workers, folder, dask=cluster.scheduler_address,
                                      update_s=update_s)
    rss = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    lp = data["loss_probability"]
    print(f"designer dispersion --dask, {runs} runs (guidance update {update_s} s) on a local "
          f"cluster of {workers} workers "
          f"(whole process): {dt:.1f} s, {runs / dt:.1f} runs/s; the command's peak memory "
          f"{rss:.0f} MB")
    print(f"loss {100 * lp['estimate']:.3f}% (95% CI {100 * lp['low']:.3f}-"
          f"{100 * lp['high']:.3f}%), worst ratio {data['worst_separation_ratio']:.4f}")
    print(f"load after: {os.getloadavg()}")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=10_000)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--solves", type=int, default=400)
    ap.add_argument("--dask", type=int, metavar="N",
                    help="measure a campaign of N runs on a local Dask cluster instead")
    ap.add_argument("--update-s", type=float, default=0.01,
                    help="the guidance update of the error model (default 0.01 s, the goal's)")
    a = ap.parse_args()
    if a.dask:
        on_dask(a.dask, a.workers, a.update_s)
        return
    print(f"load before: {os.getloadavg()}")
    ref = bare_solves(a.solves)
    with tempfile.TemporaryDirectory() as folder:
        dt, data = dispersion_process(a.runs, a.workers, folder, update_s=a.update_s)
    ref2 = bare_solves(a.solves)
    ref_mean = 0.5 * (ref + ref2)
    lp = data["loss_probability"]
    print(f"{a.solves} bare IPOPT solves: {ref:.2f} s and {ref2:.2f} s "
          f"({1e3 * ref_mean / a.solves:.2f} ms a solve)")
    print(f"designer dispersion, {a.runs} runs on {a.workers} workers (whole process): "
          f"{dt:.2f} s ({1e3 * dt / a.runs:.2f} ms a run, wall)")
    print(f"ratio dispersion / solves: {dt / ref_mean:.2f} (goal <= 1)")
    chunk, kern, steps = kernel_floor(a.update_s)
    per_run = steps / 500
    floor = kern / 500 * a.runs / a.workers  # the kernel alone, the runs split evenly
    print(f"one 500-run chunk in this process: {chunk:.2f} s, of it the compiled flight "
          f"{kern:.2f} s ({100 * kern / chunk:.0f} %): {per_run:.0f} column-steps a run "
          f"(a column is one UAV of one run), {1e9 * kern / steps:.0f} ns a column-step")
    print(f"the compiled flight alone for {a.runs} runs on {a.workers} workers: "
          f"{floor:.1f} s, ratio {floor / ref_mean:.2f} to the solves")
    print(f"loss {100 * lp['estimate']:.2f}% (95% CI {100 * lp['low']:.2f}-"
          f"{100 * lp['high']:.2f}%), worst ratio {data['worst_separation_ratio']:.4f}")
    print(f"load after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
