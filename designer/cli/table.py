"""``designer table GRID --out FILE``: a gain table over an encounter grid."""

import json
import os
import sys
import time

from designer.inputs.checks import ScenarioError

NAME = "table"


def run(args):
    from designer.inputs.grid import Grid
    from designer.sweeps.tables.build import build_table
    from designer.sweeps.tables.journal import journal_path
    from designer.sweeps.tables.writers import FORMATS, format_of, write_table

    grid = Grid.from_toml(args.grid)
    fmt = args.format or format_of(args.out)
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


def register(subparsers):
    """Add ``designer table`` to the command line."""
    p = subparsers.add_parser(
        NAME, help="design every point of an encounter grid into a gain table")
    p.add_argument("grid", help="grid file (TOML; docs/scenario.md, \"Grid files\")")
    p.add_argument("--out", required=True, help="table file (.csv + .meta.json, .json, .parquet)")
    p.add_argument("--format", choices=("csv", "json", "parquet"),
                   help="default: from the --out suffix, else csv")
    p.add_argument("--workers", type=int, help="local processes (default: all cores)")
    p.add_argument("--dask", metavar="ADDRESS", help="use a running Dask scheduler instead")
    p.add_argument("--resume", action="store_true",
                   help="continue an interrupted run from the rows already done")
    p.add_argument("--quiet", action="store_true", help="no progress and no summary")
    p.set_defaults(func=run)
