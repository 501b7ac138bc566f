"""Many designs: the allocation rules, feasibility sweeps and gain tables.

Names are loaded on first use (PEP 562), so that :mod:`designer.sweeps.interrupts`, which the
command line installs before anything else, costs nothing to import.
"""

from designer import lazy

_PUBLIC = {
    "FeasibilityResult": "designer.sweeps.feasibility",
    "feasibility": "designer.sweeps.feasibility",
    "share_grid": "designer.sweeps.feasibility",
    "choose_share": "designer.sweeps.rules",
    "comprehensive_index": "designer.sweeps.rules",
    "design": "designer.sweeps.rules",
    "GainTable": "designer.sweeps.tables",
    "build_table": "designer.sweeps.tables",
}

__all__ = sorted(_PUBLIC)


__getattr__, __dir__ = lazy.names(__name__, _PUBLIC)
