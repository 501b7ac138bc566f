"""Nothing lost (issue 4, section 5): output files are the old one or the new one, whole.

A child process writes large JSON files over and over with ``designer.io.write_atomic`` and is
killed with SIGKILL at random moments; afterwards every result file that exists must parse.
The same for ``designer design --out`` killed mid-run. The only debris SIGKILL may leave are
``.tmp-*`` files (the rename never happened), never a truncated result.
"""

import json
import os
import random
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from designer.files import write_atomic

ROOT = Path(__file__).resolve().parent.parent
EXAMPLE = ROOT / "examples" / "paper_table1.toml"

WRITER = textwrap.dedent("""
    import json, sys
    from designer.files import write_atomic
    folder = sys.argv[1]
    payload = "x" * 200_000
    k = 0
    print("ready", flush=True)
    while True:
        k += 1
        for name in ("a.json", "b.json", "c.json"):
            doc = {"k": k, "name": name, "rows": [[k, i, payload[: (k * 7919 + i) % 200_000]]
                                                  for i in range(12)]}
            write_atomic(f"{folder}/{name}", json.dumps(doc))
""")


def _results(folder):
    return [p for p in Path(folder).iterdir() if not p.name.startswith(".tmp-")]


def _kill(proc):
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=10)


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    return env


def test_write_atomic_survives_sigkill(tmp_path):
    rnd = random.Random(20240604)
    seen_k = set()
    for _ in range(12):
        proc = subprocess.Popen([sys.executable, "-c", WRITER, str(tmp_path)],
                                stdout=subprocess.PIPE, env=_env(), cwd=ROOT)
        try:
            assert proc.stdout.readline().strip() == b"ready"
            time.sleep(rnd.uniform(0.0, 0.4))
        finally:
            _kill(proc)
            proc.stdout.close()
        for p in _results(tmp_path):
            doc = json.loads(p.read_text())  # whole: old or new, never cut
            assert doc["name"] == p.name
            assert len(doc["rows"]) == 12
            seen_k.add(doc["k"])
        for p in Path(tmp_path).iterdir():
            assert p.name.startswith(".tmp-") or p.suffix == ".json", p
    assert seen_k, "the writer never completed a file: the test proved nothing"


def test_write_atomic_replaces_whole_and_cleans_up_on_error(tmp_path):
    p = tmp_path / "r.json"
    write_atomic(p, '{"v": 1}\n')
    assert json.loads(p.read_text()) == {"v": 1}
    write_atomic(p, '{"v": 2}\n')
    assert json.loads(p.read_text()) == {"v": 2}
    with pytest.raises(TypeError):
        write_atomic(p, b"bytes in text mode")  # fails inside the write
    assert json.loads(p.read_text()) == {"v": 2}
    assert [q.name for q in tmp_path.iterdir()] == ["r.json"], "temporary file left behind"


def test_write_atomic_creates_the_folder(tmp_path):
    p = tmp_path / "new" / "deeper" / "r.json"
    write_atomic(p, "{}\n")
    assert p.read_text() == "{}\n"


def test_design_out_survives_sigkill(tmp_path):
    """``designer design --out`` killed at random moments: the old result or the new one."""
    out = tmp_path / "result.json"
    old = '{"old": true}\n'
    out.write_text(old)
    rnd = random.Random(7)
    cmd = [sys.executable, "-m", "designer", "design", str(EXAMPLE), "--out", str(out)]
    # a full run first: how long it takes here, and what the new file is
    t0 = time.perf_counter()
    done = subprocess.run(cmd, capture_output=True, env=_env(), cwd=ROOT, timeout=120)
    full = time.perf_counter() - t0
    assert done.returncode == 0, done.stderr
    new = out.read_text()
    assert json.loads(new)["success"] is True
    for _ in range(6):
        out.write_text(old)
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                env=_env(), cwd=ROOT)
        time.sleep(rnd.uniform(0.3 * full, 1.05 * full))
        if proc.poll() is None:
            _kill(proc)
        else:
            proc.wait()
        text = out.read_text()
        assert text in (old, new) or json.loads(text)["success"] is True
        json.loads(text)
        for p in tmp_path.iterdir():
            assert p.name == "result.json" or p.name.startswith(".tmp-"), p
