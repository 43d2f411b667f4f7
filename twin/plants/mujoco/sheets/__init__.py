"""The simulated sheet, one interface whatever its model (`SheetModel`): each model is one
module holding its builder (`add_to`: the sheet into the scenario's MjSpec) and its reader
(pose, the material under a point, its buckle, its contacts, loads on it).

- `twin.plants.mujoco.sheets.strips`: hinged rigid strips (`StripSheet`);
- `twin.plants.mujoco.sheets.shell`: a flexcomp shell (`ShellSheet`);
- `twin.plants.mujoco.sheets.layout`: what both share (the layout under the nips, C, the initial
  arch).

A new sheet model is a module with a class like these and an entry in `SHEET_MODELS`.
"""

from __future__ import annotations

from typing import Protocol

import mujoco
import numpy as np
from numpy.typing import NDArray

from twin.config import Scenario, SheetKind
from twin.plants.mujoco.sheets.shell import ShellSheet
from twin.plants.mujoco.sheets.strips import StripSheet

FloatArray = NDArray[np.float64]


class SheetModel(Protocol):
    """A sheet model: built into a spec, then read from the simulation's data."""

    bodies: NDArray[np.int_]

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, scenario: Scenario) -> None: ...

    @staticmethod
    def add_to(spec: mujoco.MjSpec, scenario: Scenario) -> mujoco.MjSpec:
        """The spec with this sheet in it (possibly a new spec)."""
        ...

    def set_velocity(self, vx: float, vy: float) -> None: ...

    def pose(self) -> tuple[FloatArray, float, FloatArray, float]:
        """(C in world, phi, C's velocity, phidot)."""
        ...

    def material_at(self, point: FloatArray) -> tuple[FloatArray, FloatArray]:
        """(u, v) of the sheet under a world point, and that material point's velocity."""
        ...

    def top_at(self, point: FloatArray) -> float: ...

    def touches(self, contact: mujoco.MjContact) -> NDArray[np.bool_]:
        """(ncon,) which of the data's contacts involve the sheet."""
        ...

    def section(self) -> FloatArray: ...

    def buckle_height(self) -> float: ...

    def apply_load(self, force_n: FloatArray) -> None: ...

    def apply_drag(self, drag_n: float) -> None: ...


#: The sheet models by `[sheet] kind`.
SHEET_MODELS: dict[SheetKind, type[StripSheet] | type[ShellSheet]] = {
    SheetKind.STRIPS: StripSheet,
    SheetKind.SHELL: ShellSheet,
}


def sheet_model(kind: SheetKind) -> type[StripSheet] | type[ShellSheet]:
    return SHEET_MODELS[kind]


__all__ = ["SHEET_MODELS", "SheetModel", "ShellSheet", "StripSheet", "sheet_model"]
