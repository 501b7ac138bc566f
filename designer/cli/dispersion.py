"""``designer dispersion SCENARIO --runs N [--seed S] --out FILE.json``: a design flown under
the errors of real flight (docs/dispersion.md; CONTRACT.md section 8).

Exit codes: 0 the campaign was flown and written (and, with ``[design] loss_probability``,
its upper 95 % bound is within it); 1 the design to fly failed (the file still written,
``success: false`` and the reason), or its loss bound exceeds the declared loss probability;
2 bad input or usage (nothing written); 130 interrupted (nothing written: the file is
written once, atomically, at the end).
"""

import os
import sys

from designer.inputs.checks import ScenarioError

NAME = "dispersion"
MAX_RUNS = 100_000_000


def run(args):
    from designer.cli.table import check_address
    from designer.files import check_output_file, check_output_folder, dumps, write_atomic
    from designer.inputs.scenario import Scenario
    from designer.inputs.uncertainty import from_file
    from designer.sweeps import interrupts

    scenario = Scenario.from_toml(args.scenario)
    names = [u.name for u in scenario.uavs]
    unc = scenario.uncertainty
    if args.uncertainty is not None:
        unc = from_file(args.uncertainty, names)
    if not 1 <= args.runs <= MAX_RUNS:
        raise ScenarioError(f"--runs: must be in [1, {MAX_RUNS}], got {args.runs}")
    if args.seed < 0:
        raise ScenarioError(f"--seed: must be >= 0, got {args.seed}")
    _check_memory(args.runs, len(names))
    if args.workers is not None and args.workers < 1:
        raise ScenarioError(f"--workers: must be >= 1, got {args.workers}")
    if args.dask is not None:
        if args.workers is not None:
            raise ScenarioError("--workers and --dask: give one (the runs go to local "
                                "processes or to a Dask scheduler)")
        check_address(args.dask)
    inputs = tuple(p for p in (args.scenario, args.result, args.uncertainty) if p)
    check_output_file(args.out, suffixes=(".json",), inputs=inputs)
    if args.figures is not None:
        check_output_folder(args.figures, option="--figures")
    if unc is not None and not args.quiet:
        unlagged = [n for n in names if (e := unc.of(n)).lag_s == 0.0
                    and (e.position_sigma_m > 0.0 or e.los_sigma_deg > 0.0)]
        if unlagged:  # the heading then follows every noisy command at once (review)
            print(f"designer: warning: white navigation noise with lag_s = 0 for "
                  f"{', '.join(unlagged)}: the heading jumps to each noisy command with no "
                  f"rate limit (the jumps are not in the peaks, and near the aim point they "
                  f"can spoil the pass); give the autopilot's lag, e.g. lag_s = 0.1",
                  file=sys.stderr)
    result = _result(args, scenario, names)
    try:
        out = _fly(args, scenario, result, unc)
    except KeyboardInterrupt as exc:  # what was kept: the chunks flown
        from designer.sweeps.dispersion.campaign import journal_folder

        folder = journal_folder(args.out)
        n = len([f for f in os.listdir(folder) if f.startswith("chunk-")]) \
            if os.path.isdir(folder) else 0
        exc.kept = (f"{n} chunks of runs saved in {folder}; run the same command again to "
                    "continue" if n else "nothing was written")
        raise
    text = dumps(out[0])
    with interrupts.final():
        write_atomic(args.out, text)
        from designer.sweeps.dispersion.campaign import clear_journal, journal_folder

        clear_journal(journal_folder(args.out))  # the campaign is whole
        if args.figures is not None and out[1] is not None:
            from designer.output.dispersion_plots import write_figures

            write_figures(out[0], out[1], out[2], args.figures)
        if not args.quiet:
            for line in summary_lines(out[0]):
                print(line)
            print(f"dispersion written to {args.out}")
    return exit_code(out[0], unc)


#: The share of the available memory a campaign's summary may take.
MEMORY_SHARE = 0.5


