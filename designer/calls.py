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
"""

import threading

import casadi as ca
import numpy as np


class Evaluator:
    """``f`` (every input and output dense) called through its buffer; one buffer a thread.

    Raises ValueError for an argument of the wrong shape, and RuntimeError, as an ordinary
    call does, when the evaluation reports a failure.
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
            b = self._local.buffer = (buf, ev, ins, outs)
        return b

    def __call__(self, *args):
        buf, ev, ins, outs = self._buffer()
        for i, (a, x) in enumerate(zip(ins, args, strict=True)):
            x = np.asarray(x, dtype=float)
            m, n = self._in_shapes[i]
            # an (m, n) array, or its m*n entries in column-major order
            if not (x.shape == (m, n) or x.shape == (m * n,) or (n == 1 and x.shape == (m,))):
                raise ValueError(f"input {i} of {self.function.name()} must be ({m}, {n}) "
                                 f"or flat with {m * n} entries, got shape {x.shape}")
            a[:] = np.ravel(x, order="F")
        ev()
        if buf.ret() != 0:
            raise RuntimeError(f"the evaluation of {self.function.name()} failed")
        res = []
        for o, (m, n) in zip(outs, self._shapes, strict=True):
            # a matrix comes back as the (m, n) view of a copy in CasADi's column-major order
            res.append(o.copy() if n == 1 else o.copy().reshape((n, m)).T)
        return res

