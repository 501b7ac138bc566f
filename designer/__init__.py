"""Offset-guidance gain designer: CasADi/IPOPT design, validation and export of the gains.

The public API::

    from designer import Scenario, design, feasibility, GainTable

    scenario = Scenario.from_toml("examples/paper_table1.toml")
    result = design(scenario)            # DesignResult: success, status, message, uavs, ...

Names are loaded on first use (PEP 562), so ``import designer`` and the command line cost
only what they use.
"""

from designer import lazy
from designer.version import __version__

#: Public name -> module that defines it.
_PUBLIC = {
    "Scenario": "designer.inputs.scenario",
    "ScenarioError": "designer.inputs.checks",
    "Grid": "designer.inputs.grid",
    "design": "designer.sweeps.rules",
    "choose_share": "designer.sweeps.rules",
    "DesignResult": "designer.gains.result",
    "Status": "designer.gains.result",
    "load_result": "designer.gains.loading",
    "FleetResult": "designer.gains.fleet_result",
    "fly_mission": "designer.gains.mission",
    "feasibility": "designer.sweeps.feasibility",
    "FeasibilityResult": "designer.sweeps.feasibility",
    "GainTable": "designer.sweeps.tables.gaintable",
    "build_table": "designer.sweeps.tables.build",
    "GainProgram": "designer.solver.program",
}

__all__ = ["__version__", *_PUBLIC]


__getattr__, __dir__ = lazy.names(__name__, _PUBLIC)
