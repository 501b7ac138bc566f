"""Benchmark of the pair design against one bare IPOPT solve (issue 11; not a test).

Every figure is measured interleaved with its reference in the same run (the machine is
shared: timings are noisy, ratios less so) and printed as a ratio:

- the reference: one bare IPOPT solve of the paper's UAV A problem (N = 4, b1 = 0.4 fixed),
  ``GainProgram.solve_ipopt`` on the whole NLP (:func:`reference`), from its first guess;
- the square problem by Newton (``GainProgram.solve``), and its gains against IPOPT's;
- the validation flight: RK4 (the default) and the precise DOP853, each against a DOP853 at
  rtol = atol = 1e-13 (scaled);
- the validated pair design, N and b1 fixed (paper_table1, no phase 2) and free
  (paper_free_gains), and with phase 2; a 3D pair (space_climb_through), without and with
  phase 2;
- the ``designer design`` process against ``python -c "import numpy, casadi"``;
- which kernels ran (the compiled library or CasADi's virtual machine, docs/speed.md), and
  the pair designs again with the library off (``DESIGNER_COMPILED=0``, in a second process
  running ``--pair-only``, with its own reference).

    python benchmarks/bench_design.py [--runs 20] [--pair-only]
"""

import argparse
import os
import statistics
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from designer import GainProgram, Scenario, calls, design  # noqa: E402
from designer.flight import fly  # noqa: E402
from designer.flight import validate as V  # noqa: E402
from designer.solver.problem import GainProblem  # noqa: E402

PAPER_A = GainProblem(speed_mps=989.95, aim_distance_m=27000.0, theta0_rad=0.0501,
                      psi0_rad=0.0, max_overload_g=6.0, N_bounds=(4.0, 4.0),
                      b1_bounds=(0.4, 0.4))


def reference(program):
    """The reference of every ratio: one bare IPOPT solve of PAPER_A from the designer's
    first guess, on the whole NLP (closing rows included) with the default options (the
    designer itself solves the lean NLP: designer.solver.transcription). It takes 9
    iterations; issue 11 quotes 25 iterations and ~50 ms for "the same NLP shape", which the
    code as it stood when the issue was filed does not reproduce (commit 98869b0: the same
    9 iterations, 11.6 ms, measured in this session)."""
    solver = program.full_solver(program.ipopt_solver)
    return lambda: program.solve_ipopt(PAPER_A, solver=solver)


def timed(f):
    t = time.perf_counter()
    out = f()
    return time.perf_counter() - t, out


