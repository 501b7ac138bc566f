"""Writing figures: each saved atomically (a reader sees the old file or the new one,
whole), with an ordinary file's permissions, and closed."""

import os
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt


def readable(path):
    """Give ``path`` the permissions of an ordinary new file (mkstemp makes it 0600)."""
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(path, 0o666 & ~umask)


def save_atomic(fig, path, *, fmt=None):
    """Save a figure so that a reader sees the old file or the new one, whole."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fmt = fmt or path.suffix.lstrip(".")
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=f".{fmt}", dir=path.parent)
    os.close(fd)
    try:
        fig.savefig(tmp, format=fmt, dpi=120)
        readable(tmp)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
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
