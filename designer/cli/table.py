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
    """Every file a build to ``out`` writes: the table, its sidecar, journals and lock (the
    refinement slabs' journals, named by their digests, aside)."""
    from designer.sweeps.tables.journal import journal_path, probe_journal_path

    files = [out, journal_path(out), probe_journal_path(journal_path(out)), f"{out}.lock"]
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
    settings = certify_settings(args, grid) if args.certify else None
    with TableLock(args.out):
        if args.resume:
            done, why = _already_complete(args.out, fmt, grid, journal, settings)
            if done:
                if not args.quiet:
                    print(f"{args.out}: already complete; nothing to do")
                return 0
            if why and not args.quiet:
                print(f"designer: --resume: {args.out} {why}; building it again",
                      file=sys.stderr)
        t0 = time.perf_counter()
        grid, rows, cert, journals = _build(args, grid, journal)
        _write(args, grid, rows, fmt, journals, t0, cert)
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
    for opt, v in (("--probes", args.probes), ("--max-rounds", args.max_rounds)):
        if v is not None and v < 0:
            raise ScenarioError(f"{opt}: must be >= 0, got {v}")
    return fmt


def _already_complete(out, fmt, grid, journal, settings=None):
    """(whether ``out`` is this grid's whole table already, why not when it is a finished
    table of this grid that does not do: None otherwise).

    Complete: no journal beside it, and its metadata names the grid's digest and row count
    (a refined table: its source grid's digest); with ``--certify`` (``settings``, the
    certify settings in force), a certified table made with those same settings -- the
    probes' (``random_probes``, ``extra_probes``, ``seed``) and the refinement's caps
    (``max_rounds``, ``max_breakpoints``), which all change what is written."""
    if not os.path.exists(out) or os.path.exists(journal):
        return False, None
    done_meta = f"{out}.meta.json" if fmt != "json" else out
    try:
        with open(done_meta, encoding="utf-8") as fh:
            old = json.load(fh)
    except (OSError, ValueError):
        old = {}
    if not isinstance(old, dict):
        return False, None
    cert = old.get("certification")
    refined = (cert or {}).get("refinement") or {}
    ours = (refined.get("source_grid_digest") == grid.digest()
            or (old.get("grid_digest") == grid.digest() and old.get("rows") == grid.n_rows))
    if not ours:
        return False, None
    if settings is None:
        return True, None
    if not isinstance(cert, dict):
        return False, "is not certified"
    was = {**{k: cert.get(k) for k in ("random_probes", "extra_probes", "seed")},
           **{k: refined.get(k) for k in ("max_rounds", "max_breakpoints")}}
    changed = [f"{k} {was[k]} -> {settings[k]}" for k in sorted(settings)
               if was.get(k) != settings[k]]
    if changed:
        return False, f"was certified with other [certify] settings ({', '.join(changed)})"
    return True, None


def certify_settings(args, grid):
    """The grid's [certify] settings with the command line's overrides."""
    from designer.inputs.grid import CERTIFY_DEFAULTS

    settings = {**CERTIFY_DEFAULTS, **grid.certify}
    for key, v in (("random_probes", args.probes), ("seed", args.seed),
                   ("max_rounds", args.max_rounds)):
        if v is not None:
            settings[key] = v
    return settings


def _build(args, grid, journal):
    """(grid, rows, certification, journals): the rows, journalled as they come, and with
    ``--certify`` probed and refined (:mod:`designer.sweeps.tables.refine`: the refined
    grid, its slabs' journals). An interrupt leaves the journals and says what they hold
    (``exc.kept``, printed by the command line)."""
    from designer.sweeps.tables.build import Workers, build_table
    from designer.sweeps.tables.journal import read_journal
    from designer.sweeps.tables.refine import build_certified

    show = not args.quiet and sys.stderr.isatty() and sys.stdout.isatty()
    stage = ["rows"]
    try:
        # one pool (or Dask client) for the whole build: first rows, probes, slabs
        with Workers(args.workers, args.dask) as pool:

            def build(g, path):
                return build_table(g, journal=path, resume=args.resume, progress=show,
                                   pool=pool)

            if not args.certify:
                return grid, build(grid, journal), None, [journal]

            def staged(g, path):
                rows = build(g, path)
                stage[0] = "refinement"
                return rows

            return build_certified(grid, build=staged, settings=certify_settings(args, grid),
                                   journal=journal, progress=show, pool=pool,
                                   resume=args.resume)
    except KeyboardInterrupt as exc:
        if stage[0] == "refinement":
            exc.kept = (f"the {grid.n_rows} first rows, the refinement rows and the cells "
                        f"probed so far are saved in {journal} and beside it; run the same "
                        "command with --resume to continue")
            raise
        try:
            n = len(read_journal(journal, grid.digest(), n_rows=grid.n_rows))
        except (ScenarioError, OSError):
            n = 0
        exc.kept = (f"{n} of {grid.n_rows} rows saved in {journal}; run the same command "
                    "with --resume to continue")
        raise


def _write(args, grid, rows, fmt, journals, t0, cert):
    """The table written and its journals removed, as one step an interrupt cannot split
    (once written, the work is done: exit 0 stands); the summary line unless ``--quiet``."""
    from designer.sweeps import interrupts
    from designer.sweeps.tables.writers import write_table

    with interrupts.final():
        written = write_table(args.out, grid, rows, fmt, certification=cert)
        for path in journals:
            if path and os.path.exists(path):
                os.unlink(path)
        ok = sum(1 for r in rows if r["success"])
        if not args.quiet:
            dt = time.perf_counter() - t0
            print(f"{len(rows)} rows ({ok} designed and validated, {len(rows) - ok} not) "
                  f"in {dt:.1f} s; written to {', '.join(written)}")
            if cert is not None:
                from designer.sweeps.tables.certify import refinement_line, summary_line

                line = refinement_line(cert)
                if line:
                    print(line)
                print(summary_line(cert))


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
                   help="processes designing rows and flying probes, this one included "
                        "(default: all cores)")
    p.add_argument("--dask", metavar="ADDRESS",
                   help="use a running Dask scheduler at [tcp://]HOST:PORT instead")
    p.add_argument("--resume", action="store_true",
                   help="continue an interrupted run from the rows (and, with --certify, "
                        "the probed cells) already done")
    p.add_argument("--quiet", action="store_true", help="no progress and no summary")
    p.add_argument("--certify", action="store_true",
                   help="probe every cell by flying interpolated gains (centre, face centres, "
                        "seeded random points) and record it in the metadata (docs/tables.md)")
    p.add_argument("--probes", type=int, metavar="N",
                   help="seeded random probes per cell besides centre and faces (default: "
                        "the grid's [certify] random_probes, 4)")
    p.add_argument("--seed", type=int,
                   help="the probes' seed (default: [certify] seed, 0)")
    p.add_argument("--max-rounds", type=int, metavar="N",
                   help="refinement rounds at most (default: [certify] max_rounds, 3; "
                        "0: failing cells are marked uncertified, none refined)")
    p.set_defaults(func=run)
