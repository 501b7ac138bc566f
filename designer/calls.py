"""CasADi functions called on numpy arrays without the per-call conversions, and the
compiled library of the hot ones.

An ordinary call of a :class:`casadi.Function` from Python converts every input to a ``DM``
and every output back to numpy: for the small functions the designer calls thousands of
times (the Newton residual of the square problem, the RK4 flights) that costs more than the
evaluation itself (measured on the square problem's residual and Jacobian: 140 us a call
with the conversions, 44 us through the function's buffer). :class:`Evaluator` keeps one
buffer per thread, bound to preallocated numpy arrays, and copies the arguments in and the
results out: the same numbers as an ordinary call, bit for bit.

Arrays are exchanged in CasADi's column-major order: an input of shape (m, n) takes any
array of that shape (or its m*n entries in column-major order); an output of shape (m, n)
is returned as an (m, n) array (a column vector, m x 1, as a flat array of m).

:func:`kernel` gives the evaluator of one of the designer's hot functions, compiled when it
can be. The compiled functions live in a user cache (:func:`cache_dir`), keyed by their
*content*: the SHA-256 of the CasADi version, the compiler flags and every function's
serialized graph (:mod:`designer.compiled` generates the C and compiles it, once, at first
use). A process finds its library in two steps:

1. the digest of this installation's sources (:func:`source_digest`: every ``.py`` file of
   the ``designer`` and ``models`` packages, found by walking them, and the CasADi and NumPy
   versions) names the content key recorded for it (``kernels/sources/<digest>``);
2. the content key names the library folder (``kernels/<key>/manifest.json``: the function
   names and the shared object holding each).

When step 1 finds nothing -- a new installation, any source edited, another CasADi --
:func:`library` runs ``python -m designer.compiled`` (another process, so that this one
never builds what it does not fly): it builds every function, hashes their serialization,
and compiles only when no library of that content exists (a docstring edit costs ~1 s, a
change of the model ~10 s of compiling, once). A library therefore never disagrees with the
functions it stands for, whatever file or version changed. Its functions are then used
without building their CasADi counterparts (about 0.1-0.5 s less to start a process).

Without a C compiler (or when compiling fails) that is recorded for the content key and
every function runs in CasADi's virtual machine, with the same numbers.
``DESIGNER_COMPILED=0`` turns the library off (nothing is looked up or compiled);
``DESIGNER_CACHE`` sets the cache folder.
"""

import hashlib
import json
import os
import subprocess
import sys
import threading
from pathlib import Path

import casadi as ca
import numpy as np

_LIBRARY = []  # [] until looked for; then [folder or None]
_MANIFEST = {}  # function name -> shared object of the library

#: The packages whose every source file is in :func:`source_digest`.
SOURCE_PACKAGES = ("designer", "models")


def enabled():
    """Whether the compiled library may be used (``DESIGNER_COMPILED`` is not ``0``)."""
    return os.environ.get("DESIGNER_COMPILED", "1") != "0"


def cache_dir():
    """The designer's user cache: ``$DESIGNER_CACHE``, else ``$XDG_CACHE_HOME`` or
    ``~/.cache``, under ``offset-guidance-designer``."""
    env = os.environ.get("DESIGNER_CACHE")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "offset-guidance-designer"


def source_digest(root=None):
    """SHA-256 (hex) of the CasADi and NumPy versions and of every ``.py`` file of the
    packages :data:`SOURCE_PACKAGES` under ``root`` (default: where this installation's
    packages are), by relative path: any edit, added or removed file changes it."""
    root = Path(__file__).resolve().parents[1] if root is None else Path(root)
    h = hashlib.sha256(f"casadi {ca.__version__}\nnumpy {np.__version__}\n".encode())
    for pkg in SOURCE_PACKAGES:
        for f in sorted((root / pkg).rglob("*.py")):
            rel = f.relative_to(root)
            if "__pycache__" in rel.parts:
                continue
            h.update(f"{rel.as_posix()}\n{f.stat().st_size}\n".encode())
            h.update(f.read_bytes())
    return h.hexdigest()


def source_record(cache, digest):
    """The file that records the content key of the sources of ``digest``."""
    return Path(cache) / "kernels" / "sources" / digest


def library_folder(cache, key):
    """The folder of the library of content ``key``."""
    return Path(cache) / "kernels" / key


def read_manifest(folder):
    """``{name: shared object path}`` of the library in ``folder``, or None when it holds no
    usable library (not built, or its build failed: then ``failed.txt`` says why)."""
    try:
        data = json.loads((Path(folder) / "manifest.json").read_text())
    except (OSError, ValueError):
        return None
    return {name: str(Path(folder) / so) for name, so in data["functions"].items()}


def _lookup(cache, digest):
    try:
        key = source_record(cache, digest).read_text().strip()
    except OSError:
        return None, None
    folder = library_folder(cache, key)
    return folder, read_manifest(folder)


