"""``designer plot RESULT [--out DIR] [--format png|svg|pdf] [--allow-failed]``: the paper's
figures."""

NAME = "plot"
FORMATS = ("png", "svg", "pdf")


def run(args):
    import matplotlib

    matplotlib.use("Agg")  # the command line draws to files only
    from designer.files import check_output_folder
    from designer.gains.fleet_result import FleetResult
    from designer.gains.loading import load_result
    from designer.output.fleet_plots import FLEET_FIGURES, write_fleet_figures
    from designer.output.plots import FIGURES, write_figures
    from designer.output.space_plots import SPACE_FIGURES, write_space_figures

    result = load_result(args.result)
    if isinstance(result, FleetResult):  # a fleet's figures (docs/fleets.md)
        FIGURES, write_figures = FLEET_FIGURES, write_fleet_figures  # noqa: N806
    elif result.dimension == 3:  # a 3D pair's (docs/space.md)
        FIGURES, write_figures = SPACE_FIGURES, write_space_figures  # noqa: N806
    check_output_folder(args.out, inside=[f"{name}.{args.format}" for name in FIGURES])
    written = write_figures(result, args.out, fmt=args.format)
    for name, path in written.items():
        print(f"{path}  ({FIGURES[name]})")
    if not result.success and not args.allow_failed:
        # drawn (titled NOT DESIGNED), but not a design: the exit code says so
        print(f"the result is not a design ({result.status}: {result.message}); "
              "exit code 1 (--allow-failed: 0)")
        return 1
    return 0


def register(sub):
    p = sub.add_parser(NAME, help="draw the paper's figures (Figs. 4-10) from a result")
    p.add_argument("result", help="a result file of `designer design --out` (JSON)")
    p.add_argument("--out", default="figs", help="folder for the figures (default figs/)")
    p.add_argument("--format", default="png", choices=FORMATS, help="file format (default png)")
    p.add_argument("--allow-failed", action="store_true",
                   help="exit 0 for a result with success false too (its figures are drawn "
                        "and titled NOT DESIGNED either way)")
    p.set_defaults(func=run)
