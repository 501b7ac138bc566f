"""Fuzzing the scenario loader (issue 4, section 1).

Random bytes, random mutations of the example files and random documents go into
``Scenario.from_toml`` / ``Scenario.from_dict``. The only outcomes allowed are a valid
:class:`Scenario` (whose numbers then satisfy CONTRACT.md section 1) or a
:class:`ScenarioError` with a one-line message; any other exception is a bug in the loader.
"""

import copy
import math
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from designer import Scenario, ScenarioError

#: The scenario examples (files with [[uav]] tables; grid files for ``designer table`` are not
#: scenarios and have their own loader).
EXAMPLES = sorted(p for p in (Path(__file__).resolve().parent.parent / "examples").glob("*.toml")
                  if "[[uav]]" in p.read_text())
EXAMPLE_LINES = [p.read_text().splitlines() for p in EXAMPLES]

FAST = settings(max_examples=200, deadline=None,
                suppress_health_check=[HealthCheck.too_slow])
SLOW = settings(max_examples=5000, deadline=None,
                suppress_health_check=[HealthCheck.too_slow])


@pytest.fixture(scope="module")
def folder():
    with tempfile.TemporaryDirectory() as d:
        yield Path(d)


def check_scenario(s):
    """What a Scenario that the loader let through must satisfy (CONTRACT.md section 1)."""
    assert isinstance(s, Scenario)
    assert len(s.uavs) >= 2 and len({u.name for u in s.uavs}) == len(s.uavs)
    for u in s.uavs:
        assert u.position_m.shape == (s.dimension,) and all(math.isfinite(x) for x in u.position_m)
        assert math.isfinite(u.heading_rad)
        for x in (u.speed_mps, u.radius_m, u.max_overload_g, u.importance):
            assert math.isfinite(x) and x > 0
        if u.target_m is not None:
            assert u.target_m.shape == (s.dimension,) and all(math.isfinite(x) for x in u.target_m)
    assert 0.0 <= s.allocation.share <= 1.0
    assert s.allocation.side in ("auto", "left", "right")
    d = s.design
    for lo, hi in (d.N_bounds, d.b1_bounds):
        assert math.isfinite(lo) and math.isfinite(hi) and lo <= hi
    assert d.N_bounds[0] > 1.0 and d.b1_bounds[0] > 0.0
    assert d.N is None or (math.isfinite(d.N) and d.N > 1.0)
    assert d.b1 is None or (math.isfinite(d.b1) and d.b1 > 0.0)
    assert isinstance(d.refine_aim, bool)


def load_text(folder, raw: bytes):
    path = folder / "fuzz.toml"
    path.write_bytes(raw)
    return load_path(path)


def load_path(path):
    try:
        s = Scenario.from_toml(path)
    except ScenarioError as exc:
        msg = str(exc)
        assert msg and "\n" not in msg, f"message must be one non-empty line: {msg!r}"
        return None
    check_scenario(s)
    return s


def load_dict(doc):
    try:
        s = Scenario.from_dict(doc)
    except ScenarioError as exc:
        msg = str(exc)
        assert msg and "\n" not in msg, f"message must be one non-empty line: {msg!r}"
        return None
    check_scenario(s)
    return s


