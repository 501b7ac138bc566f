"""Figures from a result file (issue 5, section 2) and the examples that draw them."""

import json
import os
import subprocess
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from designer import (  # noqa: E402
    FeasibilityResult,
    Scenario,
    design,  # noqa: E402
)
from designer.cli import main  # noqa: E402
from designer.files import dumps  # noqa: E402
from designer.gains.mission import fly_mission  # noqa: E402
from designer.output.plots import (  # noqa: E402
    FIGURES,
    plot_feasibility,
    plot_overload,
    plot_trajectories,
    write_figures,
)

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def paper_json(tmp_path_factory):
    data = design(Scenario.from_toml(EXAMPLES / "paper_table1.toml")).to_dict()
    path = tmp_path_factory.mktemp("result") / "result.json"
    path.write_text(dumps(data))
    return path, json.loads(path.read_text())


def test_cli_writes_every_figure(paper_json, tmp_path, capsys):
    path, _ = paper_json
    out = tmp_path / "figs"
    assert main(["plot", str(path), "--out", str(out)]) == 0
    files = sorted(p.name for p in out.iterdir())
    assert files == sorted(f"{name}.png" for name in FIGURES)  # no temporary files left
    for name in FIGURES:
        blob = (out / f"{name}.png").read_bytes()
        assert blob.startswith(PNG_MAGIC) and len(blob) > 10_000
    assert "mission.png" in capsys.readouterr().out


@pytest.mark.parametrize("fmt, magic", [("svg", b"<?xml"), ("pdf", b"%PDF")])
def test_other_formats(paper_json, tmp_path, fmt, magic):
    path, _ = paper_json
    assert main(["plot", str(path), "--out", str(tmp_path), "--format", fmt]) == 0
    for name in FIGURES:
        assert (tmp_path / f"{name}.{fmt}").read_bytes().startswith(magic)


def test_bad_input_exit_2(tmp_path, capsys):
    missing = tmp_path / "none.json"
    assert main(["plot", str(missing), "--out", str(tmp_path / "f")]) == 2
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    assert main(["plot", str(bad), "--out", str(tmp_path / "f")]) == 2
    other = tmp_path / "other.json"
    other.write_text(json.dumps({"schema": "something/1"}))
    assert main(["plot", str(other), "--out", str(tmp_path / "f")]) == 2
    err = capsys.readouterr().err
    assert "cannot read" in err and "invalid JSON" in err and "not a design result" in err
    assert not (tmp_path / "f").exists()


def test_pass_is_tangent_near_15_15(paper_json):
    """Fig. 9: the circles at the closest approach touch near (15 km, 15 km)."""
    _, data = paper_json
    tracks = fly_mission(data)
    t_ca = data["validation"]["time_of_closest_approach_s"]
    a, b = tracks["A"].at(t_ca), tracks["B"].at(t_ca)
    # the samples are 0.05 s apart: interpolation is within a metre of the flown separation
    assert np.hypot(*(a - b)) == pytest.approx(data["validation"]["min_separation_m"], abs=2.0)
    assert np.allclose((a + b) / 2, [15000.0, 15000.0], atol=300.0)
    fig, ax = plot_trajectories(data, tracks=tracks)
    assert len(ax.patches) == 2  # both safety circles
    assert ax.get_xlabel() == "x (km)" and "paper-table1" in ax.get_title()
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert any("UAV A" in s for s in labels) and any("unavoided" in s for s in labels)
    dashed = [ln for ln in ax.get_lines() if ln.get_linestyle() == "--"]
    assert len(dashed) == 2
    plt.close(fig)


def test_overload_on_given_axes_decays_from_its_peak(paper_json):
    _, data = paper_json
    fig, ax = plt.subplots()
    fig2, ax2 = plot_overload(data, ax=ax)
    assert fig2 is fig and ax2 is ax
    a = ax.get_lines()[0]
    t, n = a.get_xdata(), a.get_ydata()
    early = t < data["uavs"][0]["t_reach_s"]
    assert n[early][0] == pytest.approx(n[early].max())  # the peak is at t0, then decays
    assert n[early][-1] < 0.1 * n[early][0]
    assert ax.get_ylabel() == "overload n (g)"
    plt.close(fig)


def test_feasibility_plot():
    rows = [{"share": s, "peak_A_g": 5 * s, "limit_A_g": 3.0, "peak_B_g": 5 * (1 - s),
             "limit_B_g": 4.0} for s in np.linspace(0, 1, 11)]
    sweep = FeasibilityResult(intervals=[[0.2, 0.6]], ends=[], rows=rows, message="demo",
                              evaluations=11, shares=[r["share"] for r in rows])
    fig, ax = plot_feasibility(sweep, name="demo")
    assert len(ax.patches) == 1 and "demo" in ax.get_title()
    plt.close(fig)


def test_result_without_phase2(tmp_path):
    """A design without targets (schema 1) still draws: the mission figure shows phase 1."""
    data = design(Scenario.from_toml(EXAMPLES / "paper_table1.toml")).to_dict()
    for u in data["uavs"]:
        u.pop("phase2", None)
    data.pop("mission", None)
    data["schema"] = "designer.design/1"
    written = write_figures(data, tmp_path)
    assert all(p.stat().st_size > 10_000 for p in written.values())


@pytest.mark.parametrize("script", ["plot_paper.py",  # the others with -m slow (6 s each)
                                    pytest.param("plot_two_thirds.py", marks=pytest.mark.slow),
                                    pytest.param("plot_crossing.py", marks=pytest.mark.slow)])
def test_examples_run_headless(script, tmp_path):
    env = {**os.environ, "MPLBACKEND": "Agg"}
    env.pop("DISPLAY", None)
    proc = subprocess.run([sys.executable, str(EXAMPLES / script), str(tmp_path)], env=env,
                          capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "PASSED" in proc.stdout and "arrives" in proc.stdout
    for name in FIGURES:
        assert (tmp_path / f"{name}.png").stat().st_size > 10_000
