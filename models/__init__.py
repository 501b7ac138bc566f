"""Physics of the offset-guidance collision avoidance (numpy, SI units, radians).

The modules follow the paper's sections:

- :mod:`models.angles` -- angle branches used throughout (docs/law.md);
- :mod:`models.cone` -- collision judgement (section 2 of the paper);
- :mod:`models.allocation` -- the velocity change, its split and the aim points (section 3);
- :mod:`models.law` -- the offset guidance law, eqs. (4)/(8), the kinematics, eqs. (2)-(3),
  the overload, the least reach time, the design margin and the gain rotation.

Nothing here imports a solver, a plotting library or the command line (an import-linter
contract in pyproject.toml keeps it so).
"""

from models.allocation import AimGeometry, aim_geometry, velocity_change
from models.angles import branch, heading, shift_branch, unwrap_near, wrap_2pi, wrap_pi
from models.cone import Conflict, judge_conflict
from models.law import (
    G0,
    OVERLOAD_MARGIN,
    OffsetGains,
    design_limit_g,
    heading_rate,
    least_reach_time,
    offset_heading,
    overload_g,
    paper_gains,
    polar_rates,
    rotate_offset,
)

__all__ = [
    "G0",
    "OVERLOAD_MARGIN",
    "AimGeometry",
    "Conflict",
    "OffsetGains",
    "aim_geometry",
    "branch",
    "design_limit_g",
    "heading",
    "heading_rate",
    "judge_conflict",
    "least_reach_time",
    "offset_heading",
    "overload_g",
    "paper_gains",
    "polar_rates",
    "rotate_offset",
    "shift_branch",
    "unwrap_near",
    "velocity_change",
    "wrap_2pi",
    "wrap_pi",
]