def interleaved(runs, ref, cands):
    """Median times of ref and of each candidate, measured round-robin."""
    times = {k: [] for k in ["ref", *cands]}
    for _ in range(runs):
        times["ref"].append(timed(ref)[0])
        for k, f in cands.items():
            times[k].append(timed(f)[0])
    return {k: statistics.median(v) for k, v in times.items()}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=20)
    ap.add_argument("--pair-only", action="store_true",
                    help="only the reference and the pair designs (N and b1 fixed, with and "
                         "without phase 2)")
    args = ap.parse_args()
    print(f"load: {Path('/proc/loadavg').read_text().split()[:3]}")
    program = GainProgram.shared()
    bare = reference(program)
    ip = bare()
    if args.pair_only:
        return pair_only(args.runs, program, bare)
    print(f"reference: bare IPOPT solve of paper UAV A (N=4, b1=0.4): {ip.iterations} "
          f"iterations")

    # Newton on the square problem
    newton = program.solve(PAPER_A)
    gap = max(abs(getattr(newton.gains, k) - getattr(ip.gains, k)) for k in "N b0 b1 c".split())
    print(f"Newton gains vs IPOPT's: largest difference {gap:.1e} rad; "
          f"t_reach {abs(newton.t_reach_s - ip.t_reach_s):.1e} s")

    table1 = Scenario.from_toml(ROOT / "examples/paper_table1.toml")
    free = Scenario.from_toml(ROOT / "examples/paper_free_gains.toml")
    climb = Scenario.from_toml(ROOT / "examples/space_climb_through.toml")  # 3D, with targets
    r1 = design(table1, program=program, phase2=False)
    rf = design(free, program=program, phase2=False)
    uavs = [u.flown() for u in r1.uavs]
    req = r1.validation.required_separation_m
    design(table1, program=program)  # warm-up of phase 2
    design(climb, program=program)  # ... and of the 3D flights

    med = interleaved(args.runs, bare, {
        "newton": lambda: program.solve(PAPER_A),
        "flight rk4": lambda: fly(uavs, req),
        "pair fixed": lambda: design(table1, program=program, phase2=False),
        "pair fixed + phase 2": lambda: design(table1, program=program),
        "pair free": lambda: design(free, program=program, phase2=False),
        "3D pair fixed": lambda: design(climb, program=program, phase2=False),
        "3D pair fixed + phase 2": lambda: design(climb, program=program),
    })
    ref = med["ref"]
    print(f"\nbare IPOPT solve: {1e3 * ref:.2f} ms (median of {args.runs})")
    targets = {"pair fixed": 0.1, "pair free": 3.0}
    for k, t in med.items():
        if k == "ref":
            continue
        tgt = f"   target <= {targets[k]:g}" if k in targets else ""
        print(f"  {k:24s} {1e3 * t:8.2f} ms = {t / ref:6.3f} bare solves{tgt}")
    p2 = med["pair fixed + phase 2"] - med["pair fixed"]
    print(f"  phase 2 alone (difference) {1e3 * p2:8.2f} ms = {p2 / med['pair fixed']:6.2f} x "
          f"phase 1 (the pair fixed)   target <= 1")
    sv = rf.timings["solves"]
    print(f"  pair free: {rf.timings['rounds']} rounds, solves (s, iterations): "
          + ", ".join(f"({s * 1e3:.1f} ms, {i})" for s, i in sv))

    # accuracy of the flights against a tight DOP853
    print("\nflight accuracy against DOP853 at rtol = atol = 1e-13 (scaled):")
    for name, r in (("paper_table1", r1), ("paper_free_gains", rf)):
        us = [u.flown() for u in r.uavs]
        rq = r.validation.required_separation_m
        V.PRECISE_RTOL = V.PRECISE_ATOL = 1e-13
        tight = fly(us, rq, method="precise")
        V.PRECISE_RTOL = V.PRECISE_ATOL = 1e-12
        for m in ("rk4", "precise"):
            t, v = timed(lambda m=m, us=us, rq=rq: fly(us, rq, method=m))
            print(f"  {name:16s} {m:8s} {1e3 * t:7.2f} ms: min separation off by "
                  f"{abs(v.min_separation_m - tight.min_separation_m):.1e} m, peak by "
                  f"{max(abs(np.subtract(v.peak_overload_g, tight.peak_overload_g))):.1e} g"
                  f" (steps {v.steps})")

    # Newton vs IPOPT cold on the free problem's start (for the record)
    freeA = replace(PAPER_A, N_bounds=(1.5, 10.0), b1_bounds=(0.01, 5.0))
    t, s = timed(lambda: program.solve(freeA))
    print(f"\nfree UAV A alone: {1e3 * t:.1f} ms = {t / ref:.2f} bare solves, "
          f"{s.iterations} iterations, peak {s.peak_overload_g:.4f} g")

    # the process, twice: with bytecode cached (Python's default, and what `pip install .`
    # leaves: the modules are compiled once), and as this shell has it (this machine sets
    # PYTHONDONTWRITEBYTECODE=1: every run compiles the designer's modules from source)
    env_cached = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    cmd = [sys.executable, "-m", "designer", "design", str(ROOT / "examples/paper_table1.toml")]
    subprocess.run(cmd, check=True, capture_output=True, cwd=ROOT, env=env_cached)
    for label, env in (("bytecode cached", env_cached), ("as this shell runs it", None)):
        procs, bases = [], []
        for _ in range(10):
            bases.append(timed(lambda env=env: subprocess.run(
                [sys.executable, "-c", "import numpy, casadi"], check=True, env=env))[0])
            procs.append(timed(lambda env=env: subprocess.run(
                cmd, check=True, capture_output=True, cwd=ROOT, env=env))[0])
        b, p = statistics.median(bases), statistics.median(procs)
        flag = (env or os.environ).get("PYTHONDONTWRITEBYTECODE")
        print(f"`designer design paper_table1.toml` process, {label} "
              f"(PYTHONDONTWRITEBYTECODE={flag}): {p:.2f} s = {p / b:.2f} x "
              f"`python -c 'import numpy, casadi'` ({b:.2f} s)   target <= 2.5")
    kinds = sorted({f"{f.kind}" for f in program.kernels.values()})
    print(f"kernels: {calls.library() or 'no compiled library'}; the Newton residual ran "
          f"{'/'.join(kinds)}")
    env_vm = dict(os.environ, DESIGNER_COMPILED="0")
    out = subprocess.run([sys.executable, __file__, "--pair-only", "--runs", str(args.runs)],
                         check=True, capture_output=True, text=True, env=env_vm).stdout
    print("the same with the compiled library off (DESIGNER_COMPILED=0, another process):")
    print("\n".join("  " + line for line in out.splitlines() if "load" not in line))
    print(f"load: {Path('/proc/loadavg').read_text().split()[:3]}")


def pair_only(runs, program, bare):
    """The pair designs of paper_table1 against the reference (for the run with the library
    off)."""
    table1 = Scenario.from_toml(ROOT / "examples/paper_table1.toml")
    design(table1, program=program)
    med = interleaved(runs, bare, {
        "pair fixed": lambda: design(table1, program=program, phase2=False),
        "pair fixed + phase 2": lambda: design(table1, program=program),
    })
    ref = med["ref"]
    kind = program.kernels["square"].kind
    print(f"bare IPOPT solve: {1e3 * ref:.2f} ms; kernels: {kind}")
    for k in ("pair fixed", "pair fixed + phase 2"):
        print(f"{k:24s} {1e3 * med[k]:8.2f} ms = {med[k] / ref:6.3f} bare solves")


if __name__ == "__main__":
    main()
