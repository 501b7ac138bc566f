"""Every example's result as ``designer design EXAMPLE --json --reproducible`` writes it (and
the feasibility example's sweep), designed once per test session: what the codec and schema
tests read. Beside the tests, like contract_flight.py."""

import functools
import json
from pathlib import Path

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
#: Every design example: planar pairs (phase 2 included), 3D pairs and fleets (2D and 3D).
DESIGN_EXAMPLES = tuple(sorted(p.stem for p in EXAMPLES.glob("*.toml")
                               if not p.stem.startswith(("grid_", "feasibility_"))))
FEASIBILITY_EXAMPLE = "feasibility_paper"


@functools.cache
def design_text(name):
    """The JSON text the command line writes for ``examples/<name>.toml``."""
    from designer import Scenario
    from designer.files import dumps
    from designer.sweeps.rules import design

    result = design(Scenario.from_toml(EXAMPLES / f"{name}.toml"), exact_needs=True)
    return dumps(result.to_dict(reproducible=True))


@functools.cache
def feasibility_text():
    """The JSON text of ``designer feasibility examples/feasibility_paper.toml --out F.json``."""
    from designer import Scenario
    from designer.files import dumps
    from designer.sweeps.feasibility import feasibility

    return dumps(feasibility(Scenario.from_toml(EXAMPLES / f"{FEASIBILITY_EXAMPLE}.toml"))
                 .to_dict())


def design_json(name):
    """A fresh copy of :func:`design_text` parsed."""
    return json.loads(design_text(name))
