"""Input files into frozen dataclasses: scenarios and grids (no CasADi, no solver)."""

from designer.inputs.checks import ScenarioError
from designer.inputs.grid import Grid
from designer.inputs.scenario import Allocation, DesignSettings, Scenario, Uav

__all__ = ["Allocation", "DesignSettings", "Grid", "Scenario", "ScenarioError", "Uav"]
