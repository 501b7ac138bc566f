"""``designer report SCENARIO [--out DIR]``: design, fly and write an HTML report."""

import sys

NAME = "report"


def run(args):
    import os

    import matplotlib

    matplotlib.use("Agg")  # the command line draws to files only
    from designer.files import OutputError, check_output_folder
    from designer.gains.result import mission_exit_code
    from designer.inputs.scenario import Scenario
    from designer.output.fleet_plots import FLEET_FIGURES
    from designer.output.plots import FIGURES
    from designer.output.report import REPORT_FILES, write_report
    from designer.output.space_plots import SPACE_FIGURES
    from designer.sweeps import interrupts
    from designer.sweeps.rules import design

    scenario = Scenario.from_toml(args.scenario)
    # the figures this kind of report writes, checked before any work
    figures = (FLEET_FIGURES if scenario.is_fleet
               else SPACE_FIGURES if scenario.dimension == 3 else FIGURES)
    inside = [*REPORT_FILES, "figs/", *(f"figs/{name}.png" for name in figures)]
    check_output_folder(args.out, inside=inside)
    for name in inside:
        entry = os.path.join(args.out, name)
        if os.path.isfile(entry) and os.path.samefile(entry, args.scenario):
            raise OutputError(f"--out: {entry!r} is the scenario file; it would be overwritten")
    if scenario.uncertainty is not None and scenario.uncertainty.loss_probability is not None:
        from designer.sweeps.dispersion.robust import robust_design  # [design] loss_probability

        result = robust_design(scenario, progress=sys.stderr.isatty())
    else:
        result = design(scenario, exact_needs=True)
    interrupts.check()
    if scenario.is_fleet:  # the fleet's tables and figures (docs/fleets.md)
        from designer.output import fleet_report as chosen

        index = chosen.write_fleet_report(result, args.out)
    elif scenario.dimension == 3:  # a 3D pair (docs/space.md)
        from designer.output import space_report as chosen

        index = chosen.write_space_report(result, args.out)
    else:
        from designer.output import report as chosen

        index = write_report(result, args.out, scenario=scenario)
    print(chosen.verdict(result)[1])
    print(f"report written to {index}")
    return mission_exit_code(result)  # CONTRACT.md section 5, as `designer design`


def register(sub):
    p = sub.add_parser(NAME, help="design, validate, fly the mission and write an HTML report")
    p.add_argument("scenario", help="scenario file (TOML, docs/scenario.md)")
    p.add_argument("--out", default="report", help="folder of the report (default report/)")
    p.set_defaults(func=run)
