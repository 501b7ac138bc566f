"""CLI: every output is checked before any work, and refused in one line with exit 2
(issue 10, "Tracebacks where the contract promises one line and exit 2").

Each case once gave a traceback, wrote nothing silently, or replaced what it must not: an
output under a file, an existing folder as a file, an unwritable place, a figure folder or
report folder that is a file, a Dask address without a port, an empty --out, an unknown
suffix (.xlsx got CSV), --out equal to the input file, --out at a device. The checks run
before the design: none of these tests designs anything (each is well under a second).
"""

import os
from pathlib import Path

import pytest

from designer.cli import main

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "examples" / "paper_table1.toml"
SMALL = ROOT / "examples" / "grid_small.toml"


@pytest.fixture(autouse=True)
def no_design(monkeypatch):
    """Any design started by these tests fails the test: the checks come first."""
    from designer.solver.program import GainProgram

    def refuse(*a, **k):
        raise AssertionError("a design ran before the outputs were checked")

    monkeypatch.setattr(GainProgram, "solve", refuse)


def one_line_error(capsys, *words):
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("designer: error: "), err
    assert "Traceback" not in err
    for w in words:
        assert w in err, err
    return err


@pytest.fixture
def afile(tmp_path):
    p = tmp_path / "afile"
    p.write_text("not a folder\n")
    return p


def test_design_out_under_a_file(afile, capsys):
    assert main(["design", str(PAPER), "--out", str(afile / "r.json")]) == 2
    one_line_error(capsys, "--out", "is a file, not a folder")
    assert afile.read_text() == "not a folder\n"


def test_design_out_deeper_under_a_file(afile, capsys):
    assert main(["design", str(PAPER), "--out", str(afile / "sub" / "r.json")]) == 2
    one_line_error(capsys, "is a file, not a folder")


@pytest.mark.parametrize("trailing", ["", "/"])
def test_design_out_an_existing_folder(tmp_path, capsys, trailing):
    d = tmp_path / "d.json"
    d.mkdir()
    assert main(["design", str(PAPER), "--out", str(d) + trailing]) == 2
    one_line_error(capsys, "--out", "folder")
    assert list(d.iterdir()) == []


def test_design_out_unwritable(capsys):
    # /proc refuses new files even to root (os.access would say yes to root)
    assert main(["design", str(PAPER), "--out", "/proc/self/r.json"]) == 2
    one_line_error(capsys, "not writable")


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write a read-only folder")
def test_design_out_in_a_read_only_folder(tmp_path, capsys):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        assert main(["design", str(PAPER), "--out", str(ro / "r.json")]) == 2
        one_line_error(capsys, "not writable")
    finally:
        ro.chmod(0o700)


def test_design_out_empty(capsys):
    assert main(["design", str(PAPER), "--out", ""]) == 2
    one_line_error(capsys, "--out", "empty")


def test_design_out_unknown_suffix(tmp_path, capsys):
    assert main(["design", str(PAPER), "--out", str(tmp_path / "r.txt")]) == 2
    one_line_error(capsys, "must end in .json")
    assert not (tmp_path / "r.txt").exists()


def test_design_out_is_the_scenario(tmp_path, capsys):
    sc = tmp_path / "s.json"  # a scenario that happens to be named .json
    sc.write_bytes(PAPER.read_bytes())
    assert main(["design", str(sc), "--out", str(sc)]) == 2
    one_line_error(capsys, "input file")
    assert sc.read_bytes() == PAPER.read_bytes()


def test_design_out_at_a_device(tmp_path, capsys):
    dev = tmp_path / "null.json"
    os.symlink("/dev/null", dev)  # a device by a .json name (root could replace /dev/null)
    assert main(["design", str(PAPER), "--out", str(dev)]) == 2
    one_line_error(capsys, "not a regular file")
    assert os.path.islink(dev)


def test_write_atomic_never_renames_over_a_device(tmp_path):
    from designer.files import OutputError, write_atomic

    dev = tmp_path / "dev"
    os.symlink("/dev/null", dev)
    with pytest.raises(OutputError, match="not a regular file"):
        write_atomic(dev, "x")
    assert os.path.islink(dev) and list(tmp_path.iterdir()) == [dev]


def test_plot_out_onto_a_file(afile, tmp_path, capsys):
    result = tmp_path / "r.json"
    result.write_text((ROOT / "tests" / "data" / "before_house" /
                       "design_paper_table1.json").read_text())
    assert main(["plot", str(result), "--out", str(afile)]) == 2
    one_line_error(capsys, "--out", "not a folder")


