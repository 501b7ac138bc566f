"""``designer plot RESULT [--out DIR] [--format png|svg|pdf]``: the paper's figures."""

NAME = "plot"
FORMATS = ("png", "svg", "pdf")


def run(args):
    import matplotlib

    matplotlib.use("Agg")  # the command line draws to files only
    from designer.gains.result import load_result
    from designer.output.plots import FIGURES, write_figures

    result = load_result(args.result)
    written = write_figures(result, args.out, fmt=args.format)
    for name, path in written.items():
        print(f"{path}  ({FIGURES[name]})")
    return 0


def register(sub):
    p = sub.add_parser(NAME, help="draw the paper's figures (Figs. 4-10) from a result")
    p.add_argument("result", help="a result file of `designer design --out` (JSON)")
    p.add_argument("--out", default="figs", help="folder for the figures (default figs/)")
    p.add_argument("--format", default="png", choices=FORMATS, help="file format (default png)")
    p.set_defaults(func=run)
