"""Physics of the offset-guidance collision avoidance (numpy, SI units, radians).

The modules follow the paper's sections:

- :mod:`models.angles` -- angle branches used throughout (CONTRACT.md section 2);
- :mod:`models.cone` -- collision judgement (section 2 of the paper);
- :mod:`models.allocation` -- the velocity change, its split and the aim points (section 3);
- :mod:`models.law` -- the offset guidance law, eqs. (4)/(8), and the kinematics, eqs. (2)-(3).

Nothing here imports a solver, a plotting library or the command line.
"""

from models.allocation import AimGeometry, aim_geometry, velocity_change
from models.angles import heading, unwrap_near, wrap_2pi, wrap_pi
from models.cone import Conflict, judge_conflict
from models.law import (
    G0,
    OffsetGains,
    heading_rate,
    overload_g,
    offset_heading,
    paper_gains,
    polar_rates,
)

__all__ = [
    "G0",
    "AimGeometry",
    "Conflict",
    "OffsetGains",
    "aim_geometry",
    "heading",
    "heading_rate",
    "overload_g",
    "judge_conflict",
    "offset_heading",
    "paper_gains",
    "polar_rates",
    "unwrap_near",
    "velocity_change",
    "wrap_2pi",
    "wrap_pi",
]
