"""Writing a gain table: CSV + JSON sidecar, JSON, or Parquet + sidecar, always atomically."""

import csv
import io
import json
import os

from designer.files import dumps, write_atomic
from designer.gains.result import SCHEMA
from designer.inputs.scenario import parse_design
from designer.sweeps.tables.build import TABLE_SCHEMA
from designer.sweeps.tables.rows import COLUMNS, col_unit, columns_of
from designer.version import __version__

FORMATS = ("csv", "json", "parquet")


FRAME = ("canonical encounter: A at (0, 0), B at (range_m, 0); crossing_angle_deg = "
         "heading_B - heading_A; bearing_offset_deg = direction of v_A - v_B from the "
         "line of sight A->B")
FRAME_3D = ("canonical 3D encounter (z up): A at (0, 0, 0), B at (range_m, 0, "
            "altitude_difference_m), range_m the horizontal distance; crossing_angle_deg = "
            "heading_B - heading_A (azimuths); bearing_offset_deg = direction of the horizontal "
            "part of v_A - v_B from +x (the horizontal line of sight), the headings built with "
            "the horizontal speeds s*cos(flight_path); flight_path_deg_A/B the climbs")
ANGLES_3D = (". 3D: lambda0 = 0 (the canonical frame); theta0, psi0 and c are in each UAV's "
             "manoeuvre plane, from the e1 of its canonical plane_basis (docs/space.md), as "
             "designed; GainTable.gains_for rebuilds the plane from the encounter "
             "(docs/results.md)")


def metadata(grid, rows):
    """The JSON sidecar: tool, schema, units, conventions and the grid definition."""
    ok = sum(1 for r in rows if r["success"])
    return {
        "schema": TABLE_SCHEMA,
        "design_schema": SCHEMA,
        "tool": {"name": "designer", "version": __version__},
        "grid": grid.definition(),
        "grid_digest": grid.digest(),
        "rows": len(rows),
        "rows_succeeded": ok,
        "row_order": "Cartesian product of grid.axes in the order of `axis_order`, "
                     "the last varying fastest; index from 0",
        "axis_order": [k for k, _ in grid.axes],
        "columns": [{"name": c, "unit": col_unit(c)} for c in columns_of(grid)],
        "frame": FRAME_3D if grid.dimension == 3 else FRAME,
        "angle_convention": ("angles relative to the initial line of sight A->B (lambda0): "
                             "theta_rel = theta - lambda0, psi_rel = psi - lambda0, "
                             "c_rel = c + (N - 1)*lambda0; N, b0, b1, t_reach, aim_distance "
                             "unchanged by a rotation. Branch: A's theta0_rel in (-pi, pi], "
                             "B's in (0, 2*pi]. To fly: theta0 = theta0_rel + lambda0, "
                             "c = c_rel - (N - 1)*lambda0, aim point = position + "
                             "aim_distance*(cos theta0, sin theta0), moving with the partner's "
                             "initial velocity (docs/law.md)")
                            + (ANGLES_3D if grid.dimension == 3 else ""),
    }


def law_end(grid):
    """The ``law_end`` entry of a certified table's metadata (CONTRACT section 8's rule, for
    the flight software the table is exported to; an uncertified table's metadata is as it
    always was)."""
    return {"rule": "range", "terminal_fraction": _terminal_fraction(grid),
            "meaning": "the law ends when the measured range to the aim point is down to "
                       "terminal_fraction*R, or at t_reach, whichever first; then the "
                       "velocity flown is held (CONTRACT section 8; the C export's "
                       "designer_law_active)"}


def _terminal_fraction(grid):
    """The grid's [design] terminal_fraction (the scenario's default when not given)."""
    return float(parse_design(grid.design).terminal_fraction)


def _cell(v):
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    return str(v)


def table_csv(rows, *, columns=COLUMNS):
    """The rows as CSV text (``columns``, by default the 2D :data:`COLUMNS`; empty cells
    for missing values)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for r in rows:
        w.writerow([_cell(r[c]) for c in columns])
    return buf.getvalue()


def write_table(path, grid, rows, fmt, *, certification=None):
    """Write the table atomically: CSV + ``PATH.meta.json``, JSON, or Parquet + sidecar;
    ``certification`` (:func:`designer.sweeps.tables.certify.certify`) goes into the
    metadata under that key."""
    meta = metadata(grid, rows)
    if certification is not None:
        meta["law_end"] = law_end(grid)
        meta["certification"] = certification
    if fmt == "json":
        write_atomic(path, dumps({**meta, "table": rows}))
        return [path]
    if fmt == "parquet":
        import pyarrow as pa
        import pyarrow.parquet as pq

        tbl = pa.Table.from_pylist(rows)
        tbl = tbl.replace_schema_metadata({"designer": json.dumps(meta)})
        folder = os.path.dirname(os.path.abspath(path))
        tmp = os.path.join(folder, f".tmp-{os.path.basename(path)}")
        pq.write_table(tbl, tmp)
        os.replace(tmp, path)
    else:
        write_atomic(path, table_csv(rows, columns=columns_of(grid)))
    side = f"{path}.meta.json"
    write_atomic(side, dumps(meta))
    return [path, side]


def format_of(path):
    """The table format of an output path by its suffix (csv when none matches)."""
    low = path.lower()
    for fmt in FORMATS:
        if low.endswith("." + fmt):
            return fmt
    return "csv"
