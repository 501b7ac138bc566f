"""``designer export TABLE --c DIR``: the table as C99 for a flight computer.

Writes ``DIR/designer_table.h`` and ``DIR/designer_table.c`` (CONTRACT section 7;
docs/onboard.md). A table built without ``--certify`` is refused unless ``--uncertified``
(then every cell is answered and ``DESIGNER_CERTIFIED`` is 0). Exit 0 when written, 2 for
bad input (nothing written).
"""

import os

from designer.inputs.checks import ScenarioError

NAME = "export"
FILES = ("designer_table.h", "designer_table.c")


def run(args):
    from designer.cli.lookup import load_table
    from designer.files import check_output_file, write_atomic
    from designer.sweeps.tables.export import c_files

    table = load_table(args.table)
    if os.path.exists(args.c) and not os.path.isdir(args.c):
        raise ScenarioError(f"--c: {args.c} is not a folder")
    os.makedirs(args.c, exist_ok=True)
    paths = [os.path.join(args.c, f) for f in FILES]
    for path in paths:
        check_output_file(path, option="--c", inputs=(args.table,))
    try:
        header, source = c_files(table, uncertified=args.uncertified)
    except ValueError as exc:
        raise ScenarioError(f"{args.table}: {exc}") from None
    for path, text in zip(paths, (header, source), strict=True):
        write_atomic(path, text)
    if not args.quiet:
        print(f"written {', '.join(paths)} ({len(table.axes)} axes, {len(table.rows)} rows"
              f"{'' if args.uncertified else ', certified cells only'})")
    return 0


def register(sub):
    p = sub.add_parser(NAME, help="export a gain table as C99 for flight software")
    p.add_argument("table", help="a table written by `designer table` (CSV, JSON or Parquet)")
    p.add_argument("--c", required=True, metavar="DIR",
                   help="write DIR/designer_table.h and DIR/designer_table.c")
    p.add_argument("--uncertified", action="store_true",
                   help="export a table built without --certify (every cell answered)")
    p.add_argument("--quiet", action="store_true", help="no summary line")
    p.set_defaults(func=run)
