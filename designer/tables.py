"""Gain tables: one full design per point of an encounter grid (issue 3, sections 3-4).

Grid file (TOML)
----------------
::

    name = "grid-small"            # optional, echoed in the metadata

    [axes]                         # every encounter parameter, either here (varied) ...
    range_m = [25000.0, 30000.0]                         # a list of values, or
    bearing_offset_deg = {start = 0.0, stop = 2.0, num = 3}   # num values, ends included
    share = [0.3, 0.5]

    [fixed]                        # ... or here (one value for every row)
    crossing_angle_deg = 90.0
    speed_A_mps = 700.0
    speed_B_mps = 700.0
    radius_A_m = 1500.0
    radius_B_m = 1500.0
    max_overload_A_g = 6.0
    max_overload_B_g = 6.0
    side = "auto"                  # optional, [allocation] side of every row

    [design]                       # optional: the scenario's [design] table, for every row
    N = 4.0
    b1 = 0.4

The encounter of a row, in its canonical frame (line of sight A->B along +x):

- A at (0, 0), B at (``range_m``, 0);
- ``crossing_angle_deg`` = heading_B - heading_A;
- ``bearing_offset_deg`` = direction of A's velocity relative to B, v_AB, measured from the
  line of sight (0: dead on a collision course; the straight-line miss is
  ``range_m * sin|offset|`` while closing); A's heading follows from the speeds;
- A takes ``share`` of the relative-velocity change (CONTRACT.md section 2).

Rows are the Cartesian product of the axes in the order of :data:`PARAMS` (the last one varies
fastest), numbered from 0: the order is fixed by the grid file alone, whatever the workers.

Exported angles are relative to the initial line of sight A->B, lambda0: theta_rel = theta -
lambda0, psi_rel = psi - lambda0, ``c_rel = c + (N - 1) * lambda0``; N, b0, b1, t_reach and R
do not change with a rotation. A's angles are on the branch theta0_rel in (-pi, pi], B's on
(0, 2*pi], so the columns are continuous in the grid (c shifts by 2*pi*k*(N - 1) with the
branch).
"""

from dataclasses import dataclass
import csv
import hashlib
import io
import itertools
import json
import math
import os
import sys
import time

import numpy as np

from designer.io import dumps, write_atomic
from designer.scenario import ScenarioError, parse_design, read_toml

TABLE_SCHEMA = "designer.table/1"
#: Encounter parameters of a grid, in row order (the last varies fastest).
PARAMS = ("range_m", "crossing_angle_deg", "bearing_offset_deg", "speed_A_mps", "speed_B_mps",
          "radius_A_m", "radius_B_m", "max_overload_A_g", "max_overload_B_g", "share")
UNITS = {"range_m": "m", "crossing_angle_deg": "deg", "bearing_offset_deg": "deg",
         "speed_A_mps": "m/s", "speed_B_mps": "m/s", "radius_A_m": "m", "radius_B_m": "m",
         "max_overload_A_g": "g", "max_overload_B_g": "g", "share": "1"}
PER_UAV = (("N", "1"), ("b0", "rad"), ("b1", "1/s"), ("c", "rad"), ("theta0", "rad"),
           ("psi0", "rad"), ("aim_distance", "m"), ("t_reach", "s"), ("peak", "g"))
#: Rows per task sent to a worker: consecutive row indices, aligned to multiples of CHUNK
#: whatever the backend or resume point, so that the warm-start chain inside a chunk (and so
#: every row's bits) is the same in every run.
CHUNK = 16
FORMATS = ("csv", "json", "parquet")
GRID_KEYS = {"name", "axes", "fixed", "design"}


def _col_unit(name):
    if name in UNITS:
        return UNITS[name]
    for k, u in PER_UAV:
        if name in (_col_name(k, "A"), _col_name(k, "B")):
            return u
    return {"tangency_error": "1", "min_separation_m": "m", "aim_correction_rad": "rad"}.get(name, "")


def _col_name(k, uav):
    suffix = {"theta0": "_rad", "psi0": "_rad", "aim_distance": "_m", "t_reach": "_s",
              "peak": "_g"}.get(k, "")
    return f"{k}_{uav}{suffix}"


