"""The traction-curve rig: what a lab measures on a real roller, run on the twin's nips.

The scenario's sheet is fed straight (unsteered, both wheels at the scenario's speed, the
sheet flat: no buckle) while a steady tangential load is applied to it, opposite to the
wheels' heading (`along`, a drag) or across it (`across`, a side load), in steps from small to
past the Coulomb cone (the rig stops at the first step that slides: past the cone the sheet
runs away from the nips). Each nip then carries half the load. Per step, once steady: each nip's
tangential force and creepage (slip speed at the contact point over the rolling speed
r |th_dot|, along or across the heading, signed so that force = K x creepage) and whether it
slides. Samples in which a wheel crosses a strip hinge (it then touches two strips, and the
sheet's discretisation, not the contact, sets its creep for a few ms) are left out and counted.
The load's resultant acts at the middle of the nip line, so that it turns nothing (a side load
at the sheet's centre of mass, 0.16 m behind the nips here, would also load the nips along
the heading, against each other). The points lie on the stated law K x creepage up to mu N
(`twin.plants.mujoco.nips`), or, with `contact.creep = "solver"`, on MuJoCo's own.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from twin.config import Scenario, parse_scenario, with_overrides
from twin.core.errors import ConfigError, SimulationError
from twin.core.schema import json_text

FloatArray = NDArray[np.float64]

DIRECTIONS = ("along", "across")
#: Load per nip as a fraction of mu N: the linear range, the cone, and past it.
LOAD_FRACTIONS = (0.1, 0.2, 0.3, 0.45, 0.6, 0.75, 0.9, 1.05, 1.2)
#: Each load step settles before it is read: from `SETTLE_MIN_TIMES` response times tau =
#: sigma / V after it starts (a load step on the free sheet rings at the patch's stiffness
#: against the sheet's mass and decays as exp(-t / (2 tau))), its point is the mean of the
#: last window of `SETTLE_WINDOW_TIMES` tau (at least `SETTLE_WINDOW_MIN_S`) once that mean's
#: force and creepage agree with the window's before to `SETTLE_TOL`, within
#: `SETTLE_MAX_TIMES` tau of the start.
SETTLE_MIN_TIMES = 5.0
SETTLE_WINDOW_TIMES = 2.0
SETTLE_WINDOW_MIN_S = 4e-3
SETTLE_TOL = 1e-3
SETTLE_MAX_TIMES = 60.0


def _settled(samples: list[Any], window: int) -> bool:
    """The mean of the last `window` samples within `SETTLE_TOL` of the window's before."""
    if len(samples) < 2 * window:
        return False
    last = np.mean(samples[-window:], axis=0)
    before = np.mean(samples[-2 * window : -window], axis=0)
    return bool(np.all(np.abs(last - before) <= SETTLE_TOL * np.maximum(np.abs(last), 1e-12)))


@dataclass(frozen=True)
class TractionPoint:
    force_n: float  # mean tangential force per nip on the sheet, in the load's reaction direction
    creepage: float  # mean creepage of the nips, signed like force_n
    sliding: bool  # the nips were on the cone for most of the step's second half
    load_n: float  # the load per nip applied
    normal_n: float  # mean normal force per nip
    hinge_samples: int  # samples left out: a wheel on a strip hinge (two contacts)


def rig_scenario(scenario: Scenario, overrides: dict[str, Any] | None = None) -> Scenario:
    """The scenario fed straight, square and flat (no buckle, no drag), for the rig."""
    text = with_overrides(
        scenario.source_text,
        {"initial.x_m": 0.0, "initial.phi_deg": 0.0, "sheet.initial_buckle_m": 0.0,
         "contact.platen_drag_n": 0.0, **(overrides or {})},
    )  # fmt: skip
    return parse_scenario(text, origin=f"traction rig of {scenario.name!r}")


