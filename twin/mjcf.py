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

import math
from importlib import resources
from pathlib import Path

import mujoco
import numpy as np

from twin.config import CreepMode, Scenario, SheetKind
from twin.errors import ConfigError, ModelError
from twin.names import SHEET_JOINT, SIDES, strip_body, strip_geom, strip_hinge, strip_support


def _models_dir() -> Path:
    """The MJCF folder: `twin.models`, the package data an installed wheel carries
    (pyproject.toml maps it onto the repository's top-level models/), else models/ of the
    source checkout this module sits in (run without installing)."""
    try:
        # A namespace package (models/ has no __init__.py): files() is a MultiplexedPath,
        # whose children are real paths.
        scene = resources.files("twin.models") / "scene.xml"
        if scene.is_file():
            return Path(str(scene)).parent
    except ModuleNotFoundError:
        pass
    return Path(__file__).resolve().parents[1] / "models"


MODELS_DIR = _models_dir()
SCENE_XML = MODELS_DIR / "scene.xml"

#: Collision bits: wheels and idlers touch the strips' boxes, the platen their capsules.
BOX_BITS = 4
SUPPORT_BITS = 2
#: A soft contact at the nips that is nearly rigid: impedance 0.99 -> 0.999 over 10 um.
NIP_SOLIMP = (0.99, 0.999, 1e-5, 0.5, 2.0)


def bending_rigidity(scenario: Scenario) -> float:
    """D = E t^3 / (12 (1 - nu^2)), N m."""
    s = scenario.sheet
    return s.youngs_modulus_pa * s.thickness_m**3 / (12.0 * (1.0 - s.poisson_ratio**2))


def hinge_stiffness(scenario: Scenario) -> float:
    """k = D L / w, N m/rad, for strips w = W / N wide and L long."""
    s = scenario.sheet
    return bending_rigidity(scenario) * s.length_m / (s.width_m / s.n_strips)


def _sheet_layout(scenario: Scenario) -> tuple[np.ndarray, float, np.ndarray]:
    """World (x, y) of the root strip's centre, the sheet's yaw at t = 0, and the nips'
    material coordinates u (from the sheet's left edge), shape (2,).

    The sheet's reference point C (`reference_point_local`) is placed at the scenario's
    initial (x, y, phi). Raises `ConfigError` if the sheet does not lie under both nips.
    """
    sh, ini, b = scenario.sheet, scenario.initial, scenario.mechanism.nip_half_span_m
    c, s = math.cos(ini.phi_rad), math.sin(ini.phi_rad)
    rot = np.array([[c, -s], [s, c]])
    root = np.array([ini.x_m, ini.y_m]) - rot @ reference_point_local(scenario)[:2]
    w = sh.width_m / sh.n_strips
    u_nips = np.zeros(2)
    for k, x_nip in enumerate((-b, b)):
        # The nip point in the root strip's frame, then in sheet material coordinates.
        local = rot.T @ (np.array([x_nip, 0.0]) - root)
        u, v = local[0] + w / 2.0, local[1] + sh.length_m / 2.0  # from left and trailing edges
        if not (0.0 < u < sh.width_m and 0.0 < v < sh.length_m):
            raise ConfigError(
                f"at t = 0 nip {k + 1} (x = {x_nip:+.3f} m) is not on the sheet: it falls at "
                f"({u:.4f}, {v:.4f}) m from the sheet's left and trailing edges, outside "
                f"{sh.width_m} x {sh.length_m} m; move the sheet (initial.*) or resize it (sheet.*)"
            )
        u_nips[k] = u
    return root, ini.phi_rad, u_nips


def nip_material_u(scenario: Scenario) -> np.ndarray:
    """(2,) where the nips sit across the sheet at t = 0 (material u from its left edge)."""
    return _sheet_layout(scenario)[2]


def reference_point_local(scenario: Scenario) -> np.ndarray:
    """C in the root strip's frame: the centre line, `reference_from_leading_edge_m` behind
    the leading edge (+y is the direction of travel)."""
    sh = scenario.sheet
    w = sh.width_m / sh.n_strips
    return np.array(
        [sh.width_m / 2.0 - w / 2.0, sh.length_m / 2.0 - sh.reference_from_leading_edge_m, 0.0]
    )


def arch_height_m(scenario: Scenario, u_nips: np.ndarray) -> float:
    """Height of the raised-cosine arch over the span whose excess length is the scenario's
    initial buckle: delta = (pi h)^2 / (4 l) for z = h/2 (1 - cos(2 pi s / l))."""
    span = float(u_nips[1] - u_nips[0])
    return 2.0 / math.pi * math.sqrt(scenario.sheet.initial_buckle_m * span)


