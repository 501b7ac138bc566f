"""Properties over random fleets (issue 13): 3-8 UAVs converging on a region, mixed speeds,
radii, limits and importances, sometimes a non-cooperative intruder.

Every fleet either designs -- and then the independent n-body re-flight of the JSON
(tests/test_crosscheck_fleet.py) finds every pair at or beyond its required separation
(-0.1 %), every binding pair in the band, every peak within its limit -- or says why in a
sentence naming a UAV (status infeasible / validation_failed / solver_failed), never both
claimed and false. The campaign's status counts are asserted: at least 60 % of these
fleets (built to be resolvable: 1-4 g limits, conflicts a minute or more ahead) must design.
Default: 6 fleets (about 4 s); `-m slow`: 40.
"""

import json
import math

import numpy as np
import pytest
from test_crosscheck_fleet import refly

from designer import Scenario
from designer.files import dumps
from designer.gains.fleet import design_fleet


def random_fleet(rng, n):
    """n UAVs 20-35 km from the origin, each flying at a point within 3 km of it."""
    uavs, placed = [], []
    while len(uavs) < n:
        a = rng.uniform(0, 2 * math.pi)
        dist = rng.uniform(20000.0, 35000.0)
        p = np.array([dist * math.cos(a), dist * math.sin(a)])
        if any(np.hypot(*(p - q)) < 4000.0 for q in placed):
            continue
        aim = rng.uniform(-3000.0, 3000.0, 2)
        d = aim - p
        uav = {"name": f"U{len(uavs) + 1}", "position_m": [float(x) for x in p],
               "speed_mps": float(rng.uniform(150.0, 350.0)),
               "heading_rad": float(math.atan2(d[1], d[0])),
               "radius_m": float(rng.uniform(300.0, 800.0)),
               "max_overload_g": float(rng.uniform(1.0, 4.0)),
               "importance": float(rng.uniform(0.5, 3.0))}
        if len(uavs) == n - 1 and rng.uniform() < 0.2:
            uav["cooperative"] = False
        uavs.append(uav)
        placed.append(p)
    return {"name": f"random-{n}", "uav": uavs, "design": {"N": 4.0}}


def campaign(count, seed):
    rng = np.random.default_rng(seed)
    counts = {}
    for _ in range(count):
        doc = random_fleet(rng, int(rng.integers(3, 9)))
        r = design_fleet(Scenario.from_dict(doc))
        counts[str(r.status)] = counts.get(str(r.status), 0) + 1
        data = json.loads(dumps(r.to_dict()))
        if not r.success:
            assert r.message and any(u["name"] in r.message for u in doc["uav"]) or \
                "pair" in r.message or "allocation" in r.message, r.message
            continue
        if str(r.status) == "no_conflict":
            continue
        flown, peaks = refly(data)
        for p in data["validation"]["pairs"]:
            s = flown[tuple(p["uavs"])][0]
            req = p["required_separation_m"]
            assert s / req - 1.0 >= -0.001, (doc, p)
            assert s == pytest.approx(p["min_separation_m"], abs=1e-4 * req)
            if p["binding"]:
                assert s / req - 1.0 <= 0.005
        for u in data["uavs"]:
            assert peaks[u["name"]] <= u["max_overload_g"] + 1e-9
            if not u["cooperative"]:
                assert u["gains"] is None
    return counts


def test_random_fleets():
    counts = campaign(6, 20261213)
    print("random fleets:", counts)
    assert counts.get("designed", 0) + counts.get("no_conflict", 0) >= 0.6 * 6, counts


@pytest.mark.slow
def test_random_fleets_long():
    counts = campaign(40, 7)
    print("random fleets:", counts)
    assert counts.get("designed", 0) + counts.get("no_conflict", 0) >= 0.6 * 40, counts
