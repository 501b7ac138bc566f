"""The documentation in docs/ holds what it shows.

- every ```toml block is a valid scenario (or, with an [axes] table, a valid grid file), and
  the Table 1 example says what the page says it does;
- every ```json block is valid JSON;
- the re-flight script of docs/law.md, run on a fresh `designer design` result, finds the
  result's own minimum separation;
- every key the scenario loader accepts is documented in docs/scenario.md.
"""

import json
import re
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
PAGES = sorted(DOCS.glob("*.md"))


from designer import Grid, Scenario  # noqa: E402
from designer.inputs.scenario import ALLOCATION_KEYS, DESIGN_KEYS, TOP_KEYS, UAV_KEYS  # noqa: E402


def _blocks(lang, pages=PAGES):
    """(page name, block text) of every fenced block of language ``lang``."""
    fence = re.compile(rf"^```{lang}[ \t]*\n(.*?)^```[ \t]*$", re.S | re.M)
    return [(p.name, m.group(1)) for p in pages for m in fence.finditer(p.read_text("utf-8"))]


TOML_BLOCKS = _blocks("toml")
JSON_BLOCKS = _blocks("json")


def test_the_docs_have_examples():
    assert {p.name for p in PAGES} >= {"README.md", "scenario.md", "law.md", "results.md",
                                       "cli.md"}
    assert len(TOML_BLOCKS) >= 4  # Table 1, two more scenarios, a grid
    assert JSON_BLOCKS


@pytest.mark.parametrize(("page", "text"), TOML_BLOCKS,
                         ids=[f"{p}#{i}" for i, (p, _) in enumerate(TOML_BLOCKS)])
def test_toml_block_loads(page, text):
    data = tomllib.loads(text)
    if "axes" in data:
        grid = Grid.from_dict(data)
        assert grid.n_rows >= 1
    elif set(data) == {"uncertainty"}:  # an --uncertainty file (docs/cli.md, dispersion)
        from designer.inputs.uncertainty import parse

        assert parse(data["uncertainty"], []).declared
    else:
        scenario = Scenario.from_dict(data)
        assert len(scenario.uavs) == len(data["uav"]) >= 2
        if page == "fleets.md":  # the fleet page's example is a fleet, designed as one
            assert scenario.is_fleet


def test_table1_example_says_what_the_page_says():
    """The paper's section 4 encounter (Table 1), as docs/scenario.md writes it."""
    texts = [t for p, t in TOML_BLOCKS if p == "scenario.md"
             and tomllib.loads(t).get("name") == "paper-table1"]
    assert len(texts) == 1
    s = Scenario.from_dict(tomllib.loads(texts[0]))
    a, b = s.uavs
    assert (a.name, b.name) == ("A", "B")
    assert list(a.position_m) == [0.0, 30000.0] and list(b.position_m) == [30000.0, 30000.0]
    assert a.speed_mps == b.speed_mps == 700.0
    assert a.radius_m == b.radius_m == 1500.0
    assert a.max_overload_g == b.max_overload_g == 6.0
    assert a.heading_rad == pytest.approx(-0.25 * 3.141592653589793, abs=1e-15)
    assert b.heading_rad == pytest.approx(1.25 * 3.141592653589793, abs=1e-15)
    assert list(a.target_m) == [30000.0, 0.0] and list(b.target_m) == [0.0, 0.0]
    assert s.allocation.share == 0.5 and s.allocation.side == "auto"
    assert (s.design.N, s.design.b1, s.design.refine_aim) == (4.0, 0.4, True)


def test_grid_example_row_count():
    grids = [tomllib.loads(t) for _, t in TOML_BLOCKS if "axes" in tomllib.loads(t)]
    assert grids, "docs/scenario.md shows a grid file"
    assert Grid.from_dict(grids[0]).n_rows == 24  # "This grid has 2 x 2 x 3 x 2 = 24 rows"


