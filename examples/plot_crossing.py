"""Design, fly and draw a 90-degree crossing with unequal overload limits (A 1 g takes 70 %, B 0.25 g).

Run from anywhere (headless, no window opens)::

    python examples/plot_crossing.py [OUT_DIR]

It designs examples/crossing_unequal.toml (both phases: the avoidance, then back to the targets), prints
the summary, and writes the figures (sight angles, headings, overload, the pass, the whole
mission) as PNG files to OUT_DIR (default: figs/crossing_unequal/).
"""

from pathlib import Path
import sys

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # run from a checkout without installing

from designer.cli import summary  # noqa: E402
from designer.pipeline import design  # noqa: E402
from designer.plots import write_figures  # noqa: E402
from designer.scenario import Scenario  # noqa: E402


def main(out_dir=None):
    scenario = Scenario.from_toml(ROOT / "examples" / "crossing_unequal.toml")
    result = design(scenario)
    print(summary(result.data))
    for m in (result.data.get("mission") or {}).get("uavs", []):
        if "miss_at_target_m" in m:
            print(f"UAV {m['name']}: arrives {m['miss_at_target_m']:.3g} m from its target at "
                  f"t = {m['total_time_s']:.2f} s; {m['extra_path_m']:+.1f} m of path and "
                  f"{m['extra_time_s']:+.2f} s against the straight flight")
        else:
            print(f"UAV {m['name']}: {m.get('message')}")
    out = Path(out_dir) if out_dir else ROOT / "figs" / "crossing_unequal"
    for path in write_figures(result.data, out).values():
        print(f"wrote {path}")
    return result.exit_code


if __name__ == "__main__":
    sys.exit(main(sys.argv[1] if len(sys.argv) > 1 else None))
