"""Shared body of the plot_*.py example scripts: design a scenario, print, draw."""

from pathlib import Path
import sys

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # run from a checkout without installing

from designer.cli import summary  # noqa: E402
from designer.pipeline import design  # noqa: E402
from designer.plots import write_figures  # noqa: E402
from designer.scenario import Scenario  # noqa: E402


def run(stem, out_dir=None):
    """Design examples/STEM.toml (both phases), print the summary, write the figures."""
    scenario = Scenario.from_toml(ROOT / "examples" / f"{stem}.toml")
    result = design(scenario)
    print(summary(result.data))
    for m in (result.data.get("mission") or {}).get("uavs", []):
        if "miss_at_target_m" in m:
            print(f"UAV {m['name']}: arrives {m['miss_at_target_m']:.3g} m from its target at "
                  f"t = {m['total_time_s']:.2f} s; {m['extra_path_m']:+.1f} m of path and "
                  f"{m['extra_time_s']:+.2f} s against the straight flight")
        else:
            print(f"UAV {m['name']}: {m.get('message')}")
    out = Path(out_dir) if out_dir else ROOT / "figs" / stem
    for path in write_figures(result.data, out).values():
        print(f"wrote {path}")
    return result.exit_code
