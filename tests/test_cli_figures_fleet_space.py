"""Figures of fleets and 3D pairs (issues 12 and 13): every figure written, headless, with
what it must show (checked on the artists, not by eye)."""

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import pytest  # noqa: E402
from conftest import example_path  # noqa: E402

from designer import Scenario, design  # noqa: E402
from designer.output.fleet_plots import (  # noqa: E402
    FLEET_FIGURES,
    plot_fleet_separations,
    plot_fleet_trajectories,
    write_fleet_figures,
)
from designer.output.fleet_report import write_fleet_report  # noqa: E402
from designer.output.space_plots import SPACE_FIGURES, plot_space_plan, write_space_figures  # noqa: E402

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def fleet():
    return design(Scenario.from_toml(example_path("fleet_roundabout_four")))


@pytest.fixture(scope="module")
def space():
    return design(Scenario.from_toml(example_path("space_vertical_head_on")))


def test_fleet_figures_written(fleet, tmp_path):
    written = write_fleet_figures(fleet, tmp_path)
    assert set(written) == set(FLEET_FIGURES)
    for path in written.values():
        blob = path.read_bytes()
        assert blob.startswith(PNG) and len(blob) > 10_000


def test_fleet_trajectories_draw_the_binding_pairs_circles(fleet):
    fig, ax = plot_fleet_trajectories(fleet)
    n_binding = sum(p.binding for p in fleet.pairs)
    assert len(ax.patches) == 2 * n_binding  # both circles of every binding pair
    assert len([ln for ln in ax.get_lines() if ln.get_linestyle() == "-"]) >= 4
    plt.close(fig)


def test_fleet_separations_touch_the_required_line(fleet):
    fig, ax = plot_fleet_separations(fleet)
    bold = [ln for ln in ax.get_lines() if "binding" in (ln.get_label() or "")]
    assert len(bold) == sum(p.binding for p in fleet.pairs)
    for ln in bold:  # tangent: the least ratio is 1 within the band
        assert 1.0 - 1e-3 <= min(ln.get_ydata()) <= 1.005
    plt.close(fig)


@pytest.mark.parametrize("name", ["fleet_roundabout_four", "fleet_space_four"])
def test_fleet_separations_are_the_pairs_claims(name):
    """Each binding pair's curve reaches the least separation its result claims (to the
    figure's sampling, 2e-3 of required), in the plane and in 3D (where the separation has a
    vertical part: the figure once drew the horizontal distance alone)."""
    result = design(Scenario.from_toml(example_path(name)))
    fig, ax = plot_fleet_separations(result)
    curves = {ln.get_label().split(" ")[0]: ln for ln in ax.get_lines()
              if "binding" in (ln.get_label() or "")}
    for p in result.pairs:
        if p.binding:
            ratio = p.min_separation_m / p.required_separation_m
            assert min(curves["-".join(p.uavs)].get_ydata()) == pytest.approx(ratio, abs=2e-3)
    plt.close(fig)


def test_fleet_report(fleet, tmp_path):
    index = write_fleet_report(fleet, tmp_path)
    html = index.read_text()
    assert 'class="verdict pass"' in html and html.count("<figure>") == len(FLEET_FIGURES)
    assert (tmp_path / "result.json").exists()


def test_space_figures_written(space, tmp_path):
    written = write_space_figures(space, tmp_path)
    assert set(written) == set(SPACE_FIGURES)
    for path in written.values():
        assert path.read_bytes().startswith(PNG)


def test_space_plan_view_circles_at_the_closest_approach(space):
    fig, ax = plot_space_plan(space)
    assert len(ax.patches) == 2 and ax.get_xlabel() == "x (km)"
    plt.close(fig)


@pytest.mark.parametrize("name, figures", [("fleet_three_converging", FLEET_FIGURES),
                                           ("space_vertical_head_on", SPACE_FIGURES)])
def test_cli_plot_and_report(name, figures, tmp_path, capsys):
    from designer.cli import main

    result = tmp_path / "r.json"
    assert main(["design", str(example_path(name)), "--out", str(result)]) == 0
    assert main(["plot", str(result), "--out", str(tmp_path / "figs")]) == 0
    assert sorted(p.stem for p in (tmp_path / "figs").iterdir()) == sorted(figures)
    assert main(["report", str(example_path(name)), "--out", str(tmp_path / "rep")]) == 0
    html = (tmp_path / "rep" / "index.html").read_text()
    assert 'class="verdict pass"' in html and html.count("<figure>") == len(figures)
    assert "PASS" in capsys.readouterr().out


def test_fleet_report_with_targets(tmp_path):
    result = design(Scenario.from_toml(example_path("fleet_four_to_targets")))
    html = write_fleet_report(result, tmp_path).read_text()
    assert "Phase 2 and mission" in html and html.count("<tr>") >= 1 + 4 + 1 + 4


def test_a_3d_pair_too_late_is_recorded_and_drawn(tmp_path):
    """A 3D pair already within r_A + r_B: the result records its geometry (range, no cone),
    as a planar one does, and ``plot --allow-failed`` draws it (it raised an AttributeError
    on the missing conflict; found in review)."""
    import math

    from designer.cli import main
    from designer.files import dumps

    sc = Scenario.from_dict({"name": "late3d", "design": {"N": 4.0, "b1": 0.4}, "uav": [
        {"name": "A", "position_m": [0.0, 0.0, 3000.0], "speed_mps": 250.0,
         "heading_deg": 0.0, "radius_m": 500.0, "max_overload_g": 3.0},
        {"name": "B", "position_m": [600.0, 0.0, 3000.0], "speed_mps": 230.0,
         "heading_deg": 180.0, "radius_m": 500.0, "max_overload_g": 3.0}]})
    r = design(sc)
    assert str(r.status) == "too_late"
    assert r.conflict.range_m == pytest.approx(600.0)
    assert math.isnan(r.conflict.cone_half_angle_rad)
    path = tmp_path / "r.json"
    path.write_text(dumps(r.to_dict()))  # as designer design writes it
    assert main(["plot", str(path), "--out", str(tmp_path / "figs"), "--allow-failed"]) == 0
    assert {p.stem for p in (tmp_path / "figs").glob("*.png")} == set(SPACE_FIGURES)
