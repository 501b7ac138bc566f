"""Figures of issue 22, part 6: 3D figures fly phase 2, the fleet plot marks intruders and
names the other pairs, angle axes show degrees without offset notation, identical A/B
curves stay visible. Headless (Agg)."""

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pytest  # noqa: E402

from designer.cli import main  # noqa: E402
from designer.gains.result import as_result  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def designed(tmp_path, example):
    out = tmp_path / f"{example}.json"
    assert main(["design", str(ROOT / "examples" / f"{example}.toml"), "--out", str(out)]) == 0
    return json.loads(out.read_text())


def test_3d_figures_fly_phase_2(tmp_path):
    from designer.output import space_plots

    result = as_result(designed(tmp_path, "space_climb_through"))
    h = space_plots._history(result)
    arrivals = [u.phase2.arrival_time_s for u in result.uavs]
    assert h.t_s[-1] >= max(arrivals)  # before: stopped at ~113 s
    for i, u in enumerate(result.uavs):
        # the return peak the result states (0.76 g for A), sampled at 12000 points over the
        # mission: within 2 % (the peak is at the switch and decays as exp(-b1 t))
        want = max(u.peak_overload_g, u.phase2.peak_overload_g)
        assert h.overload_g[i].max() == pytest.approx(want, rel=0.02)
    fig, ax = space_plots.plot_space_overload(result, history=h)
    a, b = ax.get_lines()[0], ax.get_lines()[2]  # the A and B curves (limits between)
    assert a.get_linestyle() != b.get_linestyle()
    plt.close(fig)
    fig, axes = space_plots.plot_space_angles(result, history=h)
    fig.canvas.draw()
    assert all(ax.yaxis.get_offset_text().get_text() == "" for ax in axes)
    plt.close(fig)


def test_pair_angle_axes_have_no_offset_and_identical_curves_differ_in_style(tmp_path):
    from designer.output import plots

    result = as_result(designed(tmp_path, "paper_table1"))
    tracks = plots.fly_mission(result)
    for make in (plots.plot_sight_angles, plots.plot_headings):
        fig, axes = make(result, tracks=tracks)
        fig.canvas.draw()
        for ax in fig.axes:
            assert ax.yaxis.get_offset_text().get_text() == ""
        plt.close(fig)
    fig, ax = plots.plot_overload(result, tracks=tracks)
    curves = [ln for ln in ax.get_lines() if ln.get_label().startswith("UAV ")]
    assert len(curves) == 2 and curves[0].get_linestyle() != curves[1].get_linestyle()
    plt.close(fig)


def test_the_fleet_plot_marks_intruders_and_names_the_other_pairs(tmp_path):
    from designer.output import fleet_plots

    result = designed(tmp_path, "fleet_intruder")
    fig, ax = fleet_plots.plot_fleet_trajectories(result)
    labels = ax.get_legend_handles_labels()[1]
    intruders = [u["name"] for u in result["uavs"] if not u["cooperative"]]
    assert intruders
    for name in intruders:
        assert f"{name} (intruder, not cooperative)" in labels
    plt.close(fig)
    result = designed(tmp_path, "fleet_circle_swap_eight")
    fig, ax = fleet_plots.plot_fleet_separations(result)
    labels = ax.get_legend_handles_labels()[1]
    other = [x for x in labels if x.startswith("other pairs: ")]
    names = {f"{p['uavs'][0]}-{p['uavs'][1]}" for p in result["validation"]["pairs"]
             if not p["binding"]}
    assert len(other) == 1  # one legend entry for them all, naming them
    listed = other[0][len("other pairs: "):].split(" and ")[0].split(", ")
    assert listed and set(listed) <= names  # every pair it names is a non-binding pair
    plt.close(fig)
