"""Geometry at the edges (issue 4, section 2): each encounter has a defined answer.

Either the design passes validation (CONTRACT.md section 4: tangency error within
[-0.001, 0.005], flown peaks within the limits) or ``success`` is false with a message that
says why -- never an exception, never gains presented as usable by a failed result.
"""

import json
import math
import os
from pathlib import Path

import numpy as np
import pytest

from designer import Scenario, design
from designer.cli import main
from designer.files import dumps
from models.cone import judge_conflict

BAND = (-0.001, 0.005)  # CONTRACT.md section 4
PAPER = Path(__file__).resolve().parents[1] / "examples" / "paper_table1.toml"
R = 1500.0


def scenario(pa, hdg_a, sa, pb, hdg_b, sb, *, ra=R, rb=R, g=6.0, share=0.5, side="auto",
             **design_keys):
    """A pair scenario; headings in degrees."""
    return Scenario.from_dict({
        "name": "edge",
        "uav": [
            {"name": "A", "position_m": list(map(float, pa)), "speed_mps": float(sa),
             "heading_deg": float(hdg_a), "radius_m": float(ra), "max_overload_g": float(g)},
            {"name": "B", "position_m": list(map(float, pb)), "speed_mps": float(sb),
             "heading_deg": float(hdg_b), "radius_m": float(rb), "max_overload_g": float(g)},
        ],
        "allocation": {"share": float(share), "side": side},
        "design": design_keys,
    })


def scenario_toml(path, s_text):
    path.write_text(s_text)
    return path


def check(result):
    """The common promise of every edge: a success that holds, or a failure that says so."""
    d = result.to_dict()
    text = dumps(d)  # serialisable without NaN
    assert json.loads(text)["success"] is result.success
    assert result.exit_code == (0 if result.success else 1)
    assert d["success"] is result.success and d["status"] == result.status
    assert isinstance(result.message, str) and result.message
    if result.success and result.status != "no_conflict":
        v = d["validation"]
        assert v["passed"] is True, v
        assert BAND[0] <= v["tangency_error"] <= BAND[1], v
        for peak, u in zip(v["peak_overload_g"], d["uavs"], strict=True):
            assert peak <= u["max_overload_g"], (peak, u["max_overload_g"])
        for u in d["uavs"]:
            assert u["gains"] is not None
            assert all(math.isfinite(x) for x in u["gains"].values())
    if not result.success:
        # no gains may be presented as usable: a UAV entry with gains belongs to a failed
        # result only next to an explanation in the top-level message
        assert d["success"] is False and result.message
        for u in d.get("uavs") or []:
            if u.get("gains") is not None:
                assert result.status in ("infeasible", "solver_failed", "validation_failed")
    return d


_cache = {}


def run(key, s):
    if key not in _cache:
        _cache[key] = design(s)
    return _cache[key]


# ---------------------------------------------------------------- the encounters
HEAD_ON = scenario([0, 0], 0, 700, [30000, 0], 180, 700)


def test_exactly_head_on_tie_goes_left():
    """v_AB on the line of sight: both tangents are equally near; CONTRACT.md: a tie goes left."""
    r = run("head_on", HEAD_ON)
    d = check(r)
    assert r.success and r.status == "designed"
    assert d["allocation"]["side"] == "left"
    c = d["conflict"]
    assert c["unavoided_miss_m"] == pytest.approx(0.0, abs=1e-6)
    # left = counter-clockwise: the tangent direction of A's relative velocity lies above the
    # line of sight (which is +x here)
    tangent = d["allocation"]["tangent_rad"]
    assert 0.0 < math.remainder(tangent - c["line_of_sight_rad"], 2 * math.pi) < math.pi / 2


def test_head_on_right_when_asked():
    r = design(scenario([0, 0], 0, 700, [30000, 0], 180, 700, side="right"))
    d = check(r)
    assert r.success and d["allocation"]["side"] == "right"
    assert math.remainder(d["allocation"]["tangent_rad"], 2 * math.pi) < 0.0


def test_tail_chase_small_relative_speed():
    """A overtakes B at 10 m/s relative speed: a slow, gentle manoeuvre."""
    r = design(scenario([0, 0], 0, 710, [20000, 0], 0, 700))
    d = check(r)
    assert d["conflict"]["relative_speed_mps"] == pytest.approx(10.0)
    assert r.success


