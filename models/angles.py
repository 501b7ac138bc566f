"""Angle branches (docs/law.md): headings in [0, 2*pi), sight angles near them."""

import numpy as np

TWO_PI = 2.0 * np.pi


def _scalar(a):
    """Whether ``a`` is one real number (a Python or numpy float or int): then the branches
    are taken with Python's float arithmetic, whose % and round() are numpy's np.mod and
    np.round for one float (the same result, without the array machinery)."""
    return type(a) in (float, int, np.float64)


def _out(a):
    return float(a) if np.ndim(a) == 0 else a


def wrap_2pi(angle):
    """Return ``angle`` on the branch [0, 2*pi)."""
    if _scalar(angle):
        a = float(angle) % TWO_PI
        return 0.0 if a >= TWO_PI else a
    a = np.mod(np.asarray(angle, dtype=float), TWO_PI)
    # np.mod returns exactly 2*pi for tiny negative inputs
    return _out(np.where(a >= TWO_PI, 0.0, a))


def wrap_pi(angle):
    """Return ``angle`` on the branch (-pi, pi]."""
    if _scalar(angle):
        return np.pi - (np.pi - float(angle)) % TWO_PI
    return _out(np.pi - np.mod(np.pi - np.asarray(angle, dtype=float), TWO_PI))


def unwrap_near(angle, reference):
    """Return ``angle + 2*pi*k`` that lies within pi of ``reference`` (k = the nearest
    integer to (reference - angle) / 2*pi)."""
    if _scalar(angle) and _scalar(reference):
        a = float(angle)
        k = (float(reference) - a) / TWO_PI
        if k == k and abs(k) != float("inf"):  # (round() refuses NaN and infinities)
            return a + TWO_PI * round(k)
    a = np.asarray(angle, dtype=float)
    return _out(a + TWO_PI * np.round((np.asarray(reference, dtype=float) - a) / TWO_PI))


def heading(vector):
    """Direction of a planar vector on [0, 2*pi), measured from +x counter-clockwise."""
    if type(vector) is np.ndarray and vector.shape == (2,) and vector.dtype == np.float64:
        return wrap_2pi(float(np.arctan2(vector[1], vector[0])))
    v = np.asarray(vector, dtype=float)
    return wrap_2pi(np.arctan2(v[1], v[0]))


def branch(heading_rad, bearing_rad):
    """(psi0, theta0) on the branches of docs/law.md: psi0 in [0, 2*pi), theta0
    the bearing unwrapped to within pi of psi0."""
    psi0 = wrap_2pi(heading_rad)
    return psi0, unwrap_near(bearing_rad, psi0)


def shift_branch(theta0, psi0, c, N, reference):
    """Move (theta0, psi0) by 2*pi*k so that theta0 lies in (reference - pi, reference + pi].

    The offset c of the law follows (:func:`models.law.rotate_offset` with a = -2*pi*k:
    c + 2*pi*k*(N - 1)); ``c=None`` is passed through.
    """
    k = np.ceil((theta0 - reference - np.pi) / TWO_PI)
    if k == 0:
        return theta0, psi0, c
    shift = TWO_PI * k
    return (float(theta0 - shift), float(psi0 - shift),
            None if c is None else float(c + shift * (N - 1.0)))
