"""CLI: `designer design` on fleets -- exit codes, the result file, the summary (issue 13)."""

import json
import math
from pathlib import Path

import pytest

from designer.cli import main

ROOT = Path(__file__).resolve().parents[1]


def ring(n, *, radius_m=30000.0, speed_mps=300.0, safety_m=750.0, limit_g=3.0, b1=0.4):
    uavs = "".join(
        f'[[uav]]\nposition_m = [{radius_m * math.cos(2 * math.pi * k / n)!r}, '
        f'{radius_m * math.sin(2 * math.pi * k / n)!r}]\nspeed_mps = {speed_mps}\n'
        f"heading_rad = {math.remainder(2 * math.pi * k / n + math.pi, 2 * math.pi)!r}\n"
        f"radius_m = {safety_m}\n"
        f"max_overload_g = {limit_g}\n\n" for k in range(n))
    return f'name = "ring-{n}"\n\n{uavs}[design]\nN = 4.0\nb1 = {b1}\n'


def test_fleet_example_designs_and_writes_schema_3(tmp_path, capsys):
    out = tmp_path / "r.json"
    assert main(["design", str(ROOT / "examples" / "fleet_roundabout_four.toml"),
                 "--out", str(out)]) == 0
    text = capsys.readouterr().out
    data = json.loads(out.read_text())
    assert data["schema"] == "designer.design/3" and data["status"] == "designed"
    assert len(data["validation"]["pairs"]) == 6
    # the summary: a line per UAV, the pairs in conflict or binding, PASSED
    for name in "ABCD":
        assert any(line.startswith(f"{name} ") for line in text.splitlines())
    assert "binding, in conflict at t0" in text and "flown: PASSED" in text


def test_fleet_whose_limit_binds_says_who_for_which_pair_and_how_many_g(tmp_path, capsys):
    """32 UAVs on a 30 km circle with b1 = 0.4 fixed: each must turn 15 deg and the law's
    initial turn rate b0*b1 then needs about 3.65 g of a 3 g limit (benchmarks/bench_fleet.py
    designs the same ring with b1 free at 0.67 g)."""
    sc = tmp_path / "ring.toml"
    sc.write_text(ring(32))
    out = tmp_path / "r.json"
    assert main(["design", str(sc), "--out", str(out)]) == 1
    data = json.loads(out.read_text())
    assert data["status"] == "infeasible" and not data["success"]
    assert "UAV A needs 3.6" in data["message"] and "(limit 3 g)" in data["message"]
    assert "for its conflict with" in data["message"]
    # a swarm's counts are reported on a failure too (issue 23): the ring's 32 UAVs can all
    # reach each other, and every pair of opposite UAVs is in conflict at t0 (at least 16)
    screening = data["allocation"]["screening"]
    assert screening["reachable_pairs"] == screening["all_pairs"] == 32 * 31 // 2
    assert screening["conflicts_t0"] >= 16 and screening["clusters"] == 1
    a = data["uavs"][0]
    assert a["needed_overload_g"] == pytest.approx(3.65, abs=0.02) and a["gains"] is None


def test_intruders_in_conflict_with_each_other_cannot_be_helped(tmp_path):
    sc = tmp_path / "s.toml"
    sc.write_text(ring(3).replace("max_overload_g = 3.0\n",
                                  "max_overload_g = 3.0\ncooperative = false\n", 2))
    out = tmp_path / "r.json"
    assert main(["design", str(sc), "--out", str(out)]) == 1
    data = json.loads(out.read_text())
    assert data["status"] == "infeasible" and "neither UAV cooperates: (A, B)" in data["message"]


def test_fleet_already_too_close_and_fleet_without_conflict(tmp_path):
    close = tmp_path / "close.toml"
    close.write_text(ring(3, radius_m=800.0))  # 1.39 km apart, 1.5 km required
    out = tmp_path / "r.json"
    assert main(["design", str(close), "--out", str(out)]) == 1
    assert json.loads(out.read_text())["status"] == "too_late"
    apart = tmp_path / "apart.toml"
    apart.write_text(ring(3).replace("heading_rad", "heading_deg = 0.0\n#"))
    assert main(["design", str(apart), "--out", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["status"] == "no_conflict" and all(u["gains"] is None for u in data["uavs"])
    assert data["validation"]["least_separation_ratio"] > 1.0


def test_reproducible_fleet_json(tmp_path, capsys):
    path = str(ROOT / "examples" / "fleet_three_converging.toml")
    texts = []
    for _ in range(2):
        assert main(["design", path, "--json", "--reproducible"]) == 0
        texts.append(capsys.readouterr().out)
    assert texts[0] == texts[1] and '"reproducible": true' in texts[0]
