"""Swarms: fleet designs of many UAVs against their number (issue 23).

Two families, each timed as one whole design (screening, allocation, gains, the n-body
validation, the re-aiming rounds), GainProgram built once outside the timings:

- random airspaces at a fixed density: one UAV per ``--area`` km² (default 175) in a square,
  random headings, 200-300 m/s, 500 m radii, 3 g, no two within 3 km at t0, seeded;
  n = 16, 32, 64, ... up to ``--max-n`` (default 1024);
- circle swaps (40 km ring, 300 m/s, 500 m radii, 3 g), every UAV flying to the antipodal
  point: the densest case there is (every pair meets at the centre), up to ``--max-swap``
  (128 on a 40 km ring are 982 m apart, within the 1000 m two radii need: too late at t0,
  which the design says at once; ``--swap-ring-km`` widens the ring).

Prints per n the wall time, the counts (conflicts at t0, reachable pairs, clusters, binding
pairs), the least separation ratio, the status, and the growth exponent fitted by least
squares to log(time) against log(n) over the sizes run (and between successive sizes).
Goals (issue 23): 128 UAVs <= 120 s, 1024 UAVs <= 15 min on 2 cores, exponent <= 1.3 for the
random airspaces. Run::

    python benchmarks/bench_swarm.py [--max-n 256] [--max-swap 64] [--workers 2] [--skip-swaps]
"""

import argparse
import math
import os
import time

import numpy as np

from designer import GainProgram, Scenario


def random_airspace(n, *, area_km2=175.0, seed=23, min_gap_m=3000.0, min_warning_s=60.0):
    """n UAVs in a square of n * area_km2: random headings, 200-300 m/s, 500 m radii, 3 g;
    no two within min_gap_m at t0, and no pair whose straight lines touch (1 km) sooner
    than min_warning_s (such a pair is beyond any 3 g turn: 3 km apart head-on at 500 m/s
    closing is 4 s from contact; drawn again, so that every airspace can be designed)."""
    rng = np.random.default_rng(seed + n)
    side = math.sqrt(n * area_km2) * 1000.0
    p, v = np.zeros((0, 2)), np.zeros((0, 2))
    speeds = []
    while len(p) < n:
        q = rng.uniform(0.0, side, 2)
        s, h = rng.uniform(200.0, 300.0), rng.uniform(-math.pi, math.pi)
        w = s * np.array([math.cos(h), math.sin(h)])
        if len(p):
            d = p - q
            if np.min(np.hypot(d[:, 0], d[:, 1])) < min_gap_m:
                continue
            u = w - v  # relative velocity of the new one
            uu = np.maximum(np.einsum("ij,ij->i", u, u), 1e-300)
            t_ca = np.einsum("ij,ij->i", d, u) / uu
            miss = np.hypot(*(d - u * t_ca[:, None]).T)
            if np.any((t_ca > 0) & (t_ca < min_warning_s + 10.0) & (miss < 1000.0)):
                continue
        p, v = np.vstack([p, q]), np.vstack([v, w])
        speeds.append((s, h))
    uavs = [{"name": f"U{k + 1}", "position_m": [float(p[k, 0]), float(p[k, 1])],
             "speed_mps": float(s), "heading_rad": float(h), "radius_m": 500.0,
             "max_overload_g": 3.0} for k, (s, h) in enumerate(speeds)]
    return Scenario.from_dict({"name": f"random-{n}", "uav": uavs, "design": {"N": 4.0}})


def circle_swap(n, *, radius_m=20000.0, speed_mps=300.0, safety_m=500.0, limit_g=3.0):
    """n UAVs on a 40 km ring, each flying to the antipodal point (bench_fleet's swap)."""
    from bench_fleet import circle_swap as swap

    return swap(n, radius_m=radius_m, speed_mps=speed_mps, safety_m=safety_m, limit_g=limit_g)


def _exponent(rows):
    if len(rows) < 2:
        return float("nan")
    x = np.log([r[0] for r in rows])
    y = np.log([r[1] for r in rows])
    return float(np.polyfit(x, y, 1)[0])


def _run(label, sizes, make, workers):
    from designer.gains.fleet import design_fleet

    print(f"\n{label}")
    print(f"{'n':>5} {'time (s)':>9} {'growth':>7} {'t0 confl':>8} {'reachable':>9} "
          f"{'clusters':>8} {'binding':>8} {'rounds':>6} {'least ratio':>11}  status")
    rows, prev = [], None
    for n in sizes:
        sc = make(n)
        t0 = time.perf_counter()
        r = design_fleet(sc, workers=workers)
        dt = time.perf_counter() - t0
        counts = r.counts()
        growth = "" if prev is None else f"{math.log(dt / prev[1]) / math.log(n / prev[0]):.2f}"
        ratio = r.least_ratio()
        print(f"{n:>5} {dt:>9.1f} {growth:>7} {counts['conflicts']:>8} "
              f"{counts['reachable_pairs']:>9} {counts['clusters']:>8} "
              f"{counts['binding_pairs']:>8} {r.allocation.get('refine_rounds', '-')!s:>6} "
              f"{'-' if ratio is None else format(ratio, '.5f'):>11}  {r.status}", flush=True)
        rows.append((n, dt))
        prev = (n, dt)
    print(f"fitted growth exponent (log t vs log n, n = {rows[0][0]}..{rows[-1][0]}): "
          f"{_exponent(rows):.2f}")
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--max-n", type=int, default=1024, help="largest random airspace")
    ap.add_argument("--min-n", type=int, default=16, help="smallest random airspace")
    ap.add_argument("--max-swap", type=int, default=128, help="largest circle swap")
    ap.add_argument("--area", type=float, default=175.0, help="km² per UAV")
    ap.add_argument("--workers", type=int, default=1, help="processes for the clusters")
    ap.add_argument("--swap-ring-km", type=float, default=40.0, help="the swaps' ring diameter")
    ap.add_argument("--skip-swaps", action="store_true")
    ap.add_argument("--skip-random", action="store_true")
    args = ap.parse_args()
    print(f"load: {os.getloadavg()}, cores: {os.cpu_count()}, workers: {args.workers}")
    GainProgram.shared()  # built once, outside the timings
    if not args.skip_random:
        sizes = []
        n = args.min_n
        while n <= args.max_n:
            sizes.append(n)
            n *= 2
        rows = _run(f"random airspaces, one UAV per {args.area:g} km²", sizes,
                    lambda n: random_airspace(n, area_km2=args.area), args.workers)
        for n, dt in rows:
            goal = 120.0 if n == 128 else (900.0 if n == 1024 else None)
            if goal:
                print(f"  n = {n}: {dt:.1f} s = {dt / goal:.2f} x the goal of {goal:g} s")
    if not args.skip_swaps:
        sizes = [s for s in (8, 16, 32, 64, 128) if s <= args.max_swap]
        _run(f"circle swaps, {args.swap_ring_km:g} km ring", sizes,
             lambda n: circle_swap(n, radius_m=500.0 * args.swap_ring_km), args.workers)


if __name__ == "__main__":
    main()