def traction_curve(
    scenario: Scenario, direction: str, fractions: tuple[float, ...] = LOAD_FRACTIONS
) -> list[TractionPoint]:
    """Run the rig; one point per load fraction of mu N."""
    from twin.plants.mujoco.plant import MujocoPlant

    if direction not in DIRECTIONS:
        raise ConfigError(f"direction must be one of {list(DIRECTIONS)}, got {direction!r}")
    rig = rig_scenario(scenario)
    plant = MujocoPlant(rig)
    r, mu_n = rig.mechanism.wheel_radius_m, rig.contact.cone_n
    w = rig.initial.speed_m_s / r
    plant.hold(np.array([w, w]), np.zeros(2))
    period = rig.simulation.control_period_s
    tau = max(rig.contact.relaxation_lengths_m()) / rig.initial.speed_m_s
    window = max(1, round(max(SETTLE_WINDOW_TIMES * tau, SETTLE_WINDOW_MIN_S) / period))
    points = []
    for fraction in fractions:
        load = fraction * mu_n
        # Both nips resist: the sheet carries 2 x load, against the heading or across it.
        force = (0.0, -2.0 * load) if direction == "along" else (-2.0 * load, 0.0)
        forces: list[FloatArray] = []
        creep: list[FloatArray] = []
        sliding: list[Any] = []
        normal: list[FloatArray] = []
        skipped = 0
        settled_from = plant.time_s + SETTLE_MIN_TIMES * tau  # the earliest steady sample
        last_step = plant.time_s + SETTLE_MAX_TIMES * tau
        while plant.time_s < last_step:
            plant.sheet.apply_load(np.array(force))
            try:
                m = plant.step(np.zeros(4), period)
            except SimulationError:  # sliding past the cone, the sheet has left the nips
                sliding.append(np.array([True, True]))
                break
            # A wheel crossing a strip hinge touches two strips: the step's settling starts
            # again from there (those samples left out and counted).
            counts = plant.nips.contact_counts()
            if (counts > 1).any():
                skipped += len(forces)
                forces, creep, sliding, normal = [], [], [], []
                settled_from = m.time_s + SETTLE_MIN_TIMES * tau
                continue
            if m.time_s < settled_from:
                continue
            if (counts == 0).any():  # a sliding nip hops off the sheet: it holds nothing
                sliding.append(np.array([True, True]))
                if len(sliding) >= window:
                    break
                continue
            speed = r * np.abs(m.pdot[4:6])
            if direction == "along":
                forces.append(m.nips.traction_along_n)
                creep.append(-m.nips.slip_along_m_s / speed)
            else:
                forces.append(m.nips.traction_across_n)
                creep.append(-m.nips.slip_across_m_s / speed)
            sliding.append(m.nips.sliding)
            normal.append(m.nips.normal_force_n)
            if _settled(forces, window) and _settled(creep, window):
                break
        # The point is the last window's mean (all of it when the step ran out first).
        forces, creep, normal = forces[-window:], creep[-window:], normal[-window:]
        sliding = sliding[-window:]
        if not forces:  # the nips let go (or the sheet left them) before any steady sample
            forces, creep, normal = [np.full(2, np.nan)], [np.full(2, np.inf)], [np.zeros(2)]
        k = rig.contact.creep_coefficients_n()[DIRECTIONS.index(direction)]
        force_mean, creep_mean = float(np.mean(forces)), float(np.mean(creep))
        points.append(
            TractionPoint(
                force_n=force_mean,
                creepage=creep_mean,
                # On the cone for most of the step, or creeping far past the law: sliding.
                sliding=bool(
                    np.mean(sliding) > 0.5 or not abs(creep_mean) <= 2.0 * abs(force_mean) / k
                ),
                load_n=load,
                normal_n=float(np.mean(normal)),
                hinge_samples=skipped,
            )
        )
        if points[-1].sliding:  # past the cone the sheet runs away: one point shows it
            break
    return points


