"""Table rows: one design result flattened, angles relative to the line of sight.

Exported angles are relative to the initial line of sight A->B, lambda0: theta_rel = theta -
lambda0, psi_rel = psi - lambda0, ``c_rel = c + (N - 1) * lambda0``; N, b0, b1, t_reach and R
do not change with a rotation. A's angles are on the branch theta0_rel in (-pi, pi], B's on
(0, 2*pi], so the columns are continuous in the grid (c shifts by 2*pi*k*(N - 1) with the
branch).

3D tables (docs/results.md): the encounter columns add ``altitude_difference_m``,
``flight_path_deg_A`` and ``flight_path_deg_B`` (:func:`columns_of`). In the canonical 3D
frame the horizontal line of sight is +x, and each UAV's manoeuvre plane has its canonical
basis (docs/space.md: normal up, e1 the projection of +x), so theta0, psi0 and c are stored
as designed, the in-plane angles from that e1 (lambda0 = 0), on the same branches.
"""

import math

from designer.gains.result import DesignResult
from designer.inputs.grid import PARAMS, UNITS
from models.angles import shift_branch
from models.law import rotate_offset

PER_UAV = (("N", "1"), ("b0", "rad"), ("b1", "1/s"), ("c", "rad"), ("theta0", "rad"),
           ("psi0", "rad"), ("aim_distance", "m"), ("t_reach", "s"), ("peak", "g"))


def col_name(k, uav):
    """The column of quantity ``k`` of UAV ``uav`` ("A" or "B"), unit in the name."""
    suffix = {"theta0": "_rad", "psi0": "_rad", "aim_distance": "_m", "t_reach": "_s",
              "peak": "_g"}.get(k, "")
    return f"{k}_{uav}{suffix}"


def col_unit(name):
    if name in UNITS:
        return UNITS[name]
    for k, u in PER_UAV:
        if name in (col_name(k, "A"), col_name(k, "B")):
            return u
    other = {"tangency_error": "1", "min_separation_m": "m", "aim_correction_rad": "rad"}
    return other.get(name, "")


OUTPUT = ("status", "success", "in_conflict", "side",
          *(col_name(k, u) for u in "AB" for k, _ in PER_UAV),
          "tangency_error", "min_separation_m", "aim_correction_rad", "message")
#: The columns of a 2D table (a 3D table's are :func:`columns_of` its grid).
COLUMNS = ("index", *PARAMS, *OUTPUT)
#: The other tangent's design of a row (grids with ``side = "auto"`` whose bearing offsets
#: straddle 0, :meth:`designer.inputs.grid.Grid.other_side_rows`): the same quantities with
#: ``other_`` in front; empty in the rows that do not need it.
OTHER = ("other_status", "other_success", "other_side",
         *(f"other_{col_name(k, u)}" for u in "AB" for k, _ in PER_UAV),
         "other_tangency_error", "other_aim_correction_rad")


def columns_of(grid):
    """The columns of ``grid``'s table: :data:`COLUMNS` in 2D, the 3D parameters added in 3D,
    :data:`OTHER` appended when some rows hold both tangents."""
    return ("index", *grid.params, *OUTPUT, *(OTHER if grid.other_side_rows() else ()))


def other_columns(result):
    """The :data:`OTHER` columns of the other tangent's design ``result`` (None: empty)."""
    if result is None:
        return dict.fromkeys(OTHER)
    row = row_of(0, {}, result)
    return {f"other_{k}": row[k] for k in (*(c[len("other_"):] for c in OTHER),)}


def _uav_columns(u, lam, ref):
    """One UAV's columns, its angles relative to the line of sight lambda0 = ``lam``."""
    g = u.gains
    N = None if g is None else g.N
    theta0, psi0 = u.theta0_rad, u.psi0_rad
    c = None if g is None else g.c
    if theta0 is not None:
        theta0, psi0 = theta0 - lam, psi0 - lam
        if c is not None:
            c = rotate_offset(c, N, -lam)
        theta0, psi0, c = shift_branch(theta0, psi0, c, N if N is not None else 1.0, ref)
    vals = {"N": N, "b0": None if g is None else g.b0, "b1": None if g is None else g.b1,
            "c": c, "theta0": theta0, "psi0": psi0, "aim_distance": u.aim_distance_m,
            "t_reach": u.t_reach_s, "peak": u.peak_overload_g}
    return vals


def row_of(index, p, result: DesignResult):
    """One table row from a design result (angles relative to the line of sight).

    The columns are ``index``, the point's parameters (in their order) and :data:`OUTPUT`. A 3D
    result's in-plane angles are stored as designed (module notes).
    """
    columns = ("index", *p, *OUTPUT)
    row = {"index": index, **p, "status": str(result.status), "success": bool(result.success)}
    conflict = result.conflict
    alloc = result.allocation
    if result.dimension == 3 or conflict is None:
        lam = 0.0  # 3D: the canonical frame's planes, angles from their own e1
    else:
        lam = conflict.line_of_sight_rad or 0.0
    row["in_conflict"] = None if conflict is None else conflict.in_conflict
    row["side"] = None if alloc is None else alloc.side
    uavs = result.uavs
    for tag, ref, i in (("A", 0.0, 0), ("B", math.pi, 1)):
        if i >= len(uavs):
            continue
        for k, v in _uav_columns(uavs[i], lam, ref).items():
            row[col_name(k, tag)] = None if v is None else float(v)
    val = result.validation
    row["tangency_error"] = None if val is None else val.tangency_error
    row["min_separation_m"] = None if val is None else val.min_separation_m
    corr = None if alloc is None else alloc.aim_correction_rad
    row["aim_correction_rad"] = None if corr is None else float(corr)
    row["message"] = result.message
    return {k: _plain(row.get(k)) for k in columns}


def error_row(index, p, exc):
    """The row of a grid point whose design raised: kept, with the reason."""
    row = dict.fromkeys(("index", *p, *OUTPUT))
    row.update({"index": index, **p, "status": "error", "success": False,
                "message": f"{type(exc).__name__}: {exc}"})
    return row


def _plain(v):
    if hasattr(v, "item") and not isinstance(v, str | bytes):
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v
