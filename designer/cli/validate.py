"""``designer validate RESULT.json [--out FILE]``: fly the gains of any result file.

The gains of RESULT.json (a design, a lookup, gains edited by hand or written by another
tool in the design schema) are flown by the designer's own validation (docs/law.md, the
adaptive RK4 flight, or ``--validate precise``), and the pass is judged as ``designer
design`` judges it: the same summary, exit 0 when it passes (band and g-limits), 1 when it
does not, 2 for a file that cannot be read or is not a pair result. Phase 1 only: the
result written with ``--out`` has the file's gains and the new ``validation``, without the
file's phase 2 and mission (not flown here).
"""

import sys

from designer.inputs.checks import ScenarioError

NAME = "validate"

#: The solver entry given to a UAV entry that has gains but no ``solver`` (gains from
#: elsewhere): the result format reads an entry without one as not designed.
EXTERNAL = {"success": True, "status": "external", "iterations": 0, "solve_time_s": None,
            "message": "gains read from the file, not solved"}


def read(path):
    """The result file as a :class:`DesignResult` (ScenarioError when it cannot be)."""
    from designer.gains.loading import read_json, result_of
    from designer.gains.result import Kind

    data = read_json(path)
    if isinstance(data, dict):
        data.setdefault("status", "designed")
        for u in data.get("uavs") or []:
            if isinstance(u, dict) and u.get("gains") is not None and not u.get("solver"):
                u["solver"] = dict(EXTERNAL)
    result = result_of(data, str(path))
    if getattr(result, "kind", None) not in (Kind.PAIR, Kind.SPACE_PAIR):
        raise ScenarioError(f"{path}: a fleet result: `designer validate` flies pairs (2D and "
                            "3D) in this version")
    return result


def revalidate(result, *, method="rk4"):
    """``result`` with its gains flown again: a new ``validation`` and the status it gives
    (designed / validation_failed), phase 2 and mission left out."""
    import dataclasses

    from designer.gains.result import Status

    val = _fly(result, method)
    margin = (result.margin or {}).get("margin") if result.margin else None
    if margin and val.min_separation_m is not None:
        # a robust design (CONTRACT section 8): flown against the widened separation, whose
        # band `passed` judges; written against the scenario's, as the design writes it
        req = float(sum(u.radius_m for u in result.uavs))
        val = dataclasses.replace(val, required_separation_m=req,
                                  tangency_error=val.min_separation_m / req - 1.0)
    if (result.guarantee or {}).get("guarantee") == "alone":  # each UAV clears it alone
        from designer.gains.alone import judged_alone

        val = judged_alone(result, val)
    uavs = tuple(dataclasses.replace(u, phase2=None) for u in result.uavs)
    if val.passed:
        status, message = Status.DESIGNED, "flown and validated (designer validate)"
    else:
        status, message = Status.VALIDATION_FAILED, f"the gains do not pass: {val.message}"
    return dataclasses.replace(result, uavs=uavs, validation=val, mission=None, status=status,
                               message=message)


def _fly(result, method):
    """The designer's flight of the result's two UAVs (2D or 3D)."""
    ua, ub = result.uavs
    radii = [u.radius_m for u in result.uavs]
    if None in radii:
        old = result.validation
        if old is None or old.required_separation_m is None:
            raise ScenarioError("uavs[].radius_m (or validation.required_separation_m): "
                                "required to judge the pass")
        required = float(old.required_separation_m)
    else:
        required = float(sum(radii))
    designed = (result.margin or {}).get("designed_radii_m") if result.margin else None
    if designed and (result.margin or {}).get("margin"):  # a robust design: its margin's band
        required = float(sum(designed[u.name] for u in result.uavs))
    if result.dimension == 3:
        from designer.flight.space import SpaceUav, fly

        flown = [SpaceUav(position_m=u.initial_position_m,
                          initial_velocity_mps=u.initial_velocity_mps,
                          max_overload_g=float(u.max_overload_g))
                 if u.gains is None else
                 SpaceUav(position_m=u.initial_position_m,
                          initial_velocity_mps=u.initial_velocity_mps,
                          max_overload_g=float(u.max_overload_g), gains=u.gains.values(),
                          aim_point_m=u.aim_point_m, frame_velocity_mps=u.frame_velocity_mps,
                          relative_speed_mps=float(u.relative_speed_mps),
                          theta0_rad=float(u.theta0_rad), t_reach_s=float(u.t_reach_s),
                          plane_basis=u.plane_basis)
                 for u in (ua, ub)]
        return fly(flown, required, method=method)
    from designer.flight import fly

    return fly([ua.flown(), ub.flown()], required, method=method)


def run(args):
    from designer.cli.emit import emit
    from designer.files import check_output_file, dumps
    from designer.output.summary import summary
    from designer.sweeps import interrupts

    result = read(args.result)
    check_output_file(args.out, suffixes=(".json",), inputs=(args.result,))
    if not result.status.success and all(u.gains is None for u in result.uavs):
        # a refused lookup or an infeasible design: flying both straight would only say
        # that the conflict is still there
        print(f"{args.result}: no gains to fly ({result.status.value}: {result.message})",
              file=sys.stderr)
        return 1
    result = revalidate(result, method=args.validate)
    interrupts.check()
    text = dumps(result.to_dict(reproducible=args.reproducible))
    emit(args, text, [summary(result)])
    return result.exit_code


def register(sub):
    p = sub.add_parser(NAME, help="fly the gains of a result file and say whether they pass")
    p.add_argument("result", help="a result file (JSON, the design schema: docs/results.md)")
    p.add_argument("--out", metavar="FILE.json",
                   help="write the result with the new validation here")
    p.add_argument("--json", action="store_true", help="print the JSON instead of the summary")
    p.add_argument("--validate", choices=("rk4", "precise"), default="rk4",
                   help="the flight: the adaptive RK4 (default) or scipy's DOP853")
    p.add_argument("--reproducible", action="store_true",
                   help="write wall-clock times as null (byte-identical JSON)")
    p.set_defaults(func=run)
