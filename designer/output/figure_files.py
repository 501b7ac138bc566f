"""Writing a set of figures: each drawn, saved atomically, closed (fleets, 3D)."""

from pathlib import Path

import matplotlib.pyplot as plt

from designer.output.plots import save_atomic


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
