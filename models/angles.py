"""Angle branches (CONTRACT.md section 2): headings in [0, 2*pi), sight angles near them."""

import numpy as np

TWO_PI = 2.0 * np.pi


def _out(a):
    return float(a) if np.ndim(a) == 0 else a


def wrap_2pi(angle):
    """Return ``angle`` on the branch [0, 2*pi)."""
    a = np.mod(np.asarray(angle, dtype=float), TWO_PI)
    # np.mod returns exactly 2*pi for tiny negative inputs
    return _out(np.where(a >= TWO_PI, 0.0, a))


def wrap_pi(angle):
    """Return ``angle`` on the branch (-pi, pi]."""
    return _out(np.pi - np.mod(np.pi - np.asarray(angle, dtype=float), TWO_PI))


def unwrap_near(angle, reference):
    """Return ``angle + 2*pi*k`` that lies within pi of ``reference``."""
    return _out(reference + wrap_pi(np.asarray(angle) - reference))


def heading(vector):
    """Direction of a planar vector on [0, 2*pi), measured from +x counter-clockwise."""
    v = np.asarray(vector, dtype=float)
    return wrap_2pi(np.arctan2(v[1], v[0]))
