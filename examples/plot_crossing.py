"""Design, fly and draw a 90-degree crossing with unequal overload limits.

A (1 g) takes 70 % of the change, B (0.25 g) the rest.

Run from anywhere (headless, no window opens)::

    python examples/plot_crossing.py [OUT_DIR]

It designs examples/crossing_unequal.toml (both phases: the avoidance, then back to the
targets), prints
the summary, and writes the figures (sight angles, headings, overload, the pass, the whole
mission) as PNG files to OUT_DIR (default: figs/crossing_unequal/).
"""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _figures import run  # noqa: E402


def main(out_dir=None):
    return run("crossing_unequal", out_dir)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1] if len(sys.argv) > 1 else None))
