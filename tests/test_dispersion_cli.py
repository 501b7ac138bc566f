"""``designer dispersion`` and the ``[uncertainty]`` table (docs/dispersion.md): the file's
layout (CONTRACT.md section 8), exit codes, refusals naming the key."""

import json
import re
import tomllib

import pytest
from example_results import EXAMPLES, design_text

from designer.cli import main
from designer.inputs.checks import ScenarioError
from designer.inputs.scenario import Scenario
from designer.inputs.uncertainty import from_file

PAPER = EXAMPLES / "paper_table1.toml"


def _scenario_with(tmp_path, extra, uav_extra=""):
    text = PAPER.read_text()
    if uav_extra:
        text = text.replace('name = "A"\n', f'name = "A"\n{uav_extra}\n', 1)
    p = tmp_path / "s.toml"
    p.write_text(text + "\n" + extra)
    return p


def test_uncertainty_table_and_overrides(tmp_path):
    s = Scenario.from_toml(_scenario_with(
        tmp_path, "[uncertainty]\nlag_s = 0.3\nposition_sigma_m = 20.0\nwind_mps = 5.0\n",
        uav_extra="lag_s = 0.7"))
    u = s.uncertainty
    assert u.of("A").lag_s == 0.7 and u.of("B").lag_s == 0.3
    assert u.of("A").position_sigma_m == 20.0 and u.wind_mps == 5.0 and u.update_s == 0.01
    plain = Scenario.from_toml(PAPER)
    assert plain.uncertainty.zero and not plain.uncertainty.declared
    assert s.design == plain.design  # the design is untouched
    assert [(u.name, u.radius_m, u.speed_mps) for u in s.uavs] == \
        [(u.name, u.radius_m, u.speed_mps) for u in plain.uavs]


@pytest.mark.parametrize(("extra", "uav_extra", "message"), [
    ("[uncertainty]\nlag = 0.3\n", "", "uncertainty.lag: unknown key"),
    ("[uncertainty]\nposition_sigma_m = -1.0\n", "", "uncertainty.position_sigma_m: must be"),
    ("[uncertainty]\nspeed_error = 0.9\n", "", "uncertainty.speed_error: must be"),
    ("[uncertainty]\nnoncompliance = true\n", "", "uncertainty.noncompliance: must be a number"),
    ("", "lag_s = -2.0", "uav[1].lag_s: must be"),
    ("", "wind_mps = 3.0", "uav[1].wind_mps: unknown key"),
    ("[uncertainty]\nupdate_s = 0.0\n", "", "uncertainty.update_s: must be"),
])
def test_bad_uncertainty_is_refused_naming_the_key(tmp_path, extra, uav_extra, message):
    with pytest.raises(ScenarioError, match=re.escape(message)):
        Scenario.from_toml(_scenario_with(tmp_path, extra, uav_extra))


def test_robust_keys_need_an_uncertainty(tmp_path):
    text = PAPER.read_text().replace("[design]\n", "[design]\nloss_probability = 0.01\n")
    p = tmp_path / "r.toml"
    p.write_text(text)
    with pytest.raises(ScenarioError, match="design.loss_probability: a robust design needs"):
        Scenario.from_toml(p)
    p.write_text(text.replace("loss_probability = 0.01", "loss_probability = 1.5")
                 + "\n[uncertainty]\nlag_s = 0.1\n")
    with pytest.raises(ScenarioError, match="design.loss_probability: must be"):
        Scenario.from_toml(p)


def test_uncertainty_file(tmp_path):
    f = tmp_path / "u.toml"
    f.write_text('[uncertainty]\nspeed_error = 0.02\n[[uav]]\nname = "B"\nspeed_error = 0.05\n')
    u = from_file(f, ["A", "B"])
    assert u.of("A").speed_error == 0.02 and u.of("B").speed_error == 0.05
    f.write_text('[uncertainty]\n[[uav]]\nname = "Z"\nlag_s = 1.0\n')
    with pytest.raises(ScenarioError, match=r"uav\[1\]\.name: must name a UAV"):
        from_file(f, ["A", "B"])