def _check_memory(runs, n_uavs):
    """Refuse, before anything is flown, a campaign whose summary would not fit: the
    quantiles keep 8 bytes a pair, a UAV and an arrival per run (docs/dispersion.md)."""
    from designer.sweeps.dispersion.campaign import available_memory, summary_bytes

    need, free = summary_bytes(n_uavs, runs), available_memory()
    if free is not None and need > MEMORY_SHARE * free:
        most = int(MEMORY_SHARE * free // summary_bytes(n_uavs, 1))
        raise ScenarioError(
            f"--runs: {runs} runs of {n_uavs} UAVs need {need / 2**30:.1f} GiB for the "
            f"campaign's quantiles (8 bytes a pair, a UAV and an arrival per run), more than "
            f"half the {free / 2**30:.1f} GiB available here; fly at most {most} runs a "
            f"campaign (campaigns of other seeds can be added up by hand)")


def exit_code(data, unc):
    if not data.get("success", True):
        return 1
    p = unc.loss_probability
    if p is not None and data["loss_probability"]["high"] > p:
        return 1
    return 0


def _result(args, scenario, names):
    """The design to fly: read with ``--result`` (its UAVs must be the scenario's), else
    designed now (a robust design when the scenario asks for one)."""
    if args.result is not None:
        from designer.gains.loading import load_result

        result = load_result(args.result)
        got = [u.name for u in result.uavs]
        if got != names:
            raise ScenarioError(f"--result: its UAVs {got} are not the scenario's {names}")
        for u, su in zip(result.uavs, scenario.uavs, strict=True):
            _same_uav(u, su, args.result)
        return result
    from designer.sweeps.rules import design

    if scenario.uncertainty is not None and scenario.uncertainty.loss_probability is not None:
        from designer.sweeps.dispersion.robust import robust_design

        return robust_design(scenario, workers=_workers(args), progress=_progress(args))
    return design(scenario, exact_needs=True)


def _same_uav(u, su, path):
    """Refuse a result whose UAV ``u`` does not start where, as fast, and with the radius
    and limit of the scenario's ``su`` (a result of another scenario would be flown under
    this scenario's name)."""
    import numpy as np

    scale = max(float(np.linalg.norm(su.position_m)), 1.0)
    checks = (("initial_position_m", u.initial_position_m, su.position_m, 1e-9 * scale),
              ("initial_velocity_mps", u.initial_velocity_mps, su.velocity_mps,
               1e-9 * max(float(np.linalg.norm(su.velocity_mps)), 1.0)),
              ("radius_m", u.radius_m, su.radius_m, 1e-9 * su.radius_m),
              ("max_overload_g", u.max_overload_g, su.max_overload_g, 1e-12))
    for key, got, want, tol in checks:
        if got is None or np.shape(got) != np.shape(want) or np.max(
                np.abs(np.asarray(got, float) - np.asarray(want, float))) > tol:
            raise ScenarioError(f"--result: {path} is not a design of this scenario: UAV "
                                f"{su.name}'s {key} is {np.round(np.asarray(got, float), 6)}"
                                f", the scenario's {np.round(np.asarray(want, float), 6)}")


def _workers(args):
    return args.workers if args.workers is not None else 1


def _progress(args):
    return not args.quiet and sys.stderr.isatty()


def _fly(args, scenario, result, unc):
    from designer.sweeps.dispersion.campaign import SCHEMA, dispersion, journal_folder

    if not result.success:
        why = f"the design to fly failed: {result.message}"
        return ({"schema": SCHEMA, "name": scenario.name, "runs": 0, "seed": args.seed,
                 "success": False, "message": why}, None, None)
    data, fan, ratio = dispersion(result, unc, runs=args.runs, seed=args.seed,
                                  workers=_workers(args), dask_address=args.dask,
                                  progress=_progress(args), journal=journal_folder(args.out))
    from designer.sweeps.dispersion.campaign import alone

    data["alone"] = alone(result)  # each UAV alone, its partner flying straight
    m = (result.margin or {}).get("margin") if getattr(result, "margin", None) else None
    if m:  # a robust design was flown: its aim margin (review)
        data["margin"] = m
    data["success"] = True
    data["message"] = "flown" if not m else f"flown: the robust design, aim margin {100 * m:.2f} %"
    if unc.zero:
        data["message"] = "flown with every error zero: each run is the nominal flight"
    return data, fan, ratio


def summary_lines(d):
    if not d.get("success", True):
        return [f"dispersion of {d['name']}: {d['message']}"]
    lp = d["loss_probability"]
    lines = [f"dispersion of {d['name']}: {d['runs']} runs (seed {d['seed']}), law ended on "
             f"range; loss of separation {100 * lp['estimate']:.2f}% "
             f"(95% CI {100 * lp['low']:.2f}-{100 * lp['high']:.2f}%), worst separation / "
             f"required {d['worst_separation_ratio']:.4f}"]
    for p in d["pairs"]:
        q = p["separation_ratio_quantiles"]
        loss = 100 * p["loss_probability"]["estimate"]
        lines.append(f"  pair {'-'.join(p['uavs'])}: loss {loss:.2f}%"
                     f", ratio 0.1% {q['0.001']:.4f}  1% {q['0.01']:.4f}  median {q['0.5']:.4f}"
                     f"  worst {p['worst_separation_ratio']:.4f}")
    for n, pk in d["peak_overload_g"].items():
        lines.append(f"  UAV {n}: peak overload median {pk['0.5']:.3f} g, 99% {pk['0.99']:.3f} g, "
                     f"max {pk['max']:.3f} g (limit {pk['limit']:g} g)")
    return lines


def register(sub):
    p = sub.add_parser(NAME, help="fly a design N times under the errors of real flight "
                                  "(Monte Carlo; docs/dispersion.md)")
    p.add_argument("scenario", help="scenario file (TOML, with an [uncertainty] table)")
    p.add_argument("--runs", type=int, default=1000, help="runs to fly (default 1000)")
    p.add_argument("--seed", type=int, default=0, help="seed of the draws (default 0)")
    p.add_argument("--out", required=True, metavar="FILE.json",
                   help="the dispersion file (schema designer.dispersion/1, written atomically)")
    p.add_argument("--result", metavar="RESULT.json",
                   help="fly this result's gains instead of designing the scenario")
    p.add_argument("--uncertainty", metavar="FILE.toml",
                   help="read the error model from this file ([uncertainty] and [[uav]] "
                        "overrides by name) instead of the scenario's: it replaces the "
                        "scenario's table and per-UAV overrides entirely")
    p.add_argument("--workers", type=int,
                   help="processes flying chunks of runs (default 1; the file is the same "
                        "whatever the split)")
    p.add_argument("--dask", metavar="ADDRESS",
                   help="fly the chunks on a running Dask scheduler at [tcp://]HOST:PORT")
    p.add_argument("--figures", metavar="DIR",
                   help="also write the figures (separation-ratio histogram, fan of paths, "
                        "the worst pair's pass, loss against margin) into DIR")
    p.add_argument("--quiet", action="store_true", help="no progress and no summary")
    p.set_defaults(func=run)