# ---------------------------------------------------------------- strategies
toml_scalar = st.one_of(
    st.integers(min_value=-(10**30), max_value=10**30).map(str),
    st.sampled_from(["0", "-0", "1", "-1", "0.0", "-0.0", "1e-320", "1e308", "1e400", "-1e400",
                     "nan", "inf", "-inf", "+inf", "9" * 400, "-" + "9" * 400, "0x10", "0o7",
                     "0b1", "1_000", "true", "false", '""', '"A"', '"B"', '"auto"', '"left"',
                     "'lit'", '"\\u00e9"', "1979-05-27", "07:32:00",
                     "1979-05-27T07:32:00Z", "[]", "{}", "[1.0]", "[1.0, 2.0]",
                     "[1.0, 2.0, 3.0]", '["a", "b"]', "[true, false]", "[nan, 0]",
                     "[[1, 2], [3, 4]]", "{x = 1.0, y = 2.0}", "[{a = 1}, {b = 2}]",
                     "[" * 3000 + "]" * 3000]),
    st.floats(allow_nan=True, allow_infinity=True).map(
        lambda x: "nan" if math.isnan(x) else ("inf" if x == math.inf else
                                                ("-inf" if x == -math.inf else repr(x)))),
    st.text(max_size=8).map(lambda s: '"' + s.encode("unicode_escape").decode("ascii")
                            .replace('"', '\\"') + '"'),
)
toml_value = st.recursive(
    toml_scalar,
    lambda inner: st.lists(inner, max_size=4).map(lambda xs: "[" + ", ".join(xs) + "]"),
    max_leaves=6,
)

KEYS = ["name", "position_m", "speed_mps", "heading_rad", "heading_deg", "radius_m",
        "max_overload_g", "target_m", "importance", "share", "side", "rule", "index_weights",
        "objective", "N", "b1", "N_bounds", "b1_bounds", "t_reach_max_s", "refine_aim",
        "aim_distance_m", "terminal_fraction", "raduis_m", "uav", "allocation", "design",
        "peak", "energy", "time"]


@st.composite
def mutated_example(draw):
    """An example file with a few random line edits."""
    lines = list(draw(st.sampled_from(EXAMPLE_LINES)))
    for _ in range(draw(st.integers(1, 4))):
        if not lines:
            break
        i = draw(st.integers(0, len(lines) - 1))
        op = draw(st.sampled_from(["delete", "duplicate", "value", "number", "key", "swap",
                                   "header", "truncate"]))
        line = lines[i]
        if op == "delete":
            del lines[i]
        elif op == "duplicate":
            lines.insert(i, line)
        elif op == "value" and "=" in line:
            key = line.split("=", 1)[0]
            lines[i] = f"{key}= {draw(toml_value)}"
        elif op == "number" and "=" in line:
            key, val = line.split("=", 1)
            factor = draw(st.sampled_from(["0", "-1", "1e-12", "1e12", "1e300", "-1e300",
                                           "nan", "inf", "1.0000001", "0.5", "2"]))
            lines[i] = f"{key}= {_scale(val, factor)}"
        elif op == "key" and "=" in line:
            val = line.split("=", 1)[1]
            lines[i] = f"{draw(st.sampled_from(KEYS))} ={val}"
        elif op == "swap":
            j = draw(st.integers(0, len(lines) - 1))
            lines[i], lines[j] = lines[j], lines[i]
        elif op == "header":
            lines.insert(i, draw(st.sampled_from(["[[uav]]", "[allocation]", "[design]",
                                                  "[uav]", "[design.N]", "[[design]]",
                                                  "[allocation.index_weights]", "[x]"])))
        elif op == "truncate":
            cut = draw(st.integers(0, len(line)))
            lines[i] = line[:cut]
    return "\n".join(lines) + draw(st.sampled_from(["\n", "", "\r\n"]))


def _scale(val, factor):
    """Replace every number in a TOML value text by number*factor (textually)."""
    import re

    val = val.split("#", 1)[0]

    def rep(m):
        try:
            x = float(m.group(0)) * float(factor)
        except (OverflowError, ValueError):
            return m.group(0)
        return "nan" if math.isnan(x) else ("inf" if x == math.inf else
                                            ("-inf" if x == -math.inf else repr(x)))

    return re.sub(r"-?\d+(\.\d+)?([eE][-+]?\d+)?", rep, val)


# random documents for from_dict: the base scenario with some entries replaced by random data
py_scalar = st.one_of(
    st.none(), st.booleans(), st.integers(min_value=-(10**400), max_value=10**400),
    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=6),
    st.sampled_from(["auto", "left", "right", "share", "importance", "optimal",
                     "min_time", "min_energy", "min_peak_overload"]),
)
py_value = st.recursive(
    py_scalar,
    lambda inner: st.one_of(st.lists(inner, max_size=4),
                            st.dictionaries(st.sampled_from(KEYS), inner, max_size=4)),
    max_leaves=8,
)

