"""Builds the MuJoCo model of a scenario: `models/scene.xml` (which includes the mechanism,
`models/nips.xml`) sized from the scenario, plus the generated sheet and the nip idlers.

The sheet (`strips`): MuJoCo 4 removed `composite` and the cable plugin, so the sheet is built
here as a chain of N rigid strips, each as long as the sheet (along travel, y) and W/N wide,
hinged to its neighbour about y. The paper's buckle is a bending across the nips (in the x-z
plane) with the sheet "transversally stiff" (Sec. II): the strips are exactly that. Hinge
stiffness from plate bending: a plate of bending rigidity D = E t^3 / (12 (1 - nu^2)) bent to
curvature kappa carries a moment D kappa per unit length; a hinge between strips w apart
turned by theta approximates kappa = theta / w over the strip length L, so
k_hinge = D L / w.

Each strip has a box (what the wheels and idlers touch) and small spheres under it (what the
platen touches: far fewer contacts than a box's four corners per strip).
"""

from __future__ import annotations

from collections.abc import Callable

import mujoco

from twin.config import CreepMode, Scenario, SheetKind
from twin.core.errors import ConfigError, ModelError
from twin.core.model_files import BOX_BITS, SCENE_XML
from twin.plants.mujoco.names import SIDES
from twin.plants.mujoco.sheets import sheet_model

#: MuJoCo's warning texts of this process, the latest last (at most `WARNING_TEXTS_KEPT`).
#: Handled here, not by MuJoCo's default handler, which would append them to MUJOCO_LOG.TXT in
#: the working directory: the twin reports every warning itself, naming it and the time
#: (`twin.plants.mujoco.plant.MujocoPlant` reads `mjData.warning` after every period).
WARNING_TEXTS: list[str] = []
WARNING_TEXTS_KEPT = 8


def _keep_warning(text: str) -> None:
    WARNING_TEXTS.append(text)
    del WARNING_TEXTS[:-WARNING_TEXTS_KEPT]


mujoco.set_mju_user_warning(_keep_warning)

#: A soft contact at the nips that is nearly rigid: impedance 0.99 -> 0.999 over 10 um.
NIP_SOLIMP = (0.99, 0.999, 1e-5, 0.5, 2.0)


def build_spec(scenario: Scenario) -> mujoco.MjSpec:
    """The composed model of a scenario (scene + mechanism + sheet + idlers) as an MjSpec."""
    try:
        spec = mujoco.MjSpec.from_file(str(SCENE_XML))
    except Exception as exc:  # mujoco raises a plain ValueError on bad XML
        raise ModelError(f"cannot load {SCENE_XML}: {exc}") from exc
    sim, contact, act = scenario.simulation, scenario.contact, scenario.actuation
    spec.option.timestep = sim.timestep_s
    spec.option.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{sim.integrator.upper()}")
    spec.option.cone = getattr(mujoco.mjtCone, f"mjCONE_{sim.cone.upper()}")
    spec.option.impratio = scenario_impratio(scenario)
    spec.option.solver = getattr(mujoco.mjtSolver, f"mjSOL_{sim.solver.upper()}")
    spec.option.iterations = sim.iterations
    spec.option.tolerance = sim.tolerance
    spec.option.noslip_iterations = sim.noslip_iterations
    if scenario.sheet.kind is SheetKind.STRIPS:
        # The nips' rows are rotated onto the wheels' headings in the dense Jacobian
        # (`twin.plants.mujoco.nip_law`); MuJoCo would go sparse past 60 dofs (41 at 30 strips).
        spec.option.jacobian = mujoco.mjtJacobian.mjJAC_DENSE

    b, r = scenario.mechanism.nip_half_span_m, scenario.mechanism.wheel_radius_m
    t = scenario.sheet.thickness_m
    solref = [contact.contact_timeconst_s, 1.0]
    for side, sign in zip(SIDES, (-1.0, 1.0), strict=True):
        # The wheel rests on the sheet, which rests on the idler whose top is the platen level.
        spec.body(f"{side}_carriage").pos = [sign * b, 0.0, t + r]
        wheel = spec.geom(f"{side}_wheel")
        wheel.size = [r, 0.0, 0.0]
        wheel.friction = [contact.wheel_friction, 0.0, 0.0]
        wheel.solref, wheel.solimp = solref, list(NIP_SOLIMP)
        spec.site(f"{side}_contact").pos = [0.0, 0.0, -r]
        ri = contact.idler_radius_m
        spec.worldbody.add_geom(
            name=f"{side}_idler", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[ri, 0, 0],
            pos=[sign * b, 0.0, -ri], contype=0, conaffinity=BOX_BITS, condim=1, priority=2,
            friction=[0, 0, 0], solref=solref, solimp=list(NIP_SOLIMP), rgba=[0.6, 0.6, 0.6, 1],
        )  # fmt: skip
        # The servo gains are nips.xml's (its default classes) unless [actuation] states one.
        if act.drive_kv is not None:
            spec.actuator(f"{side}_drive").gainprm[0] = act.drive_kv
            spec.actuator(f"{side}_drive").biasprm[2] = -act.drive_kv
        if act.steer_kp is not None:
            spec.actuator(f"{side}_steer").gainprm[0] = act.steer_kp
            spec.actuator(f"{side}_steer").biasprm[1] = -act.steer_kp
        if act.steer_kv is not None:
            spec.actuator(f"{side}_steer_rate").gainprm[0] = act.steer_kv
            spec.actuator(f"{side}_steer_rate").biasprm[2] = -act.steer_kv
        # The actuator carries the nip load less the assembly's weight (~1 N): for a load
        # lighter than the assembly it must lift, so its range spans both signs.
        nip = spec.actuator(f"{side}_nip_force")
        nip.ctrlrange = [-10.0 * contact.nip_force_n - 5.0, 5.0]
    spec.geom("platen").solref = solref
    return sheet_model(scenario.sheet.kind).add_to(spec, scenario)


def scenario_impratio(scenario: Scenario) -> float:
    """The impratio the model is built with: the scenario's, else 100 for MuJoCo's own soft
    friction and 1 for physical creep (which does not depend on it: the nip law sets its
    rows' regularisation itself, `twin.plants.mujoco.nip_law`)."""
    if scenario.simulation.impratio is not None:
        return scenario.simulation.impratio
    return 1.0 if scenario.contact.creep is CreepMode.PHYSICAL else 100.0


def compile_model(
    scenario: Scenario, extend: Callable[[mujoco.MjSpec], None] | None = None
) -> mujoco.MjModel:
    """The scenario's model; `extend` adds to its spec first (a rig's fixtures,
    `twin.experiments.traction`)."""
    try:
        spec = build_spec(scenario)
        if extend is not None:
            extend(spec)
        return spec.compile()
    except (ConfigError, ModelError):
        raise
    except Exception as exc:
        raise ModelError(f"the composed model does not compile: {exc}") from exc