#: The creepage step's size: to this fraction of the cone mu N (inside the linear law).
STEP_CONE_FRACTION = 0.25
#: The step comes after the rig has rolled this long at zero creepage, and the run lasts this
#: many of the law's response times sigma / V after it (the steady traction is the mean of the
#: last one).
STEP_AT_S = 2e-3
STEP_RESPONSE_TIMES = 8
#: The rig's carriage, which holds the sheet at the rolling speed: heavy and stiffly servoed,
#: so that the nips' traction moves it by a part in 1e4 of the creepage (a kinematic sheet).
CARRIAGE_MASS_KG = 100.0
CARRIAGE_KV = 1e5
CARRIAGE = "rig_carriage"


def _with_carriage(spec: Any) -> None:
    """The step rig's fixtures: a carriage sliding along y under a velocity servo, welded to
    the sheet's root strip (the sheet moves at the servo's speed whatever the nips do), and
    each wheel's rolling and steering angles held by joint equalities (the rolling angle a
    linear function of the carriage's travel): the creepage is set by kinematics, as a lab
    rig's drum and its motor's stiff speed loop set it. Engaged after the settle (`_Rig`)."""
    import mujoco

    from twin.plants.mujoco.names import SIDES, strip_body, strip_geom

    h = spec.option.timestep
    root = spec.body(strip_body(0))
    # MuJoCo's soft constraints are as stiff as the bodies they hold are heavy: the sheet's
    # root strip (0.3 g) held alone yields to the nips' traction by tens of um (the sheet then
    # yaws about the weld). Made heavy (its weight compensated), it holds the whole chain,
    # whose hinges are exact joints in the plane.
    root.gravcomp = 1.0
    strip = spec.geom(strip_geom(0))
    strip.mass = CARRIAGE_MASS_KG
    body = spec.worldbody.add_body(name=CARRIAGE, pos=list(root.pos), quat=list(root.quat))
    body.add_joint(name=CARRIAGE, type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0.0, 1.0, 0.0])
    body.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.01, 0.01, 0.01], mass=CARRIAGE_MASS_KG,
                  contype=0, conaffinity=0, group=3)  # fmt: skip
    spec.add_actuator(name=CARRIAGE, target=CARRIAGE, trntype=mujoco.mjtTrn.mjTRN_JOINT,
                      biastype=mujoco.mjtBias.mjBIAS_AFFINE, gainprm=[CARRIAGE_KV] + [0.0] * 9,
                      biasprm=[0.0, 0.0, -CARRIAGE_KV] + [0.0] * 7)  # fmt: skip
    # As rigid as MuJoCo's soft constraints go: the stiffest reference (2 h) at an impedance
    # of 0.9999 (a constraint of the default 0.9 gives way under the nips' traction: the
    # creepage then dips by 8 % while the traction builds).
    stiff = {"solref": [2.0 * h, 1.0], "solimp": [0.9999, 0.9999, 0.001, 0.5, 2.0]}
    spec.add_equality(
        type=mujoco.mjtEq.mjEQ_WELD,
        name1=CARRIAGE,
        name2=strip_body(0),
        objtype=mujoco.mjtObj.mjOBJ_BODY,
        active=False,
        **stiff,
    )
    for side in SIDES:
        spec.add_equality(type=mujoco.mjtEq.mjEQ_JOINT, name1=f"{side}_roll_joint",
                          name2=CARRIAGE, objtype=mujoco.mjtObj.mjOBJ_JOINT, active=False,
                          **stiff)  # fmt: skip
        spec.add_equality(
            type=mujoco.mjtEq.mjEQ_JOINT,
            name1=f"{side}_steer_joint",
            objtype=mujoco.mjtObj.mjOBJ_JOINT,
            active=False,
            **stiff,
        )


