"""Bad scenario files through the command line (issue 4, section 1; CONTRACT.md sections 1, 5).

Every row is one way a scenario can be wrong. Each must give exit code 2, exactly one line on
stderr that names the key (or the file) and what was expected, no traceback and no output file.
"""

import copy
import math
import os
from pathlib import Path

import pytest

from designer.cli import main

#: A valid pair scenario (the paper's Table 1 encounter) as a TOML document.
BASE = {
    "name": "table-base",
    "uav": [
        {"name": "A", "position_m": [0.0, 30000.0], "speed_mps": 700.0,
         "heading_rad": -0.7853981633974483, "radius_m": 1500.0, "max_overload_g": 6.0},
        {"name": "B", "position_m": [30000.0, 30000.0], "speed_mps": 700.0,
         "heading_rad": 3.9269908169872414, "radius_m": 1500.0, "max_overload_g": 6.0},
    ],
    "allocation": {"share": 0.5, "side": "auto"},
    "design": {"objective": "min_peak_overload", "N": 4.0, "b1": 0.4,
               "N_bounds": [1.5, 10.0], "b1_bounds": [0.01, 5.0], "refine_aim": True},
}


# ---------------------------------------------------------------- a tiny TOML writer
def _value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(v)


def to_toml(doc):
    """TOML text of ``doc``: scalars first, then [tables] and [[arrays of tables]]."""
    lines, tables = [], []
    for k, v in doc.items():
        if isinstance(v, dict):
            tables.append((f"[{k}]", v))
        elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            tables.extend((f"[[{k}]]", x) for x in v)
        else:
            lines.append(f"{k} = {_value(v)}")
    for head, body in tables:
        lines += ["", head] + [f"{k} = {_value(x)}" for k, x in body.items()]
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------- mutations
def _set(path, value):
    def f(doc):
        *head, last = path
        node = doc
        for k in head:
            node = node[k]
        node[last] = value
    return f


def _del(path):
    def f(doc):
        *head, last = path
        node = doc
        for k in head:
            node = node[k]
        del node[last]
    return f


def _both(*fs):
    def f(doc):
        for g in fs:
            g(doc)
    return f


U1 = ("uav", 0)
U2 = ("uav", 1)

