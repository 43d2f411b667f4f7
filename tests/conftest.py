"""Shared fixtures: the shipped scenarios and random states on the constraint manifold."""

from __future__ import annotations

import numpy as np
import pytest

from controllers.paper import PaperController
from twin.config import Scenario, load_scenario, parse_scenario, with_overrides
from twin.core.model import BuckleConvention, NipModel
from twin.engine.guard import build_controller
from twin.records.trajectory import RunResult


@pytest.fixture(scope="session")
def paper() -> Scenario:
    return load_scenario("paper")


@pytest.fixture(scope="session")
def paper_text(paper: Scenario) -> str:
    return paper.source_text


@pytest.fixture(scope="session")
def paper_text_free(paper_text: str) -> str:
    """The paper scenario without its requirements: shortened or changed variants miss the
    paper's targets (exit 3), which is not what their tests are about."""
    return with_overrides(paper_text, {"requirements": []})


@pytest.fixture(params=list(BuckleConvention), ids=lambda c: c.value)
def model(request: pytest.FixtureRequest) -> NipModel:
    return NipModel(0.100, 0.020, request.param)


def random_states(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """(p, eta) of shape (n, 8), (n, 4): generic states (steer within +-60 deg, both wheels
    rolling forwards or backwards but never near zero)."""
    rng = np.random.default_rng(seed)
    p = np.empty((n, 8))
    p[:, 0] = rng.uniform(-0.05, 0.05, n)
    p[:, 1] = rng.uniform(-0.05, 0.3, n)
    p[:, 2] = rng.uniform(-0.5, 0.5, n)
    p[:, 3] = rng.uniform(-1e-3, 1e-3, n)
    p[:, 4:6] = rng.uniform(-10, 10, (n, 2))
    p[:, 6:8] = rng.uniform(-1.0, 1.0, (n, 2))
    eta = np.empty((n, 4))
    eta[:, :2] = rng.choice([-1.0, 1.0], (n, 2)) * rng.uniform(5.0, 40.0, (n, 2))
    eta[:, 2:] = rng.uniform(-5.0, 5.0, (n, 2))
    return p, eta


def with_changes(text: str, **replacements: str) -> Scenario:
    """The scenario text with 'old line' -> 'new line' replacements (keys are just labels)."""
    for old_new in replacements.values():
        old, new = old_new.split(" => ")
        assert old in text, old
        text = text.replace(old, new)
    return parse_scenario(text)


def controller_for(scenario: Scenario) -> PaperController:
    return build_controller(scenario)


def variant(scenario: Scenario, **overrides: object) -> Scenario:
    """The scenario with {"section.key": value} overrides, validated."""
    from twin.config import with_overrides

    return parse_scenario(with_overrides(scenario.source_text, overrides))


def solver_creep(scenario: Scenario, **overrides: object) -> Scenario:
    """The scenario on MuJoCo's own soft friction (the pre-creep-law contact: stiff, creep
    ~1e-5 of the speed) with the discrete integrator, for the no-slip kinematic cases."""
    from twin.config import with_overrides

    text = with_overrides(
        scenario.source_text,
        {"contact.creep": "solver", "simulation.integrator": "discrete", **overrides},
    )
    return parse_scenario(text)


def failed_requirements(result: RunResult) -> list[str]:
    """The names of the scenario's `[[requirements]]` a run fails, as `twin run` judges them."""
    from twin.outputs.report import run_summary
    from twin.records.requirements import judge

    verdicts = judge(result.scenario.requirements, run_summary(result))
    return [v.name for v in verdicts if not v.passed]


class Blocks(list):  # type: ignore[type-arg]
    """A sink that keeps the blocks a run hands it (`twin.engine.loop.BlockSink`)."""

    def write_block(self, block: dict) -> None:  # type: ignore[type-arg]
        self.append(block)


def analytic_blocks(scenario: Scenario) -> list[dict]:  # type: ignore[type-arg]
    """The blocks an analytic run of the scenario hands its sinks."""
    from twin.engine.loop import run_analytic

    blocks = Blocks()
    run_analytic(scenario, sinks=[blocks])
    return blocks
