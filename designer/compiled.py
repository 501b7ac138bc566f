"""The designer's hot CasADi functions as C, compiled once into the user cache.

The hot functions -- the Newton residual of the square problem (``square_60``, 8 evaluations
a design), the first guess's flight (``metrics_60``), the validation's passes
(:mod:`designer.flight.passes`), the RK4 flights and tracks and phase 2's flights
(:mod:`designer.flight.rk4`) -- compiled run 2-3 times faster than in CasADi's virtual
machine and give the same numbers bit for bit (C with the same operations in the same order,
no floating-point contraction): docs/speed.md.

Nothing generated is kept in the repository. :func:`build` builds the functions, keys them by
their content (:func:`content_key`: the CasADi version, the compiler flags and every
function's serialized graph), and, when the cache holds no library of that key, writes the C
with CasADi's code generator and compiles it (in :data:`PARTS` parts, side by side) into
``<cache>/kernels/<key>/``; it then records the key for this installation's sources
(:func:`designer.calls.source_digest`). :func:`designer.calls.library` runs it at first use;
it can be run ahead (CI does)::

    python -m designer.compiled            # build (or find) this model's library; say where

The flights are compiled for 2**k steps (k = 0 .. 10); an n-step flight runs as the chunks of
n's binary digits, one after the other (:class:`designer.flight.rk4.Flight`).
"""

import argparse
import fcntl
import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import casadi as ca

from designer import calls
from designer.flight import dispersion, passes, rk4
from designer.solver import transcription

#: The compiler's flags: -O1 (-O2 compiles twice as long for no measurable gain here) and no
#: floating-point contraction, so that the C gives the virtual machine's bits.
CFLAGS = ("-O1", "-ffp-contract=off", "-fPIC", "-shared")
#: The library is compiled in this many parts at once (the machine's cores, two here).
PARTS = 2


def functions():
    """The CasADi functions the library holds: each module's ``kernel_functions()`` (their
    names are what :func:`designer.calls.kernel` looks up)."""
    return [*transcription.kernel_functions(), *rk4.kernel_functions(),
            *passes.kernel_functions(), *dispersion.kernel_functions()]


def content_key(fs):
    """SHA-256 (hex) of what a library of ``fs`` is compiled from: the CasADi version (its
    code generator), the compiler flags and each function's name and serialized graph."""
    h = hashlib.sha256(f"casadi {ca.__version__}\ncflags {' '.join(CFLAGS)}\n".encode())
    for f in sorted(fs, key=lambda f: f.name()):
        h.update(f"{f.name()}\n".encode())
        h.update(f.serialize().encode())
    return h.hexdigest()


def _parts(fs, parts):
    """``fs`` in ``parts`` groups of about equal size (largest first, each to the lightest)."""
    groups = [[] for _ in range(max(1, min(parts, len(fs))))]
    sizes = [0] * len(groups)
    for f in sorted(fs, key=lambda f: -f.n_instructions()):
        i = sizes.index(min(sizes))
        groups[i].append(f)
        sizes[i] += f.n_instructions()
    return groups


def compiler():
    """The C compiler: ``$CC``, else ``cc`` or ``gcc`` on the path, else None."""
    for cc in (os.environ.get("CC"), "cc", "gcc"):
        if cc and shutil.which(cc):
            return cc
    return None


