"""``designer design SCENARIO [--out FILE] [--json] [--reproducible]``."""

import sys
from dataclasses import replace

NAME = "design"


def run(args):
    from designer.cli.emit import emit
    from designer.files import check_output_file, dumps
    from designer.gains.result import mission_exit_code
    from designer.inputs.checks import ScenarioError
    from designer.inputs.scenario import Scenario
    from designer.output.summary import summary
    from designer.sweeps import interrupts
    from designer.sweeps.rules import design

    scenario = Scenario.from_toml(args.scenario)
    if args.avoidance_only:  # phase 1 alone: the targets are not flown to (nor judged)
        scenario = replace(scenario, uavs=tuple(replace(u, target_m=None)
                                                for u in scenario.uavs))
    check_output_file(args.out, suffixes=(".json",), inputs=(args.scenario,))
    if args.workers is not None and args.workers < 1:
        raise ScenarioError(f"--workers: must be >= 1, got {args.workers}")
    if scenario.uncertainty is not None and scenario.uncertainty.loss_probability is not None:
        from designer.sweeps.dispersion.robust import robust_design  # [design] loss_probability

        result = robust_design(scenario, progress=sys.stderr.isatty())
    elif scenario.is_fleet and (args.workers or args.dask):  # a swarm's clusters in parallel
        from designer.gains.fleet import design_fleet

        if args.dask is not None:
            from designer.cli.table import check_address

            check_address(args.dask)
        result = design_fleet(scenario, workers=args.workers or 1, dask_address=args.dask)
    else:
        result = design(scenario, exact_needs=True, validate=args.validate)
    interrupts.check()
    if not scenario.is_fleet and result.success:  # non-compliance: each UAV alone
        from designer.gains.alone import alone

        result = replace(result, alone=alone(result))
    text = dumps(result.to_dict(reproducible=args.reproducible))
    if scenario.is_fleet:  # a swarm lists its UAVs on request (docs/fleets.md, "Swarms")
        from designer.output.fleet_summary import fleet_summary

        emit(args, text, [fleet_summary(result, list_uavs=args.uavs or None)])
    else:
        emit(args, text, [summary(result)])
    return mission_exit_code(result)  # CONTRACT.md section 5: the whole mission


def register(sub):
    p = sub.add_parser(NAME, help="design and validate the gains of a scenario (a pair or a "
                                  "fleet, 2D or 3D)")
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
    p.add_argument("--workers", type=int, metavar="N",
                   help="a fleet of several clusters: processes designing them (this one and "
                        "N-1 spawned; the result does not depend on N)")
    p.add_argument("--dask", metavar="ADDRESS",
                   help="a fleet's clusters designed on the Dask scheduler at ADDRESS "
                        "(pip install '.[dask]')")
    p.add_argument("--uavs", action="store_true",
                   help="a swarm (more than 16 UAVs): list every UAV and pair in the summary "
                        "(else only on failure)")
    p.set_defaults(func=run)
