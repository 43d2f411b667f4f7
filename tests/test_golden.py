"""Behaviour kept across refactors: every shipped scenario's summary, on each plant it runs on,
equals the one committed in tests/golden/ (made by this file, `python -m tests.test_golden`).

Equal means: the same keys, the same booleans, strings and verdicts, and every number within
`RTOL` of the committed one (1e-9, relative, floored at `ATOL`): bit-for-bit on the machine
that wrote them, with room for another CPU's rounding of MuJoCo's and numba's sums. What a
run's speed decides (`wall_time_s`, `real_time_factor`) is left out. A change of behaviour
shows as the field that moved; one made on purpose is committed with the regenerated files."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Any

import pytest

from twin.config import shipped_scenarios
from twin.core.schema import json_text, to_builtins

GOLDEN = Path(__file__).resolve().parent / "golden"
RTOL = 1e-9
ATOL = 1e-15
#: What the machine's speed decides, not the physics.
VOLATILE = ("wall_time_s", "real_time_factor")
PLANTS = ("analytic", "mujoco")


def summary_of(name: str, plant: str) -> dict[str, Any]:
    """The shipped scenario's summary on the plant, as JSON data, less `VOLATILE`."""
    import twin

    data = to_builtins(twin.run(name, plant=plant).summary)
    for key in VOLATILE:
        data.pop(key, None)
    return json.loads(json_text(data, indent=None))


def _golden(name: str, plant: str) -> Path:
    return GOLDEN / f"{name}.{plant}.json"


def _differences(ours: Any, theirs: Any, path: str = "") -> list[str]:
    if isinstance(theirs, dict) and isinstance(ours, dict):
        out = [f"{path}.{k}: missing" for k in theirs if k not in ours]
        out += [f"{path}.{k}: not in the golden file" for k in ours if k not in theirs]
        for k in theirs.keys() & ours.keys():
            out += _differences(ours[k], theirs[k], f"{path}.{k}")
        return out
    if isinstance(theirs, list) and isinstance(ours, list) and len(ours) == len(theirs):
        return [d for i, (a, b) in enumerate(zip(ours, theirs, strict=True))
                for d in _differences(a, b, f"{path}[{i}]")]  # fmt: skip
    numbers = (int, float)
    if (isinstance(theirs, numbers) and isinstance(ours, numbers)
            and not isinstance(theirs, bool) and not isinstance(ours, bool)):  # fmt: skip
        if math.isclose(ours, theirs, rel_tol=RTOL, abs_tol=ATOL):
            return []
        return [f"{path}: {ours!r}, golden {theirs!r}"]
    return [] if ours == theirs else [f"{path}: {ours!r}, golden {theirs!r}"]


@pytest.mark.parametrize("plant", PLANTS)
@pytest.mark.parametrize("name", shipped_scenarios())
def test_the_shipped_scenarios_summaries_are_unchanged(name: str, plant: str) -> None:
    golden = json.loads(_golden(name, plant).read_text(encoding="utf-8"))
    assert _differences(summary_of(name, plant), golden) == []


def test_the_comparison_sees_a_moved_number_and_a_changed_verdict() -> None:
    golden = {"a": 1.0, "b": [True, {"c": "x"}], "d": None}
    assert _differences(json.loads(json.dumps(golden)), golden) == []
    assert _differences({**golden, "a": 1.0 + 1e-6}, golden) == [".a: 1.000001, golden 1.0"]
    assert _differences({**golden, "b": [False, {"c": "x"}]}, golden) == [
        ".b[0]: False, golden True"
    ]
    assert _differences({"a": 1.0, "b": golden["b"]}, golden) == [".d: missing"]


def test_every_shipped_scenario_has_its_golden_files() -> None:
    assert {p.name for p in GOLDEN.glob("*.json")} == {
        _golden(n, p).name for n in shipped_scenarios() for p in PLANTS
    }


def _write() -> None:
    GOLDEN.mkdir(exist_ok=True)
    for name in shipped_scenarios():
        for plant in PLANTS:
            text = json_text(summary_of(name, plant)) + "\n"
            _golden(name, plant).write_text(text, encoding="utf-8")
            print(_golden(name, plant).relative_to(GOLDEN.parent.parent), file=sys.stderr)


if __name__ == "__main__":
    _write()