@pytest.mark.parametrize(("page", "text"), JSON_BLOCKS,
                         ids=[f"{p}#{i}" for i, (p, _) in enumerate(JSON_BLOCKS)])
def test_json_block_parses(page, text):
    assert isinstance(json.loads(text), dict)


def test_reflight_snippet_matches_the_design(tmp_path):
    from designer.cli import main

    snippets = [t for _, t in _blocks("python", [DOCS / "law.md"]) if "def refly" in t]
    assert len(snippets) == 1
    out = tmp_path / "r.json"
    assert main(["design", str(ROOT / "examples" / "paper_table1.toml"), "--out", str(out)]) == 0
    result = json.loads(out.read_text("utf-8"))
    namespace = {"__name__": "docs_law_snippet"}  # not "__main__": define, do not run
    exec(compile(snippets[0], "docs/law.md", "exec"), namespace)
    flown = namespace["refly"](result, with_phase2=False)  # phase 1, as the validation
    pair = flown["pairs"][0]
    # The snippet is an independent flight of the same equations: its own integration, the
    # minimum taken on 10 ms samples instead of the validator's range-rate event. On the
    # examples the two agree to well under a millimetre. 0.5 m is a sixth of the narrowest
    # side of the tangency band (its lower edge, -0.1 % of 3000 m, is 3 m), so a re-flight
    # within it can only reverse the verdict of a pass within 0.5 m of a band edge.
    assert pair["min_separation_m"] == pytest.approx(
        result["validation"]["min_separation_m"], abs=0.5)
    assert pair["tangency_error"] == pytest.approx(
        result["validation"]["tangency_error"], abs=0.5 / 3000.0)
    # peak overloads: 10 ms samples against the validator's 20/s plus its solver steps
    assert flown["peak_overload_g"] == pytest.approx(
        result["validation"]["peak_overload_g"], abs=0.01)


def test_every_scenario_key_is_documented():
    text = (DOCS / "scenario.md").read_text("utf-8")
    keys = TOP_KEYS | UAV_KEYS | ALLOCATION_KEYS | DESIGN_KEYS
    missing = sorted(k for k in keys if f"`{k}`" not in text)
    assert not missing, f"docs/scenario.md does not mention {missing}"


def test_readme_python_snippet_runs(monkeypatch, capsys):
    """README's Python section runs as shown (from the repository root, as a user would)."""
    readme = ROOT / "README.md"
    (text,) = [t for _, t in _blocks("python", [readme])]
    monkeypatch.chdir(ROOT)
    scope = {}
    exec(compile(text, str(readme), "exec"), scope)  # noqa: S102 - our own README
    assert scope["result"].success and scope["data"]["validation"]["passed"]
    # the feasibility example's published interval: about [0, 0.54] (A's 3 g limit binds)
    (lo, hi), = scope["sweep"].intervals
    assert lo == 0.0 and hi == pytest.approx(0.54, abs=0.01)
    assert "True designed designed and validated" in capsys.readouterr().out


def test_dispersion_example_says_what_the_page_says(tmp_path, capsys):
    """docs/cli.md's `designer dispersion` example, run as shown: the summary it prints."""
    from designer.cli import main

    text = (DOCS / "cli.md").read_text("utf-8")
    sec = text[text.index("## `designer dispersion`"):]
    unc = next(t for p, t in TOML_BLOCKS if p == "cli.md" and "[uncertainty]" in t)
    shown = re.search(r"\$ designer dispersion (.*)\n((?:.*\n)*?)dispersion written", sec)
    (tmp_path / "unc.toml").write_text(unc)
    args = shown.group(1).replace("unc.toml", str(tmp_path / "unc.toml")).replace(
        "d.json", str(tmp_path / "d.json")).split()
    assert main(["dispersion", *args]) == 0
    printed = capsys.readouterr().out.splitlines()
    assert printed[:4] == shown.group(2).splitlines()

