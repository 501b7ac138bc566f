"""Many designs: the allocation rules, feasibility sweeps and gain tables.

Names are loaded on first use (PEP 562), so that :mod:`designer.sweeps.interrupts`, which the
command line installs before anything else, costs nothing to import.
"""

import importlib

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


def __getattr__(name):
    if name in _PUBLIC:
        value = getattr(importlib.import_module(_PUBLIC[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'designer.sweeps' has no attribute {name!r}")


def __dir__():
    return sorted(__all__)
