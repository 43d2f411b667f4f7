"""Every MJCF name the code touches, in one place; resolved to ids once at load time.

Wheel k of the paper is `SIDES[k - 1]`: wheel 1 is the left nip (x = -b), wheel 2 the right.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from twin.errors import ModelError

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


def _id(model: mujoco.MjModel, kind: mujoco.mjtObj, name: str) -> int:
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
    nips: tuple[NipIds, NipIds]
    sheet_qpos: int  # free joint: position (3) then quaternion (4)
    sheet_dof: int
    strip_bodies: np.ndarray  # (n_strips,) body ids, left to right
    strip_geoms: np.ndarray  # (n_strips,)
    platen: int

    @classmethod
    def resolve(cls, model: mujoco.MjModel, n_strips: int) -> ModelIds:
        """Look every name up; a missing one raises `ModelError` naming it."""
        j, b, g, a = (mujoco.mjtObj.mjOBJ_JOINT, mujoco.mjtObj.mjOBJ_BODY,
                      mujoco.mjtObj.mjOBJ_GEOM, mujoco.mjtObj.mjOBJ_ACTUATOR)  # fmt: skip
        nips = []
        for side in SIDES:
            carriage = _id(model, j, f"{side}_carriage_joint")
            steer = _id(model, j, f"{side}_steer_joint")
            roll = _id(model, j, f"{side}_roll_joint")
            nips.append(
                NipIds(
                    carriage_qpos=int(model.jnt_qposadr[carriage]),
                    carriage_dof=int(model.jnt_dofadr[carriage]),
                    steer_qpos=int(model.jnt_qposadr[steer]),
                    steer_dof=int(model.jnt_dofadr[steer]),
                    roll_qpos=int(model.jnt_qposadr[roll]),
                    roll_dof=int(model.jnt_dofadr[roll]),
                    wheel_body=_id(model, b, f"{side}_wheel"),
                    wheel_geom=_id(model, g, f"{side}_wheel"),
                    idler_geom=_id(model, g, f"{side}_idler"),
                    nip_force=_id(model, a, f"{side}_nip_force"),
                    drive=_id(model, a, f"{side}_drive"),
                    steer=_id(model, a, f"{side}_steer"),
                    steer_rate=_id(model, a, f"{side}_steer_rate"),
                    drive_torque=_id(model, a, f"{side}_drive_torque"),
                    steer_torque=_id(model, a, f"{side}_steer_torque"),
                )
            )
        sheet = _id(model, j, SHEET_JOINT)
        return cls(
            nips=(nips[0], nips[1]),
            sheet_qpos=int(model.jnt_qposadr[sheet]),
            sheet_dof=int(model.jnt_dofadr[sheet]),
            strip_bodies=np.array([_id(model, b, strip_body(i)) for i in range(n_strips)]),
            strip_geoms=np.array([_id(model, g, strip_geom(i)) for i in range(n_strips)]),
            platen=_id(model, g, PLATEN),
        )
