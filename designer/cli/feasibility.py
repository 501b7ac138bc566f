"""``designer feasibility SCENARIO``: which shares of the velocity change are flyable."""

import sys

from designer.inputs.checks import ScenarioError

NAME = "feasibility"


def rows_text(rows):
    """The sweep table for a terminal (tangency error in percent; the files keep the
    fraction, as every result file does)."""
    def f(x, spec):
        return "-" if x is None else format(x, spec)

    def pct(x):  # the tangency error in percent, as every printed line gives it
        return None if x is None else 100.0 * x

    lines = [f"{'share':>7} {'ok':>3} {'peak A':>7} {'lim A':>6} {'peak B':>7} {'lim B':>6} "
             f"{'t_A (s)':>8} {'t_B (s)':>8} {'tang. (%)':>10}  binding"]
    for r in rows:
        lines.append(
            f"{r['share']:>7.4f} {'yes' if r['success'] else 'no':>3} {f(r['peak_A_g'], '.3f'):>7} "
            f"{f(r['limit_A_g'], 'g'):>6} {f(r['peak_B_g'], '.3f'):>7} {f(r['limit_B_g'], 'g'):>6} "
            f"{f(r['t_reach_A_s'], '.3f'):>8} {f(r['t_reach_B_s'], '.3f'):>8} "
            f"{f(pct(r['tangency_error']), '+.3f'):>10}  {r['binding']}")
    return "\n".join(lines)


def parse_shares(text):
    """``START:STOP:STEP`` into the grid; ScenarioError (exit 2) when malformed."""
    from designer.sweeps.feasibility import share_grid

    parts = text.split(":")
    if len(parts) != 3:
        raise ScenarioError(f"--shares: expected START:STOP:STEP, got {text!r}")
    try:
        start, stop, step = (float(p) for p in parts)
    except ValueError:
        raise ScenarioError(
            f"--shares: expected three numbers START:STOP:STEP, got {text!r}") from None
    try:
        return share_grid(start, stop, step)
    except ValueError as exc:
        raise ScenarioError(f"--shares: {exc}") from None


def run(args):
    from designer.files import check_output_file
    from designer.inputs.scenario import Scenario
    from designer.sweeps import interrupts
    from designer.sweeps.feasibility import feasibility

    scenario = Scenario.from_toml(args.scenario)
    if scenario.is_fleet:
        raise ScenarioError(f"{args.scenario}: feasibility sweeps a pair's share; a fleet "
                            "(more than two UAVs, or an intruder) splits each conflict by "
                            "importance (docs/fleets.md)")
    shares = parse_shares(args.shares)
    check_output_file(args.out, suffixes=(".json", ".csv"), inputs=(args.scenario,))
    if not args.tol > 0:
        raise ScenarioError(f"--tol: must be > 0, got {args.tol!r}")
    check_output_file(args.plot, option="--plot", suffixes=(".png", ".svg", ".pdf"),
                      inputs=(args.scenario,))
    progress = None
    if not args.quiet and sys.stderr.isatty():
        def progress(done, total):
            print(f"\rdesigning share {done}/{total}", end="" if done < total else "\n",
                  file=sys.stderr, flush=True)
    result = feasibility(scenario, shares=shares, tol=args.tol, progress=progress)
    with interrupts.final():  # once written, the work is done: its exit code stands
        _write(args, scenario, result)
    return result.exit_code


def _write(args, scenario, result):
    from designer.files import dumps, write_atomic

    if not args.quiet:
        print(rows_text(result.rows))
    print(result.message)
    if args.out is not None:
        text = result.to_csv() if args.out.lower().endswith(".csv") else dumps(result.to_dict())
        write_atomic(args.out, text)
        if not args.quiet:
            print(f"written to {args.out}")
    if args.plot is not None:
        import matplotlib

        matplotlib.use("Agg")  # the command line draws to files only
        from designer.output.plots import plot_feasibility, save_atomic

        fig, _ = plot_feasibility(result, name=scenario.name)
        save_atomic(fig, args.plot)
        if not args.quiet:
            print(f"figure written to {args.plot}")


def register(subparsers):
    """Add ``designer feasibility`` to the command line."""
    p = subparsers.add_parser(
        NAME, help="sweep A's share of the velocity change; report the feasible interval(s)")
    p.add_argument("scenario", help="scenario file (TOML, docs/scenario.md)")
    p.add_argument("--shares", default="0:1:0.01", metavar="START:STOP:STEP",
                   help="the share grid (default 0:1:0.01); interval ends are then bisected")
    p.add_argument("--tol", type=float, default=1e-3, help="bisection tolerance (default 1e-3)")
    p.add_argument("--out", help="write the sweep: .json (intervals, ends, rows) or .csv (rows)")
    p.add_argument("--plot", metavar="FILE",
                   help="draw each UAV's peak overload against the share, limits and feasible "
                        "interval(s) shaded (.png, .svg or .pdf)")
    p.add_argument("--quiet", action="store_true", help="print only the one-line answer")
    p.set_defaults(func=run)