def library():
    """Folder of the compiled library of this model, or None (``DESIGNER_COMPILED=0``, no
    C compiler, or a failed build: then every kernel runs in the virtual machine). Looked
    up once a process; built first when no library is recorded for these sources."""
    if not _LIBRARY:
        found = None
        if enabled():
            cache, digest = cache_dir(), source_digest()
            folder, manifest = _lookup(cache, digest)
            if folder is None:
                _build(cache)
                folder, manifest = _lookup(cache, digest)
            if manifest is not None:
                _MANIFEST.update(manifest)
                found = folder
        _LIBRARY.append(found)
    return _LIBRARY[0]


def set_library(folder):
    """Use the library in ``folder`` for the functions made from now on in this process, or
    none (``None``: every kernel in the virtual machine); what a test or a benchmark uses to
    compare the two ways in one process. Returns the folder used before."""
    before = library()
    _LIBRARY[:] = [None if folder is None else Path(folder)]
    _MANIFEST.clear()
    if folder is not None:
        manifest = read_manifest(folder)
        if manifest is None:
            raise ValueError(f"{folder} holds no compiled library")
        _MANIFEST.update(manifest)
    return before


def _build(cache):
    """``python -m designer.compiled`` into ``cache`` (it says on stderr what it compiles;
    its failure leaves the virtual machine running, and is said once)."""
    env = dict(os.environ, DESIGNER_COMPILED="0", DESIGNER_CACHE=str(cache))
    try:
        subprocess.run([sys.executable, "-m", "designer.compiled", "--quiet-if-cached"],
                       env=env, check=True, timeout=900)
    except (OSError, subprocess.SubprocessError) as exc:
        print(f"designer: the compiled kernels could not be built ({exc}); running in "
              f"CasADi's virtual machine (the same results, slower)", file=sys.stderr)


def trusted():
    """Whether the compiled library of this model is in use (:func:`library`)."""
    return library() is not None


def kernel(name, build):
    """The :class:`Evaluator` of the kernel ``name``: the compiled library's when it holds
    ``name`` (``build`` is not called), else that of ``build()``'s CasADi function (the
    virtual machine)."""
    if trusted() and name in _MANIFEST:
        ev = Evaluator(ca.external(name, _MANIFEST[name]))
        ev.kind = "compiled"
        return ev
    return Evaluator(build())


class Evaluator:
    """``f`` (every input and output dense) called through its buffer; one buffer a thread.

    Raises ValueError for an argument of the wrong shape, and RuntimeError, as an ordinary
    call does, when the evaluation reports a failure. :attr:`kind` says what runs: "vm", or
    "compiled" for a :func:`kernel` of the compiled library.
    """

    def __init__(self, f: ca.Function):
        for kind, n, nnz, numel in (("input", f.n_in(), f.nnz_in, f.numel_in),
                                    ("output", f.n_out(), f.nnz_out, f.numel_out)):
            for i in range(n):
                if nnz(i) != numel(i):
                    raise ValueError(f"{kind} {i} of {f.name()} is sparse: densify it first")
        self.function = f
        self._in_shapes = [(f.size1_in(i), f.size2_in(i)) for i in range(f.n_in())]
        self._shapes = [(f.size1_out(i), f.size2_out(i)) for i in range(f.n_out())]
        self._local = threading.local()
        self.kind = "vm"

    def _buffer(self):
        b = getattr(self._local, "buffer", None)
        if b is None:
            f = self.function
            ins = [np.zeros(f.nnz_in(i)) for i in range(f.n_in())]
            outs = [np.zeros(f.nnz_out(i)) for i in range(f.n_out())]
            buf, ev = f.buffer()
            for i, a in enumerate(ins):
                buf.set_arg(i, memoryview(a))
            for i, a in enumerate(outs):
                buf.set_res(i, memoryview(a))
            # each input with its (m, n) view in CasADi's column-major order and the shapes
            # it is taken in; each output with the shape it is returned in
            slots = [(a, a.reshape((n, m)).T, (m, n), (m * n,), (m,) if n == 1 else None)
                     for a, (m, n) in zip(ins, self._in_shapes, strict=True)]
            plan = [(o, None if n == 1 else (n, m))
                    for o, (m, n) in zip(outs, self._shapes, strict=True)]
            b = self._local.buffer = (buf, ev, slots, plan)
        return b

    def __call__(self, *args):
        buf, ev, slots, plan = self._buffer()
        if len(args) != len(slots):
            raise TypeError(f"{self.function.name()} takes {len(slots)} inputs, "
                            f"got {len(args)}")
        for i, ((a, v, full, flat, col), x) in enumerate(zip(slots, args, strict=True)):
            x = np.asarray(x, dtype=float)
            # an (m, n) array, or its m*n entries in column-major order
            shape = x.shape
            if shape == full:
                v[...] = x
            elif shape == flat or shape == col:
                a[:] = x
            else:
                raise ValueError(f"input {i} of {self.function.name()} must be {full} "
                                 f"or flat with {flat[0]} entries, got shape {shape}")
        ev()
        if buf.ret() != 0:
            raise RuntimeError(f"the evaluation of {self.function.name()} failed")
        # a matrix comes back as the (m, n) view of a copy in CasADi's column-major order
        return [o.copy() if t is None else o.copy().reshape(t).T for o, t in plan]
