"""The MuJoCo twin: the scene, the names, closed-form open-loop cases, the buckle sign, and
the paper's scenario closed-loop against its targets (these run in CI)."""

from __future__ import annotations

import math
from pathlib import Path

import msgspec
import mujoco
import numpy as np
import pytest

from tests.conftest import failed_requirements, solver_creep, variant, with_changes
from twin.config import Scenario
from twin.core.errors import ConfigError, ModelError
from twin.core.model import DELTA, PHI, PHI1, PHI2, TH1, TH2, BuckleConvention, NipModel, X, Y
from twin.engine.loop import run_mujoco
from twin.plants.mujoco.mjcf import compile_model
from twin.plants.mujoco.names import ModelIds
from twin.plants.mujoco.plant import MujocoPlant, export_xml
from twin.plants.mujoco.sheets import StripSheet
from twin.records.summary import summarise, summarise_twin

R, W = 0.020, 25.0  # wheel radius and the scenario's rolling rate V / r


@pytest.fixture(scope="module")
def centred(paper: Scenario) -> Scenario:
    """The paper's sheet entering centred and square: open-loop cases start from rest in x."""
    return with_changes(
        paper.source_text,
        x="x_m = -0.012 => x_m = 0.0",
        phi="phi_deg = 10.0 => phi_deg = 0.0",
    )