@pytest.mark.parametrize("figures", [False, pytest.param(True, marks=pytest.mark.slow)])
def test_command_writes_the_contract_layout(tmp_path, capsys, figures):
    result = tmp_path / "r.json"
    result.write_text(design_text("paper_table1"))
    unc = tmp_path / "u.toml"
    unc.write_text("[uncertainty]\nlag_s = 0.3\nposition_sigma_m = 20.0\nspeed_error = 0.02\n"
                   "update_s = 0.05\n")
    out = tmp_path / "d.json"
    figs = tmp_path / "figs"
    code = main(["dispersion", str(PAPER), "--runs", "6", "--seed", "3", "--result",
                 str(result), "--uncertainty", str(unc), "--out", str(out),
                 *(["--figures", str(figs)] if figures else [])])
    assert code == 0
    d = json.loads(out.read_text())
    assert d["schema"] == "designer.dispersion/1" and d["runs"] == 6 and d["seed"] == 3
    assert d["law_end"] == "range" and d["uncertainty"]["lag_s"] == 0.3
    lp = d["loss_probability"]
    assert 0.0 <= lp["low"] <= lp["estimate"] <= lp["high"] <= 1.0
    (pair,) = d["pairs"]
    assert pair["uavs"] == ["A", "B"]
    assert set(pair["separation_ratio_quantiles"]) == {"0.001", "0.01", "0.5"}
    q = pair["separation_ratio_quantiles"]
    assert pair["worst_separation_ratio"] <= q["0.001"] <= q["0.01"] <= q["0.5"]
    assert {"0.5", "0.99", "max"} <= set(d["peak_overload_g"]["A"])
    assert d["peak_overload_g"]["A"]["max"] <= 6.0 * (1 + 1e-9)  # the lag holds the limit
    assert set(d["arrival_miss_m"]) == {"A", "B"}
    # alone (its partner straight) each UAV of the paper pair makes about half the
    # separation (issue 21, measured independently: 0.502)
    assert [a["uav"] for a in d["alone"]] == ["A", "B"]
    assert all(a["separation_ratio"] == pytest.approx(0.502, abs=0.002) for a in d["alone"])
    if figures:
        assert sorted(p.name for p in figs.iterdir()) == [
            "dispersion_fan.png", "dispersion_margin.png", "dispersion_pass.png",
            "dispersion_ratio.png"]
    assert "loss of separation" in capsys.readouterr().out


