"""A swarm's joint allocation on a working set of its rows (designer.solver.allocation,
issue 23): the NLP holds only the pairs near their cones, grown by every pair an optimum
brings near, so its build and solves follow the conflicts, not the reachable pairs.

Checked against an independent evaluation of the cone condition (the angle between each
pair's new relative velocity and its line of sight at least its cone half-angle, by numpy's
arccos, not the NLP's row) over EVERY reachable pair, and against the NLP with every row.
The working set is forced on a 64-UAV random airspace (1207 reachable pairs) by lowering
its threshold, as it is used above 1000 rows.
"""

import sys
from pathlib import Path

import numpy as np
import pytest

import designer.solver.allocation as al
from designer.flight.screening import reachable_pairs

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from bench_swarm import random_airspace  # noqa: E402


@pytest.fixture(scope="module")
def airspace():
    sc = random_airspace(64)
    p = np.array([u.position_m for u in sc.uavs])
    v = np.array([u.velocity_mps for u in sc.uavs])
    r = np.array([u.radius_m for u in sc.uavs])
    return p, v, r, reachable_pairs(p, np.linalg.norm(v, axis=1), r)


def _angles(p, v, r, pairs, new):
    """Each pair's (angle of u to the line of sight, cone half-angle), independently."""
    out = []
    for i, j in pairs:
        d, u = p[j] - p[i], new[i] - new[j]
        ang = np.arccos(np.clip(u @ d / (np.linalg.norm(u) * np.linalg.norm(d)), -1.0, 1.0))
        out.append((ang, np.arcsin(min((r[i] + r[j]) / np.linalg.norm(d), 1.0))))
    return np.array(out)


def test_the_working_set_optimum_keeps_every_reachable_pair_clear(airspace, monkeypatch):
    p, v, r, pairs = airspace
    monkeypatch.setattr(al, "WORKING_SET_MIN_ROWS", 100)
    alloc = al.Allocator(p, v, r, pairs=pairs, warm=True)
    assert alloc.working and len(alloc.work) < len(pairs) // 2  # a real working set
    a = alloc.solve()
    assert a.success, a.message
    assert "working set of" in a.message
    ang = _angles(p, v, r, pairs, a.velocities_mps)
    # every reachable pair outside its cone (1e-7 rad: IPOPT's tolerance on the rows)
    assert np.all(ang[:, 0] >= ang[:, 1] - 1e-7)
    bind = {pairs.index(b) for b in a.binding}
    assert bind and np.allclose(ang[sorted(bind), 0], ang[sorted(bind), 1], atol=1e-6)
    # every UAV keeps its speed
    assert np.linalg.norm(a.velocities_mps, axis=1) == pytest.approx(
        np.linalg.norm(v, axis=1), rel=1e-9)
    # a re-aiming round (wider cones on the binding pairs) on the same working set
    b = alloc.solve({k: 1e-3 for k in a.binding})
    assert b.success
    ang_b = _angles(p, v, r, pairs, b.velocities_mps)
    widened = np.array([1e-3 if k in set(a.binding) else 0.0 for k in pairs])
    assert np.all(ang_b[:, 0] >= ang_b[:, 1] + widened - 1e-7)


def test_the_working_set_finds_an_optimum_as_good_as_every_row(airspace, monkeypatch):
    """The NLP is not convex: both are local optima, and the rows left out are inactive at
    the working set's. On this airspace they are the same optimum (measured: 147 of 1207
    rows, the same 11 binding pairs, the velocities equal to rounding); on the 256-UAV
    airspace of benchmarks/bench_swarm.py the working set's (784 of 6954 rows) was 36 %
    cheaper, the NLP with every row having ended in another local optimum."""
    p, v, r, pairs = airspace
    full = al.Allocator(p, v, r, pairs=pairs, warm=True).solve()
    monkeypatch.setattr(al, "WORKING_SET_MIN_ROWS", 100)
    work = al.Allocator(p, v, r, pairs=pairs, warm=True).solve()
    cost = [float(np.sum((x.velocities_mps - v) ** 2)) for x in (work, full)]
    assert cost[0] <= cost[1] * (1.0 + 1e-6)
    assert set(work.binding) == set(full.binding)
    assert work.velocities_mps == pytest.approx(full.velocities_mps, abs=1e-6)


@pytest.mark.slow  # ~30 s: a 91-UAV design twice over
def test_a_design_falls_back_to_every_row_when_the_working_set_optimum_cannot_be_flown(
        monkeypatch):
    """On this 91-UAV airspace the working set (its margin 0.05) ended, before the re-aiming
    fix of docs/fleets.md step 5 (a pair shown too close times the turns), in another local
    optimum than every row's, one that turned U52 by 116 deg, beyond what the offset law can
    fly (its gain design infeasible). The fleet design then designs again from its first
    round with every row. The fix removed that path here (and in 100 random airspaces of
    40-97 UAVs and 15 of 110-200 none takes it), so the failure is injected: the first gain
    design made on the working set's optimum is reported failed, as U52's was. The design
    must then give up its working set, and be the design made with every row from the start
    (to the bit), validated by its own flight (every reachable pair at or beyond its
    separation). Measured: with a margin of 0.1 the working set's optimum flew here, but
    the 1024-UAV benchmark took 10 rounds and 162 s instead of 6 and 65 s."""
    from dataclasses import replace

    import designer.gains.fleet as fleet
    from designer.sweeps.rules import design

    monkeypatch.setattr(al, "WORKING_MARGIN", 0.05)
    calls = []
    every_row = al.Allocator.every_row
    monkeypatch.setattr(al.Allocator, "every_row",
                        lambda self: calls.append(len(self.work)) or every_row(self))
    real = fleet.design_uav
    injected = []

    def first_fails(*args, **kw):
        d = real(*args, **kw)
        if injected:
            return d
        injected.append(d.name)
        return replace(d, solution=replace(d.solution, success=False, status="injected",
                                           gains=None), explanation="injected failure")

    monkeypatch.setattr(fleet, "design_uav", first_fails)
    r = design(random_airspace(91, seed=5))
    assert r.success, r.message
    assert len(injected) == 1
    assert len(r.pairs) == 1765  # the reachable pairs, every one flown
    assert len(calls) == 1 and calls[0] < len(r.pairs)  # it had a working set, gave it up
    assert all(p.min_separation_m >= p.required_separation_m * (1 - 1e-3) for p in r.pairs)
    monkeypatch.setattr(fleet, "design_uav", real)
    monkeypatch.setattr(al, "WORKING_SET_MIN_ROWS", 10**9)  # every row from the start
    alone = design(random_airspace(91, seed=5))
    assert r.to_dict(reproducible=True) == alone.to_dict(reproducible=True)
