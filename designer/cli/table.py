"""``designer table GRID --out FILE``: a gain table over an encounter grid."""

import json
import os
import re
import sys
import time

from designer.inputs.checks import ScenarioError

NAME = "table"

#: ``[scheme://]host:port`` of a Dask scheduler.
_ADDRESS = re.compile(r"^(?:(tcp|tls|ws|wss|ucx)://)?(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]+):(\d+)$")


def check_address(address):
    """A Dask scheduler address ``[tcp://]host:port`` (checked before any work)."""
    m = _ADDRESS.match(address or "")
    if m is None or not 0 < int(m.group(3)) < 65536:
        raise ScenarioError(f"--dask: expected a scheduler address [tcp://]HOST:PORT, got "
                            f"{address!r}")
    return address


def outputs_of(out, fmt):
    """Every file a build to ``out`` writes: the table, its sidecar, journal and lock."""
    from designer.sweeps.tables.journal import journal_path

    files = [out, journal_path(out), f"{out}.lock"]
    if fmt != "json":
        files.insert(1, f"{out}.meta.json")
    return files


def run(args):
    """The command: its ``--workers`` - 1 workers start first, so that their start (a fresh
    interpreter, NumPy, CasADi, the solver: ~0.2 s) overlaps this process's imports and
    grid (:mod:`designer.sweeps.tables.prestart`); unused, they are killed on the way out."""
    from designer.sweeps.tables import prestart

    cores = os.cpu_count() or 1
    n = args.workers if args.workers is not None else cores
    try:
        # only what the build would start anyway, for a grid file that is there; more
        # workers than cores (or a refused input found later) start with the build as before
        if args.dask is None and 1 < n <= cores and os.path.isfile(args.grid):
            prestart.start(n - 1)
        return _run(args)
    finally:
        prestart.discard()


def _run(args):
    """The build proper: the grid and every option checked before any work, then under the
    table's lock: nothing to do for a complete table with ``--resume``, else the rows built
    and written."""
    from designer.inputs.grid import Grid
    from designer.sweeps.tables.journal import TableLock, journal_path

    grid = Grid.from_toml(args.grid)
    fmt = _check_options(args)
    journal = journal_path(args.out)
    with TableLock(args.out):
        if args.resume and _already_complete(args.out, fmt, grid, journal):
            if not args.quiet:
                print(f"{args.out}: already complete ({grid.n_rows} rows); nothing to do")
            return 0
        t0 = time.perf_counter()
        rows = _build(args, grid, journal)
        _write(args, grid, rows, fmt, journal, t0)
    return 0


def _check_options(args):
    """The output files, ``--format``, ``--workers`` and ``--dask`` checked (ScenarioError
    naming the option); returns the table's format."""
    from designer.files import check_output_file
    from designer.sweeps.tables.writers import FORMATS, format_of

    suffixes = tuple(f".{f}" for f in FORMATS)
    check_output_file(args.out, suffixes=suffixes, inputs=(args.grid,))
    fmt = format_of(args.out)
    if args.format is not None and args.format != fmt:
        raise ScenarioError(f"--format: {args.format} does not match --out {args.out!r} "
                            f"(a .{fmt} file); leave --format out, or name the file .{args.format}")
    for path in outputs_of(args.out, fmt)[1:]:
        check_output_file(path, inputs=(args.grid,))
    if fmt == "parquet":
        try:
            import pyarrow  # noqa: F401
        except ImportError:
            raise ScenarioError("--format parquet: needs pyarrow (pip install pyarrow)") from None
    if args.workers is not None and args.workers < 1:
        raise ScenarioError(f"--workers: must be >= 1, got {args.workers}")
    if args.dask is not None:
        check_address(args.dask)
    if args.probes < 0:
        raise ScenarioError(f"--probes: must be >= 0, got {args.probes}")
    return fmt


