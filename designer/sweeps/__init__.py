"""Many designs: the allocation rules, feasibility sweeps and gain tables."""

from designer.sweeps.feasibility import FeasibilityResult, feasibility, share_grid
from designer.sweeps.rules import choose_share, comprehensive_index, design
from designer.sweeps.tables import GainTable, build_table

__all__ = ["FeasibilityResult", "GainTable", "build_table", "choose_share",
           "comprehensive_index", "design", "feasibility", "share_grid"]