#: (id, mutation of BASE, substrings that stderr must hold)
DOC_CASES = [
    # missing required keys, each of them
    *[(f"missing-{k}", _del((*U1, k)), [f"uav[1].{k}", "required"])
      for k in ("position_m", "speed_mps", "radius_m", "max_overload_g")],
    ("missing-heading", _del((*U2, "heading_rad")), ["uav[2].heading_rad", "required"]),
    ("missing-uav", _del(("uav",)), ["uav", "two or more [[uav]]"]),
    # unknown keys (typos)
    ("typo-raduis_m", _both(_del((*U1, "radius_m")), _set((*U1, "raduis_m"), 1500.0)),
     ["uav[1].raduis_m", "unknown key", "radius_m"]),
    ("typo-extra-uav-key", _set((*U2, "radius_m_"), 1.0), ["uav[2].radius_m_", "unknown key"]),
    ("typo-top-level", _set(("nmae",), "x"), ["nmae", "unknown key"]),
    ("typo-top-table", _set(("alocation",), {"share": 0.5}), ["alocation", "unknown key"]),
    ("typo-allocation", _set(("allocation", "shar"), 0.5), ["allocation.shar", "unknown key"]),
    ("typo-design", _set(("design", "objectve"), "min_time"), ["design.objectve", "unknown key"]),
    ("typo-design-bounds", _set(("design", "N_bound"), [1.5, 3.0]),
     ["design.N_bound", "unknown key"]),
    # wrong types
    ("string-for-number", _set((*U1, "speed_mps"), "700"), ["uav[1].speed_mps", "number"]),
    ("bool-for-number", _set((*U2, "radius_m"), True), ["uav[2].radius_m", "number"]),
    ("bool-for-share", _set(("allocation", "share"), False), ["allocation.share", "number"]),
    ("string-for-N", _set(("design", "N"), "4"), ["design.N", "number"]),
    ("number-for-name", _set((*U1, "name"), 3), ["uav[1].name", "string"]),
    ("number-for-side", _set(("allocation", "side"), 1), ["allocation.side", "string"]),
    ("number-for-objective", _set(("design", "objective"), 2.0), ["design.objective", "string"]),
    ("number-for-scenario-name", _set(("name",), 7), ["name", "string"]),
    ("bad-side", _set(("allocation", "side"), "sideways"), ["allocation.side", "one of"]),
    ("vertical-side-in-2d", _set(("allocation", "side"), "up"), ["allocation.side", "3D"]),
    ("bad-objective", _set(("design", "objective"), "fastest"), ["design.objective", "one of"]),
    ("number-for-bool", _set(("design", "refine_aim"), 1), ["design.refine_aim", "true or false"]),
    ("table-for-list", _set((*U1, "position_m"), {"x": 0.0, "y": 1.0}),
     ["uav[1].position_m", "list of two numbers"]),
    ("number-for-list", _set((*U2, "position_m"), 3.0), ["uav[2].position_m", "list of two"]),
    ("strings-in-list", _set((*U2, "position_m"), ["0", "1"]),
     ["uav[2].position_m", "finite numbers"]),
    ("table-for-bounds", _set(("design", "N_bounds"), {"low": 1.5, "high": 3.0}),
     ["design.N_bounds", "list [low, high]"]),
    ("uav-not-array", _set(("uav",), 3), ["uav", "array of tables"]),
    ("uav-entry-not-table", _set(("uav",), [1, 2]), ["uav[1]", "must be a table"]),
    ("allocation-not-table", _set(("allocation",), 0.5), ["allocation", "must be a table"]),
    ("design-not-table", _set(("design",), "fast"), ["design", "must be a table"]),
    # non-finite numbers
    ("nan-speed", _set((*U1, "speed_mps"), math.nan), ["uav[1].speed_mps", "finite"]),
    ("inf-radius", _set((*U2, "radius_m"), math.inf), ["uav[2].radius_m", "finite"]),
    ("-inf-heading", _set((*U1, "heading_rad"), -math.inf), ["uav[1].heading_rad", "finite"]),
    ("nan-position", _set((*U1, "position_m"), [math.nan, 0.0]),
     ["uav[1].position_m", "finite"]),
    ("inf-share", _set(("allocation", "share"), math.inf), ["allocation.share", "finite"]),
    ("nan-bounds", _set(("design", "b1_bounds"), [0.1, math.nan]),
     ["design.b1_bounds", "finite"]),
    ("huge-integer", _set((*U1, "speed_mps"), 10**400), ["uav[1].speed_mps", "finite"]),
    ("huge-integer-in-list", _set((*U1, "position_m"), [10**400, 0]),
     ["uav[1].position_m", "finite"]),
    # out of range
    ("speed-zero", _set((*U1, "speed_mps"), 0.0), ["uav[1].speed_mps", "in (0, "]),
    ("speed-negative", _set((*U2, "speed_mps"), -700.0), ["uav[2].speed_mps", "in (0, "]),
    ("radius-zero", _set((*U1, "radius_m"), 0), ["uav[1].radius_m", "in (0, "]),
    ("radius-negative", _set((*U2, "radius_m"), -3.0), ["uav[2].radius_m", "in (0, ", "-3.0"]),
    ("overload-zero", _set((*U1, "max_overload_g"), 0.0), ["uav[1].max_overload_g", "> 0"]),
    ("overload-negative", _set((*U2, "max_overload_g"), -6.0), ["uav[2].max_overload_g", "> 0"]),
    ("importance-zero", _set((*U1, "importance"), 0.0), ["uav[1].importance", "> 0"]),
    ("share-negative", _set(("allocation", "share"), -0.01), ["allocation.share", "[0, 1]"]),
    ("share-above-one", _set(("allocation", "share"), 1.5), ["allocation.share", "[0, 1]"]),
    ("N-not-above-one", _set(("design", "N"), 1.0), ["design.N", "> 1"]),
    ("b1-zero", _set(("design", "b1"), 0.0), ["design.b1", "> 0"]),
    ("t_reach_max-negative", _set(("design", "t_reach_max_s"), -1.0),
     ["design.t_reach_max_s", "> 0"]),
    ("speed-absurd", _set((*U1, "speed_mps"), 1e7), ["uav[1].speed_mps", "100000]"]),
    ("radius-absurd", _set((*U1, "radius_m"), 1e200), ["uav[1].radius_m", "1e+08]"]),
    ("position-absurd", _set((*U2, "position_m"), [1e201, 0.0]),
     ["uav[2].position_m", "coordinates must be in"]),
    # headings
    ("both-headings", _set((*U1, "heading_deg"), -45.0), ["uav[1].heading_deg", "not both"]),
    # the number of UAVs
    ("one-uav", lambda d: d["uav"].pop(), ["uav", "two or more", "got 1"]),
    # a fleet (three UAVs) is designed, without a share, and phase 2 only for pairs
    ("three-uavs-with-share", lambda d: d["uav"].append(dict(d["uav"][1], name="C")),
     ["allocation.share", "belongs to pair designs"]),
    ("fleet-target-dimension", lambda d: (d["uav"].append(dict(d["uav"][1], name="C")),
                                          d.pop("allocation"),
                                          d["uav"][0].update(target_m=[1.0, 2.0, 3.0])),
     ["uav[1].target_m", "dimension of position_m"]),
    ("same-names", _set((*U2, "name"), "A"), ["uav[2].name", "names must differ", "uav[1]"]),
    # bounds
    ("N-bounds-reversed", _set(("design", "N_bounds"), [5.0, 2.0]),
     ["design.N_bounds", "low must be <= high"]),
    ("b1-bounds-reversed", _set(("design", "b1_bounds"), [1.0, 0.1]),
     ["design.b1_bounds", "low must be <= high"]),
    ("N-bounds-short", _set(("design", "N_bounds"), [2.0]), ["design.N_bounds", "[low, high]"]),
    ("b1-bounds-long", _set(("design", "b1_bounds"), [0.1, 0.2, 0.3]),
     ["design.b1_bounds", "[low, high]"]),
    ("N-bounds-below-one", _set(("design", "N_bounds"), [0.5, 3.0]),
     ["design.N_bounds.low", "> 1"]),
    ("position-short", _set((*U1, "position_m"), [0.0]), ["uav[1].position_m", "two numbers"]),
    ("target-long", _set((*U1, "target_m"), [0.0, 1.0, 2.0]),
     ["uav[1].target_m", "dimension of position_m (2)"]),
    ("target-longer", _set((*U1, "target_m"), [0.0, 1.0, 2.0, 3.0]),
     ["uav[1].target_m", "two numbers [x, y] or three"]),
    ("mixed-dimensions", _set((*U2, "position_m"), [30000.0, 30000.0, 0.0]),
     ["uav[2].position_m", "one dimension per scenario"]),
    ("climb-in-2d", _set((*U1, "flight_path_deg"), 5.0), ["uav[1].flight_path_deg", "3D"]),
    ("resolution-in-2d", _set(("design", "resolution"), "vertical"),
     ["design.resolution", "only for 3D"]),
]

