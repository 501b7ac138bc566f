"""``designer lookup TABLE SCENARIO [--out RESULT.json]``: a table's answer, flown.

CONTRACT section 7 (docs/tables.md): the encounter of SCENARIO (any frame, either sign of its
angles) is answered from TABLE, the answered gains are flown by the designer's validation,
and the result file is of the design schema with the key ``lookup``. Exit 0 when the
answered gains pass, 1 when the lookup is refused or the answer does not pass (the reason on
the summary's first line and in ``message``), 2 for bad input.
"""


from designer.inputs.checks import ScenarioError

NAME = "lookup"


def load_table(path):
    """:meth:`GainTable.load` with every failure a bad input (exit 2, one line)."""
    from designer.sweeps.tables import GainTable

    try:
        return GainTable.load(path)
    except FileNotFoundError as exc:
        raise ScenarioError(f"{path}: no such table (or its sidecar {exc.filename})") from None
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ScenarioError(f"{path}: not a table of `designer table`: "
                            f"{type(exc).__name__}: {exc}") from None


def run(args):
    from designer.cli.emit import emit
    from designer.files import check_output_file, dumps
    from designer.inputs.scenario import Scenario
    from designer.output.summary import summary
    from designer.sweeps import interrupts

    table = load_table(args.table)
    scenario = Scenario.from_toml(args.scenario)
    if scenario.is_fleet:
        raise ScenarioError(f"{args.scenario}: a gain table answers a pair, not a fleet")
    check_output_file(args.out, suffixes=(".json",), inputs=(args.scenario, args.table))
    result, record = table.lookup(scenario, record=True)
    interrupts.check()
    data = result.to_dict(reproducible=args.reproducible)
    data["lookup"] = record
    text = dumps(data)
    emit(args, text, [summary(result), lookup_line(record)])
    return result.exit_code


def lookup_line(record):
    """The summary's last line: the cell and its certification."""
    if record["refused"]:
        return f"lookup: refused ({record['refused']})"
    cell = ", ".join(f"{k} [{a:g}, {b:g}]" for k, (a, b) in record["cell"].items() if a != b)
    cert = "certified" if record["certified"] else "not certified"
    worst = record["cell_worst_tangency_error"]
    if worst is not None:
        cert += (f" (cell worst probe {100 * worst:+.3f}%, overload/limit "
                 f"{record['cell_worst_overload_ratio']:.3f})")
    mirror = ", mirrored" if record["mirrored"] else ""
    return f"lookup: cell {cell}; {record['side']} tangent{mirror}; {cert}"


def register(sub):
    p = sub.add_parser(NAME, help="answer a pair scenario from a gain table and fly the answer")
    p.add_argument("table", help="a table written by `designer table` (CSV, JSON or Parquet)")
    p.add_argument("scenario", help="scenario file (TOML, docs/scenario.md)")
    p.add_argument("--out", metavar="RESULT.json",
                   help="write the result JSON here (the design schema with `lookup`)")
    p.add_argument("--json", action="store_true", help="print the JSON instead of the summary")
    p.add_argument("--reproducible", action="store_true",
                   help="write wall-clock times as null (byte-identical JSON)")
    p.set_defaults(func=run)