@pytest.mark.parametrize(("args", "message"), [
    (["--runs", "0"], "--runs: must be in"),
    (["--workers", "0"], "--workers: must be >= 1"),
    (["--dask", "nowhere"], "--dask: expected a scheduler address"),
    (["--seed", "-1"], "--seed: must be >= 0"),
])
def test_bad_usage_exits_2_writing_nothing(tmp_path, capsys, args, message):
    out = tmp_path / "d.json"
    assert main(["dispersion", str(PAPER), "--out", str(out), *args]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1
    assert not out.exists()


def test_a_campaign_too_big_for_the_memory_is_refused_at_once(tmp_path, capsys,
                                                               monkeypatch):
    """10^8 runs of the pair need 4 GB for the quantiles (5 values of 8 bytes a run):
    refused with what it needs and what fits, before any design, with 1 GiB available."""
    from designer.sweeps.dispersion import campaign

    assert campaign.summary_bytes(2, 10**8) == 8 * 10**8 * 5
    assert campaign.summary_bytes(8, 1) == 8 * (28 + 16)
    monkeypatch.setattr(campaign, "available_memory", lambda: 2**30)
    out = tmp_path / "d.json"
    assert main(["dispersion", str(PAPER), "--out", str(out), "--runs", "100000000"]) == 2
    err = capsys.readouterr().err.strip()
    assert "need 3.7 GiB" in err and "fly at most 13421772 runs" in err, err
    assert not out.exists()


def test_doc_example_tables_load():
    """docs/dispersion.md's TOML blocks are scenarios with the uncertainty they describe."""
    from pathlib import Path

    page = (Path(__file__).resolve().parents[1] / "docs" / "dispersion.md").read_text()
    blocks = page.split("```toml\n")[1:]
    u = Scenario.from_dict(tomllib.loads(blocks[0].split("```")[0])).uncertainty
    assert u.of("A").lag_s == 0.5 and u.of("B").lag_s == 0.3 and u.of("B").speed_error == 0.02
    r = Scenario.from_dict(tomllib.loads(blocks[1].split("```")[0])).uncertainty
    assert r.loss_probability == 0.01 and r.dispersion_runs == 4000


def _children_of(pid):
    import os

    out = set()
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat", "rb") as fh:
                    fields = fh.read().rsplit(b")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid and fields[0] != b"Z":
                out.add(int(entry))
    return out


@pytest.mark.slow  # a real process, its workers and an interrupt
def test_interrupt_writes_nothing_and_leaves_no_worker(tmp_path):
    import signal
    import subprocess
    import sys
    import time

    unc = tmp_path / "u.toml"
    unc.write_text("[uncertainty]\nposition_sigma_m = 20.0\n")
    out = tmp_path / "d.json"
    proc = subprocess.Popen([sys.executable, "-m", "designer", "dispersion", str(PAPER),
                             "--runs", "4000", "--workers", "2", "--uncertainty", str(unc),
                             "--out", str(out)], stderr=subprocess.PIPE, text=True)
    workers = set()
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and len(workers) < 2:
        workers |= {p for p in _children_of(proc.pid)}
        time.sleep(0.2)
    time.sleep(2.0)  # the workers are flying
    workers |= _children_of(proc.pid)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "interrupted" in err and not out.exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".tmp-")]
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and any(os_exists(p) for p in workers):
        time.sleep(0.1)
    assert workers and not [p for p in workers if os_exists(p)]


def os_exists(pid):

    try:
        with open(f"/proc/{pid}/stat", "rb") as fh:
            return fh.read().rsplit(b")", 1)[1].split()[0] != b"Z"
    except OSError:
        return False


def test_a_result_of_another_scenario_is_refused(tmp_path, capsys):
    # (review) the paper's design flown under crossing_unequal's name was accepted: only the
    # names were compared
    r = tmp_path / "r.json"
    assert main(["design", str(EXAMPLES / "paper_table1.toml"), "--out", str(r)]) == 0
    capsys.readouterr()
    out = tmp_path / "d.json"
    assert main(["dispersion", str(EXAMPLES / "crossing_unequal.toml"), "--result", str(r),
                 "--runs", "10", "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "is not a design of this scenario: UAV A's initial_position_m" in err
    assert not out.exists()
    assert main(["dispersion", str(EXAMPLES / "paper_table1.toml"), "--result", str(r),
                 "--runs", "10", "--out", str(out), "--quiet"]) == 0


def test_noise_without_lag_is_warned(tmp_path, capsys):
    unc = tmp_path / "u.toml"
    unc.write_text("[uncertainty]\nposition_sigma_m = 20.0\n")
    out = tmp_path / "d.json"
    main(["dispersion", str(EXAMPLES / "paper_table1.toml"), "--uncertainty", str(unc),
          "--runs", "10", "--out", str(out)])
    assert "white navigation noise with lag_s = 0 for A, B" in capsys.readouterr().err
    unc.write_text("[uncertainty]\nposition_sigma_m = 20.0\nlag_s = 0.1\n")
    main(["dispersion", str(EXAMPLES / "paper_table1.toml"), "--uncertainty", str(unc),
          "--runs", "10", "--out", str(out)])
    assert "lag_s = 0" not in capsys.readouterr().err
