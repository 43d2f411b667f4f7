"""The shipped `printer` scenario: a printer's operating point, chosen by the project's contact and
ruck theory, held by creep-robust on the twin and predicted by the analytic creep plant."""

from __future__ import annotations

import math

import pytest

from tests.conftest import failed_requirements, variant
from twin.config import Scenario, load_scenario
from twin.core.contact_theory import TYPICAL_ROLLER, bending_rigidity_n_m, operating_point
from twin.engine.loop import run_analytic, run_mujoco

CREEP = {"analytic.creep": "linear", "analytic.buckle_convention": "material"}


@pytest.fixture(scope="module")
def printer() -> Scenario:
    return load_scenario("printer")


def test_the_printer_runs_at_its_operating_point(printer: Scenario) -> None:
    """Its buckle reference and initial buckle are `operating_point` of its own sheet, roller
    and nip force (rounded up to the micrometre), on the typical roller's creep."""
    sh, ct = printer.sheet, printer.contact
    point = operating_point(
        TYPICAL_ROLLER,
        bending_rigidity_n_m(sh.youngs_modulus_pa, sh.thickness_m, sh.poisson_ratio),
        sh.grammage_g_m2 * 1e-3 * 9.81,
        sh.length_m,
        ct.wheel_friction,
        ct.nip_force_n,
    )
    rounded = math.ceil(point.buckle_m * 1e6) * 1e-6
    assert printer.reference.delta_m == pytest.approx(rounded)
    assert sh.initial_buckle_m == pytest.approx(rounded)
    assert point.push_fraction <= 0.4 and point.stiffness_margin >= 2.0 - 1e-12
    assert ct.creep_coefficients_n() == TYPICAL_ROLLER.creep_coefficients_n(ct.nip_force_n)
    assert (sh.width_m, sh.length_m, sh.grammage_g_m2) == (0.210, 0.297, 80.0)  # A4 80 g/m^2


@pytest.mark.slow
def test_creep_robust_holds_the_printer_and_the_papers_law_does_not(printer: Scenario) -> None:
    """On the twin creep-robust meets all six requirements (measured: x -0.26 um, late delta
    peak to peak 0.003 um); the paper's law keeps a 36 um peak-to-peak limit cycle of the
    buckle. The analytic creep plant gives both verdicts."""
    assert failed_requirements(run_mujoco(printer)) == []
    assert failed_requirements(run_analytic(variant(printer, **CREEP))) == []
    paper_law = variant(printer, **{"controller.kind": "paper"})
    assert "the buckle has settled" in failed_requirements(run_mujoco(paper_law))
    assert "the buckle has settled" in failed_requirements(
        run_analytic(variant(paper_law, **CREEP))
    )