class _Rig:
    """The step rig engaged on a settled plant: the sheet moving at V, the wheels rolling at
    (1 + xi) V / r on it and steered by psi, all held by the fixtures (`_with_carriage`)."""

    def __init__(self, plant: Any, speed: float) -> None:
        import mujoco

        m, d = plant.model, plant.data
        self.plant, self.speed = plant, speed
        self.r = plant.scenario.mechanism.wheel_radius_m
        joint, act = mujoco.mjtObj.mjOBJ_JOINT, mujoco.mjtObj.mjOBJ_ACTUATOR
        self.carriage_qpos = int(m.jnt_qposadr[mujoco.mj_name2id(m, joint, CARRIAGE)])
        # The weld holds the sheet's root where the settle left it: its anchor at the root's
        # origin, expressed in the carriage's frame, and the relative orientation now
        # (eq_data: anchor on body 2, anchor on body 1, relative quaternion, torque scale).
        carriage, root = m.eq_obj1id[0], m.eq_obj2id[0]
        offset = d.xmat[carriage].reshape(3, 3).T @ (d.xpos[root] - d.xpos[carriage])
        relative = np.zeros(4)
        inverse = np.zeros(4)
        mujoco.mju_negQuat(inverse, d.xquat[carriage])
        mujoco.mju_mulQuat(relative, inverse, d.xquat[root])
        m.eq_data[0, :11] = [0.0, 0.0, 0.0, *offset, *relative, 1.0]
        d.eq_active[:] = 1
        d.qvel[int(m.jnt_dofadr[mujoco.mj_name2id(m, joint, CARRIAGE)])] = speed
        d.ctrl[mujoco.mj_name2id(m, act, CARRIAGE)] = speed
        self.set(0.0, 0.0)

    def set(self, xi: float, psi: float) -> None:
        """From now on the wheels roll at (1 + xi) V / r (creepage xi along the heading) and
        are both steered by psi (creepage sin psi across it: both pull the sheet towards +x,
        against the carriage, which holds it in tension; toed in they would compress the
        sheet between them into a ruck); the rolling angles stay continuous."""
        import mujoco

        plant, m, d = self.plant, self.plant.model, self.plant.data
        travel = d.qpos[self.carriage_qpos] - m.qpos0[self.carriage_qpos]
        w = (1.0 + xi) * self.speed / self.r
        steer = np.array([psi, psi])
        for k, nip in enumerate(plant.ids.nips):
            # eq_data[:5] is the polynomial joint1 - joint1_0 = a0 + a1 (joint2 - joint2_0).
            roll = d.qpos[nip.roll_qpos] - m.qpos0[nip.roll_qpos]
            rate = w / self.speed  # rad per m the carriage travels
            m.eq_data[1 + 2 * k, :5] = [roll - rate * travel, rate, 0.0, 0.0, 0.0]
            m.eq_data[2 + 2 * k, :5] = [steer[k] - m.qpos0[nip.steer_qpos], 0.0, 0.0, 0.0, 0.0]
            d.qpos[nip.steer_qpos] = steer[k]
            d.qvel[nip.roll_dof] = w
        plant.hold(np.array([w, w]), steer)
        mujoco.mj_forward(m, d)
        plant.nips.update(d)


@dataclass(frozen=True)
class StepResponse:
    """A rolling nip's traction after a step in creepage (`step_response`)."""

    direction: str
    speed_m_s: float
    relaxation_length_m: float  # the scenario's sigma in that direction
    expected_response_time_s: float  # sigma / V
    response_time_s: float  # to 63.2 % of the steady traction's change, measured
    solver_lag_s: (
        float  # the realised law's own lag beyond sigma / V (`twin.plants.mujoco.nip_law`)
    )
    steady_force_n: float  # per nip, the mean over the last response time
    steady_creepage: float  # per nip, measured at the contact point
    creep_coefficient_n: float
    time_s: FloatArray  # (n,)
    force_n: FloatArray  # (n,) per nip (the mean of the two)
    creepage: FloatArray  # (n,)


