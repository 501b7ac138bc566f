"""The compiled kernels (designer/compiled.py, the cache of designer/calls.py): a library is
keyed by the content of its functions and found by the digest of every source, it gives the
virtual machine's numbers bit for bit, a design is the same bits with it and without it, and
nothing generated is tracked by git."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from designer import calls, compiled
from designer.calls import Evaluator
from designer.flight import rk4
from models.law import OffsetGains, OffsetLaw

ROOT = Path(__file__).resolve().parents[1]
#: CI sets it where a C compiler exists: there the library must have been built, and no test
#: of it may skip for want of it.
REQUIRED = os.environ.get("DESIGNER_REQUIRE_COMPILED") == "1"
needs_library = pytest.mark.skipif(
    not REQUIRED and (not calls.enabled() or calls.library() is None),
    reason="no compiled library (DESIGNER_COMPILED=0, or no C compiler): the designer runs "
           "in CasADi's virtual machine")
#: A tracked file larger than this is generated or data that belongs elsewhere (issue 19).
LARGEST_TRACKED_BYTES = 300_000


def test_the_library_is_built_where_required():
    if not REQUIRED:
        pytest.skip("DESIGNER_REQUIRE_COMPILED is not 1 (CI sets it where a C compiler exists)")
    assert calls.library() is not None, "the compiled library was not built"
    assert calls.read_manifest(calls.library()) is not None


@needs_library
def test_every_function_of_the_library_runs_compiled_with_the_same_bits():
    """Each kernel of the library against its CasADi function in the virtual machine, on
    inputs in [0.1, 1] (the branches of the legs and events get their test in
    test_unit_phase2_speed and in the whole designs below)."""
    rng = np.random.default_rng(11)
    for f in compiled.functions():
        ev = calls.kernel(f.name(), lambda: None)
        assert ev.kind == "compiled", f.name()
        args = [rng.uniform(0.1, 1.0, f.nnz_in(i)) for i in range(f.n_in())]
        for a, b in zip(ev(*args), Evaluator(f)(*args), strict=True):
            assert np.array_equal(a, b, equal_nan=True), f.name()


def _small(scale=2.0, name="small_kernel"):
    """A small function to compile in a test (a fraction of a second)."""
    x = ca.SX.sym("x", 3)
    return ca.Function(name, [x], [ca.sin(x) * scale + ca.exp(-x)])


def test_the_content_key_follows_the_graphs_the_compiler_flags_and_casadi(monkeypatch):
    """The key changes with any function's graph (one constant), a function's name, an
    added function, the flags or CasADi's version, and with nothing else (order, rebuild)."""
    base = compiled.content_key([_small(), _small(3.0, "other")])
    assert base == compiled.content_key([_small(3.0, "other"), _small()])  # rebuilt, reordered
    changed = [compiled.content_key([_small(2.0000001), _small(3.0, "other")]),
               compiled.content_key([_small(name="renamed"), _small(3.0, "other")]),
               compiled.content_key([_small(), _small(3.0, "other"), _small(1.0, "third")])]
    monkeypatch.setattr(compiled, "CFLAGS", (*compiled.CFLAGS, "-DX"))
    changed.append(compiled.content_key([_small(), _small(3.0, "other")]))
    monkeypatch.setattr(compiled, "CFLAGS", compiled.CFLAGS[:-1])
    monkeypatch.setattr(ca, "__version__", "3.6.0")
    changed.append(compiled.content_key([_small(), _small(3.0, "other")]))
    assert len({base, *changed}) == 6


@pytest.mark.skipif(compiled.compiler() is None, reason="no C compiler on this machine")
def test_a_library_is_compiled_once_per_content_and_found_by_the_sources(tmp_path):
    """Compiled into the cache on the first build; the second build of the same content
    (another source digest: an edited docstring) compiles nothing and records the same key;
    other content compiles again. The compiled function gives the virtual machine's bits."""
    f = _small()
    key, fresh = compiled.build([f], cache=tmp_path, digest="a", say=lambda _: None)
    assert fresh
    again, fresh2 = compiled.build([f], cache=tmp_path, digest="b", say=lambda _: None)
    assert (again, fresh2) == (key, False)
    for digest in ("a", "b"):
        assert calls.source_record(tmp_path, digest).read_text().strip() == key
    manifest = calls.read_manifest(calls.library_folder(tmp_path, key))
    assert set(manifest) == {"small_kernel"}
    x = np.array([0.1, -2.0, 7.5])
    ours = Evaluator(ca.external("small_kernel", manifest["small_kernel"]))(x)[0]
    assert np.array_equal(ours, Evaluator(f)(x)[0])
    other, fresh3 = compiled.build([_small(2.5)], cache=tmp_path, digest="a",
                                   say=lambda _: None)
    assert fresh3 and other != key
    assert calls.source_record(tmp_path, "a").read_text().strip() == other
    assert not list(tmp_path.glob("kernels/.build-*"))  # no temporary folder left


def test_a_failed_compile_is_recorded_and_leaves_the_virtual_machine(tmp_path, monkeypatch):
    """A compiler that fails: the key's folder says why, holds no library, and the failure
    is not retried (the second build compiles nothing) until asked to (``retry``)."""
    monkeypatch.setenv("CC", "false")
    said = []
    key, fresh = compiled.build([_small()], cache=tmp_path, digest="a", say=said.append)
    assert not fresh and "not compiled" in said[-1]
    folder = calls.library_folder(tmp_path, key)
    assert "false failed" in (folder / "failed.txt").read_text()
    assert calls.read_manifest(folder) is None
    said.clear()
    assert compiled.build([_small()], cache=tmp_path, digest="a", say=said.append) == (key,
                                                                                       False)
    assert said == []
    monkeypatch.delenv("CC")
    if compiled.compiler() is not None:  # a compiler there now: --retry builds it
        assert compiled.build([_small()], cache=tmp_path, digest="a", say=said.append,
                              retry=True) == (key, True)
        assert calls.read_manifest(folder) is not None