def test_plot_out_onto_a_folder_holding_a_folder_for_a_figure(tmp_path, capsys):
    result = tmp_path / "r.json"
    result.write_text((ROOT / "tests" / "data" / "before_house" /
                       "design_paper_table1.json").read_text())
    (tmp_path / "figs" / "mission.png").mkdir(parents=True)
    assert main(["plot", str(result), "--out", str(tmp_path / "figs")]) == 2
    one_line_error(capsys, "mission.png", "not a regular file")


def test_report_out_onto_a_file(afile, capsys):
    assert main(["report", str(PAPER), "--out", str(afile)]) == 2
    one_line_error(capsys, "--out", "not a folder")


def test_report_out_holding_the_scenario(tmp_path, capsys):
    folder = tmp_path / "rep"
    folder.mkdir()
    sc = folder / "result.json"
    sc.write_bytes(PAPER.read_bytes())
    assert main(["report", str(sc), "--out", str(folder)]) == 2
    one_line_error(capsys, "scenario file")
    assert sc.read_bytes() == PAPER.read_bytes()


def test_feasibility_outputs_checked_first(afile, tmp_path, capsys):
    assert main(["feasibility", str(PAPER), "--out", str(afile / "f.json")]) == 2
    one_line_error(capsys, "--out", "not a folder")
    assert main(["feasibility", str(PAPER), "--plot", str(tmp_path / "f.jpg")]) == 2
    one_line_error(capsys, "--plot", ".png, .svg or .pdf")
    assert main(["feasibility", str(PAPER), "--out", ""]) == 2
    one_line_error(capsys, "empty")


@pytest.mark.parametrize("address", ["nonsense", "tcp://host", "host:0", "host:99999",
                                     "tcp://:8786", ""])
def test_table_dask_nonsense(tmp_path, capsys, address):
    assert main(["table", str(SMALL), "--out", str(tmp_path / "t.csv"), "--dask",
                 address]) == 2
    one_line_error(capsys, "--dask", "HOST:PORT")
    assert list(tmp_path.iterdir()) == []  # not even a journal


@pytest.mark.parametrize("name", ["t.xlsx", "t", "t.csv.bak"])
def test_table_unknown_suffix(tmp_path, capsys, name):
    assert main(["table", str(SMALL), "--out", str(tmp_path / name)]) == 2
    one_line_error(capsys, "must end in .csv, .json or .parquet")
    assert list(tmp_path.iterdir()) == []


def test_table_format_against_suffix(tmp_path, capsys):
    assert main(["table", str(SMALL), "--out", str(tmp_path / "t.csv"), "--format",
                 "json"]) == 2
    one_line_error(capsys, "--format", "does not match")


def test_table_outputs(afile, tmp_path, capsys):
    assert main(["table", str(SMALL), "--out", ""]) == 2
    one_line_error(capsys, "empty")
    assert main(["table", str(SMALL), "--out", str(afile / "t.csv")]) == 2
    one_line_error(capsys, "not a folder")
    (tmp_path / "t.csv.meta.json").mkdir()
    assert main(["table", str(SMALL), "--out", str(tmp_path / "t.csv")]) == 2
    one_line_error(capsys, "t.csv.meta.json", "folder")
    grid_copy = tmp_path / "g.json"
    grid_copy.write_bytes(SMALL.read_bytes())
    assert main(["table", str(grid_copy), "--out", str(grid_copy)]) == 2
    one_line_error(capsys, "input file")


@pytest.mark.parametrize("example, figure", [("fleet_roundabout_four", "fleet_trajectories"),
                                             ("space_climb_through", "space_plan")])
def test_report_checks_the_figures_of_a_fleet_or_3d_report_first(tmp_path, capsys, example,
                                                                  figure):
    """A fleet's or a 3D pair's report writes its own figures; a folder where one of them
    goes is refused before any design (it was found only after the work)."""
    from designer.output.fleet_plots import FLEET_FIGURES
    from designer.output.space_plots import SPACE_FIGURES

    assert figure in {**FLEET_FIGURES, **SPACE_FIGURES}
    (tmp_path / "rep" / "figs" / f"{figure}.png").mkdir(parents=True)
    assert main(["report", str(ROOT / "examples" / f"{example}.toml"),
                 "--out", str(tmp_path / "rep")]) == 2
    one_line_error(capsys, f"{figure}.png", "not a regular file")