#: (id, raw bytes of the file, substrings of stderr)
RAW_CASES = [
    ("not-toml", b"this is = = not toml\n[[", ["not valid TOML"]),
    ("not-toml-json", b'{"uav": []}', ["not valid TOML"]),
    ("not-utf8", b"name = \"\xff\xfe\xfa\"\n", ["not UTF-8"]),
    ("binary", bytes(range(256)), ["not"]),
    ("empty", b"", ["uav", "required"]),
    ("only-comment", b"# nothing here\n", ["uav", "required"]),
    ("nested-too-deep", b"name = " + b"[" * 20000, ["nested too deeply"]),
    ("duplicate-key", b"name = \"again\"\n" + to_toml(BASE).encode(), ["not valid TOML"]),
]


def _run(capsys, path, out):
    code = main(["design", str(path), "--out", str(out)])
    captured = capsys.readouterr()
    return code, captured.err


def _check(code, err, out, expected):
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, f"expected one stderr line, got {err!r}"
    assert "Traceback" not in err
    for s in expected:
        assert s in lines[0], f"{s!r} not in {lines[0]!r}"
    assert not Path(out).exists(), "an output file was written for bad input"
    # no temporary file left behind either
    parent = Path(out).parent
    assert not parent.exists() or not [p for p in parent.iterdir() if p.name.startswith(".tmp-")]


