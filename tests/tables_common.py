"""What the table tests share: a tiny grid (2 x 2 x 2 x 1 rows: both tangents, one share)
and ``designer table`` run in-process with its printed lines."""

import contextlib
import io

from designer.cli import main


def tiny_grid(*, certify, design_extra=""):
    """The tiny grid's TOML, its ``[certify]`` table holding ``certify`` (lines) and its
    ``[design]`` table ``design_extra`` besides N, b1 and the objective."""
    return ("""name = "tiny"
[axes]
range_m = [25000.0, 30000.0]
crossing_angle_deg = [90.0, 120.0]
bearing_offset_deg = [0.0, 1.0]
[fixed]
share = 0.3
speed_A_mps = 700.0
speed_B_mps = 700.0
radius_A_m = 1500.0
radius_B_m = 1500.0
max_overload_A_g = 6.0
max_overload_B_g = 6.0
side = "auto"
[design]
objective = "min_peak_overload"
N = 4.0
b1 = 0.4
""" + design_extra + "[certify]\n" + certify)


def run_table(args):
    """``designer table ARGS`` in this process (it must exit 0): the lines it printed."""
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(["table", *map(str, args)]) == 0
    return buf.getvalue().splitlines()
