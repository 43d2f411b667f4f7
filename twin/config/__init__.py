"""Scenario configuration: the declared sections (`twin.config.scenario`) and the overrides
that studies and sweeps apply to them (`twin.config.overrides`)."""

from twin.config.overrides import OverrideKey, with_overrides
from twin.config.scenario import (
    PHYSICAL_CREEP_INTEGRATORS,
    SCENARIO_PACKAGE,
    ActuationConfig,
    AnalyticSettings,
    ContactConfig,
    CreepMode,
    InitialState,
    Mechanism,
    ReferenceSection,
    Requirement,
    Scenario,
    SheetConfig,
    SheetKind,
    SimulationConfig,
    check_period,
    load_scenario,
    parse_scenario,
    scenario_with_overrides,
    shipped_scenarios,
)

__all__ = [
    "PHYSICAL_CREEP_INTEGRATORS",
    "SCENARIO_PACKAGE",
    "ActuationConfig",
    "AnalyticSettings",
    "ContactConfig",
    "CreepMode",
    "InitialState",
    "Mechanism",
    "OverrideKey",
    "ReferenceSection",
    "Requirement",
    "Scenario",
    "SheetConfig",
    "SheetKind",
    "SimulationConfig",
    "check_period",
    "load_scenario",
    "parse_scenario",
    "scenario_with_overrides",
    "shipped_scenarios",
    "with_overrides",
]
