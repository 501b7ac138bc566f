"""docs/scenario.md's "What is refused" table says what the loader says (issue 22, part 5:
two of its "refused" examples were accepted). Each example message is produced here by a
scenario built to break that one rule, and must be the doc's text exactly."""

import re
from pathlib import Path

import pytest

from designer.inputs.checks import ScenarioError
from designer.inputs.scenario import Scenario

DOC = Path(__file__).resolve().parents[1] / "docs" / "scenario.md"


def uav(**k):
    base = dict(position_m=[0.0, 30000.0], speed_mps=700.0, heading_rad=0.0, radius_m=1500.0,
                max_overload_g=6.0)
    base.update(k)
    return {key: v for key, v in base.items() if v is not None}


def two(first=None, **top):
    return {"uav": [first or uav(), uav(position_m=[30000.0, 30000.0])], **top}


#: doc row's first column -> a scenario breaking that rule alone
CASES = {
    "a key not in the tables above": two(uav(radius=1.0)),
    "a required key missing": {"uav": [uav(), uav(position_m=[1.0, 2.0], radius_m=None)]},
    "a wrong type": two(uav(speed_mps="700")),
    "a non-finite number": two(uav(speed_mps=float("nan"))),
    "a value out of range": two(allocation={"share": 1.5}),
    "a choice not in the list": two(allocation={"side": "centre"}),
    "a vector that is neither two nor three numbers": two(uav(position_m=[0.0])),
    "bounds in the wrong order": two(design={"N_bounds": [5.0, 2.0]}),
    "fewer than two `[[uav]]` tables": {"uav": [uav()]},
    "two UAVs with the same name": {"uav": [uav(name="A"), uav(name="A",
                                                               position_m=[1.0, 2.0])]},
    "an empty name": two(uav(name="")),
}


def doc_rows():
    text = DOC.read_text()
    part = text[text.index("## What is refused"):text.index("## Grid files")]
    rows = {}
    for line in part.splitlines():
        m = re.match(r"\| (.+?) \| `(.+)` \|$", line)
        if m:
            rows[m.group(1).split(" (")[0]] = m.group(2)
    return rows


@pytest.mark.parametrize("problem", sorted(CASES))
def test_each_refusal_in_the_doc_is_what_the_loader_says(problem):
    rows = doc_rows()
    assert problem in rows, f"docs/scenario.md has no row {problem!r}"
    with pytest.raises(ScenarioError) as exc:
        Scenario.from_dict(CASES[problem])
    assert str(exc.value) == rows[problem]
