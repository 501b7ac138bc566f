"""CasADi functions called on numpy arrays without the per-call conversions.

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

:func:`kernel` gives the evaluator of one of the designer's hot functions: from the compiled
library when the package has one (:mod:`designer.compiled`: the same functions as C, built
at install time, never at run time) *and* it was generated from this very model -- the same
source files (:data:`MODEL_SOURCES`) and CasADi version, whose digest (:func:`model_digest`)
the library holds as its ``kernels_digest`` function; its functions are then used without
building their CasADi counterparts (that saves ~0.1 s a process: the transcription and
phase 2's legs). A library of another digest (a source edited since it was generated, or
another CasADi) is not used at all: CasADi's virtual machine runs everything, with the same
results as before the library existed (``python -m designer.compiled`` and a reinstall
rebuild it). ``DESIGNER_COMPILED=0`` in the environment turns the library off.
"""

import hashlib
import importlib.machinery
import os
import threading
from pathlib import Path

import casadi as ca
import numpy as np

_LIBRARY = []  # [] until looked for; then [path or None]
_TRUSTED = []  # [] until checked; then [True or False]

#: The files the compiled library is generated from, relative to the designer package (a
#: folder: its .py files): what :func:`model_digest` hashes.
MODEL_SOURCES = ("compiled.py", "flight/rk4.py", "flight/passes.py", "solver/transcription.py",
                 "../models")
#: The library's function giving the digest of the model it was generated from.
DIGEST_FUNCTION = "kernels_digest"


def model_digest():
    """The model's digest: 16 numbers (SHA-256 of the CasADi version and of the source files
    of :data:`MODEL_SOURCES`, two bytes a number), as :mod:`designer.compiled` stores it."""
    h = hashlib.sha256(f"casadi {ca.__version__}\n".encode())
    here = Path(__file__).parent
    for rel in MODEL_SOURCES:
        path = (here / rel).resolve()
        files = sorted(path.glob("*.py")) if path.is_dir() else [path]
        for f in files:
            h.update(f"{rel}/{f.name}\n".encode())
            h.update(f.read_bytes())
    d = h.digest()
    return [float(d[i] * 256 + d[i + 1]) for i in range(0, len(d), 2)]


def trusted():
    """Whether the compiled library was generated from this model (:func:`model_digest`)."""
    if not _TRUSTED:
        ok = False
        lib = library()
        if lib is not None:
            try:
                ext = ca.external(DIGEST_FUNCTION, lib)
                ok = Evaluator(ext)()[0].tolist() == model_digest()
            except (RuntimeError, OSError, ValueError):
                ok = False
        _TRUSTED.append(ok)
    return _TRUSTED[0]


def kernel(name, build):
    """The :class:`Evaluator` of the kernel ``name``: the compiled library's when the library
    was generated from this model (:func:`trusted`; ``build`` is not called), else that of
    ``build()``'s CasADi function (the virtual machine)."""
    if trusted():
        try:
            ext = ca.external(name, library())
        except RuntimeError:  # not in the library: the virtual machine's
            ext = None
        if ext is not None:
            ev = Evaluator(ext)
            ev.kind = "compiled"
            return ev
    return Evaluator(build())


def library():
    """Path of the compiled library (``designer/_kernels*.so`` or the platform's suffix),
    or None when it was not built or ``DESIGNER_COMPILED=0``."""
    if not _LIBRARY:
        found = None
        if os.environ.get("DESIGNER_COMPILED", "1") != "0":
            here = Path(__file__).parent
            for suffix in importlib.machinery.EXTENSION_SUFFIXES:
                if (here / f"_kernels{suffix}").is_file():
                    found = str(here / f"_kernels{suffix}")
                    break
        _LIBRARY.append(found)
    return _LIBRARY[0]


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
