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
    unc = scenario.uncertainty
    runs = args.dispersion
    if runs is None:  # a declared error model flies a campaign (not a robust design's own)
        runs = (DEFAULT_RUNS if unc is not None and unc.declared
                and unc.loss_probability is None else 0)
    from designer.cli.dispersion import MAX_RUNS
    from designer.inputs.checks import ScenarioError

    if not 0 <= runs <= MAX_RUNS:
        raise ScenarioError(f"--dispersion: must be in [0, {MAX_RUNS}], got {runs}")
    if runs and (unc is None or not unc.declared):
        raise ScenarioError("--dispersion: the scenario declares no [uncertainty] table (the "
                            "errors to fly under)")
    from designer.output.dispersion_plots import FIGURES as DISPERSION_FIGURES

    campaign = [*DISPERSION_FIGURES, "dispersion.json"] if runs else []
    inside = [*REPORT_FILES, "figs/", *(f"figs/{name}.png" for name in figures),
              *(f"figs/{n}.png" if n != "dispersion.json" else n for n in campaign)]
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
    extra = _campaign(result, unc, runs, args.out) if runs else []
    if scenario.is_fleet:  # the fleet's tables and figures (docs/fleets.md)
        from designer.output import fleet_report as chosen

        index = chosen.write_fleet_report(result, args.out, extra=extra)
    elif scenario.dimension == 3:  # a 3D pair (docs/space.md)
        from designer.output import space_report as chosen

        index = chosen.write_space_report(result, args.out, extra=extra)
    else:
        from designer.output import report as chosen

        index = write_report(result, args.out, scenario=scenario, extra=extra)
    print(chosen.verdict(result)[1])
    print(f"report written to {index}")
    return mission_exit_code(result)  # CONTRACT.md section 5, as `designer design`


#: Runs of the report's dispersion campaign when the scenario declares [uncertainty].
DEFAULT_RUNS = 1000


def _campaign(result, unc, runs, out):
    """Fly the report's dispersion campaign (seed 0): write ``dispersion.json`` and its
    figures into the report folder; the HTML lines of its section."""
    import os

    from designer.files import dumps, write_atomic
    from designer.output.dispersion_plots import FIGURES, write_figures
    from designer.output.dispersion_report import campaign_section
    from designer.output.report import figures_section
    from designer.sweeps.dispersion.campaign import dispersion

    if not result.success:
        return campaign_section({"success": False, "message": "the design failed; there "
                                 "are no gains to fly"})
    data, fan, ratio = dispersion(result, unc, runs=runs, seed=0,
                                  progress=sys.stderr.isatty())
    write_atomic(os.path.join(out, "dispersion.json"), dumps(data))
    figs = {}
    if fan is not None:
        written = write_figures(data, fan, ratio, os.path.join(out, "figs"))
        figs = {k: f"figs/{os.path.basename(str(p))}" for k, p in written.items()}
    return campaign_section(data, figures_section(figs, FIGURES)[1:])  # under its heading


def register(sub):
    p = sub.add_parser(NAME, help="design, validate, fly the mission and write an HTML report")
    p.add_argument("scenario", help="scenario file (TOML, docs/scenario.md)")
    p.add_argument("--out", default="report", help="folder of the report (default report/)")
    p.add_argument("--dispersion", type=int, metavar="RUNS", default=None,
                   help="fly a dispersion campaign of RUNS runs for the report (default "
                        f"{DEFAULT_RUNS} when the scenario declares [uncertainty], else none; "
                        "0: none)")
    p.set_defaults(func=run)
