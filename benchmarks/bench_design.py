"""Benchmark of the core design on the paper example (not a test).

Prints the median time per stage over repeated runs: model build, each IPOPT solve with its
iteration count, refinement rounds, validation, the whole design (import excluded), and the
wall time of a whole ``designer design`` process.

    python benchmarks/bench_design.py [--runs 30] [SCENARIO ...]
"""

import argparse
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from designer import GainProgram, Scenario, design  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("scenarios", nargs="*", default=[
        str(ROOT / "examples/paper_table1.toml"), str(ROOT / "examples/paper_free_gains.toml")])
    ap.add_argument("--runs", type=int, default=30)
    args = ap.parse_args()

    builds = []
    for _ in range(3):
        t = time.perf_counter()
        GainProgram()
        builds.append(time.perf_counter() - t)
    print("model build (SX, RK4 60 steps, nlpsol): median "
          f"{1e3 * statistics.median(builds):.0f} ms "
          f"over {len(builds)}")
    program = GainProgram.shared()
    for path in args.scenarios:
        sc = Scenario.from_toml(path)
        design(sc, program=program)  # warm-up
        totals, rounds, vals, first, later = [], [], [], [], []
        for _ in range(args.runs):
            r = design(sc, program=program)
            totals.append(r.timings["total_s"])
            rounds.append(r.timings["rounds"])
            vals.extend(r.timings["validations"])
            s = r.timings["solves"]
            first.extend(s[:2])
            later.extend(s[2:])
        print(f"\n{Path(path).name}: success={r.success}, tangency error "
              f"{100 * r.data['validation']['tangency_error']:+.3f}%")
        print(f"  whole design (solves + refinement + validation): median "
              f"{1e3 * statistics.median(totals):.1f} ms over {args.runs} runs")
        print(f"  refinement rounds: median {statistics.median(rounds):g}")
        first_ms = 1e3 * statistics.median(t for t, _ in first)
        print(f"  first-round IPOPT solve: median {first_ms:.1f} ms, "
              f"{statistics.median(i for _, i in first):g} iterations")
        if later:
            print(f"  re-aimed (warm-started) IPOPT solve: median "
                  f"{1e3 * statistics.median(t for t, _ in later):.1f} ms, "
                  f"{statistics.median(i for _, i in later):g} iterations")
        print(f"  validation (solve_ivp DOP853): median {1e3 * statistics.median(vals):.1f} ms")
    procs = []
    for _ in range(5):
        t = time.perf_counter()
        subprocess.run([sys.executable, "-m", "designer", "design", args.scenarios[0]],
                       check=True, capture_output=True, cwd=ROOT)
        procs.append(time.perf_counter() - t)
    print(f"\nwhole `designer design {Path(args.scenarios[0]).name}` process: median "
          f"{statistics.median(procs):.2f} s over {len(procs)}")


if __name__ == "__main__":
    main()
