"""Shared fixtures: the paper's example scenarios and their designs, each designed once.

The process-wide CasADi/IPOPT program (``GainProgram.shared()``) is built once per session;
designs of the example files are cached per (example, refine_aim), so the paper, re-flight
and invariance tests do not redo them.
"""

import copy
import sys
import tomllib
from pathlib import Path

import pytest

# contract_flight.py (the independent re-flyer) sits beside the tests; keep it importable
# whatever import mode pytest uses.
TESTS_DIR = Path(__file__).resolve().parent
if str(TESTS_DIR) not in sys.path:
    sys.path.insert(0, str(TESTS_DIR))

ROOT = TESTS_DIR.parent
EXAMPLES = ROOT / "examples"
PAPER_EXAMPLES = ("paper_table1", "paper_two_thirds", "paper_free_gains")


def example_path(name):
    """Path of ``examples/<name>.toml``."""
    return EXAMPLES / f"{name}.toml"


def load_example(name, **design_overrides):
    """The parsed TOML of an example (a fresh copy), with ``[design]`` keys overridden."""
    with open(example_path(name), "rb") as fh:
        data = tomllib.load(fh)
    data = copy.deepcopy(data)
    data.setdefault("design", {}).update(design_overrides)
    return data


def design_data(data, *, program=None):
    """Design a scenario given as a TOML dict; returns the DesignResult."""
    from designer import Scenario, design

    return design(Scenario.from_dict(data), program=program)


@pytest.fixture(scope="session")
def program():
    """The process-wide gain program, built once."""
    from designer.solver.program import GainProgram

    return GainProgram.shared()


@pytest.fixture(scope="session")
def example_design(program):
    """``example_design(name, refine_aim=None)`` -> DesignResult, cached for the session.

    ``refine_aim=None`` designs the example as it is; True/False overrides the file.
    """
    cache = {}

    def get(name, refine_aim=None):
        key = (name, refine_aim)
        if key not in cache:
            overrides = {} if refine_aim is None else {"refine_aim": refine_aim}
            cache[key] = design_data(load_example(name, **overrides), program=program)
        return cache[key]

    return get


#: The planar examples with targets whose phase 2 the speed tests check (``designed``).
PHASE2_EXAMPLES = ("paper_table1", "paper_free_gains", "crossing_unequal", "paper_two_thirds")


@pytest.fixture(scope="module", params=PHASE2_EXAMPLES)
def designed(request):
    """Each example of :data:`PHASE2_EXAMPLES` designed with its phase 2 (once a module)."""
    from designer import Scenario, design

    result = design(Scenario.from_toml(example_path(request.param)))
    assert result.success, result.message
    return result


@pytest.fixture(scope="session")
def dask_scheduler():
    """The address of a Dask ``LocalCluster`` (2 single-threaded worker processes) started
    for the tests that send tables to it; skipped when distributed is not installed.

    The designer's :func:`~designer.sweeps.tables.build.local_cluster`: no dashboard and
    every port picked free by the system, so that nothing depends on the machine's ports
    (tests/test_crosscheck_tables.py builds a table with 8787 taken)."""
    pytest.importorskip("distributed")
    from designer.sweeps.tables.build import local_cluster

    with local_cluster(2) as cluster:
        yield cluster.scheduler_address


def pytest_collection_modifyitems(config, items):
    """Tests marked ``slow`` (long campaigns) run only with ``-m slow``."""
    if "slow" in (config.option.markexpr or ""):
        return
    skip = pytest.mark.skip(reason="slow: run with -m slow")
    for item in items:
        if "slow" in item.keywords:
            item.add_marker(skip)
