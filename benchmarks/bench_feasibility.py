"""Feasibility sweeps against one bare IPOPT solve (issue 11; not a test).

``feasibility`` on the paper's case (examples/feasibility_paper.toml: N = 4, b1 = 0.4 fixed)
and on the same case with N and b1 free, each measured interleaved with the reference (one
bare IPOPT solve of the paper's UAV A, as in bench_design.py) and printed with the number of
designs it made. Issue 11 quotes 5.8 s (fixed) and 7.2 s (free) before, "a few times faster"
wanted.

    python benchmarks/bench_feasibility.py [--runs 3]
"""

import argparse
import statistics
import sys
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench_design import reference, timed  # noqa: E402

from designer import GainProgram, Scenario, feasibility  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=3)
    args = ap.parse_args()
    print(f"load: {Path('/proc/loadavg').read_text().split()[:3]}")
    program = GainProgram.shared()
    bare = reference(program)
    fixed = Scenario.from_toml(ROOT / "examples/feasibility_paper.toml")
    free = replace(fixed, design=replace(fixed.design, N=None, b1=None))
    cases = {"fixed": fixed, "free": free}
    for sc in cases.values():  # warm-up: every solver built
        feasibility(sc, program=program)
    times = {k: [] for k in ("ref", *cases)}
    last = {}
    for _ in range(args.runs):
        refs = [timed(bare)[0] for _ in range(5)]
        times["ref"].append(statistics.median(refs))
        for k, sc in cases.items():
            t, last[k] = timed(lambda sc=sc: feasibility(sc, program=program))
            times[k].append(t)
    ref = statistics.median(times["ref"])
    print(f"bare IPOPT solve: {1e3 * ref:.2f} ms")
    before = {"fixed": 5.8, "free": 7.2}
    for k in cases:
        t = statistics.median(times[k])
        r = last[k]
        print(f"  feasibility {k:5s}: {t:6.2f} s = {t / ref:7.1f} bare solves, "
              f"{r.evaluations} designs ({1e3 * t / r.evaluations:.1f} ms each); "
              f"{before[k] / t:.1f}x faster than the issue's {before[k]} s; "
              f"intervals {[[round(a, 4), round(b, 4)] for a, b in r.intervals]}")
    print(f"load: {Path('/proc/loadavg').read_text().split()[:3]}")


if __name__ == "__main__":
    main()
