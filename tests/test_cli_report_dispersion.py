"""``designer report`` of a scenario with ``[uncertainty]``: a dispersion campaign in the
report (issue 21: "a section in the HTML report"), the same campaign as ``designer
dispersion`` with the same runs and seed, its file and figures in the report folder."""

import json
from pathlib import Path

import pytest

from designer.cli import main

ROOT = Path(__file__).resolve().parents[1]
ERRORS = "\n[uncertainty]\nlag_s = 0.3\nposition_sigma_m = 20.0\nspeed_error = 0.02\n"


@pytest.fixture()
def scenario(tmp_path):
    path = tmp_path / "pair.toml"
    path.write_text((ROOT / "examples" / "paper_table1.toml").read_text() + ERRORS)
    return path


def test_the_report_flies_the_campaign_designer_dispersion_flies(scenario, tmp_path, capsys):
    out = tmp_path / "rep"
    assert main(["report", str(scenario), "--out", str(out), "--dispersion", "30"]) == 0
    html = (out / "index.html").read_text("utf-8")
    assert "Dispersion under the declared errors" in html
    data = json.loads((out / "dispersion.json").read_text())
    for name in ("dispersion_ratio", "dispersion_fan", "dispersion_pass",
                 "dispersion_margin"):
        assert (out / "figs" / f"{name}.png").stat().st_size > 1000
        assert f'src="figs/{name}.png"' in html
    alone = tmp_path / "d.json"
    assert main(["dispersion", str(scenario), "--runs", "30", "--seed", "0", "--out",
                 str(alone), "--quiet"]) == 0
    ref = json.loads(alone.read_text())
    assert data["loss_probability"] == ref["loss_probability"]
    assert data["pairs"] == ref["pairs"]
    # 20 m noise loses separation in about 40 % of the paper pair's runs (issue 21)
    assert 0.1 < data["loss_probability"]["estimate"] < 0.8
    pct = f"{100 * data['loss_probability']['estimate']:.3g} %"
    assert f"loss of separation {pct}" in html


@pytest.mark.parametrize(("extra", "runs", "message"), [
    ("", "10", "--dispersion: the scenario declares no [uncertainty] table"),
    (ERRORS, "-1", "--dispersion: must be in [0, "),
])
def test_bad_dispersion_requests_are_refused(tmp_path, capsys, extra, runs, message):
    path = tmp_path / "s.toml"
    path.write_text((ROOT / "examples" / "paper_table1.toml").read_text() + extra)
    assert main(["report", str(path), "--out", str(tmp_path / "r"), "--dispersion",
                 runs]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "r").exists()
