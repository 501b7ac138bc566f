"""CLI: interrupts and kills at random moments (issue 10, "Interrupts and kills").

Each run of ``designer design``, ``feasibility`` or ``table`` (one worker, in the command's own
process, or two worker processes) gets SIGINT, SIGTERM or SIGKILL at a random moment, and:

- SIGINT and SIGTERM end it with exit code 130 and one line on stderr that says what was
  kept (``designer: interrupted; 96 of 4000 rows saved in t.csv.partial.jsonl; run the same
  command with --resume to continue``), no traceback and no CasADi warning; a run the signal
  reached after its work was done exits with its own code (0) and whole outputs;
- no output file is written by an interrupted run, and none is ever half written;
- nothing false is recorded: the table resumed from an interrupted or killed run's journal
  equals an uninterrupted build byte for byte (a row whose solve the interrupt reached was
  once journalled as ``solver_failed``);
- no process is left: every process of the run (its worker processes and multiprocessing's
  resource tracker included; found by a marker in their environment) is gone within a few
  seconds, SIGKILL of the parent included.

The default campaign runs 4 cases, one of each command and kind of stop; ``-m slow`` runs the
7 of every command with every signal and 40 more with seeded random commands, signals and
moments, and prints the counts (measured: all 7 stopped by their signal; 39 of the 40, one
table finished first).
"""

import json
import os
import random
import signal
import subprocess
import sys
import threading
import time
import uuid
from collections import Counter
from pathlib import Path

import pytest
from processes import tagged

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
#: Marker in the environment of every process of a run (inherited by its workers).
TAG = "DESIGNER_TEST_RUN"
#: Rough durations (s) of an uninterrupted run on 2 idle cores: the random moments are drawn
#: in [0.5, T] (before 0.2 s or so the interpreter itself is starting, with Python's own
#: handlers); a run the signal reaches after its work is "completed" (and checked so).
#: The commands are chosen to outlast 0.5 s now that designs take milliseconds (measured,
#: issue 11's second round: the free-gain pair validated by the precise flight 0.6-1.0 s,
#: the free-gain feasibility sweep 2.5-3 s; third round, rows at ~0.9 ms: the 4000-row
#: table 3.5-4 s on one process and 2-2.5 s on two; issue 20: 2000 rows as long).
DURATION = {"design": 0.8, "feasibility": 2.8, "table1": 3.2, "table2": 2.2}


def grid_text():
    """grid_500.toml with twenty ranges: 2000 rows, about 3.5 s in one process (a table must
    still be running when the signal comes; since issue 20 the rows next to bearing offset
    0 are designed on both tangents, which doubled a row's cost: forty ranges took 7-16 s)."""
    text = (EXAMPLES / "grid_500.toml").read_text()
    return text.replace("range_m = {start = 20000.0, stop = 32000.0, num = 5}",
                        "range_m = {start = 20000.0, stop = 32000.0, num = 20}")


def free_feasibility_text():
    """examples/feasibility_paper.toml with N and b1 free: a sweep of IPOPT solves, ~2.5 s."""
    text = (EXAMPLES / "feasibility_paper.toml").read_text()
    kept = [line for line in text.splitlines()
            if not line.replace(" ", "").startswith(("N=", "b1="))]
    return "\n".join(kept) + "\n"


@pytest.fixture(scope="module")
def campaign_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("interrupts")
    (d / "grid.toml").write_text(grid_text())
    (d / "feasibility_free.toml").write_text(free_feasibility_text())
    return d


@pytest.fixture(scope="module")
def reference(campaign_dir):
    """The uninterrupted table of the campaign's grid (and its sidecar)."""
    from designer.cli import main

    out = campaign_dir / "reference.csv"
    assert main(["table", str(campaign_dir / "grid.toml"), "--out", str(out), "--workers", "1",
                 "--quiet"]) == 0
    return out.read_bytes(), Path(f"{out}.meta.json").read_bytes()


def command(kind, folder, grid):
    if kind == "design":
        return ["design", str(EXAMPLES / "paper_free_gains.toml"), "--validate", "precise",
                "--out", str(folder / "r.json")], folder / "r.json"
    if kind == "feasibility":
        return ["feasibility", str(grid.parent / "feasibility_free.toml"), "--quiet",
                "--out", str(folder / "f.json")], folder / "f.json"
    workers = kind[-1]
    return ["table", str(grid), "--out", str(folder / "t.csv"), "--workers", workers,
            "--quiet"], folder / "t.csv"


