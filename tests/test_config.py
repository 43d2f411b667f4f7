"""Scenario loading and validation: every bad input names its key and value."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import pytest

from tests.conftest import with_changes
from twin.config import load_scenario, parse_scenario, shipped_scenarios, with_overrides
from twin.core.errors import ConfigError
from twin.engine.guard import build_controller


def test_shipped_scenarios() -> None:
    assert {"paper", "paper-x10"} <= set(shipped_scenarios())
    paper, x10 = load_scenario("paper"), load_scenario("paper-x10")
    assert paper.initial.x_m == -0.012 and x10.initial.x_m == -0.010
    assert paper.controller_kind == "paper"
    assert paper.controller_params["k"] == [60.0, 60.0, 60.0, 600.0]
    assert paper.controller_params["q"] == [900.0, 900.0, 900.0, 90000.0]
    assert paper.reference.delta_m == 5e-6
    assert paper.initial.phi_rad == pytest.approx(0.17453292519943295)


def test_load_by_path(tmp_path: Path, paper_text: str) -> None:
    path = tmp_path / "mine.toml"
    path.write_text(with_overrides(paper_text, {"name": "mine"}))
    assert load_scenario(path).name == "mine"
    assert load_scenario(str(path)).name == "mine"


@pytest.mark.parametrize(
    ("old_new", "match"),
    [
        (
            "wheel_radius_m = 0.020 => wheel_radius_m = 0.0",
            r"mechanism\.wheel_radius_m must be a number > 0\.0, got 0\.0",
        ),
        ("wheel_radius_m = 0.020 => wheel_radius_m = -0.02", r"mechanism\.wheel_radius_m.*-0\.02"),
        (
            'nip_half_span_m = 0.100 => nip_half_span_m = "wide"',
            r"mechanism\.nip_half_span_m must be a number, got 'wide'",
        ),
        (
            "speed_m_s = 0.5             # wheels => speed_m_s = 0.0 #",
            r"initial\.speed_m_s must be a number > 0\.0, got 0\.0",
        ),
        (
            "y0_m = 0.0\nspeed_m_s = 0.5 => y0_m = 0.0\nspeed_m_s = -0.5",
            r"reference\.speed_m_s must be a number > 0\.0, got -0\.5",
        ),
        (
            "phi_deg = 10.0 => phi_deg = 95.0",
            r"initial\.phi_deg must be a number < 90\.0, got 95\.0",
        ),
        ("delta_m = 0.0 => delta_m = -0.3", r"initial\.delta_m must be > -2"),
        ("duration_s = 0.4 => duration_s = -1", r"duration_s must be a number > 0\.0, got -1"),
        (
            'duration_s = 0.4 => duration_s = 0.4\ncolour = "red"',
            r"unknown key colour; allowed: \['actuation', 'analytic'",
        ),
        (
            "x_m = -0.012 => x_m = -0.012\nz_m = 0.0",
            r"unknown key initial\.z_m; allowed: \['delta_m', 'phi_deg'",
        ),
        ("x_m = -0.012 => xx_m = -0.012", r"unknown key initial\.xx_m"),
        ("y_m = 0.010\n => \n", r"missing key initial\.y_m"),
        (
            "[controller] => [analytic]\nstep_s = 0.0\n[controller]",
            r"analytic\.step_s must be a number > 0\.0, got 0\.0",
        ),
        (
            '[controller] => [analytic]\nbuckle_convention = "up"\n[controller]',
            r"analytic\.buckle_convention must be one of \['paper', 'material'\], got 'up'",
        ),
    ],
)
def test_bad_values_are_named(paper_text: str, old_new: str, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        with_changes(paper_text, change=old_new)


@pytest.mark.parametrize(
    ("old_new", "match"),
    [
        (
            "k = [60.0, 60.0, 60.0, 600.0] => k = [60.0, 60.0, 0.0, 600.0]",
            r"controller 'paper': controller\.k\[2\] must be a number > 0\.0, got 0\.0",
        ),
        (
            "q = [900.0, 900.0, 900.0, 90000.0] => q = [900.0]",
            r"controller\.q must be a list of 4 entries, got \[900\.0\]",
        ),
        ("tau_s = [1e-4, 1e-4] => tau_s = 1e-4", r"controller\.tau_s must be a list, got 0\.0001"),
        (
            "c = [1000.0, 1000.0] => c = [1000.0, true]",
            r"controller\.c\[1\] must be a number, got True",
        ),
        (
            "c = [1000.0, 1000.0] => cc = [1000.0, 1000.0]",
            r"unknown key controller\.cc; allowed: \['c', 'k', 'q', 'tau_s'\]",
        ),
        (
            'kind = "paper" => kind = "pid"',
            r"neither a built-in controller \['creep-robust', 'manoeuvre', 'paper'\]",
        ),
        ('kind = "paper" => kind = "no_such_module:Pid"', r"module 'no_such_module' cannot be"),
        ('kind = "paper" => kind = "math:Pid"', r"module 'math' has no class 'Pid'"),
        ('kind = "paper" => kind = "fractions:Fraction"', r"Fraction lacks reset\(\) and step\(\)"),
        ('kind = "paper" => kind = 3', r"controller\.kind must be a non-empty string"),
        ('kind = "paper"\n => \n', r"missing key controller\.kind"),
    ],
)
def test_controller_parameters_are_named_when_built(paper_text: str, old_new: str,
                                                     match: str) -> None:  # fmt: skip
    """`twin.config` keeps the [controller] table as written; the controller checks it."""
    with pytest.raises(ConfigError, match=match):
        build_controller(with_changes(paper_text, change=old_new))


def test_missing_section_and_bad_toml(paper_text: str) -> None:
    start = paper_text.index("[reference]")
    end = paper_text.index("[controller]")
    with pytest.raises(ConfigError, match="missing key reference"):
        parse_scenario(paper_text[:start] + paper_text[end:])
    with pytest.raises(ConfigError, match="not valid TOML"):
        parse_scenario("name = ")


def test_unknown_scenario_and_missing_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"unknown scenario 'papr'.*'paper'"):
        load_scenario("papr")
    with pytest.raises(ConfigError, match="does not exist"):
        load_scenario(tmp_path / "nope.toml")


def test_error_names_the_source_file(tmp_path: Path, paper_text: str) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(with_overrides(paper_text, {"mechanism.wheel_radius_m": 0}))
    with pytest.raises(ConfigError, match=r"bad\.toml: mechanism\.wheel_radius_m"):
        load_scenario(path)


def test_one_override_parser_for_studies_and_sweeps(paper_text: str) -> None:
    """ "name", "section.name", "section.name[i]" and deeper paths; anything else is named.
    Values keep their TOML types through the writer (an integer, inf), and a list entry must
    exist."""
    from twin.config import OverrideKey, with_overrides

    assert OverrideKey.parse("duration_s") == OverrideKey(("duration_s",))
    assert OverrideKey.parse("controller.k[3]") == OverrideKey(("controller", "k", 3))
    deep = OverrideKey.parse("sensing.sensors[1].delay_s")
    assert deep.path == ("sensing", "sensors", 1, "delay_s")
    assert str(deep) == "sensing.sensors[1].delay_s" and deep.section == "sensing"
    for bad in ("controller.k[x]", ".name", "sheet.", "k[1]x", "a..b", "[1]"):
        with pytest.raises(ConfigError, match=r"is not 'name', 'section\.name'"):
            OverrideKey.parse(bad)
    text = with_overrides(paper_text, {"sheet.n_strips": 12, "controller.k[3]": 700.0,
                                       "contact.creep_coefficient_along_n": math.inf})  # fmt: skip
    data = tomllib.loads(text)
    assert data["sheet"]["n_strips"] == 12 and isinstance(data["sheet"]["n_strips"], int)
    assert data["controller"]["k"] == [60.0, 60.0, 60.0, 700.0]
    assert data["contact"]["creep_coefficient_along_n"] == math.inf
    with pytest.raises(ConfigError, match=r"'controller.k' has no entry \[4\]"):
        with_overrides(paper_text, {"controller.k[4]": 1.0})
    with pytest.raises(ConfigError, match="'name' is not a table"):
        with_overrides(paper_text, {"name.x": 1.0})


def test_overrides_on_the_parsed_base_equal_the_toml_round_trip(paper_text: str) -> None:
    """The sweep's fast path (no TOML read per run) gives the very scenario, source text
    included, that writing and reading the TOML gives (a sweep's run, `with_text=False`, the
    same but for the text, which it does not write); the cached base is not changed."""
    from msgspec.structs import replace

    from twin.config import parse_scenario, scenario_with_overrides, with_overrides

    cases = [
        {"initial.x_m": 0.003, "sheet.n_strips": 15},
        {"controller.k[3]": 300.0, "contact.creep_coefficient_along_n": 80.0},
        {"duration_s": 0.1, "name": "other"},
    ]
    for overrides in cases:
        slow = parse_scenario(with_overrides(paper_text, overrides))
        fast = scenario_with_overrides(paper_text, overrides, origin="test")
        assert fast == slow and fast.source_text == slow.source_text
        bare = scenario_with_overrides(paper_text, overrides, origin="test", with_text=False)
        assert bare.source_text == "" and replace(bare, source_text=slow.source_text) == slow
    again = scenario_with_overrides(paper_text, {}, origin="test")
    assert again.controller["k"][3] == 600.0 and again.sheet.n_strips == 40


def test_an_override_can_add_a_section(paper_text: str) -> None:
    from twin.config import parse_scenario, scenario_with_overrides, with_overrides

    assert "[analytic]" not in paper_text
    overrides = {"analytic.loop": "continuous"}
    fast = scenario_with_overrides(paper_text, overrides, origin="test")
    assert fast == parse_scenario(with_overrides(paper_text, overrides))
    assert fast.analytic.loop == "continuous"