def _compile(fs, folder, *, parts=PARTS):
    """Write the C of ``fs`` and compile it into ``folder`` (which must not exist yet),
    atomically: a temporary folder beside it, renamed when every part is built. Returns
    None, or the reason it could not be built."""
    cc = compiler()
    if cc is None:
        return "no C compiler (set CC, or install gcc)"
    tmp = Path(tempfile.mkdtemp(prefix=".build-", dir=folder.parent))
    jobs, manifest = [], {}
    try:
        for i, group in enumerate(_parts(fs, parts)):
            cg = ca.CodeGenerator(f"kernels_{i}", {"with_header": False, "verbose": False})
            for f in group:
                cg.add(f)
                manifest[f.name()] = f"kernels_{i}.so"
            (tmp / f"kernels_{i}.c").write_text(cg.dump())
            jobs.append(subprocess.Popen(
                [cc, *CFLAGS, f"kernels_{i}.c", "-o", f"kernels_{i}.so", "-lm"], cwd=tmp,
                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True))
        errors = [job.communicate()[1] for job in jobs]
        if any(job.returncode for job in jobs):
            return f"{cc} failed: " + " ".join(e.strip() for e in errors)[-400:]
        for i in range(len(jobs)):
            (tmp / f"kernels_{i}.c").unlink()  # the source is regenerated, never kept
        (tmp / "manifest.json").write_text(json.dumps(
            {"casadi": ca.__version__, "cflags": list(CFLAGS), "functions": manifest},
            indent=1))
        tmp.rename(folder)
        tmp = None
        return None
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
        for job in jobs:  # interrupted: no compiler left running
            if job.poll() is None:
                job.kill()
                job.wait()


def build(fs=None, *, cache=None, digest=None, say=print, retry=False):
    """Find or compile the library of ``fs`` (default :func:`functions`) in ``cache``
    (default :func:`designer.calls.cache_dir`), and record its key for the sources of
    ``digest`` (default this installation's, :func:`designer.calls.source_digest`).

    Returns ``(key, compiled)``: the content key, and whether this call compiled it (False
    when the cache had it). A build that fails is recorded (``failed.txt`` in the key's
    folder) so that later processes do not try again: they run the virtual machine.
    Concurrent builds wait for each other (a lock in the cache). ``retry`` compiles again
    where a build of this key failed (a C compiler installed since).
    """
    cache = calls.cache_dir() if cache is None else Path(cache)
    digest = calls.source_digest() if digest is None else digest
    fs = functions() if fs is None else fs
    key = content_key(fs)
    kernels = cache / "kernels"
    (kernels / "sources").mkdir(parents=True, exist_ok=True)
    folder = calls.library_folder(cache, key)
    compiled = False
    with open(kernels / ".lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file closes
        if retry and (folder / "failed.txt").exists():
            shutil.rmtree(folder)
        if not folder.exists():
            say(f"designer: compiling the kernels of this model once ({len(fs)} functions, "
                f"10-30 s) into {folder}")
            t = time.perf_counter()
            why = _compile(fs, folder)
            if why is None:
                compiled = True
                say(f"designer: compiled in {time.perf_counter() - t:.1f} s")
            else:
                folder.mkdir()
                (folder / "failed.txt").write_text(why + "\n")
                say(f"designer: the kernels were not compiled ({why}); CasADi's virtual "
                    f"machine runs them (the same results, about twice as slow; once a compiler is "
                    f"there: python -m designer.compiled --retry)")
        record = calls.source_record(cache, digest)
        part = record.with_name(f".{record.name}.{os.getpid()}")
        part.write_text(key + "\n")
        part.replace(record)
    return key, compiled


def main(argv=None):
    """``python -m designer.compiled [--quiet-if-cached]``: build or find the library."""
    ap = argparse.ArgumentParser(prog="python -m designer.compiled", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quiet-if-cached", action="store_true",
                    help="say nothing when the library was in the cache already")
    ap.add_argument("--retry", action="store_true",
                    help="compile again where this model's build failed before")
    args = ap.parse_args(argv)
    key, compiled = build(say=lambda text: print(text, file=sys.stderr), retry=args.retry)
    if not args.quiet_if_cached:
        folder = calls.library_folder(calls.cache_dir(), key)
        usable = calls.read_manifest(folder) is not None
        print(f"kernels {key[:16]}: {folder} ({'compiled now' if compiled else 'cached'}"
              f"{'' if usable else ', not usable: see failed.txt'})", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