def step_response(scenario: Scenario, direction: str) -> StepResponse:
    """The law's dynamics on the twin: the scenario's nips roll on a sheet held at the rolling
    speed V by the rig's carriage; at `STEP_AT_S` the creepage steps from 0 to xi, K xi =
    `STEP_CONE_FRACTION` mu N (along: both wheels rolling (1 + xi) V / r; across: both
    steered by asin(xi)). The traction follows (sigma / V) dF/dt + F = K xi:
    `response_time_s`, to 63.2 % of its steady change, is sigma / V plus the realised law's own
    lag (`solver_lag_s`)."""
    from twin.plants.mujoco.plant import MujocoPlant

    if direction not in DIRECTIONS:
        raise ConfigError(f"direction must be one of {list(DIRECTIONS)}, got {direction!r}")
    if scenario.contact.creep.value != "physical":
        raise ConfigError("twin traction --step measures the physical creep law: "
                          "contact.creep = 'physical'")  # fmt: skip
    rig = rig_scenario(scenario)
    j = DIRECTIONS.index(direction)
    k = rig.contact.creep_coefficients_n()[j]
    sigma = rig.contact.relaxation_lengths_m()[j]
    speed, r = rig.initial.speed_m_s, rig.mechanism.wheel_radius_m
    xi = STEP_CONE_FRACTION * rig.contact.cone_n / k
    plant = MujocoPlant(rig, extend=_with_carriage)
    fixture = _Rig(plant, speed)
    period = rig.simulation.control_period_s
    tau = sigma / speed
    n = round((STEP_AT_S + STEP_RESPONSE_TIMES * tau) / period)
    times, forces, creep = [], [], []
    t_step = math.nan
    for _ in range(n):
        if math.isnan(t_step) and plant.time_s >= STEP_AT_S - 0.5 * period:
            t_step = plant.time_s  # the step acts from here
            if direction == "along":
                fixture.set(xi, 0.0)
            else:
                fixture.set(0.0, math.asin(xi))
        meas = plant.step(np.zeros(4), period)
        rolling = r * np.abs(meas.pdot[4:6])
        if direction == "along":
            f, v = meas.nips.traction_along_n, meas.nips.slip_along_m_s
        else:
            f, v = meas.nips.traction_across_n, meas.nips.slip_across_m_s
        times.append(meas.time_s)
        forces.append(float(np.mean(f)))
        creep.append(float(np.mean(-v / rolling)))
    t, f_n, xi_t = np.array(times), np.array(forces), np.array(creep)
    before = f_n[t <= t_step + 1e-12][-1]
    last = t >= t[-1] - tau
    steady = float(np.mean(f_n[last]))
    target = before + (1.0 - math.exp(-1.0)) * (steady - before)
    i = int(np.flatnonzero((t > t_step) & ((f_n - target) * np.sign(steady - before) >= 0))[0])
    t63 = t[i - 1] + (target - f_n[i - 1]) / (f_n[i] - f_n[i - 1]) * (t[i] - t[i - 1])
    return StepResponse(
        direction=direction,
        speed_m_s=speed,
        relaxation_length_m=sigma,
        expected_response_time_s=tau,
        response_time_s=float(t63 - t_step),
        solver_lag_s=plant.nips.solver_lag_s(speed),
        steady_force_n=steady,
        steady_creepage=float(np.mean(xi_t[last])),
        creep_coefficient_n=k,
        time_s=t - t_step,
        force_n=f_n,
        creepage=xi_t,
    )


def write_step(scenario: Scenario, direction: str, out_dir: Path) -> dict[str, Any]:
    """Run the step rig (`step_response`) and write step.json and step.png into out_dir."""
    r = step_response(scenario, direction)
    result = {
        "scenario": scenario.name,
        "direction": direction,
        "speed_m_s": r.speed_m_s,
        "relaxation_length_m": r.relaxation_length_m,
        "expected_response_time_s": r.expected_response_time_s,
        "response_time_s": r.response_time_s,
        "solver_lag_s": r.solver_lag_s,
        "steady_force_n": r.steady_force_n,
        "steady_creepage": r.steady_creepage,
        "creep_coefficient_n": r.creep_coefficient_n,
        "timestep_s": scenario.simulation.timestep_s,
        "time_s": r.time_s.tolist(),
        "force_n": r.force_n.tolist(),
        "creepage": r.creepage.tolist(),
    }
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "step.json").write_text(json_text(result) + "\n", encoding="utf-8")
    _step_figure(r, scenario.name, out_dir / "step.png")
    return result


