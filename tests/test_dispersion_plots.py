"""The dispersion figures drawn from a real campaign (docs/dispersion.md, "Figures"): a run
that lost separation is red in every figure and no UAV is drawn red otherwise; the pass figure
marks each run's exact least separation of the worst pair against the required line."""

import matplotlib
import numpy as np
import pytest
from conftest import load_example
from matplotlib.colors import to_rgba

from designer import Scenario
from designer.inputs.uncertainty import Uncertainty, parse
from designer.output.dispersion_plots import (
    FAN_COLOURS,
    LOST_COLOUR,
    margin_plot,
    pass_fan,
    path_fan,
)
from designer.sweeps.dispersion.campaign import dispersion
from designer.sweeps.rules import design

matplotlib.use("Agg")
RED = to_rgba(LOST_COLOUR)


@pytest.fixture(scope="module")
def campaign():
    r = design(Scenario.from_dict(load_example("paper_table1")))
    unc = parse({"position_sigma_m": 20.0, "lag_s": 0.1}, [])
    assert isinstance(unc, Uncertainty)
    return dispersion(r, unc, runs=30, seed=3)


def _colours(ax):
    return [to_rgba(line.get_color()) for line in ax.get_lines() if len(line.get_xdata()) > 1]


def test_lost_runs_are_red_and_no_uav_is(campaign):
    data, fan, _ = campaign
    lost = np.asarray(fan["ratio"]) < 1.0
    assert 0 < lost.sum() < lost.size  # 20 m noise loses some runs, not all (issue 21: ~40 %)
    fig, ax = path_fan(data, fan)
    colours = _colours(ax)
    n_uav = len(fan["names"])
    assert sum(c == RED for c in colours) == n_uav * int(lost.sum())
    assert all(to_rgba(c) != RED for c in FAN_COLOURS)
    assert len(colours) == n_uav * lost.size
    fig.clf()


def test_pass_figure_marks_each_runs_least_separation(campaign):
    data, fan, _ = campaign
    fig, ax = pass_fan(data, fan)
    dots = [line for line in ax.get_lines() if line.get_marker() == "o"]
    req = data["pairs"][0]["required_separation_m"]
    ys = np.array([line.get_ydata()[0] for line in dots])
    assert np.sort(ys) == pytest.approx(np.sort(np.asarray(fan["ratio"]) * req), rel=1e-12)
    below = [line for line in dots if line.get_ydata()[0] < req]
    assert all(to_rgba(line.get_color()) == RED for line in below)
    assert ax.get_ylim()[0] <= ys.min()  # every dot is inside the axes
    fig.clf()


def test_margin_figure_is_logarithmic_and_shows_every_margin(campaign):
    """The loss against the margin on a log axis: each margin of the curve is a dot at its
    estimate when some run is lost, else a triangle at its 95 % upper bound (0 cannot be
    drawn on a log axis, and the bound is what a zero-loss campaign shows)."""
    data, _, _ = campaign
    curve = data["margin_curve"]
    assert any(p["losses"] for p in curve) and any(not p["losses"] for p in curve)
    fig, ax = margin_plot(data)
    assert ax.get_yscale() == "log"
    dots = {(round(x, 9), round(y, 9)) for line in ax.get_lines() if line.get_marker() == "o"
            for x, y in zip(line.get_xdata(), line.get_ydata(), strict=True)}
    tris = {(round(x, 9), round(y, 9)) for line in ax.get_lines() if line.get_marker() == "v"
            for x, y in zip(line.get_xdata(), line.get_ydata(), strict=True)}
    for p in curve:
        at = round(100 * p["margin"], 9)
        if p["losses"]:
            assert (at, round(100 * p["estimate"], 9)) in dots
        else:
            assert (at, round(100 * p["high"], 9)) in tris
    assert ax.get_ylim()[0] < min(100 * p["high"] for p in curve)
    fig.clf()
