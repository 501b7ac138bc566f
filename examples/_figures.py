"""Shared body of the plot_*.py example scripts: design a scenario, print, draw."""

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # run from a checkout without installing

from designer import Scenario, design  # noqa: E402
from designer.output.plots import write_figures  # noqa: E402
from designer.output.summary import summary  # noqa: E402


def run(stem, out_dir=None):
    """Design examples/STEM.toml (both phases), print the summary, write the figures."""
    scenario = Scenario.from_toml(ROOT / "examples" / f"{stem}.toml")
    result = design(scenario)
    print(summary(result))
    for m in result.mission.uavs if result.mission is not None else ():
        if m.miss_at_target_m is not None:
            print(f"UAV {m.name}: arrives {m.miss_at_target_m:.3g} m from its target at "
                  f"t = {m.total_time_s:.2f} s; {m.extra_path_m:+.1f} m of path and "
                  f"{m.extra_time_s:+.2f} s against the straight flight")
        else:
            print(f"UAV {m.name}: {m.message}")
    out = Path(out_dir) if out_dir else ROOT / "figs" / stem
    for path in write_figures(result, out).values():
        print(f"wrote {path}")
    return result.exit_code