OUTPUT = ("status", "success", "in_conflict", "side",
          *(_col_name(k, u) for u in "AB" for k, _ in PER_UAV),
          "tangency_error", "min_separation_m", "aim_correction_rad", "message")
COLUMNS = ("index", *PARAMS, *OUTPUT)


# ---------------------------------------------------------------- the grid
@dataclass(frozen=True)
class Grid:
    """A parsed grid file: axes (varied), fixed values and the common [design] table."""

    name: str
    axes: tuple  # ((param, (values...)), ...) in PARAMS order, only the varied ones
    fixed: tuple  # ((param, value), ...)
    side: str
    design: dict  # the raw [design] table (validated by parse_design)

    @property
    def n_rows(self):
        return math.prod(len(v) for _, v in self.axes)

    def definition(self):
        """The grid as plain data (for metadata and the resume check)."""
        return {"name": self.name, "axes": {k: list(v) for k, v in self.axes},
                "fixed": dict(self.fixed), "side": self.side, "design": self.design}

    def digest(self):
        text = json.dumps(self.definition(), sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def points(self):
        """(index, {param: value}) of every row, in row order."""
        fixed = dict(self.fixed)
        names = [k for k, _ in self.axes]
        for i, combo in enumerate(itertools.product(*(v for _, v in self.axes))):
            p = dict(fixed)
            p.update(zip(names, combo, strict=True))
            yield i, {k: p[k] for k in PARAMS}

    @classmethod
    def from_dict(cls, data, *, default_name="grid"):
        if not isinstance(data, dict):
            raise ScenarioError("grid: must be a TOML table")
        for k in data:
            if k not in GRID_KEYS:
                raise ScenarioError(f"{k}: unknown key (allowed: {', '.join(sorted(GRID_KEYS))})")
        name = data.get("name", default_name)
        if not isinstance(name, str):
            raise ScenarioError(f"name: must be a string, got {name!r}")
        axes_in = data.get("axes", {})
        fixed_in = data.get("fixed", {})
        design = data.get("design", {})
        for key, tbl in (("axes", axes_in), ("fixed", fixed_in), ("design", design)):
            if not isinstance(tbl, dict):
                raise ScenarioError(f"{key}: must be a table [{key}]")
        side = fixed_in.get("side", "auto")
        if side not in ("auto", "left", "right"):
            raise ScenarioError(f"fixed.side: must be one of 'auto', 'left', 'right', got {side!r}")
        for k in axes_in:
            if k not in PARAMS:
                raise ScenarioError(f"axes.{k}: unknown parameter (allowed: {', '.join(PARAMS)})")
        for k in fixed_in:
            if k not in (*PARAMS, "side"):
                raise ScenarioError(f"fixed.{k}: unknown parameter (allowed: "
                                    f"{', '.join((*PARAMS, 'side'))})")
        axes, fixed = [], []
        for k in PARAMS:
            if k in axes_in and k in fixed_in:
                raise ScenarioError(f"axes.{k}: given in both [axes] and [fixed]")
            if k in axes_in:
                vals = _axis_values(axes_in[k], f"axes.{k}")
                axes.append((k, vals))
            elif k in fixed_in:
                fixed.append((k, _number(fixed_in[k], f"fixed.{k}")))
            else:
                raise ScenarioError(f"{k}: required: give it in [axes] or in [fixed]")
        parse_design(design)  # validates the [design] table with the scenario's rules
        grid = cls(name=name, axes=tuple(axes), fixed=tuple(fixed), side=side, design=design)
        for i, p in grid.points():  # every row must be a valid scenario (exit 2 otherwise)
            try:
                row_scenario(grid, p)
            except ScenarioError as exc:
                raise ScenarioError(f"grid row {i} ({_point_text(p)}): {exc}") from None
        return grid

    @classmethod
    def from_toml(cls, path):
        stem = os.path.basename(str(path)).rsplit(".", 1)[0]
        return cls.from_dict(read_toml(path), default_name=stem)


def _point_text(p):
    return ", ".join(f"{k}={v:g}" for k, v in p.items())


def _number(v, key):
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise ScenarioError(f"{key}: must be a finite number, got {v!r}")
    return float(v)


def _axis_values(v, key):
    if isinstance(v, list):
        if not v:
            raise ScenarioError(f"{key}: must not be empty")
        vals = [_number(x, key) for x in v]
    elif isinstance(v, dict):
        extra = set(v) - {"start", "stop", "num"}
        if extra or len(v) != 3:
            raise ScenarioError(f"{key}: a range is {{start = ..., stop = ..., num = ...}}, got {v!r}")
        num = v["num"]
        if isinstance(num, bool) or not isinstance(num, int) or num < 1:
            raise ScenarioError(f"{key}.num: must be an integer >= 1, got {num!r}")
        start, stop = _number(v["start"], f"{key}.start"), _number(v["stop"], f"{key}.stop")
        vals = [float(x) for x in np.linspace(start, stop, num)]
    else:
        vals = [_number(v, key)]
    if any(b <= a for a, b in zip(vals, vals[1:], strict=False)):
        raise ScenarioError(f"{key}: values must be strictly increasing, got {vals!r}")
    return tuple(vals)


# ---------------------------------------------------------------- rows
def canonical_headings(p):
    """(heading_A, heading_B) in rad for a grid point (line of sight along +x)."""
    chi = math.radians(p["crossing_angle_deg"])
    delta = math.radians(p["bearing_offset_deg"])
    rel = p["speed_A_mps"] - p["speed_B_mps"] * complex(math.cos(chi), math.sin(chi))
    # v_AB = e^{i h_A} (v_A - v_B e^{i chi}): its direction is h_A + arg(rel)
    h_a = delta - (math.atan2(rel.imag, rel.real) if abs(rel) > 0 else 0.0)
    return h_a, h_a + chi


def scenario_dict(grid, p):
    """The scenario (CONTRACT.md section 1, as parsed TOML) of a grid point."""
    h_a, h_b = canonical_headings(p)
    return {
        "name": grid.name,
        "uav": [
            {"name": "A", "position_m": [0.0, 0.0], "speed_mps": p["speed_A_mps"],
             "heading_rad": h_a, "radius_m": p["radius_A_m"],
             "max_overload_g": p["max_overload_A_g"]},
            {"name": "B", "position_m": [p["range_m"], 0.0], "speed_mps": p["speed_B_mps"],
             "heading_rad": h_b, "radius_m": p["radius_B_m"],
             "max_overload_g": p["max_overload_B_g"]},
        ],
        "allocation": {"share": p["share"], "side": grid.side},
        "design": dict(grid.design),
    }


def row_scenario(grid, p):
    from designer.scenario import Scenario

    return Scenario.from_dict(scenario_dict(grid, p))


def _branch(theta0, psi0, c, N, ref):
    """Move (theta0, psi0) by 2*pi*k so that theta0 is in (ref - pi, ref + pi]; c follows."""
    k = math.ceil((theta0 - ref - math.pi) / (2 * math.pi))
    if k == 0:
        return theta0, psi0, c
    shift = 2 * math.pi * k
    return theta0 - shift, psi0 - shift, None if c is None else c + shift * (N - 1.0)


def row_of(index, p, result):
    """One table row from a design result (angles relative to the line of sight)."""
    data = result.data
    row = {"index": index, **p, "status": result.status, "success": bool(result.success)}
    conflict = data.get("conflict") or {}
    alloc = data.get("allocation") or {}
    lam = conflict.get("line_of_sight_rad", 0.0) or 0.0
    row["in_conflict"] = conflict.get("in_conflict")
    row["side"] = alloc.get("side")
    uavs = data.get("uavs") or [{}, {}]
    for tag, u, ref in zip("AB", uavs, (0.0, math.pi), strict=True):
        g = u.get("gains") or {}
        N = g.get("N")
        theta0, psi0 = u.get("theta0_rad"), u.get("psi0_rad")
        c = g.get("c")
        if theta0 is not None:
            theta0, psi0 = theta0 - lam, psi0 - lam
            if c is not None:
                c = c + (N - 1.0) * lam
            theta0, psi0, c = _branch(theta0, psi0, c, N if N is not None else 1.0, ref)
        vals = {"N": N, "b0": g.get("b0"), "b1": g.get("b1"), "c": c, "theta0": theta0,
                "psi0": psi0, "aim_distance": u.get("aim_distance_m"),
                "t_reach": u.get("t_reach_s"), "peak": u.get("peak_overload_g")}
        for k, _ in PER_UAV:
            v = vals[k]
            row[_col_name(k, tag)] = None if v is None else float(v)
    val = data.get("validation") or {}
    row["tangency_error"] = val.get("tangency_error")
    row["min_separation_m"] = val.get("min_separation_m")
    corr = alloc.get("aim_correction_rad")
    row["aim_correction_rad"] = None if corr is None else float(corr)
    row["message"] = result.message
    return {k: _plain(row.get(k)) for k in COLUMNS}


def _plain(v):
    if hasattr(v, "item") and not isinstance(v, str | bytes):
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


# ---------------------------------------------------------------- workers
_LOCK = None


def _init_worker():
    """Process-pool initializer: one BLAS thread, one solver built once per process."""
    os.environ["OMP_NUM_THREADS"] = "1"
    from designer.nlp import GainProgram

    GainProgram.shared()


def run_chunk(grid_def, items):
    """Design the rows ``items`` = [(index, point), ...]; never raises for a row.

    Runs in a worker process (local pool or Dask); the solver is the process's shared one,
    and a lock keeps a multi-threaded worker from entering it twice (MUMPS is not
    thread-safe). Each row starts from the nearest row of the chunk solved before it (in
    grid steps, the latest on a tie): its aim correction and, with N or b1 free, its IPOPT
    solution and multipliers (:class:`designer.pipeline.WarmStart`).
    """
    global _LOCK
    import threading

    from designer.nlp import GainProgram
    from designer.pipeline import design

    os.environ.setdefault("OMP_NUM_THREADS", "1")
    if _LOCK is None:
        _LOCK = threading.Lock()
    grid = _grid_from_definition(grid_def)
    shape = tuple(len(v) for _, v in grid.axes)
    solved = []  # (grid position, WarmStart) of the rows designed so far
    out = []
    with _LOCK:
        program = GainProgram.shared()
        for index, p in items:
            here = np.unravel_index(index, shape) if shape else ()
            warm = _nearest(solved, here)
            try:
                result = design(row_scenario(grid, p), program=program, phase2=False, warm=warm)
                out.append(row_of(index, p, result))
            except Exception as exc:  # a row that breaks is kept, with its reason
                out.append(_error_row(index, p, exc))
                continue
            if result.warm is not None:
                solved.append((here, result.warm))
    return out


def _nearest(solved, here):
    """The WarmStart of the solved row fewest grid steps from ``here`` (latest on a tie)."""
    best, best_d = None, None
    for pos, warm in solved:
        d = sum(abs(int(a) - int(b)) for a, b in zip(pos, here, strict=True))
        if best_d is None or d <= best_d:
            best, best_d = warm, d
    return best


def _error_row(index, p, exc):
    row = dict.fromkeys(COLUMNS)
    row.update({"index": index, **p, "status": "error", "success": False,
                "message": f"{type(exc).__name__}: {exc}"})
    return row


def _grid_from_definition(d):
    return Grid(name=d["name"], axes=tuple((k, tuple(v)) for k, v in d["axes"].items()),
                fixed=tuple(d["fixed"].items()), side=d["side"], design=d["design"])


def _chunks(items, size):
    """Group (index, point) pairs by ``index // size`` (aligned chunks, in row order)."""
    groups = {}
    for item in items:
        groups.setdefault(item[0] // size, []).append(item)
    return [groups[k] for k in sorted(groups)]


# ---------------------------------------------------------------- building a table
def journal_path(out):
    return f"{out}.partial.jsonl"


def _read_journal(path, digest):
    """Rows already computed by an interrupted run (a torn last line is dropped)."""
    rows = {}
    if not os.path.exists(path):
        return rows
    with open(path, encoding="utf-8") as fh:
        lines = fh.read().split("\n")
    if not lines or not lines[0]:
        return rows
    try:
        head = json.loads(lines[0])
    except json.JSONDecodeError:
        return rows
    if head.get("grid_digest") != digest:
        raise ScenarioError(f"--resume: {path} belongs to another grid "
                            f"(digest {head.get('grid_digest')}, this grid {digest})")
    for line in lines[1:]:
        if not line:
            continue
        try:
            r = json.loads(line)
        except json.JSONDecodeError:
            break  # torn by the interruption: redo from here
        rows[r["index"]] = r
    return rows


class _Progress:
    def __init__(self, total, done, enabled):
        self.total, self.done, self.enabled = total, done, enabled
        self.t0 = time.perf_counter()
        self.start_done = done
        self.bar = None
        if enabled:
            try:
                from tqdm import tqdm
            except ImportError:
                tqdm = None
            if tqdm is not None:
                self.bar = tqdm(total=total, initial=done, unit="row", file=sys.stderr)

    def update(self, n):
        self.done += n
        if not self.enabled:
            return
        if self.bar is not None:
            self.bar.update(n)
            return
        dt = time.perf_counter() - self.t0
        rate = (self.done - self.start_done) / dt if dt > 0 else 0.0
        left = (self.total - self.done) / rate if rate > 0 else float("nan")
        print(f"\rrows {self.done}/{self.total}  {rate:.1f} rows/s  {left:.0f} s left   ",
              end="", file=sys.stderr, flush=True)

    def close(self):
        if self.bar is not None:
            self.bar.close()
        elif self.enabled:
            print(file=sys.stderr)


def build_table(grid, *, workers=None, dask_address=None, journal=None, resume=False,
                progress=False, chunk=CHUNK):
    """Design every row of ``grid``; returns the rows in row order.

    Parameters
    ----------
    grid : Grid
    workers : int, optional
        Local processes (default: all cores); 1 runs in this process.
    dask_address : str, optional
        Send the rows to this Dask distributed scheduler instead.
    journal : str, optional
        Append each finished row here (JSON lines) so that ``resume`` can continue.
    resume : bool
        Skip the rows already in ``journal``.
    progress : bool
        Show a progress line on stderr.
    """
    digest = grid.digest()
    done = _read_journal(journal, digest) if (resume and journal) else {}
    # a chunk is journalled in one write; one torn by the interruption is redone whole, so
    # that its warm-start chain, and with it every row's bits, is that of an uninterrupted run
    for k in {i // chunk for i in done}:
        span = range(k * chunk, min((k + 1) * chunk, grid.n_rows))
        if not all(i in done for i in span):
            for i in span:
                done.pop(i, None)
    points = [(i, p) for i, p in grid.points() if i not in done]
    todo = list(_chunks(points, chunk))
    jf = None
    if journal:
        # (re)start the journal with the rows kept: a torn last line is not appended to
        head = json.dumps({"grid_digest": digest, "schema": TABLE_SCHEMA}) + "\n"
        write_atomic(journal, head + "".join(json.dumps(done[i]) + "\n" for i in sorted(done)))
        jf = open(journal, "a", encoding="utf-8")  # noqa: SIM115 - closed below
    bar = _Progress(grid.n_rows, len(done), progress)
    grid_def = grid.definition()

    def take(rows):
        for r in rows:
            done[r["index"]] = r
        if jf is not None:
            jf.write("".join(json.dumps(r) + "\n" for r in rows))
            jf.flush()
        bar.update(len(rows))

    try:
        if not todo:
            pass
        elif dask_address:
            _run_dask(dask_address, grid_def, todo, take)
        else:
            n = workers or os.cpu_count() or 1
            if n <= 1:
                for items in todo:
                    take(run_chunk(grid_def, items))
            else:
                _run_local(n, grid_def, todo, take)
    finally:
        bar.close()
        if jf is not None:
            jf.close()
    return [done[i] for i in range(grid.n_rows)]


def _run_local(n, grid_def, todo, take):
    """Rows over ``n`` fresh processes ("spawn": no solver or BLAS state copied by fork).

    OMP_NUM_THREADS=1 is in the environment the workers start with, so their BLAS reads it
    at import; the initializer then builds each worker's solver once.
    """
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor, as_completed

    old = os.environ.get("OMP_NUM_THREADS")
    os.environ["OMP_NUM_THREADS"] = "1"
    try:
        pool = ProcessPoolExecutor(max_workers=n, initializer=_init_worker,
                                   mp_context=mp.get_context("spawn"))
        with pool:
            futs = [pool.submit(run_chunk, grid_def, items) for items in todo]
            for f in as_completed(futs):
                take(f.result())
    finally:
        if old is None:
            os.environ.pop("OMP_NUM_THREADS", None)
        else:
            os.environ["OMP_NUM_THREADS"] = old


def _run_dask(address, grid_def, todo, take):
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise ScenarioError("--dask: needs the optional extra: pip install '.[dask]'") from None
    try:
        client = Client(address, timeout="10s")
    except OSError as exc:
        raise ScenarioError(f"--dask: cannot reach the scheduler at {address} ({exc})") from None
    try:
        futs = [client.submit(run_chunk, grid_def, items, pure=False) for items in todo]
        for f in as_completed(futs):
            take(f.result())
    finally:
        client.close()


# ---------------------------------------------------------------- output
def metadata(grid, rows):
    """The JSON sidecar: tool, schema, units, conventions and the grid definition."""
    from designer import __version__
    from designer.pipeline import SCHEMA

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
        "columns": [{"name": c, "unit": _col_unit(c)} for c in COLUMNS],
        "frame": ("canonical encounter: A at (0, 0), B at (range_m, 0); crossing_angle_deg = "
                  "heading_B - heading_A; bearing_offset_deg = direction of v_A - v_B from the "
                  "line of sight A->B"),
        "angle_convention": ("angles relative to the initial line of sight A->B (lambda0): "
                             "theta_rel = theta - lambda0, psi_rel = psi - lambda0, "
                             "c_rel = c + (N - 1)*lambda0; N, b0, b1, t_reach, aim_distance "
                             "unchanged by a rotation. Branch: A's theta0_rel in (-pi, pi], "
                             "B's in (0, 2*pi]. To fly: theta0 = theta0_rel + lambda0, "
                             "c = c_rel - (N - 1)*lambda0, aim point = position + "
                             "aim_distance*(cos theta0, sin theta0), moving with the partner's "
                             "initial velocity (CONTRACT.md section 3)"),
    }


def _cell(v):
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    return str(v)


def table_csv(rows):
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(COLUMNS)
    for r in rows:
        w.writerow([_cell(r[c]) for c in COLUMNS])
    return buf.getvalue()


def write_table(path, grid, rows, fmt):
    """Write the table atomically: CSV + ``PATH.meta.json``, JSON, or Parquet + sidecar."""
    meta = metadata(grid, rows)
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
        write_atomic(path, table_csv(rows))
    side = f"{path}.meta.json"
    write_atomic(side, dumps(meta))
    return [path, side]


# ---------------------------------------------------------------- reading and interpolating
def encounter_parameters(scenario):
    """The grid coordinates of a scenario, and its line of sight lambda0 (rad)."""
    ua, ub = scenario.uavs
    d = ub.position_m - ua.position_m
    lam = math.atan2(d[1], d[0])
    v_ab = ua.velocity_mps - ub.velocity_mps
    wrap = lambda a: (a + math.pi) % (2 * math.pi) - math.pi  # noqa: E731
    p = {
        "range_m": float(np.hypot(*d)),
        "crossing_angle_deg": math.degrees(wrap(ub.heading_rad - ua.heading_rad)),
        "bearing_offset_deg": math.degrees(wrap(math.atan2(v_ab[1], v_ab[0]) - lam)),
        "speed_A_mps": ua.speed_mps, "speed_B_mps": ub.speed_mps,
        "radius_A_m": ua.radius_m, "radius_B_m": ub.radius_m,
        "max_overload_A_g": ua.max_overload_g, "max_overload_B_g": ub.max_overload_g,
        "share": scenario.allocation.share,
    }
    return p, lam


class GainTable:
    """A gain table loaded from disk, with multilinear interpolation over its axes.

    Examples
    --------
    >>> t = GainTable.load("table.csv")                       # doctest: +SKIP
    >>> g = t.interpolate(range_m=27000.0, share=0.4)         # doctest: +SKIP
    >>> t.gains_for(scenario)["A"]["gains"]                   # doctest: +SKIP
    """

    #: Columns interpolated; b0 is then taken from eq. (5) for the actual initial heading.
    FIELDS = tuple(_col_name(k, u) for u in "AB"
                   for k in ("N", "b0", "b1", "c", "theta0", "psi0", "aim_distance", "t_reach",
                             "peak"))

    def __init__(self, rows, meta):
        self.rows = rows
        self.meta = meta
        grid = meta["grid"]
        self.axes = {k: tuple(v) for k, v in grid["axes"].items()}
        self.fixed = dict(grid["fixed"])
        shape = tuple(len(v) for v in self.axes.values())
        if len(rows) != math.prod(shape):
            raise ValueError(f"the table has {len(rows)} rows, its grid {math.prod(shape)}")
        rows = sorted(rows, key=lambda r: int(r["index"]))
        self._ok = np.array([_truthy(r["success"]) for r in rows]).reshape(shape)
        self._side = np.array([r["side"] or "" for r in rows], dtype=object).reshape(shape)
        self._values = {f: np.array([_num_or_nan(r[f]) for r in rows]).reshape(shape)
                        for f in self.FIELDS}

    @classmethod
    def load(cls, path):
        """Load a table written by ``designer table`` (CSV + sidecar, JSON or Parquet)."""
        path = os.fspath(path)
        if path.endswith(".json"):
            with open(path, encoding="utf-8") as fh:
                data = json.load(fh)
            rows = data.pop("table")
            return cls(rows, data)
        with open(f"{path}.meta.json", encoding="utf-8") as fh:
            meta = json.load(fh)
        if path.endswith(".parquet"):
            import pyarrow.parquet as pq

            return cls(pq.read_table(path).to_pylist(), meta)
        with open(path, encoding="utf-8", newline="") as fh:
            rows = list(csv.DictReader(fh))
        return cls(rows, meta)

    def interpolate(self, **point):
        """Multilinear interpolation of the gain columns at ``point`` (grid coordinates).

        Every axis of the grid must be given, inside its range; a fixed parameter, when
        given, must equal the table's value. The cell's corner rows must all have succeeded.

        Raises
        ------
        ValueError
            Outside the grid, a wrong fixed value, or a failed corner row.
        """
        for k, v in point.items():
            if k not in PARAMS:
                raise ValueError(f"`{k}` is not a grid parameter (allowed: {', '.join(PARAMS)})")
            if k in self.fixed and not math.isclose(v, self.fixed[k], rel_tol=1e-9, abs_tol=1e-9):
                raise ValueError(f"`{k}` is fixed at {self.fixed[k]:g} in this table, got {v!r}")
        idx, wts = [], []
        for k, vals in self.axes.items():
            if k not in point:
                raise ValueError(f"`{k}` is an axis of this table: give it")
            x = float(point[k])
            if not vals[0] - 1e-12 <= x <= vals[-1] + 1e-12:
                raise ValueError(f"`{k}` must be in [{vals[0]:g}, {vals[-1]:g}] (the grid), got {x!r}")
            if len(vals) == 1:
                idx.append((0, 0))
                wts.append(0.0)
                continue
            j = int(np.clip(np.searchsorted(vals, x, side="right") - 1, 0, len(vals) - 2))
            idx.append((j, j + 1))
            wts.append((x - vals[j]) / (vals[j + 1] - vals[j]))
        out = dict.fromkeys(self.FIELDS, 0.0)
        sides = set()
        for corner in itertools.product((0, 1), repeat=len(idx)):
            w = 1.0
            at = []
            for bit, (j0, j1), t in zip(corner, idx, wts, strict=True):
                w *= t if bit else 1.0 - t
                at.append(j1 if bit else j0)
            if w == 0.0:
                continue
            at = tuple(at)
            if not self._ok[at]:
                raise ValueError(f"the table's row at {dict(zip(self.axes, at, strict=True))} "
                                 "(axis indices) did not design: cannot interpolate there")
            sides.add(self._side[at])
            for f in self.FIELDS:
                out[f] += w * self._values[f][at]
        if len(sides) > 1:
            raise ValueError("the cell spans both sides (left and right tangents): its gains do "
                             "not interpolate; build the table with a fixed `side`")
        return out

    def gains_for(self, scenario):
        """Gains to fly for ``scenario`` (any frame), interpolated from the table.

        Returns
        -------
        dict
            For "A" and "B": ``gains`` {N, b0, b1, c} in the scenario's frame, ``theta0_rad``,
            ``aim_point_m``, ``frame_velocity_mps``, ``relative_speed_mps``, ``t_reach_s``
            (CONTRACT.md section 3). b0 follows eq. (5) from the actual initial heading, so
            the flown velocity starts on the UAV's own.
        """
        p, lam = encounter_parameters(scenario)
        given = {k: v for k, v in p.items() if k in self.axes or k in self.fixed}
        v = self.interpolate(**given)
        ua, ub = scenario.uavs
        v_ab = ua.velocity_mps - ub.velocity_mps
        out = {}
        for tag, me, other, vrel in (("A", ua, ub, v_ab), ("B", ub, ua, -v_ab)):
            N = v[f"N_{tag}"]
            theta0 = v[f"theta0_{tag}_rad"] + lam
            c = v[f"c_{tag}"] - (N - 1.0) * lam
            psi0 = math.atan2(vrel[1], vrel[0])
            psi0 += 2 * math.pi * round((theta0 - psi0) / (2 * math.pi))  # near theta0
            b0 = psi0 - N * theta0 - c  # eq. (5)
            R = v[f"aim_distance_{tag}_m"]
            out[tag] = {
                "gains": {"N": N, "b0": b0, "b1": v[f"b1_{tag}"], "c": c},
                "theta0_rad": theta0,
                "aim_point_m": me.position_m + R * np.array([math.cos(theta0), math.sin(theta0)]),
                "frame_velocity_mps": other.velocity_mps.copy(),
                "relative_speed_mps": float(np.hypot(*vrel)),
                "t_reach_s": v[f"t_reach_{tag}_s"],
            }
        return out


def _truthy(v):
    return v is True or v == "true" or v == "True"


def _num_or_nan(v):
    if v is None or v == "":
        return math.nan
    return float(v)


# ---------------------------------------------------------------- command line
def _cmd(args):
    grid = Grid.from_toml(args.grid)
    fmt = args.format or _format_of(args.out)
    if fmt not in FORMATS:
        raise ScenarioError(f"--format: must be one of {', '.join(FORMATS)}, got {fmt!r}")
    if fmt == "parquet":
        try:
            import pyarrow  # noqa: F401
        except ImportError:
            raise ScenarioError("--format parquet: needs pyarrow (pip install pyarrow)") from None
    if args.workers is not None and args.workers < 1:
        raise ScenarioError(f"--workers: must be >= 1, got {args.workers}")
    journal = journal_path(args.out)
    if args.resume and os.path.exists(args.out) and not os.path.exists(journal):
        done_meta = f"{args.out}.meta.json" if fmt != "json" else args.out
        try:
            with open(done_meta, encoding="utf-8") as fh:
                old = json.load(fh)
        except (OSError, json.JSONDecodeError):
            old = {}
        if old.get("grid_digest") == grid.digest() and old.get("rows") == grid.n_rows:
            if not args.quiet:
                print(f"{args.out}: already complete ({grid.n_rows} rows); nothing to do")
            return 0
    show = not args.quiet and sys.stderr.isatty() and sys.stdout.isatty()
    t0 = time.perf_counter()
    rows = build_table(grid, workers=args.workers, dask_address=args.dask, journal=journal,
                       resume=args.resume, progress=show)
    written = write_table(args.out, grid, rows, fmt)
    os.unlink(journal)
    ok = sum(1 for r in rows if r["success"])
    if not args.quiet:
        dt = time.perf_counter() - t0
        print(f"{len(rows)} rows ({ok} designed and validated, {len(rows) - ok} not) in "
              f"{dt:.1f} s; written to {', '.join(written)}")
    return 0


def _format_of(path):
    low = path.lower()
    for fmt in FORMATS:
        if low.endswith("." + fmt):
            return fmt
    return "csv"


def register(subparsers):
    """Add ``designer table`` to the command line."""
    p = subparsers.add_parser("table", help="design every point of an encounter grid into a gain table")
    p.add_argument("grid", help="grid file (TOML; see examples/grid_small.toml)")
    p.add_argument("--out", required=True, help="table file (.csv + .meta.json, .json, .parquet)")
    p.add_argument("--format", choices=FORMATS, help="default: from the --out suffix, else csv")
    p.add_argument("--workers", type=int, help="local processes (default: all cores)")
    p.add_argument("--dask", metavar="ADDRESS", help="use a running Dask scheduler instead")
    p.add_argument("--resume", action="store_true",
                   help="continue an interrupted run from the rows already done")
    p.add_argument("--quiet", action="store_true", help="no progress and no summary")
    p.set_defaults(func=_cmd)