def _already_complete(out, fmt, grid, journal):
    """Whether ``out`` is this grid's whole table already (no journal beside it, and its
    metadata names the grid's digest and row count)."""
    if not os.path.exists(out) or os.path.exists(journal):
        return False
    done_meta = f"{out}.meta.json" if fmt != "json" else out
    try:
        with open(done_meta, encoding="utf-8") as fh:
            old = json.load(fh)
    except (OSError, ValueError):
        old = {}
    return (isinstance(old, dict) and old.get("grid_digest") == grid.digest()
            and old.get("rows") == grid.n_rows)


def _build(args, grid, journal):
    """The rows, journalled as they come; an interrupt leaves the journal and says how many
    rows it holds (``exc.kept``, printed by the command line)."""
    from designer.sweeps.tables.build import build_table
    from designer.sweeps.tables.journal import read_journal

    show = not args.quiet and sys.stderr.isatty() and sys.stdout.isatty()
    try:
        return build_table(grid, workers=args.workers, dask_address=args.dask,
                           journal=journal, resume=args.resume, progress=show)
    except KeyboardInterrupt as exc:
        try:
            n = len(read_journal(journal, grid.digest(), n_rows=grid.n_rows))
        except (ScenarioError, OSError):
            n = 0
        exc.kept = (f"{n} of {grid.n_rows} rows saved in {journal}; run the same command "
                    "with --resume to continue")
        raise


def _write(args, grid, rows, fmt, journal, t0):
    """The table written and its journal removed, as one step an interrupt cannot split
    (once written, the work is done: exit 0 stands); the summary line unless ``--quiet``."""
    from designer.sweeps import interrupts
    from designer.sweeps.tables.writers import write_table

    cert = _certify(args, grid, rows) if args.certify else None
    with interrupts.final():
        written = write_table(args.out, grid, rows, fmt, certification=cert)
        os.unlink(journal)
        ok = sum(1 for r in rows if r["success"])
        if not args.quiet:
            dt = time.perf_counter() - t0
            print(f"{len(rows)} rows ({ok} designed and validated, {len(rows) - ok} not) "
                  f"in {dt:.1f} s; written to {', '.join(written)}")
            if cert is not None:
                from designer.sweeps.tables.certify import summary_line

                print(summary_line(cert))


def _certify(args, grid, rows):
    """The table's certification (``--certify``): every cell probed by flying its answers."""
    from designer.sweeps.tables.certify import certify
    from designer.sweeps.tables.gaintable import GainTable
    from designer.sweeps.tables.writers import metadata

    table = GainTable(rows, metadata(grid, rows))
    return certify(table, grid, random_probes=args.probes, seed=args.seed)


def register(subparsers):
    """Add ``designer table`` to the command line."""
    p = subparsers.add_parser(
        NAME, help="design every point of an encounter grid into a gain table")
    p.add_argument("grid", help="grid file (TOML; docs/scenario.md, \"Grid files\")")
    p.add_argument("--out", required=True,
                   help="table file: .csv (+ .meta.json), .json or .parquet (+ .meta.json)")
    p.add_argument("--format", choices=("csv", "json", "parquet"),
                   help="the format; must match the --out suffix (which is the default)")
    p.add_argument("--workers", type=int,
                   help="processes designing rows, this one included (default: all cores)")
    p.add_argument("--dask", metavar="ADDRESS",
                   help="use a running Dask scheduler at [tcp://]HOST:PORT instead")
    p.add_argument("--resume", action="store_true",
                   help="continue an interrupted run from the rows already done")
    p.add_argument("--quiet", action="store_true", help="no progress and no summary")
    p.add_argument("--certify", action="store_true",
                   help="probe every cell by flying interpolated gains (centre, face centres, "
                        "seeded random points) and record it in the metadata (docs/tables.md)")
    p.add_argument("--probes", type=int, default=4, metavar="N",
                   help="seeded random probes per cell besides centre and faces (default 4)")
    p.add_argument("--seed", type=int, default=0, help="the probes' seed (default 0)")
    p.set_defaults(func=run)
