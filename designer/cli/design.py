"""``designer design SCENARIO [--out FILE] [--json] [--reproducible]``."""

import sys
from dataclasses import replace

NAME = "design"


def run(args):
    from designer.cli.emit import emit
    from designer.files import check_output_file, dumps
    from designer.gains.result import mission_exit_code
    from designer.inputs.scenario import Scenario
    from designer.output.summary import summary
    from designer.sweeps import interrupts
    from designer.sweeps.rules import design

    scenario = Scenario.from_toml(args.scenario)
    if args.avoidance_only:  # phase 1 alone: the targets are not flown to (nor judged)
        scenario = replace(scenario, uavs=tuple(replace(u, target_m=None)
                                                for u in scenario.uavs))
    check_output_file(args.out, suffixes=(".json",), inputs=(args.scenario,))
    if scenario.uncertainty is not None and scenario.uncertainty.loss_probability is not None:
        from designer.sweeps.dispersion.robust import robust_design  # [design] loss_probability

        result = robust_design(scenario, progress=sys.stderr.isatty())
    else:
        result = design(scenario, exact_needs=True, validate=args.validate)
    interrupts.check()
    text = dumps(result.to_dict(reproducible=args.reproducible))
    emit(args, text, [summary(result)])
    return mission_exit_code(result)  # CONTRACT.md section 5: the whole mission


def register(sub):
    p = sub.add_parser(NAME, help="design and validate the gains for a pair scenario")
    p.add_argument("scenario", help="scenario file (TOML, docs/scenario.md)")
    p.add_argument("--out", metavar="FILE.json",
                   help="write the result JSON here (atomically; docs/results.md)")
    p.add_argument("--json", action="store_true", help="print the JSON instead of the summary")
    p.add_argument("--validate", choices=("rk4", "precise"), default="rk4",
                   help="the validation flight of a pair (planar or 3D): the adaptive RK4 "
                        "(default) or scipy's DOP853 near double precision (slower)")
    p.add_argument("--avoidance-only", action="store_true",
                   help="design the avoidance (phase 1) alone: the targets are ignored, and the "
                        "exit code judges the avoidance only")
    p.add_argument("--reproducible", action="store_true",
                   help="write the solver's wall-clock times as null, so that the same input "
                        "gives byte-identical JSON")
    p.set_defaults(func=run)
