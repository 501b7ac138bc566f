"""Design, fly and draw the paper's section 4 case, share 1/2 (Table 1, Figs. 4-10).

Run from anywhere (headless, no window opens)::

    python examples/plot_paper.py [OUT_DIR]

It designs examples/paper_table1.toml (both phases: the avoidance, then back to the targets), prints
the summary, and writes the figures (sight angles, headings, overload, the pass, the whole
mission) as PNG files to OUT_DIR (default: figs/paper_table1/).
"""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _figures import run  # noqa: E402


def main(out_dir=None):
    return run("paper_table1", out_dir)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1] if len(sys.argv) > 1 else None))
