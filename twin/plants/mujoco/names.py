"""Every MJCF name the code touches, in one place; resolved to ids once at load time.

Wheel k of the paper is `SIDES[k - 1]`: wheel 1 is the left nip (x = -b), wheel 2 the right.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco

from twin.core.errors import ModelError

SIDES = ("left", "right")
SHEET_ROOT = "sheet"
SHEET_JOINT = "sheet_joint"
PLATEN = "platen"


def strip_body(i: int) -> str:
    return SHEET_ROOT if i == 0 else f"sheet_{i}"


def strip_geom(i: int) -> str:
    return f"sheet_strip_{i}"


def strip_support(i: int, j: int) -> str:
    return f"sheet_support_{i}_{j}"


def strip_hinge(i: int) -> str:
    return f"sheet_hinge_{i}"


def resolve_id(model: mujoco.MjModel, kind: mujoco.mjtObj, name: str) -> int:
    index = mujoco.mj_name2id(model, kind, name)
    if index < 0:
        raise ModelError(f"the model has no {kind.name.removeprefix('mjOBJ_').lower()} {name!r}")
    return int(index)


@dataclass(frozen=True)
class NipIds:
    """Ids of one nip assembly."""

    carriage_qpos: int
    carriage_dof: int
    steer_qpos: int
    steer_dof: int
    roll_qpos: int
    roll_dof: int
    wheel_body: int
    wheel_geom: int
    idler_geom: int
    nip_force: int
    drive: int
    steer: int
    steer_rate: int
    drive_torque: int
    steer_torque: int


@dataclass(frozen=True)
class ModelIds:
    """Ids of the mechanism and the platen (the sheet's are resolved by
    `twin.plants.mujoco.sheets`)."""

    nips: tuple[NipIds, NipIds]
    platen: int

    @classmethod
    def resolve(cls, model: mujoco.MjModel) -> ModelIds:
        """Look every name up; a missing one raises `ModelError` naming it."""
        j, b, g, a = (mujoco.mjtObj.mjOBJ_JOINT, mujoco.mjtObj.mjOBJ_BODY,
                      mujoco.mjtObj.mjOBJ_GEOM, mujoco.mjtObj.mjOBJ_ACTUATOR)  # fmt: skip
        nips = []
        for side in SIDES:
            carriage = resolve_id(model, j, f"{side}_carriage_joint")
            steer = resolve_id(model, j, f"{side}_steer_joint")
            roll = resolve_id(model, j, f"{side}_roll_joint")
            nips.append(
                NipIds(
                    carriage_qpos=int(model.jnt_qposadr[carriage]),
                    carriage_dof=int(model.jnt_dofadr[carriage]),
                    steer_qpos=int(model.jnt_qposadr[steer]),
                    steer_dof=int(model.jnt_dofadr[steer]),
                    roll_qpos=int(model.jnt_qposadr[roll]),
                    roll_dof=int(model.jnt_dofadr[roll]),
                    wheel_body=resolve_id(model, b, f"{side}_wheel"),
                    wheel_geom=resolve_id(model, g, f"{side}_wheel"),
                    idler_geom=resolve_id(model, g, f"{side}_idler"),
                    nip_force=resolve_id(model, a, f"{side}_nip_force"),
                    drive=resolve_id(model, a, f"{side}_drive"),
                    steer=resolve_id(model, a, f"{side}_steer"),
                    steer_rate=resolve_id(model, a, f"{side}_steer_rate"),
                    drive_torque=resolve_id(model, a, f"{side}_drive_torque"),
                    steer_torque=resolve_id(model, a, f"{side}_steer_torque"),
                )
            )
        return cls(nips=(nips[0], nips[1]), platen=resolve_id(model, g, PLATEN))