class Run:
    """One command started, signalled after ``delay`` s, and what became of it."""

    def __init__(self, kind, sig, delay, folder, grid):
        self.kind, self.sig, self.delay, self.folder = kind, sig, delay, folder
        folder.mkdir(parents=True, exist_ok=True)
        self.args, self.out = command(kind, folder, grid)
        self.tag = uuid.uuid4().hex
        env = dict(os.environ, **{TAG: self.tag}, PYTHONPATH=str(ROOT))
        self.proc = subprocess.Popen([sys.executable, "-m", "designer", *self.args], cwd=folder,
                                     env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                     start_new_session=True)

    def signal_and_wait(self):
        time.sleep(self.delay)
        self.proc.send_signal(self.sig)
        t = time.monotonic()
        try:
            self.stdout, self.stderr = self.proc.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.stdout, self.stderr = self.proc.communicate()
        self.stop_s = time.monotonic() - t
        self.rc = self.proc.returncode

    def left(self, wait_s=8.0):
        """Processes of this run still alive after up to ``wait_s`` s."""
        deadline = time.monotonic() + wait_s
        while True:
            pids = tagged(f"{TAG}={self.tag}")
            if not pids or time.monotonic() > deadline:
                return pids
            time.sleep(0.1)

    def cleanup(self):
        for pid in tagged(f"{TAG}={self.tag}"):
            try:
                os.kill(pid, signal.SIGKILL)
            except OSError:
                pass


def outcome(run, reference):
    """'interrupted', 'killed' or 'completed', after checking what each promises."""
    err = run.stderr.decode(errors="replace")
    assert "Traceback" not in err and "WARNING" not in err, err
    table = run.kind.startswith("table")
    journal = Path(f"{run.out}.partial.jsonl")
    if run.rc == 130:
        assert err.count("\n") == 1 and err.startswith("designer: interrupted; "), err
        assert not run.out.exists(), run.out
        if table and journal.exists() and "rows saved in" in err:
            assert "--resume" in err
        return "interrupted"
    if run.rc == -signal.SIGKILL:  # an output it left is whole (it may have been done)
        if run.out.exists():
            assert run.out.read_bytes() == reference[0] if table else whole_json(run.out)
        return "killed"
    assert run.rc == 0, (run.rc, err)
    if table:
        assert run.out.exists() and not journal.exists()
    else:
        assert whole_json(run.out)
    return "completed"


def whole_json(path):
    data = json.loads(path.read_text())
    return isinstance(data, dict) and "schema" in data


def campaign(cases, campaign_dir, grid, reference, *, parallel):
    """Run ``cases`` [(kind, signal, delay)], ``parallel`` at a time; check every one."""
    counts = Counter()
    runs = []
    for k in range(0, len(cases), parallel):
        batch = [Run(kind, sig, delay, campaign_dir / f"run-{uuid.uuid4().hex[:8]}", grid)
                 for j, (kind, sig, delay) in enumerate(cases[k:k + parallel])]
        threads = [threading.Thread(target=r.signal_and_wait) for r in batch]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        runs += batch
    try:
        for run in runs:
            what = outcome(run, reference)
            left = run.left()
            assert not left, f"{run.kind} {run.sig!r}: processes left {left}"
            counts[(run.kind, signal.Signals(run.sig).name, what)] += 1
            if what != "completed":
                assert run.stop_s < 10, (run.kind, run.stop_s)
            if run.kind.startswith("table") and what != "completed":
                resume(run, grid, reference)
    finally:
        for run in runs:
            run.cleanup()
    return counts


def resume(run, grid, reference):
    """Resume an interrupted table in this process: byte for byte the uninterrupted one."""
    from designer.cli import main

    assert main(["table", str(grid), "--out", str(run.out), "--workers", "1", "--resume",
                 "--quiet"]) == 0
    table, meta = reference
    assert run.out.read_bytes() == table
    assert Path(f"{run.out}.meta.json").read_bytes() == meta


#: The default campaign: one case of each command and kind of stop (SIGINT of a design and of
#: a one-process table, SIGTERM of a sweep, SIGKILL of a two-worker table, both tables then
#: resumed); :func:`test_interrupt_campaign_all_kinds` (``-m slow``) runs the seven cases of
#: every command with every signal.
CASES = [("design", signal.SIGINT, 0.4), ("feasibility", signal.SIGTERM, 1.0),
         ("table1", signal.SIGINT, 1.2), ("table2", signal.SIGKILL, 1.4)]
