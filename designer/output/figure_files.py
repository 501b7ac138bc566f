"""Writing figures: each saved atomically (a reader sees the old file or the new one,
whole), with an ordinary file's permissions, and closed."""

import io
from pathlib import Path

import matplotlib.pyplot as plt

from designer.files import write_atomic


def save_atomic(fig, path, *, fmt=None):
    """Save a figure so that a reader sees the old file or the new one, whole
    (:func:`designer.files.write_atomic`: an ordinary file's permissions, never over a file
    that is not a regular one)."""
    path = Path(path)
    fmt = fmt or path.suffix.lstrip(".")
    buf = io.BytesIO()
    fig.savefig(buf, format=fmt, dpi=120)
    write_atomic(path, buf.getvalue(), mode="wb")
    return path


def write_each(makers, out_dir, *, fmt="png"):
    """``makers``: name -> callable returning (fig, ax). Returns name -> path written."""
    written = {}
    for name, make in makers.items():
        fig, _ = make()
        try:
            written[name] = save_atomic(fig, Path(out_dir) / f"{name}.{fmt}", fmt=fmt)
        finally:
            plt.close(fig)
    return written


def axes_for(ax, figsize):
    """(fig, ax): a new figure of ``figsize`` when ``ax`` is None, else ``ax``'s own."""
    if ax is None:
        return plt.subplots(figsize=figsize, layout="constrained")
    return ax.figure, ax
