"""A gain table as C99 for a flight computer (``designer export TABLE --c DIR``; CONTRACT
section 7; docs/onboard.md).

Two files, ``designer_table.h`` and ``designer_table.c``: C99, libm only, no dynamic memory,
no global mutable state (every table is ``static const``; the functions keep nothing between
calls). ``designer_lookup(point, out)`` does what :meth:`GainTable.interpolate` does, in the
same order of operations, so that its outputs equal Python's to rounding (exactly, compiled
without floating-point contraction: ``-std=c99`` does that with GCC and Clang):

1. each axis value checked against the grid with the boundary tolerance of
   :data:`GainTable.BOUNDARY_RTOL` and moved onto a breakpoint within it; outside: refused;
2. the tangent: the table's fixed side, or with ``side = "auto"`` right when the bearing
   offset (in rad) is below -1e-9, else left (a 3D table: the rows' own, which must agree);
3. the cell (the breakpoint below, the last cell at the top end) and its weights; the corners
   in the order of ``itertools.product((0, 1), repeat=AXES)``, each weight the product of
   its axes' t or 1 - t in axis order, corners of weight 0 skipped; each corner the row's own
   design on that tangent, else its other tangent's (the ``other_*`` columns), else refused;
4. the sum of weight x value per output, an output equal at every corner that value exactly;
5. refused in a cell the table's certification does not certify (every cell accepted in a
   table exported with ``uncertified=True``: ``DESIGNER_CERTIFIED`` is then 0).

Values are written as C99 hexadecimal floating constants (exact); a missing value is NAN.

Beyond CONTRACT section 7's API (which it extends, changing nothing of it), the export has
``designer_law_active(t, range_m, aim_distance_m, t_reach_s)``: CONTRACT section 8's end of
the law, 1 while the measured range to the aim point is above
``DESIGNER_TERMINAL_FRACTION``·R and t is before t_reach, 0 once either ends it (then the
host holds the velocity flown). ``DESIGNER_TERMINAL_FRACTION`` is the grid's [design]
terminal_fraction (default 0.01), also in the table's metadata (``law_end``).
"""

import math

import numpy as np

from designer.inputs.scenario import parse_design
from designer.sweeps.tables.certify import cell_indices, cell_key
from designer.sweeps.tables.gaintable import GainTable
from designer.version import __version__
from models.allocation import TIE_EPS_RAD

#: The outputs: the numeric columns :meth:`GainTable.interpolate` returns that an onboard
#: answer needs (docs/onboard.md), in this order, named as it names them.
OUTPUTS = (*GainTable.FIELDS, "aim_correction_rad",
           *(f"{k}_{u}" for u in "AB" for k in ("turn_ratio", "reach_fraction", "c_own")))


def _hex(x):
    x = float(x)
    if math.isnan(x):
        return "NAN"
    if math.isinf(x):
        return "INFINITY" if x > 0 else "-INFINITY"
    return x.hex()


def _block(values, per_line=4):
    items = [_hex(v) for v in values]
    lines = [", ".join(items[i:i + per_line]) for i in range(0, len(items), per_line)]
    return ",\n    ".join(lines)