ALL_CASES = [("design", signal.SIGINT, 0.4), ("design", signal.SIGTERM, 0.5),
             ("feasibility", signal.SIGINT, 1.0), ("table1", signal.SIGINT, 1.2),
             ("table2", signal.SIGTERM, 1.2), ("table2", signal.SIGKILL, 1.4),
             ("table1", signal.SIGKILL, 1.0 + random.Random(10).random())]


def _campaign_of(cases, campaign_dir, reference, capsys, interrupted):
    grid = campaign_dir / "grid.toml"
    counts = campaign(cases, campaign_dir, grid, reference, parallel=4)
    with capsys.disabled():
        print(f"\ninterrupt campaign: {dict(sorted(counts.items()))}")
    assert sum(counts.values()) == len(cases)
    # the signals reach the work: each table run is stopped before its end
    tables = sum(1 for kind, _, _ in cases if kind.startswith("table"))
    assert sum(n for (kind, _, what), n in counts.items()
               if kind.startswith("table") and what != "completed") == tables
    assert sum(n for (_, _, what), n in counts.items() if what == "interrupted") >= interrupted


def test_interrupt_campaign(campaign_dir, reference, capsys):
    _campaign_of(CASES, campaign_dir, reference, capsys, interrupted=2)


@pytest.mark.slow
def test_interrupt_campaign_all_kinds(campaign_dir, reference, capsys):
    _campaign_of(ALL_CASES, campaign_dir, reference, capsys, interrupted=3)


@pytest.mark.slow
def test_interrupt_campaign_random(campaign_dir, reference, capsys):
    grid = campaign_dir / "grid.toml"
    rng = random.Random(2026)
    kinds = ("design", "feasibility", "table1", "table2")
    sigs = (signal.SIGINT, signal.SIGTERM, signal.SIGKILL)
    cases = []
    for _ in range(40):
        kind = rng.choice(kinds)
        cases.append((kind, rng.choice(sigs), rng.uniform(0.5, DURATION[kind])))
    counts = campaign(cases, campaign_dir, grid, reference, parallel=2)
    with capsys.disabled():
        print(f"\nrandom interrupt campaign (40 runs): {dict(sorted(counts.items()))}")
    assert sum(counts.values()) == 40
    assert sum(n for (_, _, what), n in counts.items() if what != "completed") >= 20


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_while_the_command_starts(sig):
    """Before the command line takes over the signals (its imports take 0.2 s or more on a
    busy machine), SIGINT or SIGTERM ends ``designer`` at once with exit code 130 and one
    line, no traceback: the signal is sent as the command line's import begins."""
    code = ("import builtins, os\n"
            "real = builtins.__import__\n"
            "def hook(name, *a, **k):\n"
            "    if name == 'designer.cli':\n"
            f"        os.kill(os.getpid(), {int(sig)})\n"
            "    return real(name, *a, **k)\n"
            "builtins.__import__ = hook\n"
            "import designer.__main__ as entry\n"
            "raise SystemExit(entry.entry())\n")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       cwd=ROOT, env=dict(os.environ, PYTHONPATH=str(ROOT)), timeout=60)
    assert p.returncode == 130, (p.returncode, p.stderr)
    assert p.stderr.count("\n") == 1 and p.stderr.startswith("designer: interrupted; ")
    assert "Traceback" not in p.stderr


def test_importing_the_package_keeps_pythons_signal_handling():
    """``import designer`` (and its command-line module) installs no handler: a library
    caller keeps Python's default SIGINT handling."""
    code = ("import signal, designer, designer.__main__\n"
            "print(signal.getsignal(signal.SIGINT) is signal.default_int_handler,"
            " signal.getsignal(signal.SIGTERM) == signal.SIG_DFL)\n")
    # the child starts with SIGINT at its default, as from a terminal (a job started in the
    # background of a shell inherits SIGINT ignored, and Python then keeps it ignored)
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       cwd=ROOT, env=dict(os.environ, PYTHONPATH=str(ROOT)), timeout=60,
                       preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    assert p.stdout.split() == ["True", "True"], p.stdout + p.stderr
