"""CLI: results that once misled (issue 10, "Results that mislead"), and the command line's
own help.

- plot of a failed design exited 0 and drew "the tangent pass": it now exits 1 (figures still
  written, titled NOT DESIGNED) unless --allow-failed;
- the design summary showed the avoidance's peak only: phase 2, the arrivals and the whole
  mission's peak per UAV follow;
- "needs 6.227 g" was still infeasible at 6.2345 g: the figure is the least limit the
  designer then accepts, worded "needs 3.0514 g for share 0.55 (limit 3 g)";
- the feasibility table gave the tangency error as a fraction, every other line in percent;
- the report showed two arrival times without saying which is which;
- figures of a very long flight asked for hundreds of GiB: the samples are capped;
- ``designer`` alone lists every command; ``--version``.
"""

import json
import tomllib
from pathlib import Path

import pytest

from designer.cli import main

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
PAPER = EXAMPLES / "paper_table1.toml"
LIMITED = EXAMPLES / "feasibility_paper.toml"


@pytest.fixture(scope="module")
def infeasible_json(tmp_path_factory):
    d = tmp_path_factory.mktemp("infeasible")
    sc = d / "s.toml"
    sc.write_text(PAPER.read_text().replace("max_overload_g = 6.0", "max_overload_g = 2.0", 1))
    out = d / "r.json"
    assert main(["design", str(sc), "--out", str(out)]) == 1
    return sc, out


def test_plot_of_a_failed_design_exits_1_unless_allowed(infeasible_json, tmp_path, capsys,
                                                        monkeypatch):
    _, result = infeasible_json
    assert main(["plot", str(result), "--out", str(tmp_path / "f")]) == 1
    out = capsys.readouterr().out
    assert "not a design" in out and "--allow-failed" in out
    assert len(list((tmp_path / "f").glob("*.png"))) == 5  # drawn all the same
    import designer.output.plots as plots

    monkeypatch.setattr(plots, "write_figures", lambda *a, **k: {})  # drawn above already
    assert main(["plot", str(result), "--out", str(tmp_path / "g"), "--allow-failed"]) == 0


def test_figures_of_a_failed_design_say_so(infeasible_json):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from designer.gains.loading import load_result
    from designer.output.plots import plot_trajectories

    fig, ax = plot_trajectories(load_result(infeasible_json[1]))
    try:
        assert "NOT DESIGNED (infeasible)" in ax.get_title()
        assert "the tangent pass" not in ax.get_title()
        labels = ax.get_legend_handles_labels()[1]
        assert "UAV A flown (not a design)" in labels
    finally:
        plt.close(fig)


def test_summary_shows_phase2_and_the_mission_peaks(capsys):
    assert main(["design", str(PAPER)]) == 0
    out = capsys.readouterr().out
    lines = out.splitlines()
    i = lines.index("phase 2, back to the targets (the law on each UAV's own heading):")
    a, b = lines[i + 2].split(), lines[i + 3].split()
    assert a[0] == "A" and a[-1] == "3.420" and a[-3] == "63.89"  # peak, arrival
    assert b[0] == "B" and b[-1] == "4.172" and b[-3] == "57.79"
    assert lines[-1] == ("mission: peak overload over both phases A 3.420 g (limit 6 g), "
                         "B 4.172 g (limit 6 g); all UAVs arrive")


def test_the_needed_figure_is_accepted_and_one_below_is_not(tmp_path, capsys):
    from dataclasses import replace

    from designer import Scenario
    from designer.sweeps.rules import design

    def with_limit_of_a(scenario, g):
        a, *others = scenario.uavs
        return replace(scenario, uavs=(replace(a, max_overload_g=g), *others))

    sc = tmp_path / "s.toml"
    sc.write_text(LIMITED.read_text().replace("share = 0.5", "share = 0.55"))
    assert main(["design", str(sc), "--out", str(tmp_path / "r.json")]) == 1
    result = json.loads((tmp_path / "r.json").read_text())
    need = result["uavs"][0]["needed_overload_g"]
    assert result["message"] == f"UAV A needs {need:g} g for share 0.55 (limit 3 g)"
    assert need > 3.04  # the figure before re-aiming was 3.040: too low
    scenario = Scenario.from_toml(sc)
    assert design(with_limit_of_a(scenario, need)).success
    assert not design(with_limit_of_a(scenario, round(need - 1e-4, 4))).success
    assert "needs" in capsys.readouterr().out


def test_feasibility_table_gives_the_tangency_error_in_percent(capsys):
    assert main(["feasibility", str(LIMITED), "--shares", "0.5:0.5:0.1"]) == 0
    head, row = capsys.readouterr().out.splitlines()[:2]
    assert "tang. (%)" in head
    assert float(row.split()[8]) == pytest.approx(0.15, abs=0.12)  # percent, not 0.0015


def test_report_labels_both_arrival_times(tmp_path):
    from designer import Scenario
    from designer.output.report import render
    from designer.sweeps.rules import design

    html = render(design(Scenario.from_toml(PAPER)), {})
    assert "law ends (s)" in html and "arrival at target (s)" in html
    assert "total time (s)" not in html and ">arrival (s)<" not in html


def test_figures_of_a_very_long_flight_are_capped():
    """Two UAVs at 1 mm/s 10 km apart: a pass of 5e6 s, once sampled at 20 per second."""
    from designer import Scenario
    from designer.output.plots import MAX_SAMPLES, fly_mission, samples_per_s
    from designer.sweeps.rules import design

    text = (PAPER.read_text().replace("speed_mps = 700.0", "speed_mps = 0.001")
            .replace("radius_m = 1500.0", "radius_m = 500.0"))
    data = tomllib.loads(text)
    for u in data["uav"]:
        u.pop("target_m", None)
    result = design(Scenario.from_dict(data))
    assert result.success, result.message
    assert samples_per_s(result) < 0.01
    tracks = fly_mission(result)
    for tr in tracks.values():
        assert tr.t_s.size < 3 * MAX_SAMPLES
        assert tr.t_s[-1] > 1e6


def test_figures_of_an_ordinary_flight_keep_20_per_second(tmp_path):
    from designer.gains.loading import load_result
    from designer.output.plots import samples_per_s

    result = load_result(ROOT / "tests" / "data" / "before_house" /
                         "design_paper_table1.json")
    assert samples_per_s(result) == 20.0


def test_no_command_lists_every_command(capsys):
    assert main([]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    for name in ("design", "feasibility", "table", "plot", "report"):
        assert name in err


def test_version(capsys):
    from designer import __version__

    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == f"designer {__version__}"