@pytest.mark.parametrize("dv", [1.0, 0.1, 0.001])
@pytest.mark.parametrize("gains", [{}, {"N": 4.0, "b1": 0.4}], ids=["free", "paper"])
def test_tail_chase_crawling_relative_speed(dv, gains):
    """Down to 1 mm/s relative speed (a 200-day closing): a design, and a gentle one.

    The campaign found two faults here: the first guess of the peak carried an absolute
    1e-3 g (1e4 times the scale of such a turn), and the validation sampled 20 times a
    second over 2e7 s. Both fixed; with N, b1 free the continuation starts at the low
    corner of the bounds for such slow encounters.
    """
    r = design(scenario([0, 0], 0, 700.0 + dv, [20000, 100], 0, 700, **gains), phase2=False)
    d = check(r)
    assert r.success, r.message
    assert d["conflict"]["relative_speed_mps"] == pytest.approx(dv)
    # the relative velocity turns by less than the cone's half-angle alpha, at a rate of at
    # most alpha * b1 (b1 = 0.4, or the gentler free optimum): n <= dv * alpha * 0.4 / g0
    alpha = d["conflict"]["cone_half_angle_rad"]
    assert max(d["validation"]["peak_overload_g"]) <= dv * alpha * 0.4 / 9.80665


def test_equal_velocities_no_conflict(tmp_path, capsys):
    s = scenario([0, 0], 45, 700, [20000, 0], 45, 700)
    r = design(s)
    d = check(r)
    assert r.success and r.status == "no_conflict"
    assert d["conflict"]["in_conflict"] is False
    assert "no conflict" in r.message
    assert all(u["gains"] is None for u in d["uavs"])
    # through the command line: exit 0
    p = tmp_path / "same.toml"
    p.write_text(EQUAL_TOML)
    out = tmp_path / "r.json"
    assert main(["design", str(p), "--out", str(out)]) == 0
    assert json.loads(out.read_text())["status"] == "no_conflict"
    capsys.readouterr()


EQUAL_TOML = """
[[uav]]
position_m = [0.0, 0.0]
speed_mps = 700.0
heading_deg = 45.0
radius_m = 1500.0
max_overload_g = 6.0
[[uav]]
position_m = [20000.0, 0.0]
speed_mps = 700.0
heading_deg = 45.0
radius_m = 1500.0
max_overload_g = 6.0
"""


def test_already_within_r_sum_is_too_late(tmp_path, capsys):
    """CONTRACT.md section 5: infeasible -> exit 1, the result file written with the reason."""
    r = design(scenario([0, 0], 0, 700, [2000, 0], 180, 700))
    d = check(r)
    assert not r.success and r.status == "too_late"
    assert "too late" in r.message
    assert not any((u.get("gains") is not None) for u in d["uavs"])
    # the geometry is still reported: range, closing, and no cone (NaN: null in the JSON)
    c = d["conflict"]
    assert c["in_conflict"] is True and c["range_m"] == pytest.approx(2000.0)
    assert c["time_to_contact_s"] == 0.0 and c["relative_speed_mps"] == pytest.approx(1400.0)
    assert json.loads(dumps(d))["conflict"]["cone_half_angle_rad"] is None
    assert [u["name"] for u in d["uavs"]] == ["A", "B"]
    assert all("too late" in u["message"] for u in d["uavs"])
    p = tmp_path / "late.toml"
    p.write_text(EQUAL_TOML.replace("[20000.0, 0.0]", "[2000.0, 0.0]"))
    out = tmp_path / "r.json"
    assert main(["design", str(p), "--out", str(out)]) == 1
    written = json.loads(out.read_text())
    assert written["success"] is False and "too late" in written["message"]
    capsys.readouterr()


def test_touching_at_t0_is_too_late():
    r = design(scenario([0, 0], 0, 700, [3000, 0], 180, 700))
    check(r)
    assert not r.success and r.status == "too_late"


def straight_line_miss(pa, va, pb, vb):
    """Independent closest approach of two straight lines: (miss, closing?)."""
    d = np.subtract(pb, pa, dtype=float)
    w = np.subtract(va, vb, dtype=float)
    ww = float(w @ w)
    if ww == 0.0:
        return float(np.hypot(*d)), False
    t = float(d @ w) / ww
    if t <= 0.0:
        return float(np.hypot(*d)), False
    return float(np.hypot(*(d - w * t))), True


@pytest.mark.parametrize("crossing_deg", [180.0, 150.0, 120.0, 90.0, 45.0])
@pytest.mark.parametrize("factor", [1 - 1e-3, 1 - 1e-6, 1 + 1e-6, 1 + 1e-3])
def test_miss_near_r_sum_matches_the_cone(crossing_deg, factor):
    """The cone judgement agrees with the straight-line miss just inside and just outside."""
    r_sum = 2 * R
    va = 700.0 * np.array([1.0, 0.0])
    vb = 650.0 * np.array([math.cos(math.radians(crossing_deg)),
                           math.sin(math.radians(crossing_deg))])
    w = va - vb
    u = w / np.hypot(*w)
    n = np.array([-u[1], u[0]])
    pa = np.array([0.0, 0.0])
    pb = pa + 30000.0 * u + factor * r_sum * n  # B's miss vector is factor*r_sum off the line
    miss, closing = straight_line_miss(pa, va, pb, vb)
    assert miss == pytest.approx(factor * r_sum, rel=1e-9)
    c = judge_conflict(pa, va, pb, vb, R, R)
    assert c.in_conflict == (closing and miss < r_sum)
    assert c.unavoided_miss_m == pytest.approx(miss, rel=1e-9)


