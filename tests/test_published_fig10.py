"""The paper's phase 2 (section 4, Fig. 10): ``[phase2] switch = "paper"`` (issue 22, part 7).

Published values: the paper prints A: b0 = 0.2493, c = -16.4934; B: b0 = 0.2808, c = -11.781
(N = 4, b1 = 0.4), to 4-5 digits. examples/paper_fig10.toml builds them by the paper's
construction (c = (1 - N)*theta_P from the conflict point (15 km, 15 km), b0 from eq. (5) with
the heading continuous) at a switch at t = 31.296 s; the independent re-flight of docs/law.md
("Fly it yourself") checks what the result says of that phase 2.
"""

import json
import re
import tomllib
from pathlib import Path

import pytest

from designer import Scenario
from designer.cli import main
from designer.inputs.checks import ScenarioError
from designer.sweeps.rules import design

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "paper_fig10.toml"
#: The paper's printed phase-2 gains and their rounding (half a unit of the last digit).
PRINTED = {"A": (0.2493, -16.4934, 5e-5, 5e-5), "B": (0.2808, -11.781, 5e-5, 5e-4)}


@pytest.fixture(scope="module")
def fig10(tmp_path_factory):
    out = tmp_path_factory.mktemp("fig10") / "r.json"
    code = main(["design", str(EXAMPLE), "--out", str(out)])
    return code, json.loads(out.read_text("utf-8"))


def _refly():
    text = (ROOT / "docs" / "law.md").read_text("utf-8")
    (snippet,) = [t for t in re.findall(r"```python\n(.*?)```", text, re.S) if "def refly" in t]
    namespace = {"__name__": "docs_law_snippet"}
    exec(compile(snippet, "docs/law.md", "exec"), namespace)
    return namespace["refly"]


def test_the_four_printed_phase2_gains_are_reproduced(fig10):
    _, r = fig10
    for u in r["uavs"]:
        b0, c, tol_b0, tol_c = PRINTED[u["name"]]
        g = u["phase2"]["gains"]
        assert u["phase2"]["construction"] == "paper"
        assert (g["N"], g["b1"]) == (4.0, 0.4)
        assert g["b0"] == pytest.approx(b0, abs=tol_b0)
        assert g["c"] == pytest.approx(c, abs=tol_c)
        assert u["phase2"]["switch_time_s"] == 31.296


def test_the_papers_gains_exceed_the_example_limit_and_the_mission_says_so(fig10):
    """Flown independently, the paper's phase 2 arrives but starts at 7.6 g and 9.6 g (at the
    switch, about s*b1*b0/g0 from the decaying term) over the example's 6 g: exit 1."""
    code, r = fig10
    assert code == 1
    assert r["mission"]["success"] is False and r["mission"]["all_arrived"] is True
    assert "UAV A flies 7.6" in r["mission"]["message"] and "above its limit 6 g" \
        in r["mission"]["message"]
    flown = _refly()(r)  # both phases, DOP853 on 10 ms samples
    peaks = [u["phase2"]["peak_overload_g"] for u in r["uavs"]]
    assert peaks == pytest.approx([7.60, 9.63], abs=0.01)  # the designer's flight
    assert flown["peak_overload_g"] == pytest.approx(peaks, abs=0.02)  # the re-flight's
    for u in r["uavs"]:
        p = u["phase2"]
        s, g = p["speed_mps"], p["gains"]
        # at the switch the decaying term turns the heading at b1*b0 (the sight line barely
        # moves): the overload there is within 15 % of s*b1*b0/g0
        assert p["peak_overload_g"] == pytest.approx(s * g["b1"] * g["b0"] / 9.80665, rel=0.15)
        assert p["miss_at_target_m"] < 0.01
    (pair,) = flown["pairs"]
    assert pair["min_separation_m"] == pytest.approx(r["validation"]["min_separation_m"],
                                                     abs=0.5)


def test_the_designers_switch_time_gives_other_b0s_the_same_cs():
    """Without switch_time_s the paper's construction switches where the designer does
    (30.08 s): the c's stay the paper's (they depend on the conflict point alone), the b0's
    follow the heading there."""
    text = EXAMPLE.read_text("utf-8").replace("switch_time_s = 31.296\n", "")
    r = design(Scenario.from_dict(tomllib.loads(text)))
    for u in r.uavs:
        b0, c, _, tol_c = PRINTED[u.name]
        assert u.phase2.switch_time_s == pytest.approx(30.079, abs=1e-3)
        assert u.phase2.gains.c == pytest.approx(c, abs=tol_c)
        assert abs(u.phase2.gains.b0 - b0) > 0.01  # 0.2348 and 0.2620


def test_the_designer_at_the_papers_switch_time_stays_within_the_limit():
    text = EXAMPLE.read_text("utf-8").replace('switch = "paper"', 'switch = "designer"')
    r = design(Scenario.from_dict(tomllib.loads(text)))
    assert r.mission.success, r.mission.message
    for u in r.uavs:
        assert u.phase2.construction is None
        assert u.phase2.switch_time_s == 31.296
        assert u.phase2.peak_overload_g <= 6.0


def _scenario(extra, *, fleet=False, space=False, targets=True):
    z = ", 0.0" if space else ""
    tgt = 'target_m = [30000.0, 0.0' + z + ']\n' if targets else ""
    uav = ('[[uav]]\nposition_m = [{x}, 30000.0' + z + ']\nspeed_mps = 700.0\n'
           'heading_deg = {h}\nradius_m = 1500.0\nmax_overload_g = 6.0\n' + tgt)
    text = uav.format(x=0.0, h=-45.0) + uav.format(x=30000.0, h=225.0)
    if fleet:
        text += uav.format(x=90000.0, h=90.0)
    top = extra.startswith("phase2 =")  # a top-level key goes before the tables
    return Scenario.from_dict(tomllib.loads(extra + text if top else text + extra))


@pytest.mark.parametrize("kw, extra, message", [
    ({}, '[phase2]\nswitch = "Paper"\n', "phase2.switch"),
    ({}, "[phase2]\nswitch_time_s = -1.0\n", "phase2.switch_time_s"),
    ({}, "[phase2]\nswitch_at = 3.0\n", "phase2.switch_at"),
    ({}, "phase2 = 3\n", "phase2: must be a table"),
    ({"fleet": True}, '[phase2]\nswitch = "paper"\n', "this scenario is a fleet"),
    ({"space": True}, '[phase2]\nswitch = "paper"\n', "this scenario is a 3D pair"),
    ({"targets": False}, '[phase2]\nswitch = "paper"\n', "no [[uav]] has a target_m"),
])
def test_phase2_table_errors_name_the_key(kw, extra, message):
    with pytest.raises(ScenarioError, match=re.escape(message)):
        _scenario(extra, **kw)


def test_a_switch_before_the_pass_is_refused_with_the_reason(capsys, tmp_path):
    text = EXAMPLE.read_text("utf-8").replace("switch_time_s = 31.296", "switch_time_s = 20.0")
    path = tmp_path / "early.toml"
    path.write_text(text, "utf-8")
    assert main(["design", str(path)]) == 1
    first = capsys.readouterr().out.splitlines()[0]
    assert "MISSION FAILED: UAV A: phase2.switch_time_s = 20 s is before its t_reach and " \
           "the pair's closest approach (30.079 s)" in first
