"""Reading a result file back: a pair's (2D or 3D) :class:`DesignResult` or a fleet's
:class:`FleetResult`, after checking the keys a re-flight needs.

The file's ``kind`` (``pair``, ``space_pair``, ``fleet``) says which: the contract's
``schema`` names a 3D pair and a fleet alike (``designer.design/3``). A file without
``kind``, written before it was added, is told by the old rule: ``designer.design/3``
without a ``conflict`` is a fleet.
"""

import json

from designer.gains import codec
from designer.gains.fleet_result import FleetResult
from designer.gains.result import SCHEMA, SCHEMA_3D, SCHEMA_PHASE2, DesignResult, Kind, Status
from designer.inputs.checks import ScenarioError

#: The typed result of each kind.
TYPES = {Kind.PAIR: DesignResult, Kind.SPACE_PAIR: DesignResult, Kind.FLEET: FleetResult}


def kind_of(data, where="result"):
    """The :class:`Kind` of a result's JSON: its ``kind``, or (a file written before
    ``kind`` existed) the old rule; ScenarioError for an unknown kind."""
    if "kind" in data:
        try:
            return Kind(data["kind"])
        except ValueError:
            known = ", ".join(k.value for k in Kind)
            raise ScenarioError(f"{where}: kind: unknown kind {data['kind']!r} (one of "
                                f"{known})") from None
    if data.get("schema") == SCHEMA_3D:
        return Kind.FLEET if "conflict" not in data else Kind.SPACE_PAIR
    return Kind.PAIR


def check_result(data, where="result"):
    """The keys a result needs to be re-flown; ScenarioError naming the first one missing."""
    if not isinstance(data, dict) or not str(data.get("schema", "")).startswith("designer.design/"):
        raise ScenarioError(
            f"{where}: not a design result (schema designer.design/1, /2 or /3 expected)")
    fleet = kind_of(data, where) is Kind.FLEET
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


def result_of(data, where="result"):
    """The typed result of a result's JSON dict, by its kind (after :func:`check_result`)."""
    check_result(data, where)
    return TYPES[kind_of(data, where)].from_dict(data)


def read_json(path):
    """The JSON of a result file; ScenarioError naming the problem when it cannot be read
    or is not JSON."""
    try:
        with open(path, encoding="utf-8") as fh:
            return json.load(fh)
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read the file ({exc.strerror or exc})") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ScenarioError(f"{path}: not a result file (invalid JSON: {exc})") from None


def load_result(path):
    """Read a design result file (JSON) into a :class:`DesignResult` (a
    :class:`~designer.gains.fleet_result.FleetResult` for kind ``fleet``); ScenarioError
    naming the problem when it cannot be read or is not a result."""
    return result_of(read_json(path), str(path))


#: The committed schema file of each kind (docs/schemas/, docs/results.md).
SCHEMA_FILES = {Kind.PAIR: "design-pair.json", Kind.SPACE_PAIR: "design-space-pair.json",
                Kind.FLEET: "design-fleet.json"}


def result_schema(kind):
    """The JSON Schema of a design result of ``kind``, from its type's declaration
    (:func:`designer.gains.codec.json_schema`) narrowed to that kind."""
    kind = Kind(kind)
    ref = {"$ref": "#/$defs/Conflict3" if kind is Kind.SPACE_PAIR else "#/$defs/Conflict"}
    fix = {"kind": {"const": kind.value},
           "schema": ({"enum": [SCHEMA, SCHEMA_PHASE2]} if kind is Kind.PAIR
                      else {"const": SCHEMA_3D})}
    if kind is not Kind.FLEET:
        fix["conflict"] = {"anyOf": [ref, {"type": "null"}]}
    return codec.json_schema(TYPES[kind], schema_id=f"designer/{SCHEMA_FILES[kind]}",
                             title=f"designer design result, kind {kind.value}", fix=fix)
