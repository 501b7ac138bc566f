"""A dispersion campaign stopped part-way loses nothing (the house rule): ``designer
dispersion`` keeps each chunk as it is flown (``OUT.partial/``), a run again flies only the
chunks missing and writes the file an uninterrupted campaign writes, byte for byte, then
removes the journal; a journal of another campaign (other runs or seed) is not used."""

import os
from pathlib import Path

import pytest

import designer.sweeps.dispersion.campaign as campaign
from designer.cli import main

REAL_RUN_CHUNK = campaign.run_chunk
ERRORS = "\n[uncertainty]\nlag_s = 0.3\nposition_sigma_m = 20.0\nspeed_error = 0.02\n"


@pytest.fixture()
def scenario(tmp_path, monkeypatch):
    from conftest import example_path

    monkeypatch.setattr(campaign, "CHUNK", 40)  # small chunks: the same mechanism, quicker
    path = tmp_path / "pair.toml"
    path.write_text(example_path("paper_table1").read_text() + ERRORS)
    return path


class Crash(Exception):
    """A crash in the middle of a campaign (an interrupt is tested in a real process by
    tests/test_cli_interrupts.py; the journal is written the same way for both)."""


def _counting(monkeypatch, stop_at=None):
    flown = []
    real = REAL_RUN_CHUNK

    def run_chunk(job, k, n, keep_paths=0):
        if stop_at is not None and k == stop_at:
            raise Crash(f"the machine went down while chunk {k} flew")
        flown.append(k)
        return real(job, k, n, keep_paths)

    monkeypatch.setattr(campaign, "run_chunk", run_chunk)
    return flown


def test_an_interrupted_campaign_resumes_to_the_same_file(scenario, tmp_path, monkeypatch):
    runs = str(3 * campaign.CHUNK)  # three chunks
    whole = tmp_path / "whole.json"
    assert main(["dispersion", str(scenario), "--runs", runs, "--seed", "4", "--out",
                 str(whole), "--quiet"]) == 0
    assert not os.path.exists(campaign.journal_folder(whole))  # removed once written

    out = tmp_path / "d.json"
    args = ["dispersion", str(scenario), "--runs", runs, "--seed", "4", "--out", str(out),
            "--quiet"]
    flown = _counting(monkeypatch, stop_at=2)
    with pytest.raises(Crash):
        main(args)
    assert flown == [0, 1] and not out.exists()  # nothing written but the journal
    journal = campaign.journal_folder(out)
    assert sorted(os.listdir(journal)) == ["campaign.key", "chunk-0.npz", "chunk-1.npz"]

    flown = _counting(monkeypatch)
    assert main(args) == 0
    assert flown == [2]  # only the chunk missing
    assert out.read_bytes() == whole.read_bytes()
    assert not os.path.exists(journal)


def test_a_journal_of_another_campaign_is_not_used(scenario, tmp_path, monkeypatch):
    out = tmp_path / "d.json"
    _counting(monkeypatch, stop_at=1)
    with pytest.raises(Crash):
        main(["dispersion", str(scenario), "--runs", "80", "--seed", "4", "--out", str(out),
              "--quiet"])
    assert os.listdir(campaign.journal_folder(out)) != []
    flown = _counting(monkeypatch)
    assert main(["dispersion", str(scenario), "--runs", "80", "--seed", "5", "--out",
                 str(out), "--quiet"]) == 0
    assert flown == [0, 1]  # another seed: every chunk flown again


@pytest.mark.slow  # ~30 s: a real campaign on two worker processes, stopped by SIGINT
def test_ctrl_c_keeps_the_chunks_flown_and_the_rerun_completes_them(scenario, tmp_path):
    """The command in its own process group on 2 workers, SIGINT once its first chunks are
    in the journal: exit 130 with nothing written but the journal, no process left; the
    same command again flies the rest and writes the file of an uninterrupted campaign."""
    import signal
    import subprocess
    import sys
    import time
    import uuid

    from conftest import example_path
    from processes import tagged

    scen = tmp_path / "big.toml"
    scen.write_text(example_path("paper_table1").read_text() + ERRORS)
    out, whole = tmp_path / "d.json", tmp_path / "whole.json"
    args = ["dispersion", str(scen), "--runs", "6000", "--seed", "2", "--workers", "2",
            "--quiet"]
    root = Path(__file__).resolve().parents[1]
    tag = uuid.uuid4().hex
    env = dict(os.environ, DESIGNER_TEST_RUN=tag, PYTHONPATH=str(root))
    proc = subprocess.Popen([sys.executable, "-m", "designer", *args, "--out", str(out)],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            start_new_session=True)
    journal = Path(campaign.journal_folder(out))
    deadline = time.monotonic() + 120
    while not list(journal.glob("chunk-*.npz")) and time.monotonic() < deadline:
        time.sleep(0.1)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err.decode()
    assert "chunks of runs saved in" in err.decode() and "run the same command again" \
        in err.decode()
    assert not out.exists() and list(journal.glob("chunk-*.npz"))
    t = time.monotonic()
    while tagged(f"DESIGNER_TEST_RUN={tag}") and time.monotonic() - t < 10:
        time.sleep(0.1)
    assert not tagged(f"DESIGNER_TEST_RUN={tag}")  # no worker left behind
    kept = len(list(journal.glob("chunk-*.npz")))
    assert subprocess.run([sys.executable, "-m", "designer", *args, "--out", str(out)],
                          env=env, capture_output=True).returncode == 0
    assert subprocess.run([sys.executable, "-m", "designer", *args, "--out", str(whole)],
                          env=env, capture_output=True).returncode == 0
    assert out.read_bytes() == whole.read_bytes() and kept < 12
    assert not journal.exists()