@pytest.mark.parametrize("factor", [1 - 1e-6, 1 + 1e-6], ids=["just-inside", "just-outside"])
def test_miss_near_r_sum_design(factor):
    s = scenario([0, 0], 0, 700, [30000, factor * 2 * R], 180, 700)
    r = design(s)
    d = check(r)
    assert d["conflict"]["in_conflict"] is (factor < 1)
    assert r.success
    assert r.status == ("designed" if factor < 1 else "no_conflict")


def test_diverging_no_conflict(capsys, tmp_path):
    r = design(scenario([0, 0], 180, 700, [30000, 0], 0, 700))
    d = check(r)
    assert r.success and r.status == "no_conflict" and d["conflict"]["in_conflict"] is False


def test_cone_half_angle_near_half_pi():
    """Range just above r_A + r_B: the turn cannot be flown; a clear 'cannot'."""
    r = design(scenario([0, 0], 0, 700, [3010, 0], 180, 700))
    d = check(r)
    assert d["conflict"]["cone_half_angle_rad"] > 1.4
    assert not r.success and r.status == "infeasible"
    assert "needs" in r.message and "limit" in r.message
    assert all(u["gains"] is None for u in d["uavs"])


def test_very_long_range():
    r = design(scenario([0, 0], 0, 700, [200000, 0], 180, 700))
    check(r)
    assert r.success and r.status == "designed"


def test_tiny_radii():
    r = design(scenario([0, 0], 0, 700, [30000, 0], 180, 700, ra=0.01, rb=0.01))
    check(r)
    assert r.success


def test_huge_radii():
    r = design(scenario([0, 0], 0, 700, [300000, 0], 180, 700, ra=50000, rb=50000))
    check(r)
    assert r.success


@pytest.mark.parametrize("share", [0.0, 1.0])
def test_share_zero_and_one_one_uav_flies_straight(share):
    r = design(scenario([0, 0], 0, 700, [30000, 0], 170, 700, share=share))
    d = check(r)
    assert r.success and r.status == "designed"
    straight = 1 if share == 1.0 else 0  # share is A's: share 1 -> B straight
    u = d["uavs"][straight]
    assert u["gains"]["b0"] == 0.0
    assert u["peak_overload_g"] == 0.0
    assert d["validation"]["peak_overload_g"][straight] == pytest.approx(0.0, abs=1e-9)
    other = d["uavs"][1 - straight]
    assert other["gains"]["b0"] != 0.0 and other["peak_overload_g"] > 0.0


def test_limit_too_low_is_infeasible():
    r = design(scenario([0, 0], 0, 700, [30000, 0], 180, 700, g=0.01))
    d = check(r)
    assert not r.success and r.status == "infeasible"
    assert "needs" in r.message
    assert all(u["gains"] is None for u in d["uavs"])


def _without_timings(text):
    d = json.loads(text)
    d.pop("reproducible", None)
    for u in d["uavs"]:
        for s in (u.get("solver"), (u.get("phase2") or {}).get("solver")):
            if s:
                s.pop("solve_time_s", None)
    return json.dumps(d)


def test_same_input_same_numbers():
    """Two runs agree on every number except the measured solve times."""
    a = dumps(run("head_on", HEAD_ON).to_dict())
    b = dumps(design(HEAD_ON).to_dict())
    assert _without_timings(a) == _without_timings(b)


def test_same_input_byte_identical_json(tmp_path):
    """`--reproducible`: two processes (own hash seeds, own solver builds), the same bytes.

    Without it the result keeps CONTRACT.md's ``solver.solve_time_s``, a wall-clock time.
    """
    import subprocess
    import sys

    src = tmp_path / "s.toml"
    src.write_text(PAPER.read_text())
    outs = []
    for k, seed in enumerate(("1", "2")):
        out = tmp_path / f"r{k}.json"
        subprocess.run([sys.executable, "-m", "designer", "design", str(src), "--out", str(out),
                        "--reproducible"], check=True, capture_output=True,
                       env={**os.environ, "PYTHONHASHSEED": seed})
        outs.append(out.read_bytes())
    assert outs[0] == outs[1]
    d = json.loads(outs[0])
    assert d["reproducible"] is True and d["success"] is True
    assert all(u["solver"]["solve_time_s"] is None for u in d["uavs"])
    assert all(u["phase2"]["solver"]["solve_time_s"] is None for u in d["uavs"])
    # the default keeps the measured times (CONTRACT.md section 4), and the same numbers
    assert main(["design", str(src), "--out", str(tmp_path / "t.json")]) == 0
    timed = json.loads((tmp_path / "t.json").read_text())
    assert all(u["solver"]["solve_time_s"] > 0 for u in timed["uavs"])
    assert _without_timings(json.dumps(timed)) == _without_timings(outs[0].decode())
