"""Fleet designs against the fleet size: n UAVs on a circle, each flying to the antipodal point.

Prints, for n = 2, 4, 8, 16, 32 (radius 30 km, 300 m/s, safety radius 750 m, 3 g, N = 4, b1
free in its bounds: with b1 = 0.4 fixed the 32-ring would need 3.65 g, the law's initial
turn rate b0*b1 being set by the 15 deg each UAV must turn), the wall time of one whole
design (allocation, gains, n-body flight, re-aiming rounds), the rounds, the binding pairs,
the least pair separation / required, the largest peak overload, and the growth exponent
of the time between successive sizes (log(t2/t1) / log(n2/n1)). Reference: the first
size's time. Run:

    python benchmarks/bench_fleet.py [--sizes 2 4 8 16 32]
"""

import argparse
import math
import time

from designer import GainProgram, Scenario
from designer.gains.fleet import design_fleet


def circle_swap(n, radius_m=30000.0, speed_mps=300.0, safety_m=750.0, limit_g=3.0):
    uavs = []
    for k in range(n):
        a = 2 * math.pi * k / n
        uavs.append({"name": f"U{k + 1}", "position_m": [radius_m * math.cos(a),
                                                          radius_m * math.sin(a)],
                     "speed_mps": speed_mps,
                     "heading_rad": math.remainder(a + math.pi, 2 * math.pi),
                     "radius_m": safety_m,
                     "max_overload_g": limit_g})
    # (n = 2 is a pair for `designer design`; design_fleet, called directly, takes it as a
    # fleet of two)
    return Scenario.from_dict({"name": f"circle-swap-{n}", "uav": uavs, "design": {"N": 4.0}})


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--sizes", type=int, nargs="+", default=[2, 4, 8, 16, 32])
    args = ap.parse_args()
    GainProgram.shared()  # built once, outside the timings
    print(f"{'n':>4} {'time (s)':>9} {'x first':>8} {'growth':>7} {'rounds':>7} "
          f"{'binding':>8} {'least ratio':>12} {'peak (g)':>9}  status")
    first, prev = None, None
    for n in args.sizes:
        sc = circle_swap(n)
        t0 = time.perf_counter()
        r = design_fleet(sc)
        dt = time.perf_counter() - t0
        first = first or dt
        growth = "" if prev is None else f"{math.log(dt / prev[1]) / math.log(n / prev[0]):.2f}"
        peak = max((u.peak_overload_g or 0.0) for u in r.uavs) if r.uavs else float("nan")
        ratio = r.least_ratio()
        print(f"{n:>4} {dt:>9.2f} {dt / first:>8.1f} {growth:>7} "
              f"{r.allocation.get('refine_rounds', '-'):>7} "
              f"{sum(p.binding for p in r.pairs):>8} "
              f"{'-' if ratio is None else format(ratio, '.5f'):>12} {peak:>9.3f}  {r.status}")
        prev = (n, dt)


if __name__ == "__main__":
    main()