def test_the_source_digest_covers_every_file_of_both_packages(tmp_path):
    """Every .py file of designer/ and models/, found by walking (no list kept by hand):
    an edit in a nested module, an added file or a removed one changes the digest; bytecode
    caches do not."""
    for pkg in calls.SOURCE_PACKAGES:
        shutil.copytree(ROOT / pkg, tmp_path / pkg, ignore=shutil.ignore_patterns("*.pyc"))
    base = calls.source_digest(tmp_path)
    assert base == calls.source_digest(ROOT)  # the same files, wherever they lie
    cache = tmp_path / "designer" / "__pycache__"
    cache.mkdir(exist_ok=True)
    (cache / "x.py").write_text("ignored = 1\n")
    assert calls.source_digest(tmp_path) == base
    digests = set()
    nested = tmp_path / "designer" / "flight" / "rk4.py"
    text = nested.read_text()
    nested.write_text(text + "\n")
    digests.add(calls.source_digest(tmp_path))
    nested.write_text(text)
    assert calls.source_digest(tmp_path) == base
    (tmp_path / "models" / "extra.py").write_text("X = 1\n")
    digests.add(calls.source_digest(tmp_path))
    (tmp_path / "models" / "extra.py").unlink()
    (tmp_path / "models" / "angles.py").unlink()
    digests.add(calls.source_digest(tmp_path))
    assert base not in digests and len(digests) == 3


def test_no_generated_or_large_file_is_tracked():
    """Generated code belongs to the build (the cache), not to git: no tracked C source of
    the kernels, no shared object, no file over 300 KB."""
    if not (ROOT / ".git").exists() or shutil.which("git") is None:
        pytest.skip("not a git checkout")
    files = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True,
                           check=True).stdout.decode().split("\0")
    big = [f for f in files if f and (ROOT / f).is_file()
           and (ROOT / f).stat().st_size > LARGEST_TRACKED_BYTES]
    assert big == []
    assert not [f for f in files if f.endswith((".so", ".pyd")) or "_kernels" in f]


@needs_library
@pytest.mark.parametrize("n", [3, 96, 1000, 1500, 2051])
@pytest.mark.parametrize("path", [False, True])
def test_a_flight_in_chunks_is_the_one_mapaccum_bit_for_bit(n, path):
    """An n-step flight runs as the library's 2**k-step chunks of n's binary digits."""
    rng = np.random.default_rng(n)
    m = 4 if path else 3
    state = np.r_[-0.8, 0.05, 0.1, [0.0][: m - 3]]
    law = OffsetLaw(OffsetGains(N=4.0, b0=-0.05, b1=0.4, c=0.01), 1.0,
                    rng.uniform(-0.2, 0.2, 2), (0.0, 0.0))
    prm = np.r_[law.params(), [0.1][: m - 3]]  # a path flight's w_n
    ts = rk4.cosine_grid(0.0, 0.9, n)
    th = np.vstack([ts[:-1], np.diff(ts)])
    acc = np.concatenate([state, prm])
    flight = rk4.flight_function(n, path=path)
    assert flight.chunked  # the library's chunks, not one mapaccum
    one = Evaluator(rk4.chunk_function(n, path=path))(acc, th)[0]
    assert np.array_equal(flight(acc, th)[0], one.reshape(acc.size, n))


def _design_json(name, env_extra):
    env = dict(os.environ, **env_extra)
    probe = subprocess.run([sys.executable, "-c", "import designer.calls as c; "
                            "print(c.library() is not None, c.trusted())"],
                           capture_output=True, text=True, env=env, check=True, timeout=60)
    on = env_extra.get("DESIGNER_COMPILED") != "0"
    assert probe.stdout.split() == [str(on), str(on)]  # the library on, and off, for real
    out = subprocess.run([sys.executable, "-m", "designer", "design",
                          str(ROOT / "examples" / f"{name}.toml"), "--json",
                          "--reproducible"], capture_output=True, text=True, env=env,
                         check=True, timeout=120).stdout
    return json.loads(out)


@needs_library
@pytest.mark.parametrize("name", ["paper_two_thirds", "paper_free_gains", "space_climb_through"])
def test_a_design_is_the_same_bits_compiled_and_in_the_virtual_machine(name):
    """Phase 2 included, N and b1 free, a 3D pair: every number of the result."""
    assert _design_json(name, {}) == _design_json(name, {"DESIGNER_COMPILED": "0"})


@needs_library
def test_a_library_of_this_model_is_used_without_building_the_model():
    """The cache records the library's key for this installation's sources: its kernels are
    taken at once, and a design builds neither the transcription nor a kernel's CasADi
    function."""
    from designer import GainProgram, Scenario, design

    assert calls.trusted()
    built = []

    def build():
        built.append(1)
        raise AssertionError("built")

    ev = calls.kernel("rk4_64_0", build)
    assert ev.kind == "compiled" and not built
    program = GainProgram()
    r = design(Scenario.from_toml(ROOT / "examples" / "paper_table1.toml"), program=program)
    assert r.success and not program.transcription_built
