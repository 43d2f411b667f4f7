"""The typed tables (`twin.core.schema`): one declaration checks every table, errors name the key
and the value, types are kept, and the summary survives JSON (NaN as null) both ways."""

from __future__ import annotations

import json
import math
from typing import Annotated, Literal

import msgspec
import pytest
from msgspec import Meta

from twin.config import Scenario
from twin.core.errors import ConfigError
from twin.core.schema import Finite, Positive, Table, convert, json_text, nulls_as_nan
from twin.engine.loop import run_analytic
from twin.outputs.report import run_summary
from twin.records.summary import Summary


class Inner(Table, frozen=True):
    gain: Positive = 1.0
    mode: Literal["fast", "slow"] = "fast"


class Outer(Table, frozen=True):
    count: Annotated[int, Meta(ge=1)] = 3
    pair: Annotated[tuple[Finite, ...], Meta(min_length=2, max_length=2)] = (0.0, 0.0)
    inner: Inner = msgspec.field(default_factory=Inner)
    items: tuple[Inner, ...] = ()


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"count": 2.0}, "outer.count must be an integer, got 2.0"),
        ({"count": True}, "outer.count must be an integer, got True"),
        ({"count": 0}, "outer.count must be an integer >= 1, got 0"),
        ({"pair": [1.0]}, r"outer.pair must be a list of 2 entries, got [1.0]"),
        ({"pair": [1.0, math.nan]}, "outer.pair[1] must be finite, got nan"),
        ({"pair": [1.0, math.inf]}, "outer.pair[1] must be finite, got inf"),
        ({"inner": {"gain": -1}}, "outer.inner.gain must be a number > 0.0, got -1"),
        ({"inner": {"mode": "x"}}, "outer.inner.mode must be one of ['fast', 'slow'], got 'x'"),
        ({"inner": {"gian": 1}}, "unknown key outer.inner.gian; allowed: ['gain', 'mode']"),
        ({"items": [{}, {"gain": "a"}]}, "outer.items[1].gain must be a number, got 'a'"),
        ({"inner": 3}, "outer.inner must be a table, got 3"),
    ],
)
def test_errors_name_the_key_the_rule_and_the_value(data: dict, message: str) -> None:
    with pytest.raises(ConfigError) as info:
        convert(data, Outer, "outer")
    assert str(info.value) == message


def test_types_are_kept() -> None:
    """An integer stays an integer where one is declared, a float field takes an integer."""
    out = convert({"count": 7, "inner": {"gain": 2}}, Outer)
    assert out.count == 7 and type(out.count) is int
    assert out.inner.gain == 2.0 and out.inner.mode == "fast"


def test_missing_key_is_named() -> None:
    class Needs(Table, frozen=True):
        rate: float

    with pytest.raises(ConfigError, match=r"^missing key table\.rate$"):
        convert({}, Needs, "table")


def test_json_has_no_nan_and_reads_it_back() -> None:
    text = json_text({"a": math.nan, "b": [1.0, math.inf]}, indent=None)
    assert json.loads(text, parse_constant=lambda c: pytest.fail(c)) == {
        "a": None,
        "b": [1.0, None],
    }
    assert math.isnan(nulls_as_nan({"gain": None}, Inner)["gain"])


def test_summary_round_trips_through_its_json(paper: Scenario) -> None:
    """summary.json decodes back into the same `Summary`; a figure that is undefined (a
    settling time never reached) is null in the file and None in the object."""
    import dataclasses

    result = run_analytic(
        msgspec.structs.replace(paper, duration_s=0.05, source_text=paper.source_text)
    )
    summary = run_summary(dataclasses.replace(result, wall_time_s=1.5))
    data = json.loads(summary.encode())
    assert data["settling_time_s"]["x"] is None and summary.settling_time_s.x is None
    assert "slip" not in data  # the twin's own figures are absent on the analytic plant
    assert Summary.decode(summary.encode()) == summary
    with pytest.raises(ConfigError, match=r"summary\.buckle\.peak_m must be a number"):
        Summary.decode({**data, "buckle": {**data["buckle"], "peak_m": "high"}})
