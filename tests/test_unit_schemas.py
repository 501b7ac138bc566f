"""The JSON Schema files in docs/schemas/: generated from the result types' declarations, so
they cannot drift, and every example's result is valid against its kind's schema, while a
result with a key missing, a wrong type or an unknown enum value is not.

Regenerate the files after changing a declaration (docs/results.md, "Schema files"):

    python tests/test_unit_schemas.py
"""

import copy
import json
import sys
from pathlib import Path

import pytest
from example_results import DESIGN_EXAMPLES, design_json, feasibility_text

from designer.gains.loading import SCHEMA_FILES, result_schema
from designer.gains.result import Kind
from designer.sweeps.feasibility import SCHEMA_FILE, feasibility_schema

jsonschema = pytest.importorskip("jsonschema")

FOLDER = Path(__file__).resolve().parents[1] / "docs" / "schemas"


def generated():
    """{file name: schema} as the declarations give them today."""
    out = {SCHEMA_FILES[k]: result_schema(k) for k in Kind}
    out[SCHEMA_FILE] = feasibility_schema()
    return out


def text(schema):
    return json.dumps(schema, indent=2) + "\n"


def validator(schema):
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


def errors(schema, data):
    """Every error's path and message, those under an ``anyOf`` (a nullable record) too."""
    out = []

    def walk(errs):
        for e in errs:
            out.append(f"{e.json_path}: {e.message}")
            walk(e.context or ())

    walk(validator(schema).iter_errors(data))
    return out


@pytest.mark.parametrize("name", sorted(generated()))
def test_committed_schema_is_the_generated_one(name):
    path = FOLDER / name
    assert path.exists(), f"{path} missing: run python tests/test_unit_schemas.py"
    assert path.read_text() == text(generated()[name]), (
        f"{path} differs from the declarations: run python tests/test_unit_schemas.py")


def committed(name):
    return json.loads((FOLDER / name).read_text())


@pytest.mark.parametrize("name", DESIGN_EXAMPLES)
def test_every_example_result_is_valid(name):
    data = design_json(name)
    assert errors(committed(SCHEMA_FILES[Kind(data["kind"])]), data) == []


def test_the_feasibility_sweep_is_valid():
    assert errors(committed(SCHEMA_FILE), json.loads(feasibility_text())) == []


def _broken(data, path, value=KeyError):
    """A deep copy of ``data`` with the key at ``path`` deleted (``value`` KeyError) or set."""
    out = copy.deepcopy(data)
    node = out
    for k in path[:-1]:
        node = node[k]
    if value is KeyError:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return out


#: (example, path, value or KeyError to delete, a word the validator's message contains)
WRONG = [
    ("paper_table1", ("status",), KeyError, "required"),
    ("paper_table1", ("status",), "done", "is not one of"),
    ("paper_table1", ("kind",), "fleet", "was expected"),
    ("paper_table1", ("uavs", 0, "max_overload_g"), "six", "is not of type"),
    ("paper_table1", ("uavs", 0, "gains", "N"), KeyError, "required"),
    ("paper_table1", ("validation", "tangency_ok"), "yes", "is not of type"),
    ("paper_table1", ("uavs", 1, "phase2", "target_m"), KeyError, "required"),
    ("paper_table1", ("allocation", "side"), KeyError, "required"),
    ("space_climb_through", ("validation", "pairs", 0, "binding"), KeyError, "required"),
    ("space_climb_through", ("conflict", "line_of_sight"), KeyError, "required"),
    ("space_climb_through", ("schema",), "designer.design/1", "was expected"),
    ("fleet_intruder", ("validation", "passed"), KeyError, "required"),
    ("fleet_intruder", ("uavs", 0, "cooperative"), 1, "is not of type"),
    ("fleet_four_to_targets", ("mission", "uavs", 0, "arrived"), "no", "is not of type"),
]


def _where(path, value):
    """The JSON path the validator names: the key's own, or its object's for a deleted key."""
    at = path[:-1] if value is KeyError else path
    return "$" + "".join(f"[{k}]" if isinstance(k, int) else f".{k}" for k in at) + ": "


@pytest.mark.parametrize(("name", "path", "value", "word"), WRONG)
def test_a_wrong_result_fails(name, path, value, word):
    data = design_json(name)
    schema = committed(SCHEMA_FILES[Kind(data["kind"])])
    assert errors(schema, data) == []
    found = errors(schema, _broken(data, path, value))
    assert any(e.startswith(_where(path, value)) and word in e for e in found), found


@pytest.mark.parametrize(("path", "value", "word"), [
    (("status",), "maybe", "is not one of"),
    (("rows", 0, "status"), "fine", "is not one of"),
    (("shares", "count"), KeyError, "required"),
    (("ends", 0, "high"), 3, "is not of type"),
])
def test_a_wrong_sweep_fails(path, value, word):
    found = errors(committed(SCHEMA_FILE), _broken(json.loads(feasibility_text()), path, value))
    assert any(e.startswith(_where(path, value)) and word in e for e in found), found


def write():
    """Write every schema file from the declarations (the command in the module notes)."""
    FOLDER.mkdir(parents=True, exist_ok=True)
    for name, schema in generated().items():
        (FOLDER / name).write_text(text(schema))
        print(f"wrote {FOLDER / name}")


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    write()