def test_base_is_valid(tmp_path):
    """The table's starting point is itself a valid scenario (otherwise the rows prove nothing)."""
    from designer import Scenario

    p = tmp_path / "base.toml"
    p.write_text(to_toml(BASE))
    s = Scenario.from_toml(p)
    assert s.name == "table-base" and len(s.uavs) == 2


@pytest.mark.parametrize(("mutate", "expected"), [c[1:] for c in DOC_CASES],
                         ids=[c[0] for c in DOC_CASES])
def test_bad_scenario_document(tmp_path, capsys, mutate, expected):
    doc = copy.deepcopy(BASE)
    mutate(doc)
    path = tmp_path / "bad.toml"
    path.write_text(to_toml(doc))
    out = tmp_path / "out" / "result.json"
    code, err = _run(capsys, path, out)
    _check(code, err, out, expected)


@pytest.mark.parametrize(("raw", "expected"), [c[1:] for c in RAW_CASES],
                         ids=[c[0] for c in RAW_CASES])
def test_bad_scenario_file(tmp_path, capsys, raw, expected):
    path = tmp_path / "bad.toml"
    path.write_bytes(raw)
    out = tmp_path / "result.json"
    code, err = _run(capsys, path, out)
    _check(code, err, out, expected)


def test_missing_file(tmp_path, capsys):
    out = tmp_path / "result.json"
    code, err = _run(capsys, tmp_path / "nope.toml", out)
    _check(code, err, out, ["nope.toml", "cannot read"])


def test_directory_instead_of_file(tmp_path, capsys):
    d = tmp_path / "adir.toml"
    d.mkdir()
    out = tmp_path / "result.json"
    code, err = _run(capsys, d, out)
    _check(code, err, out, ["adir.toml", "cannot read"])


@pytest.mark.skipif(hasattr(os, "geteuid") and os.geteuid() == 0,
                    reason="root reads files whatever their mode")
def test_unreadable_file(tmp_path, capsys):
    p = tmp_path / "secret.toml"
    p.write_text(to_toml(BASE))
    p.chmod(0)
    out = tmp_path / "result.json"
    try:
        code, err = _run(capsys, p, out)
    finally:
        p.chmod(0o600)
    _check(code, err, out, ["secret.toml", "cannot read"])


def test_bad_input_keeps_an_existing_output(tmp_path, capsys):
    """Bad input must not touch a result file already there."""
    path = tmp_path / "bad.toml"
    path.write_text("nonsense = [")
    out = tmp_path / "result.json"
    out.write_text('{"old": true}\n')
    code, err = _run(capsys, path, out)
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert out.read_text() == '{"old": true}\n'


@pytest.mark.parametrize("argv", [[], ["design"], ["frobnicate", "x.toml"],
                                  ["design", "a.toml", "--bogus"]],
                         ids=["nothing", "no-scenario", "unknown-command", "unknown-option"])
def test_bad_usage(capsys, argv):
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
