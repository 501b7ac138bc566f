"""Input files into frozen dataclasses: scenarios and grids (no CasADi, no solver).

Names are loaded on first use (PEP 562): :class:`ScenarioError`, which the command line
needs before anything else, costs no numpy to import.
"""

from designer import lazy

_PUBLIC = {
    "ScenarioError": "designer.inputs.checks",
    "Grid": "designer.inputs.grid",
    "Allocation": "designer.inputs.scenario",
    "DesignSettings": "designer.inputs.scenario",
    "Scenario": "designer.inputs.scenario",
    "Uav": "designer.inputs.scenario",
}

__all__ = sorted(_PUBLIC)


__getattr__, __dir__ = lazy.names(__name__, _PUBLIC)
