"""docs/law.md section 7: the re-fly script, taken from the doc as printed, flies pairs,
fleets and 3D results (issue 22, part 5: it crashed on 3D with "operands could not be
broadcast together with shapes (3,) (2,)"), and finds what the designer's validation says.

Tolerances: pairs 1e-6 of the required separation (both are exact flights of the same law;
the doc's script samples at 10 ms, the designer locates the minimum by an event), fleets and
3D 1e-5 (the designer's fleet flight samples its tracks too); peaks 1e-3 relative.
"""

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from designer.cli import main

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def script(tmp_path_factory):
    text = (ROOT / "docs" / "law.md").read_text()
    part = text[text.index("## 7. Fly it yourself"):]
    code = re.search(r"```python\n(.*?)```", part, re.S).group(1)
    path = tmp_path_factory.mktemp("refly") / "refly.py"
    path.write_text(code)
    return path


def run(script, result_path, *flags):
    out = subprocess.run([sys.executable, str(script), str(result_path), *flags],
                         capture_output=True, text=True, timeout=300, check=True).stdout
    pairs = {}
    for line in out.splitlines():
        m = re.match(r"(\S+)-(\S+): min separation ([\d.]+) m", line)
        if m:
            pairs[m.group(1), m.group(2)] = float(m.group(3))
    peaks = [float(x) for x in re.findall(r"([\d.]+) g", out.splitlines()[-1])]
    return pairs, peaks


@pytest.mark.parametrize("example, tol, phase1", [
    ("paper_table1", 1e-6, True),
    ("space_climb_through", 1e-5, True),
    ("fleet_space_four", 1e-5, False),
    ("fleet_four_to_targets", 1e-5, False),
])
def test_the_docs_script_reflies_the_result(script, tmp_path, example, tol, phase1):
    out = tmp_path / "r.json"
    assert main(["design", str(ROOT / "examples" / f"{example}.toml"), "--out", str(out)]) == 0
    result = json.loads(out.read_text())
    pairs, peaks = run(script, out, *(["--phase1"] if phase1 else []))
    v = result["validation"]
    if "pairs" in v and v["pairs"] and v["pairs"][0].get("min_separation_m") is not None:
        expect = {tuple(p["uavs"]): (p["min_separation_m"], p["required_separation_m"])
                  for p in v["pairs"]}
    else:
        expect = {tuple(u["name"] for u in result["uavs"]):
                  (v["min_separation_m"], v["required_separation_m"])}
    assert set(pairs) == set(expect)
    for k, (s, req) in expect.items():
        # 1 mm printed: the rounding of the script's output is within the tolerance too
        assert abs(pairs[k] - s) <= tol * req + 5e-4, (k, pairs[k], s)
    if phase1:
        want = v["peak_overload_g"]
    else:  # the whole flight: phase 1's and, where flown, phase 2's peak
        want = [max(u["peak_overload_g"] or 0.0, (u.get("phase2") or {}).get(
            "peak_overload_g") or 0.0) for u in result["uavs"]]
    assert peaks == pytest.approx(want, rel=1e-3, abs=2e-3)
