"""The ``designer`` command line (also ``python -m designer``).

Exit codes (CONTRACT.md section 5): 0 designed and validated, or no conflict; 1 infeasible or
failed validation (the result file is still written); 2 bad input or usage (one line on
stderr, no output file).
"""

import argparse
import importlib
import sys

from designer.scenario import ScenarioError


#: Sub-commands that live beside what they run: each module has ``register(subparsers)``
#: (the parser sets ``func``, which takes the parsed args and returns the exit code).
COMMAND_MODULES = {"feasibility": "designer.feasibility", "table": "designer.tables",
                   "plot": "designer.plots", "report": "designer.report"}


class UsageError(ScenarioError):
    """Bad command-line usage (exit code 2)."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit code 2, no usage dump
        raise UsageError(f"usage: {message}")


def _fmt(x, spec):
    return "-" if x is None else format(x, spec)


def summary(data):
    """A short human summary of a design result."""
    lines = [f"scenario {data.get('name')}: {data.get('message')}"]
    c = data.get("conflict")
    if c:
        alpha = c["cone_half_angle_rad"]
        cone = ("no cone (already within r_A + r_B)" if alpha is None or alpha != alpha
                else f"cone half-angle {alpha:.5f} rad")
        lines.append(
            f"conflict: {'yes' if c['in_conflict'] else 'no'}; range {c['range_m']:.1f} m, "
            f"{cone}, relative speed "
            f"{c['relative_speed_mps']:.2f} m/s, unavoided miss {c['unavoided_miss_m']:.1f} m")
    a = data.get("allocation") or {}
    if c and c["in_conflict"] and data.get("status") != "too_late":
        lines.append(f"allocation: share {a.get('share'):.4g} for {data['uavs'][0]['name']}, "
                     f"side {a.get('side')}, aim correction {a.get('aim_correction_rad', 0.0):.2e} rad")
        head = f"{'UAV':<6}{'share':>7}{'N':>9}{'b0 (rad)':>12}{'b1 (1/s)':>11}{'c (rad)':>12}" \
               f"{'t_reach (s)':>13}{'peak (g)':>10}{'limit (g)':>10}"
        lines.append(head)
        for u in data["uavs"]:
            g = u.get("gains") or {}
            lines.append(
                f"{u['name']:<6}{_fmt(u.get('share'), '.4f'):>7}{_fmt(g.get('N'), '.4f'):>9}"
                f"{_fmt(g.get('b0'), '.5f'):>12}{_fmt(g.get('b1'), '.4f'):>11}"
                f"{_fmt(g.get('c'), '.5f'):>12}{_fmt(u.get('t_reach_s'), '.3f'):>13}"
                f"{_fmt(u.get('peak_overload_g'), '.3f'):>10}{u['max_overload_g']:>10g}")
    v = data.get("validation")
    if v and data.get("status") == "no_conflict":
        lines.append(f"flown straight: min separation {_fmt(v['min_separation_m'], '.1f')} m, "
                     f"required {v['required_separation_m']:.1f} m: no manoeuvre needed")
    elif v:
        lines.append(
            f"flown: min separation {_fmt(v['min_separation_m'], '.1f')} m vs required "
            f"{v['required_separation_m']:.1f} m (tangency error "
            f"{_fmt(v['tangency_error'] and 100 * v['tangency_error'], '+.3f')}%) at t = "
            f"{_fmt(v['time_of_closest_approach_s'], '.2f')} s; peak overload "
            + ", ".join(_fmt(p, '.3f') + " g" for p in v["peak_overload_g"])
            + f"; {'PASSED' if v['passed'] else 'NOT passed'}")
    return "\n".join(lines)


def _cmd_design(args):
    from designer.io import dumps, reproducible, write_atomic
    from designer.pipeline import design
    from designer.scenario import Scenario

    scenario = Scenario.from_toml(args.scenario)
    result = design(scenario)
    data = reproducible(result.as_dict()) if args.reproducible else result.as_dict()
    text = dumps(data)
    if args.out:
        write_atomic(args.out, text)
    if args.json:
        sys.stdout.write(text)
    else:
        print(summary(result.as_dict()))
        if args.out:
            print(f"result written to {args.out}")
    return result.exit_code


def build_parser(command=None):
    """The ``designer`` parser; with ``command`` given, only that command's module is imported
    (``designer design`` then does not pay for matplotlib)."""
    parser = _Parser(prog="designer", description="Offset-guidance gain designer (CasADi/IPOPT).")
    sub = parser.add_subparsers(dest="command", parser_class=_Parser)
    p = sub.add_parser("design", help="design and validate the gains for a pair scenario")
    p.add_argument("scenario", help="scenario file (TOML, CONTRACT.md section 1)")
    p.add_argument("--out", help="write the result JSON here (atomically)")
    p.add_argument("--json", action="store_true", help="print the JSON instead of the summary")
    p.add_argument("--reproducible", action="store_true",
                   help="write the solver's wall-clock times as null, so that the same input "
                        "gives byte-identical JSON")
    p.set_defaults(func=_cmd_design)
    # further commands live beside what they run: each module has register(subparsers)
    for cmd, name in COMMAND_MODULES.items():
        if command is not None and cmd != command:
            continue
        try:
            module = importlib.import_module(name)
        except ImportError:
            continue
        module.register(sub)
    return parser


def main(argv=None):
    """Run the command line; returns the exit code (CONTRACT.md section 5)."""
    try:
        argv = sys.argv[1:] if argv is None else list(argv)
        known = {"design", *COMMAND_MODULES}
        command = argv[0] if argv and argv[0] in known else None
        args = build_parser(command).parse_args(argv)
        if getattr(args, "func", None) is None:
            raise UsageError("usage: designer {design} ... (see designer --help)")
        return args.func(args)
    except ScenarioError as exc:
        print(f"designer: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("designer: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
