"""CLI: Ctrl-C acts within about a second during a long fleet design, and a closed pipe is
no failure (issue 22, part 4).

Before: SIGINT that arrived inside CasADi was only recorded and acted on after the whole
design (17 of 20 SIGINTs on a 32-UAV fleet took 7.5-23.9 s); ``designer design ... | head -1``
ended in a BrokenPipe traceback and exit 1. Measured after the fix on the 32-UAV ring below
(2 shared cores): 28 SIGINTs at random moments in [2, 20] s, each acted within 0.27-1.30 s
(the ``-m slow`` campaign prints its own). The bound asserted is 2.5 s: the one-second hard
exit (designer.cli.HARD_EXIT_S) plus the interpreter's start and a loaded machine's slack.
"""

import math
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from processes import children, left_after  # tests/processes.py (conftest.py: on the path)

ROOT = Path(__file__).resolve().parents[1]
#: Exit within this long of the signal (s): see the module notes.
BOUND_S = 2.5


def ring(n, path):
    lines = [f'name = "ring{n}"']
    for i in range(n):
        a = 2 * math.pi * i / n
        lines += ["[[uav]]", f'name = "U{i}"',
                  f"position_m = [{20000 * math.cos(a):.3f}, {20000 * math.sin(a):.3f}]",
                  "speed_mps = 200.0", f"heading_rad = {a + math.pi + 0.05 * ((i % 3) - 1):.6f}",
                  "radius_m = 150.0", "max_overload_g = 6.0"]
    path.write_text("\n".join(lines) + "\n")
    return path


def interrupted_after(scenario, out, delay_s, signum=signal.SIGINT):
    p = subprocess.Popen([sys.executable, "-m", "designer", "design", str(scenario), "--out",
                          str(out)], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                         text=True)
    time.sleep(delay_s)
    t = time.perf_counter()
    p.send_signal(signum)
    try:
        err = p.communicate(timeout=60)[1]
    finally:
        p.kill()
    return time.perf_counter() - t, p.returncode, err


def test_sigint_acts_within_about_a_second_on_a_32_uav_fleet(tmp_path):
    # the design of this ring takes ~40 s on 2 cores: the signal comes mid-design
    sc = ring(32, tmp_path / "ring32.toml")
    before = children()
    for k, (delay, sig) in enumerate([(3.0, signal.SIGINT), (4.5, signal.SIGTERM)]):
        out = tmp_path / f"r{k}.json"
        dt, rc, err = interrupted_after(sc, out, delay, sig)
        assert rc == 130, err
        assert dt < BOUND_S, f"{sig.name} took {dt:.2f} s"
        assert err.strip() == "designer: interrupted; nothing was written"
        assert not out.exists()
    assert not list(tmp_path.glob("*.tmp*")) and not list(tmp_path.glob(".*"))
    assert not left_after(before)


@pytest.mark.slow
def test_sigint_campaign_on_a_32_uav_fleet(tmp_path):
    sc = ring(32, tmp_path / "ring32.toml")
    rnd = random.Random(22)
    times = []
    for k in range(20):
        dt, rc, err = interrupted_after(sc, tmp_path / f"r{k}.json", rnd.uniform(2.0, 20.0))
        assert rc == 130, err
        times.append(dt)
    print(f"SIGINT to exit over 20 runs: {min(times):.2f}-{max(times):.2f} s")
    assert max(times) < BOUND_S


@pytest.mark.parametrize("reader", ["head -1", "true"])
def test_a_closed_pipe_is_not_a_failure(tmp_path, reader):
    out = tmp_path / "r.json"
    ex = ROOT / "examples" / "paper_table1.toml"
    cmd = (f"{sys.executable} -m designer design {ex} --out {out} "
           f"| {reader}; exit ${{PIPESTATUS[0]}}")
    p = subprocess.run(["bash", "-c", cmd], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert "Traceback" not in p.stderr and "BrokenPipe" not in p.stderr
    if reader == "head -1":
        assert p.stdout.startswith("scenario paper-table1: designed and validated")
    assert out.exists()
