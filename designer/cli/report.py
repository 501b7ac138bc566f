"""``designer report SCENARIO [--out DIR]``: design, fly and write an HTML report."""

NAME = "report"


def run(args):
    import matplotlib

    matplotlib.use("Agg")  # the command line draws to files only
    from designer.inputs.scenario import Scenario
    from designer.output.report import verdict, write_report
    from designer.sweeps.rules import design

    scenario = Scenario.from_toml(args.scenario)
    result = design(scenario)
    index = write_report(result, args.out, scenario=scenario)
    print(verdict(result)[1])
    print(f"report written to {index}")
    return result.exit_code


def register(sub):
    p = sub.add_parser(NAME, help="design, validate, fly the mission and write an HTML report")
    p.add_argument("scenario", help="scenario file (TOML, docs/scenario.md)")
    p.add_argument("--out", default="report", help="folder of the report (default report/)")
    p.set_defaults(func=run)