def _step_figure(r: StepResponse, name: str, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t_ms = r.time_s * 1e3
    after = r.time_s >= 0.0
    tau = r.expected_response_time_s
    law = r.steady_force_n * (1.0 - np.exp(-r.time_s[after] / tau))
    fig, (ax, bx) = plt.subplots(2, 1, figsize=(6.4, 5.0), sharex=True,
                                 gridspec_kw={"height_ratios": (3, 1)})  # fmt: skip
    ax.plot(t_ms, r.force_n, "-", color="C0", lw=1.5, label="twin: traction per nip")
    ax.plot(t_ms[after], law, "--", color="k", lw=1,
            label=f"law: F (1 - exp(-t V / sigma)), sigma / V = {tau * 1e3:.3g} ms")  # fmt: skip
    ax.axvline(r.response_time_s * 1e3, color="C3", lw=0.8,
               label=f"63 % at {r.response_time_s * 1e3:.3g} ms")  # fmt: skip
    ax.set_ylabel(f"traction {r.direction} the heading [N]")
    ax.set_title(
        f"{name}: creepage step {r.direction}, V = {r.speed_m_s:g} m/s, "
        f"sigma = {r.relaxation_length_m * 1e3:.3g} mm, K = {r.creep_coefficient_n:.4g} N",
        fontsize=9,
    )
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    bx.plot(t_ms, r.creepage * 100, color="C1", lw=1.2)
    bx.set_ylabel("creepage [%]")
    bx.set_xlabel("time after the step [ms]")
    bx.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_traction(scenario: Scenario, direction: str, out_dir: Path) -> dict[str, Any]:
    """Run the rig and write traction.json and traction.png into out_dir."""
    points = traction_curve(scenario, direction)
    along, across = scenario.contact.creep_coefficients_n()
    k = along if direction == "along" else across
    result = {
        "scenario": scenario.name,
        "direction": direction,
        "creep": scenario.contact.creep.value,
        "creep_coefficient_n": k,
        "mu_n": scenario.contact.cone_n,
        "speed_m_s": scenario.initial.speed_m_s,
        "timestep_s": scenario.simulation.timestep_s,
        "points": [
            {
                "force_n": p.force_n,
                "creepage": p.creepage,
                "sliding": p.sliding,
                "load_n": p.load_n,
                "normal_n": p.normal_n,
            }
            for p in points
        ],
    }
    out_dir.mkdir(parents=True, exist_ok=True)
    # A nip that let go has no force or creepage: null in the file.
    (out_dir / "traction.json").write_text(json_text(result) + "\n", encoding="utf-8")
    _figure(result, out_dir / "traction.png")
    return result


def _figure(result: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    k, mu_n = result["creep_coefficient_n"], result["mu_n"]
    pts = [p for p in result["points"] if p["creepage"] is not None and p["force_n"] is not None]
    xi = np.array([p["creepage"] for p in pts])
    f = np.array([p["force_n"] for p in pts])
    slid = np.array([p["sliding"] for p in pts], dtype=bool)
    law_x = np.linspace(0.0, max(1.3 * mu_n / k, float(np.max(np.abs(xi), initial=0.0))), 200)
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    ax.plot(law_x * 100, np.minimum(k * law_x, mu_n), "k-", lw=1,
            label=f"law: K x creepage, K = {k:.4g} N, up to mu N = {mu_n:.3g} N")  # fmt: skip
    ax.plot(xi[~slid] * 100, f[~slid], "o", label="twin: sticking")
    ax.plot(xi[slid] * 100, f[slid], "x", color="C3", label="twin: sliding")
    ax.set_xlabel(f"creepage {result['direction']} the heading [%]")
    ax.set_ylabel("tangential force per nip [N]")
    ax.set_title(
        f"Traction curve ({result['creep']} creep), V = {result['speed_m_s']:g} m/s, "
        f"h = {result['timestep_s']:g} s",
        fontsize=9,
    )
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