def arch_angles(scenario: Scenario, u_nips: np.ndarray) -> np.ndarray:
    """Initial hinge angles, shape (n - 1,): a raised-cosine arch between the nips' material
    coordinates (excess length `initial_buckle_m`), flat outside, with zero slope at the nips
    (as a sheet clamped in a nip takes); gravity then settles it into a ruck (the plant's
    reset). Each strip's tilt is the chord of the arch over its width, so the heights close
    exactly: the sheet is at platen level at both nips."""
    sh = scenario.sheet
    n, w = sh.n_strips, sh.width_m / sh.n_strips
    edges = np.arange(n + 1) * w
    u1, u2 = u_nips
    inside = (edges > u1) & (edges < u2)
    height = arch_height_m(scenario, u_nips)
    z = np.where(inside, 0.5 * height * (1.0 - np.cos(2 * np.pi * (edges - u1) / (u2 - u1))), 0.0)
    tilt = np.arcsin(np.diff(z) / w)  # (n,) each strip's angle up from the platen
    return -np.diff(tilt)  # a hinge turn about +y that lifts the next strip is negative


def shell_grid(scenario: Scenario) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The shell's vertices and triangles: material (u, v) (n, 2), world positions at t = 0
    (n, 3) (placed like the strips, in the same initial arch), and triangles (m, 3).

    Columns across: n_strips + 1 (vertex spacing = strip width); rows along: shell_rows.
    """
    sh = scenario.sheet
    nu, nv = sh.n_strips + 1, sh.shell_rows
    w = sh.width_m / sh.n_strips
    u = np.linspace(0.0, sh.width_m, nu)
    v = np.linspace(-sh.length_m / 2.0, sh.length_m / 2.0, nv)
    uu, vv = np.meshgrid(u, v, indexing="ij")  # (nu, nv)
    uv = np.stack([uu.ravel(), vv.ravel()], axis=1)
    root_xy, yaw, u_nips = _sheet_layout(scenario)
    c, s = math.cos(yaw), math.sin(yaw)
    local = np.stack([uv[:, 0] - w / 2.0, uv[:, 1]], axis=1)  # root strip's frame
    xy = root_xy + local @ np.array([[c, s], [-s, c]])
    u1, u2 = u_nips
    inside = (uv[:, 0] > u1) & (uv[:, 0] < u2)
    height = arch_height_m(scenario, u_nips)
    z = sh.thickness_m / 2.0 + np.where(
        inside, 0.5 * height * (1.0 - np.cos(2 * np.pi * (uv[:, 0] - u1) / (u2 - u1))), 0.0
    )
    points = np.column_stack([xy, z])
    tris = []
    for i in range(nu - 1):
        for j in range(nv - 1):
            a, b, cc, dd = i * nv + j, (i + 1) * nv + j, (i + 1) * nv + j + 1, i * nv + j + 1
            tris += [(a, b, cc), (a, cc, dd)]
    return uv, points, np.array(tris)


def _shell_xml(scenario: Scenario) -> str:
    """A flexcomp dim=2 shell: Saint Venant-Kirchhoff membrane plus Kirchhoff bending
    (elastic2d "both"), the sheet's E, nu and t. Its reference shape is its t = 0 shape (flexcomp
    has no separate rest shape), so unlike the strips its initial arch is unstressed."""
    sh, contact = scenario.sheet, scenario.contact
    _, points, tris = shell_grid(scenario)
    mass = sh.grammage_g_m2 * 1e-3 * sh.width_m * sh.length_m
    point_text = " ".join(f"{x:.9g}" for x in points.ravel())
    element_text = " ".join(str(int(i)) for i in tris.ravel())
    return (
        f'<flexcomp name="sheet" type="direct" dim="2" radius="{sh.thickness_m / 2.0:.9g}" '
        f'mass="{mass:.9g}" rgba="0.96 0.96 0.92 1" point="{point_text}" element="{element_text}">'
        f'<contact condim="3" selfcollide="none" contype="{BOX_BITS}" conaffinity="1" '
        f'friction="1 0 0" solref="{contact.contact_timeconst_s:.9g} 1"/>'
        f'<elasticity young="{sh.youngs_modulus_pa:.9g}" poisson="{sh.poisson_ratio:.9g}" '
        f'thickness="{sh.thickness_m:.9g}" elastic2d="both" damping="{sh.hinge_damping_s:.9g}"/>'
        '<edge equality="false"/></flexcomp>'
    )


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
        spec.actuator(f"{side}_drive").gainprm[0] = act.drive_kv
        spec.actuator(f"{side}_drive").biasprm[2] = -act.drive_kv
        spec.actuator(f"{side}_steer").gainprm[0] = act.steer_kp
        spec.actuator(f"{side}_steer").biasprm[1] = -act.steer_kp
        spec.actuator(f"{side}_steer_rate").gainprm[0] = act.steer_kv
        spec.actuator(f"{side}_steer_rate").biasprm[2] = -act.steer_kv
        # The actuator carries the nip load less the assembly's weight (~1 N): for a load
        # lighter than the assembly it must lift, so its range spans both signs.
        nip = spec.actuator(f"{side}_nip_force")
        nip.ctrlrange = [-10.0 * contact.nip_force_n - 5.0, 5.0]
    spec.geom("platen").solref = solref
    if scenario.sheet.kind is SheetKind.STRIPS:
        _add_sheet(spec, scenario)
        return spec
    # The shell goes in as MJCF: flexcomp expands points and elements into bodies, joints
    # and a flex at compile time, which is what its XML form is for.
    xml = spec.to_xml().replace("</worldbody>", _shell_xml(scenario) + "</worldbody>", 1)
    return mujoco.MjSpec.from_string(xml)


def _add_sheet(spec: mujoco.MjSpec, scenario: Scenario) -> None:
    sh = scenario.sheet
    n, t = sh.n_strips, sh.thickness_m
    w = sh.width_m / n
    density = sh.grammage_g_m2 * 1e-3 / t  # kg/m^3
    k = hinge_stiffness(scenario)
    root_xy, yaw, u_nips = _sheet_layout(scenario)
    body = spec.worldbody.add_body(
        name=strip_body(0), pos=[root_xy[0], root_xy[1], t / 2.0],
        quat=[math.cos(yaw / 2.0), 0.0, 0.0, math.sin(yaw / 2.0)],
    )  # fmt: skip
    body.add_freejoint(name=SHEET_JOINT)
    angles = arch_angles(scenario, u_nips)
    for i in range(n):
        if i > 0:
            body = body.add_body(name=strip_body(i), pos=[w, 0.0, 0.0])
            body.add_joint(
                name=strip_hinge(i), type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0.0, 1.0, 0.0],
                pos=[-w / 2.0, 0.0, 0.0], stiffness=k, damping=k * sh.hinge_damping_s,
                # Built arched (qpos0 = the arch), unstressed flat (springref 0): paper is flat.
                ref=angles[i - 1], springref=0.0,
            )  # fmt: skip
            body.quat = [math.cos(angles[i - 1] / 2.0), 0.0, math.sin(angles[i - 1] / 2.0), 0.0]
        body.add_geom(
            name=strip_geom(i), type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[w / 2.0, sh.length_m / 2.0, t / 2.0],
            density=density, friction=[1.0, 0.0, 0.0], condim=3, contype=BOX_BITS, conaffinity=0,
            rgba=[0.96, 0.96, 0.92, 1.0],
        )  # fmt: skip
        # Platen supports: one point per strip (it only needs to stop the strip turning about
        # its hinge) and, on the outer strips, one at each end too (they fix the sheet's
        # pitch): 34 contacts for 30 strips instead of a box's 120.
        ends = (-sh.length_m / 2.0 + t, sh.length_m / 2.0 - t)
        ys = (0.0, *ends) if i in (0, n - 1) else (0.0,)
        for j, y in enumerate(ys):
            body.add_geom(
                name=strip_support(i, j), type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[t / 2.0, 0, 0],
                pos=[0.0, y, 0.0], mass=0.0, contype=SUPPORT_BITS, conaffinity=0, condim=1, group=3,
            )  # fmt: skip


def scenario_impratio(scenario: Scenario) -> float:
    """The impratio the model is built with: the scenario's, else 100 for MuJoCo's own soft
    friction and 1 for physical creep (the plant raises it if the creep law needs more,
    `twin.nips.auto_impratio`)."""
    if scenario.simulation.impratio is not None:
        return scenario.simulation.impratio
    return 1.0 if scenario.contact.creep is CreepMode.PHYSICAL else 100.0


def compile_model(scenario: Scenario) -> mujoco.MjModel:
    try:
        return build_spec(scenario).compile()
    except (ConfigError, ModelError):
        raise
    except Exception as exc:
        raise ModelError(f"the composed model does not compile: {exc}") from exc


def export_xml(scenario: Scenario, path: Path) -> Path:
    """Write the composed model as one self-contained MJCF file (loads in MuJoCo alone), with
    the keyframe "start": the state the twin starts its runs from (nips loaded, the sheet
    settled in its ruck, the wheels rolling at V / r, the servo targets in ctrl), so that the
    exported model, reset to it, feeds the sheet in a viewer. Outside the twin its nips run
    on MuJoCo's own friction: the creep law is applied by `twin.nips` every step."""
    from twin.plant_mujoco import MujocoPlant  # the plant builds on this module

    plant = MujocoPlant(scenario)  # reset to t = 0 on construction
    spec = build_spec(scenario)
    spec.option.impratio = float(plant.model.opt.impratio)  # as the plant chose it
    d = plant.data
    spec.add_key(name="start", time=0.0, qpos=d.qpos.tolist(), qvel=d.qvel.tolist(),
                 ctrl=d.ctrl.tolist())  # fmt: skip
    spec.compile()
    path.write_text(spec.to_xml(), encoding="utf-8")
    return path