def c_files(table, *, uncertified=False):
    """(header text, source text) of ``table`` (:class:`GainTable`).

    Raises ValueError for a table without certification unless ``uncertified``."""
    if not table.certified and not uncertified:
        raise ValueError("the table has no certification (build it with `designer table "
                         "--certify`), or export it with --uncertified: every cell accepted")
    outputs = OUTPUTS
    axes = list(table.axes.items())
    n_axes = len(axes)
    shape = [len(v) for _, v in axes]
    n_rows = math.prod(shape)
    sets = list(table._designs.values())
    names = sorted({str(s) for _, sides, _ in sets for s in sides.ravel() if s})
    code = {"": 0, **{s: i + 1 for i, s in enumerate(names)}}
    fixed_side = table.fixed.get("side", table.meta["grid"].get("side", "auto"))
    if fixed_side != "auto":
        rule, wanted = "fixed", code.get(fixed_side, -1)
    elif table.dimension == 3:
        rule, wanted = "rows", 0
    else:
        rule, wanted = "offset", 0
    offset_axis = next((i for i, (k, _) in enumerate(axes) if k == "bearing_offset_deg"), -1)
    offset_fixed = float(table.fixed.get("bearing_offset_deg", 0.0))
    cells = cell_indices(table.axes)
    cert = table.meta.get("certification")
    certified = [1 if uncertified or (cert and cert["cells"].get(cell_key(c), {})
                                      .get("certified")) else 0 for c in cells]
    cell_shape = [max(n - 1, 1) for n in shape]

    values, oks, sides = [], [], []
    for ok, side, vals in sets:
        for r in range(n_rows):
            at = np.unravel_index(r, shape)
            oks.append(1 if ok[at] else 0)
            sides.append(code.get(str(side[at]) if side[at] else "", 0))
            values.extend(vals[f][at] for f in outputs)
    prefix = "DESIGNER"
    terminal = float(parse_design(table.meta["grid"].get("design", {})).terminal_fraction)
    header = f"""/* designer_table.h: gain table {table.meta['grid'].get('name', '')!s} exported by
 * designer {__version__} (docs/onboard.md). C99, libm only, no dynamic memory, no global
 * mutable state. Compile without floating-point contraction (-std=c99, or -ffp-contract=off)
 * for the same bits as the designer's GainTable.interpolate.
 */
#ifndef DESIGNER_TABLE_H
#define DESIGNER_TABLE_H

#define {prefix}_AXES    {n_axes}
#define {prefix}_OUTPUTS {len(outputs)}
/* 1: designer_lookup answers certified cells only; 0: exported with --uncertified */
#define {prefix}_CERTIFIED {0 if uncertified else 1}

extern const char *const designer_axis_names[{prefix}_AXES];     /* grid order */
extern const char *const designer_output_names[{prefix}_OUTPUTS]; /* column names */

/* point: the grid parameters in the canonical frame, in grid order and the table's units.
 * Returns 0 and fills out inside a certified cell; nonzero otherwise, out untouched:
 * 1 outside the grid, 2 a corner without a design on the tangent taken (or, 3D, a cell
 * whose corners turned to different sides), 3 an uncertified cell. */
int designer_lookup(const double point[{prefix}_AXES], double out[{prefix}_OUTPUTS]);

/* The offset law: psi = N*theta + c + b0*exp(-b1*t). */
double designer_heading(double t, double theta, double N, double b0, double b1, double c);

/* The law's end (CONTRACT section 8): the grid's [design] terminal_fraction. */
#define {prefix}_TERMINAL_FRACTION {_hex(terminal)} /* {terminal!r} */

/* 1 while the law is to be flown: the measured range to the aim point range_m is above
 * DESIGNER_TERMINAL_FRACTION * aim_distance_m (R) and t (s since the manoeuvre began) is
 * before t_reach_s; 0 once either ends it (then hold the velocity flown). */
int designer_law_active(double t, double range_m, double aim_distance_m, double t_reach_s);

#endif
"""
    axis_names = ", ".join(f'"{k}"' for k, _ in axes)
    output_names = ", ".join(f'"{o}"' for o in outputs)
    breaks = []
    starts = []
    pos = 0
    for _, v in axes:
        starts.append(pos)
        breaks.extend(v)
        pos += len(v)
    src = f"""/* designer_table.c: see designer_table.h and docs/onboard.md. */
#include <math.h>
#include <stddef.h>

#include "designer_table.h"

#define N_ROWS {n_rows}
#define N_SETS {len(sets)}
#define N_CELLS {len(cells)}
#define RTOL {_hex(table.BOUNDARY_RTOL)}
#define TIE_RAD {_hex(TIE_EPS_RAD)} /* 1e-9 rad: "auto" turns right below -TIE_RAD */
#define SIDE_RULE {dict(fixed=0, rows=1, offset=2)[rule]} /* 0 fixed, 1 the rows', 2 offset */
#define SIDE_WANTED {wanted}
#define SIDE_LEFT {code.get("left", -1)}
#define SIDE_RIGHT {code.get("right", -1)}
#define OFFSET_AXIS {offset_axis}
#define OFFSET_FIXED {_hex(offset_fixed)}

const char *const designer_axis_names[DESIGNER_AXES] = {{{axis_names}}};
const char *const designer_output_names[DESIGNER_OUTPUTS] = {{{output_names}}};

static const int axis_len[DESIGNER_AXES] = {{{", ".join(map(str, shape))}}};
static const int axis_start[DESIGNER_AXES] = {{{", ".join(map(str, starts))}}};
static const int cell_len[DESIGNER_AXES] = {{{", ".join(map(str, cell_shape))}}};
static const double breakpoints[] = {{
    {_block(breaks)}
}};
/* per design set (the rows' own, then the other tangent's) and row: designed, side code */
static const unsigned char row_ok[N_SETS * N_ROWS] = {{{", ".join(map(str, oks))}}};
static const unsigned char row_side[N_SETS * N_ROWS] = {{{", ".join(map(str, sides))}}};
static const unsigned char cell_certified[N_CELLS] = {{{", ".join(map(str, certified))}}};
static const double row_values[N_SETS * N_ROWS * DESIGNER_OUTPUTS] = {{
    {_block(values)}
}};

/* The value on the axis (moved onto a breakpoint within the tolerance), or NAN outside. */
static double inside(double x, const double *v, int n)
{{
    double lo = v[0], hi = v[n - 1];
    double scale = hi - lo, tol, near, best;
    int i;
    if (fabs(lo) > scale) scale = fabs(lo);
    if (fabs(hi) > scale) scale = fabs(hi);
    if (lo == 0.0 && hi == 0.0 && scale < 1.0) scale = 1.0;
    tol = RTOL * scale;
    if (!(lo - tol <= x && x <= hi + tol)) return NAN;
    near = v[0];
    best = fabs(v[0] - x);
    for (i = 1; i < n; ++i) {{
        if (fabs(v[i] - x) < best) {{
            best = fabs(v[i] - x);
            near = v[i];
        }}
    }}
    return best <= tol ? near : x;
}}

int designer_lookup(const double point[DESIGNER_AXES], double out[DESIGNER_OUTPUTS])
{{
    int lo_idx[DESIGNER_AXES];
    double wt[DESIGNER_AXES];
    double acc[DESIGNER_OUTPUTS], first[DESIGNER_OUTPUTS];
    unsigned char same[DESIGNER_OUTPUTS];
    int a, f, corner, cell = 0, wanted = SIDE_WANTED, seen = -1, any = 0;
    for (a = 0; a < DESIGNER_AXES; ++a) {{
        const double *v = breakpoints + axis_start[a];
        int n = axis_len[a], j;
        double x = inside(point[a], v, n);
        if (isnan(x)) return 1;
        if (n == 1) {{
            lo_idx[a] = 0;
            wt[a] = 0.0;
        }} else {{
            for (j = 0; j < n && v[j] <= x; ++j) {{
            }}
            j -= 1; /* searchsorted(v, x, "right") - 1, clipped to [0, n - 2] */
            if (j < 0) j = 0;
            if (j > n - 2) j = n - 2;
            lo_idx[a] = j;
            wt[a] = (x - v[j]) / (v[j + 1] - v[j]);
        }}
        cell = cell * cell_len[a] + lo_idx[a];
    }}
    if (SIDE_RULE == 2) {{
        double off = OFFSET_AXIS >= 0 ? point[OFFSET_AXIS < 0 ? 0 : OFFSET_AXIS] : OFFSET_FIXED;
        wanted = off * (3.141592653589793 / 180.0) < -TIE_RAD ? SIDE_RIGHT : SIDE_LEFT;
    }}
    for (f = 0; f < DESIGNER_OUTPUTS; ++f) {{
        acc[f] = 0.0;
        same[f] = 1;
        first[f] = 0.0;
    }}
    for (corner = 0; corner < (1 << DESIGNER_AXES); ++corner) {{
        double w = 1.0;
        int row = 0, s, found = -1;
        for (a = 0; a < DESIGNER_AXES; ++a) {{
            int bit = (corner >> (DESIGNER_AXES - 1 - a)) & 1;
            int n = axis_len[a];
            int at = n == 1 ? 0 : lo_idx[a] + bit;
            w *= bit ? wt[a] : 1.0 - wt[a];
            row = row * n + at;
        }}
        if (w == 0.0) continue;
        for (s = 0; s < N_SETS; ++s) {{
            if (wanted != 0 && row_side[s * N_ROWS + row] != wanted) continue;
            if (row_ok[s * N_ROWS + row]) {{
                found = s;
                break;
            }}
        }}
        if (found < 0) return 2;
        if (SIDE_RULE == 1) {{
            if (seen >= 0 && seen != row_side[row]) return 2;
            seen = row_side[row];
        }}
        for (f = 0; f < DESIGNER_OUTPUTS; ++f) {{
            double x = row_values[((size_t)found * N_ROWS + row) * DESIGNER_OUTPUTS + f];
            acc[f] += w * x;
            if (!any) first[f] = x;
            else if (!(first[f] == x)) same[f] = 0;
        }}
        any = 1;
    }}
    if (!cell_certified[cell]) return 3;
    for (f = 0; f < DESIGNER_OUTPUTS; ++f) {{
        out[f] = (same[f] && !isnan(first[f])) ? first[f] : acc[f];
    }}
    return 0;
}}

double designer_heading(double t, double theta, double N, double b0, double b1, double c)
{{
    return N * theta + c + b0 * exp(-b1 * t);
}}

int designer_law_active(double t, double range_m, double aim_distance_m, double t_reach_s)
{{
    return t < t_reach_s && range_m > DESIGNER_TERMINAL_FRACTION * aim_distance_m;
}}
"""
    return header, src