def _hold(
    scenario: Scenario, rates: tuple[float, float], steer: tuple[float, float]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Run a 60 ms open-loop manoeuvre; returns (t, p, pdot) per control period."""
    plant = MujocoPlant(scenario)
    plant.hold(np.array(rates), np.array(steer))
    period = scenario.simulation.control_period_s
    rows = []
    for _ in range(round(0.06 / period)):
        rows.append(plant.step(np.zeros(4), period))
    t = np.array([m.time_s for m in rows])
    return t, np.array([m.p for m in rows]), np.array([m.pdot for m in rows])


def _slope(t: np.ndarray, values: np.ndarray, after_s: float = 0.03) -> float:
    """Least-squares rate of values over t > after_s (the servos have settled)."""
    keep = t > after_s
    return float(np.polyfit(t[keep], values[keep], 1)[0])


@pytest.mark.slow
def test_scene_runs_random_control_without_warnings(paper: Scenario) -> None:
    """1 s of pseudo-random (bounded) control of every actuator: zero MuJoCo warnings."""
    model = compile_model(paper)
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    lo, hi = model.actuator_ctrlrange[:, 0], model.actuator_ctrlrange[:, 1]
    limited = model.actuator_ctrllimited.astype(bool)
    for _ in range(round(1.0 / model.opt.timestep)):
        ctrl = rng.uniform(-1.0, 1.0, model.nu)
        data.ctrl[:] = np.where(limited, lo + (ctrl + 1.0) / 2.0 * (hi - lo), 0.05 * ctrl)
        mujoco.mj_step(model, data)
    assert not data.warning.number.any(), data.warning.number
    assert np.isfinite(data.qpos).all()


def test_every_name_resolves_and_a_missing_one_is_named(paper: Scenario) -> None:
    model = compile_model(paper)
    ids = ModelIds.resolve(model)
    assert ids.nips[0].wheel_geom != ids.nips[1].wheel_geom
    sheet = StripSheet(model, mujoco.MjData(model), paper)
    assert len(sheet.bodies) == paper.sheet.n_strips
    n = paper.sheet.n_strips
    finer = msgspec.structs.replace(paper.sheet, n_strips=n + 1)
    more = msgspec.structs.replace(paper, sheet=finer)
    with pytest.raises(ModelError, match=f"body 'sheet_{n}'"):
        StripSheet(model, mujoco.MjData(model), more)


def test_exported_model_loads_alone(paper: Scenario, tmp_path: Path) -> None:
    path = export_xml(paper, tmp_path / "paper.xml")
    model = mujoco.MjModel.from_xml_path(str(path))
    assert model.nq == compile_model(paper).nq
    assert model.opt.timestep == paper.simulation.timestep_s


def test_mjcf_servo_gains_are_the_documented_ones() -> None:
    """models/nips.xml on its own carries the servo gains of models/README.md item 11 in its
    default classes, and they are what `[actuation]` means when it states none (read without
    MuJoCo, `twin.core.model_files`); every geom is coloured by a named material."""
    from types import SimpleNamespace

    from twin.config import ActuationConfig
    from twin.core.model_files import MODELS_DIR

    model = mujoco.MjModel.from_xml_path(str(MODELS_DIR / "nips.xml"))
    defaults = SimpleNamespace(**ActuationConfig().gains())
    assert vars(defaults) == {"drive_kv": 0.05, "steer_kp": 20.0, "steer_kv": 0.02}
    for side in ("left", "right"):
        drive, steer, rate = (
            model.actuator(f"{side}_{n}") for n in ("drive", "steer", "steer_rate")
        )
        assert drive.gainprm[0] == defaults.drive_kv and drive.biasprm[2] == -defaults.drive_kv
        assert steer.gainprm[0] == defaults.steer_kp and steer.biasprm[1] == -defaults.steer_kp
        assert rate.gainprm[0] == defaults.steer_kv
    assert model.nsensor == 0
    assert (model.geom_matid >= 0).all()


def test_straight_feed_moves_at_effective_radius(centred: Scenario) -> None:
    """Unsteered, equal speeds: the sheet moves at r_eff thdot along y; r_eff is r less the
    contact's penetration, within 0.1 % of r."""
    t, p, _ = _hold(centred, (W, W), (0.0, 0.0))
    speed = _slope(t, p[:, Y])
    r_eff = speed / W
    assert abs(r_eff - R) / R < 1e-3, r_eff
    assert abs(_slope(t, p[:, X])) < 1e-4 and abs(_slope(t, p[:, PHI])) < 1e-3


def test_constant_steer_gives_analytic_lateral_speed(centred: Scenario) -> None:
    """Both wheels steered by alpha: lateral speed r thdot sin(alpha) within 1 %."""
    alpha = 0.05
    t, p, _ = _hold(centred, (W, W), (alpha, alpha))
    lateral = _slope(t, p[:, X])
    expected = R * W * math.sin(alpha)
    assert abs(lateral - expected) / expected < 0.01, (lateral, expected)


def test_wheel_speed_difference_gives_analytic_yaw_rate(centred: Scenario) -> None:
    """Unsteered, th2dot > th1dot: phidot = r (th2dot - th1dot) / (2b + delta) within 1 %."""
    t, p, _ = _hold(centred, (0.98 * W, 1.02 * W), (0.0, 0.0))
    yaw = _slope(t, p[:, PHI])
    expected = R * 0.04 * W / (0.2 + float(p[-1, DELTA]))
    assert abs(yaw - expected) / expected < 0.01, (yaw, expected)


def test_toe_in_buckles_the_sheet_with_the_material_sign(centred: Scenario) -> None:
    """The buckle-sign question (docs/model.md, "The buckle's sign"), settled by measurement:
    with the wheels toed in (phi1 > 0 > phi2) the sheet's delta, measured from its shape, grows at
    r sin(phi1) th1dot - r sin(phi2) th2dot (material balance) within 1 %; the paper's eq 12
    predicts the same rate with the opposite sign."""
    t, p, pdot = _hold(solver_creep(centred), (W, W), (0.01, -0.01))
    measured = _slope(t, p[:, DELTA])
    keep = t > 0.03
    s1, s2 = np.sin(p[keep, PHI1]), np.sin(p[keep, PHI2])
    material = float(np.mean(R * s1 * pdot[keep, TH1] - R * s2 * pdot[keep, TH2]))
    assert measured > 0.0
    assert abs(measured - material) / material < 0.01, (measured, material)
    # The paper's eq 12, evaluated by the model on the same measured wheels: the other sign.
    printed = NipModel(0.1, R, BuckleConvention.PAPER).velocities(p[keep], pdot[keep, 4:8])
    assert float(np.mean(printed[:, DELTA])) == pytest.approx(-measured, rel=0.01)


def test_toe_out_cannot_stretch_the_sheet(centred: Scenario) -> None:
    """Toe-out asks for delta to shrink; the sheet is inextensible, so the nips slide and
    delta stays put (within 1 um of where it was), far from the kinematic -10 mm/s."""
    t, p, _ = _hold(solver_creep(centred), (W, W), (-0.01, 0.01))
    assert abs(_slope(t, p[:, DELTA])) < 1e-4  # m/s, against 1e-2 m/s of kinematics
    assert p[:, DELTA].min() > -1e-6


def test_identical_runs_give_identical_records(paper: Scenario) -> None:
    short = with_changes(paper.source_text, d="duration_s = 0.4 => duration_s = 0.01")
    a, b = run_mujoco(short), run_mujoco(short)
    np.testing.assert_array_equal(a.trajectory.p, b.trajectory.p)
    np.testing.assert_array_equal(a.twin.slip_along_m_s, b.twin.slip_along_m_s)


@pytest.fixture(scope="module")
def paper_twin(paper: Scenario):  # type: ignore[no-untyped-def]
    """The paper scenario on MuJoCo's stiff soft friction: the contact the targets were set on."""
    result = run_mujoco(solver_creep(paper))
    assert result.completed, result.error
    return result


@pytest.mark.slow
def test_paper_scenario_meets_the_twin_targets(paper_twin) -> None:  # type: ignore[no-untyped-def]
    """Issue targets at t = 0.4 s: |x - x_d| <= 20 um, |phi - phi_d| <= 0.1 mrad,
    |delta - delta_d| <= 1 um, and delta never below -1 um once the buckle has formed."""
    tr = paper_twin.trajectory
    s = summarise(tr)
    assert abs(s.final_error.x_m) <= 20e-6
    assert abs(s.final_error.phi_rad) <= 1e-4
    assert abs(s.final_error.delta_m) <= 1e-6
    formed = int(np.argmax(tr.p[:, DELTA] > tr.p[0, DELTA] + 0.5e-6))
    assert formed > 0 and tr.p[formed:, DELTA].min() >= -1e-6
    twin = summarise_twin(tr, paper_twin.twin, paper_twin.scenario.contact.cone_n)
    for nip in ("nip1", "nip2"):
        assert twin.slip[nip].max_ratio < 0.05
        assert twin.slip[nip].sliding_fraction < 0.1


@pytest.mark.slow
def test_paper_controller_loses_the_buckle_on_physical_creep(paper: Scenario) -> None:
    """On the typical roller's creep (K = 47/36 N), from the rolling equilibrium, the paper's
    controller cannot hold the buckle: delta drains, a nip slides much of the time and x
    misses its target (the result `make run` reports beside creep-robust's). The run starts
    with the nips sticking: traction at t = 0 within 0.8 mu N."""
    result = run_mujoco(paper)
    assert result.completed, result.error
    s = summarise(result.trajectory)
    twin = summarise_twin(result.trajectory, result.twin, paper.contact.cone_n)
    assert twin.traction_at_start.fraction_of_cone <= 0.8
    assert twin.creep["mode"] == "physical"
    assert abs(s.final_error.x_m) > 100e-6
    assert abs(s.final_error.delta_m) > 4e-6
    assert max(twin.slip[n].sliding_fraction for n in ("nip1", "nip2")) > 0.3
    # Every micrometre the twin departs from the no-slip kinematics (here millimetres) is
    # accounted for by the measured slip, to the step's first-order error in x (5.4 um at
    # h = 1e-4 s, 2.7 um at 5e-5 s: tested slow) and within 1 um / 0.02 mrad otherwise.
    # A nip that slides half the run leaves a floor that does not shrink with h (3.1 um in y,
    # 34 urad in phi at h = 5e-5 and 2.5e-5 s; a sticking run reads 0.16 um and 4.3 urad:
    # docs/model.md, "What the reconstruction leaves").
    div, res = twin.model_divergence, twin.slip_reconstruction_residual
    assert div.x_m > 1e-3 and div.delta_m > 1e-3
    assert res.x_m < 10e-6 and res.y_m < 5e-6 and res.delta_m < 1.5e-6
    assert res.phi_rad < 5e-5


@pytest.mark.slow
def test_the_reconstruction_residual_is_the_steps_first_order_error(paper: Scenario) -> None:
    """Halving the physics step halves the x residual (within 10 %): it is the semi-implicit
    integration's O(h) error, not slip the measurement misses."""
    residual = []
    for h in (1e-4, 5e-5):
        fine = variant(paper, **{"simulation.timestep_s": h, "simulation.control_period_s": 2 * h,
                                 "contact.contact_timeconst_s": 2 * h})  # fmt: skip
        result = run_mujoco(fine)
        twin = summarise_twin(result.trajectory, result.twin, paper.contact.cone_n)
        residual.append(twin.slip_reconstruction_residual.x_m)
    assert residual[1] / residual[0] == pytest.approx(0.5, rel=0.1)


@pytest.mark.slow
def test_paper_controller_as_printed_on_the_twin(paper: Scenario) -> None:
    """The paper's controller exactly as printed (paper sign in its model) on the twin, whose
    sheet buckles with the material sign: its buckle loop is positive feedback, so delta runs
    away from its 5 um, which way depending on the first disturbance (at h = 1e-4 s it drained
    the sheet flat; at 5e-5 s it grows a 42 mm ruck), and the run misses the targets."""
    printed = solver_creep(paper, **{"simulation.controller_convention": "paper",
                                     "contact.start": "unsteered"})  # fmt: skip
    result = run_mujoco(printed)
    tr = result.trajectory
    s = summarise(tr)
    runaway = np.abs(tr.p[:, DELTA] - tr.reference[:, DELTA]).max()
    assert runaway > 4e-6 and abs(s.final_error.delta_m) > 4e-6
    assert failed_requirements(result)


def test_bad_twin_settings_are_named(paper: Scenario) -> None:
    with pytest.raises(ConfigError, match=r"control_period_s = 0.000225 must be an integer"):
        with_changes(paper.source_text, c="control_period_s = 2e-4 => control_period_s = 2.25e-4")
    with pytest.raises(ConfigError, match="contact_timeconst_s"):
        with_changes(
            paper.source_text,
            c="nip_force_n = 2.0 => nip_force_n = 2.0\ncontact_timeconst_s = 5e-5",
        )
    off = with_changes(paper.source_text, y="y_m = 0.010 => y_m = 0.500")
    with pytest.raises(ConfigError, match=r"nip 1 .* is not on the sheet"):
        MujocoPlant(off)


@pytest.fixture(scope="module")
def centred_shell(centred: Scenario) -> Scenario:
    """On MuJoCo's own friction, whose creep is the solver's and moves with the step: at the
    1e-4 s these figures were taken at (at 5e-5 s the toe-in rate reads 8.69 mm/s)."""
    return solver_creep(centred, **{"sheet.kind": "shell", "simulation.timestep_s": 1e-4})


@pytest.mark.slow
def test_shell_confirms_the_buckle_sign_and_kinematics(centred_shell: Scenario) -> None:
    """The flexcomp shell (membrane + bending, no strips) gives the same answers as the
    strips: toe-in buckles at the material rate (within 15 %: 8.72 against 10.00 mm/s, its
    soft contact creeps, as MuJoCo's friction does), constant steer moves the sheet at
    r thdot sin(alpha) within 1 %, straight feed at r thdot within 0.1 %."""
    t, p, pdot = _hold(centred_shell, (W, W), (0.01, -0.01))
    keep = t > 0.03
    material = float(
        np.mean(
            R * np.sin(p[keep, PHI1]) * pdot[keep, TH1]
            - R * np.sin(p[keep, PHI2]) * pdot[keep, TH2]
        )
    )
    measured = _slope(t, p[:, DELTA])
    assert measured > 0.0 and abs(measured - material) / material < 0.15, (measured, material)
    t, p, _ = _hold(centred_shell, (W, W), (0.05, 0.05))
    assert abs(_slope(t, p[:, X]) / (R * W * math.sin(0.05)) - 1.0) < 0.01
    t, p, _ = _hold(centred_shell, (W, W), (0.0, 0.0))
    assert abs(_slope(t, p[:, Y]) / (R * W) - 1.0) < 1e-3


@pytest.mark.slow
def test_shell_validates_the_strips_on_the_paper_scenario(paper: Scenario, paper_twin) -> None:  # type: ignore[no-untyped-def]
    """The paper scenario on the shell (about 20 s): its final state agrees with the strip
    sheet's to 0.5 um in x, 0.01 mrad in phi and 0.5 um in delta, and meets the targets."""
    shell = solver_creep(paper, **{"sheet.kind": "shell"})
    result = run_mujoco(shell)
    assert result.completed, result.error
    a, b = summarise(result.trajectory), summarise(paper_twin.trajectory)
    assert abs(a.final_error.x_m - b.final_error.x_m) < 0.5e-6
    assert abs(a.final_error.phi_rad - b.final_error.phi_rad) < 1e-5
    assert abs(a.final_error.delta_m - b.final_error.delta_m) < 0.5e-6
    assert abs(a.final_error.x_m) <= 20e-6 and abs(a.final_error.delta_m) <= 1e-6


@pytest.mark.slow
def test_the_midphase_flag_changes_nothing(paper: Scenario) -> None:
    """The model ships with the collision midphase off (a speed choice, models/README.md):
    the twin with it on again gives bitwise the same run."""
    from twin.engine.guard import build_controller
    from twin.engine.loop import run_loop
    from twin.plants.mujoco.plant import MujocoPlant

    short = msgspec.structs.replace(paper, duration_s=0.02)
    runs = []
    for midphase in (False, True):
        plant = MujocoPlant(short)
        assert plant.model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_MIDPHASE
        if midphase:
            plant.model.opt.disableflags &= ~int(mujoco.mjtDisableBit.mjDSBL_MIDPHASE)
            plant.reset()
        controller = build_controller(short, short.simulation.controller_convention)
        runs.append(run_loop(short, plant, controller, []))
    np.testing.assert_array_equal(runs[0].trajectory.p, runs[1].trajectory.p)
    np.testing.assert_array_equal(runs[0].twin.slip_along_m_s, runs[1].twin.slip_along_m_s)


@pytest.mark.slow
@pytest.mark.parametrize("buckle_m", [1e-6, 2e-6, 1e-5, 1e-4, 1e-3])
def test_any_initial_buckle_starts_where_asked_or_is_refused(
    paper: Scenario, buckle_m: float
) -> None:
    """1 um to 1 mm: the sheet settles into the ruck asked for, within 5 % of its excess length,
    with the nips sticking; a buckle whose ruck would push the nips past the cone (1 um pushes
    2.1 N against mu N = 2 N) is refused, naming the push and the cone."""
    square = {"initial.x_m": 0.0, "initial.phi_deg": 0.0, "sheet.initial_buckle_m": buckle_m}
    scenario = variant(paper, **square)
    try:
        plant = MujocoPlant(scenario)
    except (ConfigError, ModelError) as exc:
        assert buckle_m < 2e-6 and "cone" in str(exc), exc
        return
    m = plant.measure()
    assert m.p[DELTA] == pytest.approx(buckle_m, rel=0.05)
    assert m.nips.friction_force_n.max() < paper.contact.cone_n and not m.nips.sliding.any()


@pytest.mark.slow
def test_a_closed_loop_does_not_move_with_impratio(paper: Scenario) -> None:
    """Creep-robust at K = 100 N, the relaxation lengths fixed: the same run to the bit at
    impratio 1 and 5 (the law writes the friction rows' R and reference itself)."""
    k = {"contact.creep_coefficient_along_n": 100.0, "contact.creep_coefficient_across_n": 100.0,
         "controller.kind": "creep-robust", "duration_s": 0.1}  # fmt: skip
    runs = [run_mujoco(variant(paper, **k, **{"simulation.impratio": i})) for i in (1.0, 5.0)]
    assert all(r.completed for r in runs)
    np.testing.assert_array_equal(runs[0].trajectory.p, runs[1].trajectory.p)
    np.testing.assert_array_equal(runs[0].trajectory.u, runs[1].trajectory.u)


@pytest.mark.slow
def test_the_closed_loop_creeps_by_the_law_along_the_heading_too(paper: Scenario) -> None:
    """Creep-robust at K = 200 N through the paper's manoeuvre (steering rates to 25 rad/s):
    of the quasi-steady samples (the law's transient term under 5 % of its steady one, the
    traction above 0.01 N, the nip sticking) over 90 % read the law's slip -V F / K within 5 %,
    along the heading as across it (measured: 96.8 % of 1037 along, 96.4 % across). Before
    the arched strips were built on their hinges and Euler replaced implicitfast, none did
    along (18 mm/s of extra along-slip at 31 rad/s of steering)."""
    k = 200.0
    scenario = variant(paper, **{"contact.creep_coefficient_along_n": k,
                                 "contact.creep_coefficient_across_n": k,
                                 "controller.kind": "creep-robust"})  # fmt: skip
    result = run_mujoco(scenario)
    tr, tw = result.trajectory, result.twin
    assert result.completed and tw is not None
    speed = R * np.abs(tr.pdot[:, TH1 : TH2 + 1])
    period = scenario.simulation.control_period_s
    for force, slip, sigma in zip(
        (tw.traction_along_n, tw.traction_across_n),
        (tw.slip_along_m_s, tw.slip_across_m_s),
        scenario.contact.relaxation_lengths_m(),
        strict=True,
    ):
        steady = -speed * force / k
        transient = np.gradient(force, period, axis=0) * sigma / k
        quasi = (np.abs(transient) < 0.05 * np.abs(steady)) & (np.abs(force) > 0.01)
        quasi &= ~tw.sliding
        within = np.abs(slip - steady) <= 0.05 * np.abs(steady)
        assert quasi.sum() > 500 and within[quasi].mean() >= 0.9, within[quasi].mean()


def test_an_unstable_step_leaves_no_log_in_the_working_directory(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """MuJoCo's default handler appends each warning to MUJOCO_LOG.TXT in the working
    directory; the twin handles them itself (`twin.plants.mujoco.mjcf.WARNING_TEXTS`), and its
    error names
    the warning's text."""
    import mujoco

    import twin.plants.mujoco.mjcf as mjcf

    monkeypatch.chdir(tmp_path)
    model = mujoco.MjModel.from_xml_string(
        '<mujoco><worldbody><body><freejoint/><geom size=".1"/></body></worldbody></mujoco>'
    )
    data = mujoco.MjData(model)
    data.qvel[:] = 1e30
    mujoco.mj_step(model, data)
    assert data.warning.number.any() and "unstable" in mjcf.WARNING_TEXTS[-1]
    assert list(tmp_path.iterdir()) == []
