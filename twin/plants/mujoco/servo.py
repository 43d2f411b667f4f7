"""The wheels' servo targets, advanced as the paper's inputs (wheel accelerations) ask: one
kernel, run in Python by the plant (`twin.plants.mujoco.plant`) and compiled by its compiled
backend (`twin.plants.mujoco.compiled`)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from twin.core.kernel import kernel

FloatArray = NDArray[np.float64]


@kernel
def advance_targets(tg: FloatArray, u: FloatArray, h: float) -> None:
    """The servo targets (th1d_ref, th2d_ref, phi1_ref, phi2_ref, phi1d_ref, phi2d_ref) moved
    by one physics step h with the accelerations u held (the compiled backend compiles the same)."""
    tg[0] += u[0] * h
    tg[1] += u[1] * h
    tg[2] += tg[4] * h + 0.5 * u[2] * h * h
    tg[3] += tg[5] * h + 0.5 * u[3] * h * h
    tg[4] += u[2] * h
    tg[5] += u[3] * h