BASE = {
    "name": "fuzz",
    "uav": [
        {"name": "A", "position_m": [0.0, 30000.0], "speed_mps": 700.0,
         "heading_rad": -0.785, "radius_m": 1500.0, "max_overload_g": 6.0,
         "target_m": [30000.0, 0.0], "importance": 1.0},
        {"name": "B", "position_m": [30000.0, 30000.0], "speed_mps": 700.0,
         "heading_deg": 225.0, "radius_m": 1500.0, "max_overload_g": 6.0},
    ],
    "allocation": {"share": 0.5, "side": "auto", "rule": "share",
                   "index_weights": {"peak": 1.0, "energy": 0.0, "time": 0.0}},
    "design": {"objective": "min_peak_overload", "N": 4.0, "b1": 0.4, "N_bounds": [1.5, 10.0],
               "b1_bounds": [0.01, 5.0], "t_reach_max_s": 60.0, "refine_aim": True,
               "aim_distance_m": 27000.0, "terminal_fraction": 0.01},
}
PATHS = ([("name",), ("uav",), ("allocation",), ("design",)]
         + [("uav", i, k) for i in (0, 1) for k in BASE["uav"][i]]
         + [("allocation", k) for k in BASE["allocation"]]
         + [("allocation", "index_weights", k) for k in ("peak", "energy", "time")]
         + [("design", k) for k in BASE["design"]])


@st.composite
def mutated_document(draw):
    doc = copy.deepcopy(BASE)
    for _ in range(draw(st.integers(1, 3))):
        path = draw(st.sampled_from(PATHS))
        node = doc
        try:
            for k in path[:-1]:
                node = node[k]
            if draw(st.booleans()) and isinstance(node, dict):
                node.pop(path[-1], None)
            else:
                node[path[-1]] = draw(py_value)
        except (KeyError, IndexError, TypeError):
            pass  # an earlier mutation replaced the parent
    if draw(st.integers(0, 9)) == 0:
        doc[draw(st.sampled_from(KEYS))] = draw(py_value)
    return doc


# ---------------------------------------------------------------- tests
def test_examples_load():
    assert EXAMPLES, "no example files found"
    for p in EXAMPLES:
        assert load_path(p) is not None, p


def test_base_document_loads():
    assert load_dict(copy.deepcopy(BASE)) is not None


@FAST
@given(raw=st.binary(max_size=400))
def test_random_bytes(folder, raw):
    load_text(folder, raw)


@FAST
@given(text=mutated_example())
def test_mutated_examples(folder, text):
    load_text(folder, text.encode("utf-8", "surrogatepass"))


@FAST
@given(doc=mutated_document())
def test_mutated_documents(doc):
    load_dict(doc)


@FAST
@given(doc=py_value)
def test_random_documents(doc):
    load_dict(doc)


@pytest.mark.slow
class TestSlow:
    """Thousands of examples; run with ``pytest -m slow`` (skipped otherwise)."""

    @pytest.fixture(scope="class", autouse=True)
    @classmethod
    def _only_with_m_slow(cls, request):
        if "slow" not in (request.config.option.markexpr or ""):
            pytest.skip("slow: run with -m slow")

    @SLOW
    @given(raw=st.binary(max_size=2000))
    def test_random_bytes_slow(self, folder, raw):
        load_text(folder, raw)

    @SLOW
    @given(text=mutated_example())
    def test_mutated_examples_slow(self, folder, text):
        load_text(folder, text.encode("utf-8", "surrogatepass"))

    @SLOW
    @given(doc=mutated_document())
    def test_mutated_documents_slow(self, doc):
        load_dict(doc)

    @SLOW
    @given(doc=py_value)
    def test_random_documents_slow(self, doc):
        load_dict(doc)
