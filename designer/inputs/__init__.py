"""Input files into frozen dataclasses: scenarios and grids (no CasADi, no solver).

Names are loaded on first use (PEP 562): :class:`ScenarioError`, which the command line
needs before anything else, costs no numpy to import.
"""

import importlib

_PUBLIC = {
    "ScenarioError": "designer.inputs.checks",
    "Grid": "designer.inputs.grid",
    "Allocation": "designer.inputs.scenario",
    "DesignSettings": "designer.inputs.scenario",
    "Scenario": "designer.inputs.scenario",
    "Uav": "designer.inputs.scenario",
}

__all__ = sorted(_PUBLIC)


def __getattr__(name):
    if name in _PUBLIC:
        value = getattr(importlib.import_module(_PUBLIC[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'designer.inputs' has no attribute {name!r}")


def __dir__():
    return __all__
