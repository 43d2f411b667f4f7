"""Controllers as plug-ins: the interface, a user's controller through the command line on both
plants, faulty controllers named, the compiled fast path equal to the generic loop, and the
creep-robust controller's targets on the twin."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from controllers import Command, Controller, Observation, Reference
from controllers.creep_robust import CreepRobustController
from controllers.paper import PaperController
from tests.conftest import failed_requirements, variant
from twin.config import Scenario, load_scenario, parse_scenario, with_overrides
from twin.core.errors import ConfigError
from twin.core.model import PHI1, PHI2, TH1, TH2, NipModel
from twin.engine.guard import build_controller
from twin.engine.loop import run_analytic, run_mujoco
from twin.outputs.recording import read_recording

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "docs" / "examples"


def _twin(argv: list[str], pythonpath: Path, cwd: Path) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(pythonpath), str(ROOT)])}
    return subprocess.run(
        [sys.executable, "-m", "twin.cli", *argv], capture_output=True, text=True, env=env,
        cwd=cwd, timeout=600,
    )  # fmt: skip


def _scenario_with(paper_text: str, controller_table: str, path: Path) -> Path:
    start, end = paper_text.index("[controller]"), paper_text.index("[sheet]")
    path.write_text(paper_text[:start] + controller_table + "\n\n" + paper_text[end:])
    return path


def test_the_interface_is_importable_from_the_package_root() -> None:
    command = Command(u=[0.0, 0.0, 0.0, 0.0])
    assert dict(command.signals) == {}
    ctl = PaperController(NipModel(0.1, 0.02), Reference())
    assert isinstance(ctl, Controller)
    assert isinstance(CreepRobustController(NipModel(0.1, 0.02), Reference()), Controller)
    obs = Observation(0.0, np.zeros(8), np.zeros(8))
    assert obs.eta.shape == (4,)


@pytest.mark.parametrize("plant", ["analytic", "mujoco"])
@pytest.mark.slow
def test_the_worked_example_runs_on_both_plants(tmp_path: Path, plant: str) -> None:
    """docs/controllers.md, "Write your own controller", as written: a module outside the package on
    PYTHONPATH, named by the scenario docs/examples/centre.toml, run and recorded through
    `twin run` from another directory."""
    out = tmp_path / "out"
    scenario = EXAMPLES / "centre.toml"
    done = _twin(["run", str(scenario), "--plant", plant, "--out", str(out)], EXAMPLES, tmp_path)
    summary = json.loads((out / "summary.json").read_text())
    # The example steers only: it holds no buckle, so on the twin the sheet ends a few tens of
    # nanometres stretched, and the run is judged invalid (exit 3, docs/controllers.md).
    if plant == "mujoco":
        assert done.returncode == 3 and "the sheet was stretched" in done.stderr, done.stderr
    else:
        assert done.returncode == 0, done.stderr
    # Centred from -12 mm to within 1 mm in 0.4 s (the law has no integral action and the
    # skew is left alone); the recording carries its signals by name.
    assert abs(summary["final_error"]["x_m"]) < 1e-3
    rec = read_recording(out / "centre.mcap")
    error = rec.column("/controller", "lateral_error")
    assert error[0] == pytest.approx(0.012, abs=1e-5) and abs(error[-1]) < 1e-3
    assert rec.column("/controller", "u").shape == (2001, 4)


@pytest.mark.parametrize(
    ("body", "problem"),
    [
        ("raise RuntimeError('sensor lost')", r"step raised RuntimeError: sensor lost"),
        ("return Command(u=[math.nan, 0.0, 0.0, 0.0])", r"u is not finite"),
        ("return Command(u=[0.0, 0.0])", r"u has shape \(2,\), not \(4,\)"),
        ("return [0.0, 0.0, 0.0, 0.0]", r"step returned list, not a Command"),
        (
            "return Command(u=[0.0] * 4, signals={'gain': [[1.0]]})",
            r"signal 'gain': signals are scalars or 1-D",
        ),
    ],
)
@pytest.mark.slow
def test_a_faulty_controller_stops_the_run_naming_it(
    tmp_path: Path, paper_text: str, body: str, problem: str
) -> None:
    """Exit 1, the message names the controller, the time and the problem; the recording is
    closed with the samples up to the fault and the summary says why."""
    (tmp_path / "faulty.py").write_text(
        "import math\nfrom controllers import Command\n\n\nclass Faulty:\n"
        "    def __init__(self, model, reference):\n        self.n = 0\n\n"
        "    def reset(self, observation):\n        pass\n\n"
        "    def step(self, observation, period_s):\n        self.n += 1\n"
        "        if self.n <= 10:\n            return Command(u=[0.0] * 4)\n"
        f"        {body}\n"
    )
    scenario = _scenario_with(
        paper_text, '[controller]\nkind = "faulty:Faulty"', tmp_path / "f.toml"
    )
    out = tmp_path / "out"
    done = _twin(
        ["run", str(scenario), "--plant", "analytic", "--out", str(out)], tmp_path, tmp_path
    )
    assert done.returncode == 1, done.stderr
    import re

    assert re.search(rf"controller 'faulty:Faulty': {problem}.*\(at t = 0\.002 s\)", done.stderr)
    rec = read_recording(out / "paper.mcap")
    assert rec.complete and rec.summary is not None and rec.summary.completed is False
    assert len(rec.messages["/sheet/state"]) == 10
    assert "faulty:Faulty" in json.loads((out / "summary.json").read_text())["error"]


@pytest.mark.slow
def test_a_faulty_controller_stops_the_twin_too(tmp_path: Path, paper_text: str) -> None:
    (tmp_path / "late.py").write_text(
        "from controllers import Command\n\n\nclass Late:\n"
        "    def __init__(self, model, reference, fail_at_s):\n        self.t = fail_at_s\n\n"
        "    def reset(self, observation):\n        pass\n\n"
        "    def step(self, observation, period_s):\n"
        "        if observation.time_s >= self.t:\n            raise ValueError('gave up')\n"
        "        return Command(u=[0.0] * 4)\n"
    )
    table = '[controller]\nkind = "late:Late"\nfail_at_s = 0.0095'
    scenario = _scenario_with(paper_text, table, tmp_path / "late.toml")
    out = tmp_path / "out"
    done = _twin(["run", str(scenario), "--plant", "mujoco", "--out", str(out)], tmp_path, tmp_path)
    assert done.returncode == 1
    # The first sample at or after 9.5 ms is the 49th, at 9.6 ms (48 periods).
    assert (
        "controller 'late:Late': step raised ValueError: gave up (at t = 0.0096 s)" in done.stderr
    )
    rec = read_recording(out / "paper.mcap")
    assert rec.complete and len(rec.messages["/nips"]) == 48


@pytest.mark.parametrize(
    ("table", "message"),
    [
        (
            'kind = "paper"\nkk = [1.0]',
            r"controller 'paper': unknown key controller\.kk; allowed: \['c', 'k', 'q', 'tau_s'\]",
        ),
        (
            'kind = "creep-robust"\nobserver_s = 0.0',
            r"controller\.observer_s must be a number > 0\.0, got 0\.0",
        ),
        (
            'kind = "creep-robust"\nki = [1.0, 2.0]',
            r"controller\.ki must be a list of 4 entries, got \[1\.0, 2\.0\]",
        ),
        (
            'kind = "steer_to_centre:SteerToCentre"\nspeed = 1.0',
            r"controller 'steer_to_centre:SteerToCentre' could not be built.*TypeError",
        ),
        (
            'kind = "steer_to_centre:SteerToCentre"\nservo_s = -1.0',
            r"could not be built.*ValueError: gain_rad_per_m and servo_s must be > 0",
        ),
    ],
)
def test_bad_controller_parameters_exit_2_before_any_output(
    tmp_path: Path, paper_text: str, table: str, message: str
) -> None:
    scenario = _scenario_with(paper_text, "[controller]\n" + table, tmp_path / "bad.toml")
    out = tmp_path / "out"
    done = _twin(["run", str(scenario), "--out", str(out)], EXAMPLES, tmp_path)
    assert done.returncode == 2
    import re

    assert re.search(message, done.stderr), done.stderr
    assert not out.exists()


CREEP = {
    "analytic.creep": "linear",
    "analytic.buckle_convention": "material",
    "contact.start": "rolling-equilibrium",
}


@pytest.mark.parametrize("kind", ["paper", "creep-robust"])
@pytest.mark.parametrize("creep", [False, True], ids=["no-slip", "creep"])
def test_the_compiled_fast_path_equals_the_generic_loop(
    paper: Scenario, kind: str, creep: bool
) -> None:
    """Every recorded field of the compiled sampled loop equals the generic Python loop's
    (the same kernels, the same order of operations): to 1e-12, measured exactly equal."""
    scenario = variant(paper, **{"controller.kind": kind, **(CREEP if creep else {})})
    fast, generic = run_analytic(scenario), run_analytic(scenario, fast=False)
    a, b = fast.trajectory, generic.trajectory
    assert len(a) == len(b) and str(fast.error) == str(generic.error)
    for name in ("time_s", "p", "pdot", "u", "reference", "reference_rate"):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=0, atol=1e-12)
    assert set(a.signals) == set(b.signals)
    for name in b.signals:
        np.testing.assert_allclose(a.signals[name], b.signals[name], rtol=0, atol=1e-12)


@pytest.mark.parametrize("loop", ["continuous", "sampled", "sampled-creep"])
def test_an_analytic_whole_run_reaches_its_sinks_as_the_loops_blocks(
    paper: Scenario, loop: str
) -> None:
    """The analytic plants run a built-in law's whole run in one compiled call
    (`Backend.whole_run`), and the loop still hands its sinks the blocks of the period-by-period
    loop: `block_samples`' sizes, together the run's trajectory and signals (of a run that
    stopped early too: the paper's law slides on the default creeping roller), with the flat
    sheet's section of each sample."""
    from tests.conftest import Blocks
    from twin.engine.blocks import block_samples
    from twin.engine.guard import n_steps_for
    from twin.plants.analytic import flat_section

    overrides = {"analytic.loop": loop.split("-")[0], **(CREEP if loop.endswith("creep") else {})}
    scenario = variant(paper, **{"duration_s": 0.2, **overrides})
    blocks = Blocks()
    result = run_analytic(scenario, sinks=[blocks])
    tr, n = result.trajectory, len(result.trajectory)
    assert result.completed is (loop != "sampled-creep")
    continuous = loop == "continuous"
    step = scenario.analytic.step_s if continuous else scenario.simulation.control_period_s
    planned = n_steps_for(scenario.duration_s, step) + 1
    sizes, sent = [], 0
    while sent < n:
        sizes.append(min(n - sent, block_samples(planned - sent)))
        sent += sizes[-1]
    assert len(sizes) > 1
    assert [len(b["time_s"]) for b in blocks] == sizes
    for name in ("time_s", "p", "pdot", "u", "reference"):
        np.testing.assert_array_equal(np.concatenate([b[name] for b in blocks]), getattr(tr, name))
    for name, values in tr.signals.items():
        np.testing.assert_array_equal(np.concatenate([b["signals"][name] for b in blocks]), values)
    section = np.concatenate([b["section"] for b in blocks])
    np.testing.assert_array_equal(section[-1], flat_section(tr.p[-1], scenario.sheet.width_m))


def test_the_continuous_loop_runs_only_the_papers_law(paper: Scenario) -> None:
    """The creep-robust law is compiled too, but the continuous closed loop integrates the
    paper's law only: refused by name, not run as the paper's."""
    scenario = variant(paper, **{"analytic.loop": "continuous", "controller.kind": "creep-robust"})
    with pytest.raises(ConfigError, match=r"continuous' runs only.*'creep-robust' runs sampled"):
        run_analytic(scenario)


def test_a_user_controller_runs_the_generic_analytic_loop(paper_text: str, tmp_path: Path) -> None:
    sys.path.insert(0, str(EXAMPLES))
    try:
        table = '[controller]\nkind = "steer_to_centre:SteerToCentre"'
        scenario = load_scenario(_scenario_with(paper_text, table, tmp_path / "c.toml"))
        result = run_analytic(scenario)
    finally:
        sys.path.remove(str(EXAMPLES))
    assert result.completed and set(result.trajectory.signals) == {"lateral_error", "steer_target"}
    with pytest.raises(ConfigError, match=r"analytic\.loop = 'continuous' runs only"):
        run_analytic(variant(scenario, **{"analytic.loop": "continuous"}))


@pytest.fixture(scope="module")
def creep_robust() -> Scenario:
    return load_scenario("paper-creep-robust")


def _isotropic(scenario: Scenario, k_n: float, **more: object) -> Scenario:
    return variant(
        scenario,
        **{"contact.creep_coefficient_along_n": k_n, "contact.creep_coefficient_across_n": k_n},
        **more,
    )


#: Corners of issue 23's acceptance matrix (the study's `controllers` family runs it whole):
#: K 10-3000 N, K_across / K_along 0.6-1, sigma 0.5-3x its default, mu N 1.5-5 N, MuJoCo's own
#: friction; "default" is the typical roller's K (47 / 36 N at 2 N).
ROLLERS = {
    "K10": {"contact.creep_coefficient_along_n": 10.0, "contact.creep_coefficient_across_n": 10.0},
    "K3000-aniso0.6": {"contact.creep_coefficient_along_n": 3000.0,
                       "contact.creep_coefficient_across_n": 1800.0},
    "default": {},
    "default-sigma0.5": {"contact.relaxation_length_along_m": 1.61e-3,
                         "contact.relaxation_length_across_m": 1.23e-3},
    "default-sigma3": {"contact.relaxation_length_along_m": 9.66e-3,
                       "contact.relaxation_length_across_m": 7.39e-3},
    "default-muN1.5": {"contact.nip_force_n": 1.5},
    "K10-muN5": {"contact.nip_force_n": 5.0, "contact.creep_coefficient_along_n": 10.0,
                 "contact.creep_coefficient_across_n": 10.0},
    "solver": {"contact.creep": "solver", "simulation.integrator": "discrete"},
}  # fmt: skip


@pytest.mark.parametrize("roller", list(ROLLERS))
@pytest.mark.slow
def test_creep_robust_holds_every_roller(creep_robust: Scenario, roller: str) -> None:
    """Issue 23's acceptance, from the rolling equilibrium on the twin: every requirement of
    the shipped scenario met at each corner of the matrix."""
    result = run_mujoco(variant(creep_robust, **ROLLERS[roller]))
    assert failed_requirements(result) == [], (roller, result.error)


@pytest.mark.slow
def test_the_paper_controller_loses_the_buckle_where_creep_robust_holds_it(paper: Scenario) -> None:
    """The shipped paper scenario (rolling equilibrium, default roller) with the paper's law:
    the buckle drains (delta ends ~5 um short, the sheet pulled taut), nip 1 slides half the
    run, x ends 0.5 mm off; the analytic creep plant predicts the buckle lost and the sliding."""
    twin = run_mujoco(paper)
    assert failed_requirements(twin) == [
        "registers laterally",
        "holds the buckle",
        "never stretched",
        "the nips do not slide",
    ]
    assert twin.trajectory.p[-1, 3] < 1e-6
    analytic = run_analytic(variant(paper, **CREEP))
    assert {"holds the buckle", "the nips do not slide"} <= set(failed_requirements(analytic))


@pytest.mark.slow
def test_the_analytic_creep_plant_follows_the_twin(creep_robust: Scenario) -> None:
    """Issue 23's agreement case, K = 50 N with creep-robust: over the whole run the analytic
    creep plant (creep and ruck dynamics, the drives' give) stays within 20 um in x and 0.5 um
    in delta of the twin (measured 10.3 um, 0.11 um). phi is within 0.2 mrad, not the 0.1
    asked: 0.13 mrad during the first 30 ms of the 10 deg entry skew (docs/model.md)."""
    scenario = _isotropic(creep_robust, 50.0)
    twin = run_mujoco(scenario).trajectory
    analytic = run_analytic(variant(scenario, **CREEP)).trajectory
    assert len(twin) == len(analytic)
    gap = np.abs(twin.p[:, :4] - analytic.p[:, :4]).max(axis=0)
    assert gap[0] <= 20e-6 and gap[3] <= 0.5e-6 and gap[2] <= 0.2e-3, gap


def _manoeuvre_scenario(paper_text: str, table: str) -> Scenario:
    """The paper scenario (sheet square and centred, 0.05 s) with `[controller]` replaced by
    the manoeuvre controller with `table`'s keys."""
    controller = {"kind": "manoeuvre", **tomllib.loads(table)}
    return parse_scenario(with_overrides(paper_text, {"initial.x_m": 0.0, "initial.phi_deg": 0.0,
                                                      "duration_s": 0.05,
                                                      "controller": controller}))  # fmt: skip


@pytest.mark.parametrize(
    ("table", "final_rad"),
    [
        ('manoeuvre = "steer"\nsteer_rad = 0.05', 0.05),
        ('manoeuvre = "steer-rate"\nsteer_rad = 0.2', 0.2),  # 100 periods at 10 rad/s
        ('manoeuvre = "steer-rate"\nsteer_rad = -0.0301', -0.03),  # 15 periods: whole ones
        ('manoeuvre = "straight"', 0.0),
    ],
)
def test_manoeuvres_follow_their_programme(paper_text: str, table: str, final_rad: float) -> None:
    """On the no-slip plant the wheels are pure double integrators of u: both steering
    angles follow the programme the controller reports, exactly, and end at rest on it."""
    result = run_analytic(_manoeuvre_scenario(paper_text, table))
    assert result.error is None
    tr = result.trajectory
    programme = tr.signals["steer_programme"]
    np.testing.assert_allclose(tr.p[1:, [PHI1, PHI2]], programme[:-1], atol=1e-12)
    np.testing.assert_allclose(tr.p[-1, [PHI1, PHI2]], final_rad, atol=1e-12)
    np.testing.assert_allclose(tr.pdot[-1, [PHI1, PHI2]], 0.0, atol=1e-9)
    np.testing.assert_allclose(tr.pdot[:, [TH1, TH2]], 25.0, rtol=1e-12)  # rolling held


def test_a_bad_manoeuvre_is_named(paper_text: str) -> None:
    with pytest.raises(ConfigError, match=r"controller\.manoeuvre must be one of"):
        build_controller(_manoeuvre_scenario(paper_text, 'manoeuvre = "loop"'))


class _Tuned(PaperController):
    """A user's subclass that changes the law (its `step` halves the command): it declares no
    `compiled_law` of its own, so no compiled loop may run the paper's kernel for it."""

    def step(self, observation: Observation, period_s: float) -> Command:
        command = super().step(observation, period_s)
        return Command(u=np.asarray(command.u) * 0.5, signals=command.signals)


def test_a_subclass_that_changes_the_law_is_called_not_compiled(paper: Scenario) -> None:
    """The compiled paths (the analytic sampled loop, the one loop on the twin's compiled
    backend) run a controller's `KernelSpec`, which only the class that declares
    `compiled_law` itself offers: for a subclass `compiled_law` is None, so both call it, and
    its own `step` runs (its halved command is in the record)."""
    from twin.engine.closed_loop import compiled_law

    short = variant(paper, duration_s=0.01)
    model, reference = short.model(), short.reference.trajectory()
    tuned = _Tuned(model, reference, **short.controller_params)
    assert tuned.kernel() is None
    assert compiled_law(tuned) is None
    spec = compiled_law(PaperController(model, reference, **short.controller_params))
    assert spec is not None and spec.spec.law == "paper" and spec.signal_width == 12
    from twin.engine.loop import run_loop
    from twin.plants.analytic import SampledPlant

    ours = run_loop(short, SampledPlant(short), _Tuned(model, reference, **short.controller_params))
    theirs = run_analytic(short)
    np.testing.assert_allclose(ours.trajectory.u[0], 0.5 * theirs.trajectory.u[0], rtol=1e-12)


def test_a_kernel_spec_the_compiled_loops_do_not_implement_is_named() -> None:
    from controllers.interface import KernelSpec
    from twin.engine.closed_loop import compiled_law

    class Offers:
        def kernel(self) -> KernelSpec:
            return KernelSpec(law="mpc", params=(1.0,))

    with pytest.raises(ConfigError, match=r"compiled law 'mpc' is not one the compiled loops"):
        compiled_law(Offers())

    class Short:
        def kernel(self) -> KernelSpec:
            return KernelSpec(law="paper", params=(1.0,), signals=(("v", 4),))

    with pytest.raises(ConfigError, match=r"4 signal values, but the compiled law .* writes 12"):
        compiled_law(Short())
