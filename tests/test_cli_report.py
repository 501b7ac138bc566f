"""``designer report`` (issue 5, section 3): the page, and the page in a real browser."""

import html.parser
import os
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import pytest

from designer.cli import main

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
CHROMIUM = "/usr/bin/chromium"
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--no-first-run"]
#: Marks every image with its naturalWidth once the page has loaded (0: it did not load).
PROBE = ('<script>window.addEventListener("load", function () {'
         'for (const im of document.images) im.setAttribute("data-nw", String(im.naturalWidth));'
         'document.body.setAttribute("data-checked", "1");});</script>')


class _Refs(html.parser.HTMLParser):
    def __init__(self):
        super().__init__()
        self.refs = []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        for key in ("src", "href"):
            if key in a:
                self.refs.append((tag, a[key]))


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    rc = main(["report", str(EXAMPLES / "paper_table1.toml"), "--out", str(out)])
    return rc, out


def test_report_written(report):
    rc, out = report
    assert rc == 0
    page = (out / "index.html").read_text(encoding="utf-8")
    assert (out / "result.json").is_file()
    assert re.search(r'id="verdict" class="verdict pass">PASS: tangency error', page)
    for heading in ("Scenario", "Conflict judgement", "Allocation", "Gains and figures of merit",
                    "Phase 2", "Mission", "Figures"):
        assert f">{heading}" in page
    assert "paper-table1" in page


def test_no_network_and_relative_images(report):
    _, out = report
    parser = _Refs()
    parser.feed((out / "index.html").read_text(encoding="utf-8"))
    imgs = [ref for tag, ref in parser.refs if tag == "img"]
    assert len(imgs) == 5
    for _, ref in parser.refs:
        assert "://" not in ref and not ref.startswith("/"), ref
        assert (out / ref).is_file(), ref


def test_failed_design_still_reports(tmp_path):
    """Exit 1 with the reason on the page (CONTRACT.md 5), here B's overload limit."""
    text = (EXAMPLES / "crossing_unequal.toml").read_text().replace("share = 0.7", "share = 0.5")
    scenario = tmp_path / "even.toml"
    scenario.write_text(text)
    assert main(["report", str(scenario), "--out", str(tmp_path / "rep")]) == 1
    page = (tmp_path / "rep" / "index.html").read_text(encoding="utf-8")
    assert 'class="verdict fail">FAIL' in page and "needs" in page


def test_bad_scenario_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[[uav]]\nname = 3\n")
    assert main(["report", str(bad), "--out", str(tmp_path / "rep")]) == 2
    assert "designer: error:" in capsys.readouterr().err
    assert not (tmp_path / "rep").exists()


def _render(page, tmp):
    """Chromium's DOM of ``page`` after load (the probe has marked the images)."""
    with tempfile.TemporaryDirectory() as profile:
        proc = subprocess.run(
            [CHROMIUM, *FLAGS, f"--user-data-dir={profile}", "--virtual-time-budget=10000",
             "--dump-dom", page.as_uri()],
            capture_output=True, text=True, timeout=60, cwd=tmp)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return proc.stdout


@pytest.mark.skipif(not os.access(CHROMIUM, os.X_OK),
                    reason=f"no browser: {CHROMIUM} not installed (Debian package chromium); "
                           "the page is still checked without one above")
def test_report_renders_in_chromium(report, tmp_path):
    """The report as a browser sees it: every image loads (naturalWidth > 0), the verdict is
    there. A copy with a missing image shows the probe would notice (naturalWidth 0)."""
    _, out = report
    page = (out / "index.html").read_text(encoding="utf-8")
    probe = out / "_probe.html"  # beside index.html, so the relative paths resolve the same
    probe.write_text(page.replace("</body>", PROBE + "</body>"), encoding="utf-8")
    dom = _render(probe, tmp_path)
    assert 'data-checked="1"' in dom
    widths = [int(w) for w in re.findall(r'data-nw="(\d+)"', dom)]
    assert len(widths) == 5 and all(w > 0 for w in widths), widths
    assert re.search(r'id="verdict"[^>]*>PASS: ', dom)
    # the negative control: a broken image is seen as broken
    broken = tmp_path / "broken"
    shutil.copytree(out, broken)
    (broken / "figs" / "overload.png").unlink()
    probe_b = broken / "_probe.html"
    dom_b = _render(probe_b, tmp_path)
    widths_b = [int(w) for w in re.findall(r'data-nw="(\d+)"', dom_b)]
    assert sorted(widths_b)[0] == 0 and sum(w > 0 for w in widths_b) == 4
