"""Reading a result file back: a pair's (2D or 3D) :class:`DesignResult` or a fleet's
:class:`FleetResult`, after checking the keys a re-flight needs."""

import json

from designer.gains.fleet_result import FleetResult
from designer.gains.result import SCHEMA_3D, DesignResult, Status
from designer.inputs.checks import ScenarioError


def check_result(data, where="result"):
    """The keys a result needs to be re-flown; ScenarioError naming the first one missing."""
    if not isinstance(data, dict) or not str(data.get("schema", "")).startswith("designer.design/"):
        raise ScenarioError(
            f"{where}: not a design result (schema designer.design/1, /2 or /3 expected)")
    fleet = data.get("schema") == "designer.design/3"
    uavs = data.get("uavs")
    if not isinstance(uavs, list) or len(uavs) < 2 or (len(uavs) != 2 and not fleet):
        raise ScenarioError(f"{where}: uavs: {'two or more' if fleet else 'two'} UAV entries "
                            "expected (was the design run?)")
    for i, u in enumerate(uavs):
        for key in ("name", "initial_position_m", "initial_velocity_mps", "max_overload_g"):
            if key not in u:
                raise ScenarioError(f"{where}: uavs[{i}].{key}: required key is missing")
        if u.get("gains") is not None:
            for key in ("aim_point_m", "frame_velocity_mps", "relative_speed_mps", "theta0_rad",
                        "t_reach_s"):
                if key not in u:
                    raise ScenarioError(f"{where}: uavs[{i}].{key}: required key is missing")
    if "status" not in data:
        raise ScenarioError(f"{where}: status: required key is missing")
    try:
        Status(data["status"])
    except ValueError:
        raise ScenarioError(f"{where}: status: unknown status {data['status']!r}") from None


def load_result(path):
    """Read a design result file (JSON) into a :class:`DesignResult` (a
    :class:`~designer.gains.fleet_result.FleetResult` for schema ``designer.design/3``);
    ScenarioError naming the problem when it cannot be read or is not a result."""
    try:
        with open(path, encoding="utf-8") as fh:
            data = json.load(fh)
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read the file ({exc.strerror or exc})") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ScenarioError(f"{path}: not a result file (invalid JSON: {exc})") from None
    check_result(data, str(path))
    if data.get("schema") == SCHEMA_3D and "conflict" not in data:  # a fleet: no one conflict
        return FleetResult.from_dict(data)
    return DesignResult.from_dict(data)
