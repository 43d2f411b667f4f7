"""The twin's accountable side-by-side: the paper's no-slip kinematics (eqs 9-12) and the slip
reconstruction, integrated beside the MuJoCo twin from its own measured wheels.

Pure kinematics on the analytic model (`twin.core.model.sheet_rates`); it knows no simulator and no
controller, so the plant that owns it (`twin.plants.mujoco.plant.MujocoPlant`) and the studies
share it.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from twin.core.integrate import rk4_step
from twin.core.model import NipModel, sheet_rates

FloatArray = NDArray[np.float64]


class SideBySide:
    """The twin's accountable side-by-side: from the twin's state at t = 0, the paper's no-slip
    kinematics (`analytic`) and the same kinematics plus the measured contact slip
    (`reconstruction`), both driven by the measured wheels held first-order between samples.
    What the twin departs from `analytic` is the no-slip assumption's error; what it departs
    from `reconstruction` is what the measured slip does not account for."""

    def __init__(self, model: NipModel, meas: Any, period_s: float) -> None:
        self.model, self.period_s = model, period_s
        self.analytic = meas.p[:4].copy()
        self.reconstruction = meas.p[:4].copy()
        self.steer = meas.p[6:8].copy()

    def advance(self, meas: Any, rates: Any) -> None:
        """Integrate both over the sample interval that ends at `meas`, with the interval's
        mean rates (`MujocoPlant.period_mean`)."""
        m, dt, steer = self.model, self.period_s, meas.p[6:8]
        self.analytic = kinematics_step(m, self.analytic, self.steer, steer, rates, dt, False)
        self.reconstruction = kinematics_step(
            m, self.reconstruction, self.steer, steer, rates, dt, True
        )
        self.steer = steer.copy()


def kinematics_step(model: NipModel, q: FloatArray, steer_start: FloatArray,
                    steer_end: FloatArray, rates: Any, dt: float,
                    with_slip: bool) -> FloatArray:  # fmt: skip
    """One RK4 step of the sheet's (x, y, phi, delta) over a sample interval.

    Without slip, the paper's no-slip kinematics (eqs 9-12): the nips at (-b, 0) and (b, 0)
    carry the sheet at r th_k dot along their headings, with the steering angles first-order
    held between the samples and the rolling rates at their means over the interval's physics
    steps. With slip, the twin's reconstruction: the nips at their measured contact points
    carry it at the wheel-side velocity there plus the measured slip, at their interval means
    (`twin.plants.mujoco.plant.PeriodMean`)."""
    b, r, sg = model.nip_half_span_m, model.wheel_radius_m, model.sigma
    if with_slip:
        (x1, y1), (x2, _) = rates.contact_xy_m
        v = rates.material_velocity_m_s.ravel()

        def moving(t: float, p: FloatArray) -> FloatArray:
            x, y, d = float(p[0]), float(p[1]), float(p[3])
            return np.array(sheet_rates(sg, x, y, d, x1, y1, x2, v[0], v[1], v[2], v[3]))

        return rk4_step(moving, 0.0, q, dt)

    speed = [r * float(w) for w in rates.roll_rate_rad_s]

    def rolling(t: float, p: FloatArray) -> FloatArray:
        f = t / dt
        v = np.empty(4)
        for k in range(2):
            a = (1.0 - f) * steer_start[k] + f * steer_end[k]
            v[2 * k], v[2 * k + 1] = speed[k] * math.sin(a), speed[k] * math.cos(a)
        x, y, d = float(p[0]), float(p[1]), float(p[3])
        return np.array(sheet_rates(sg, x, y, d, -b, 0.0, b, v[0], v[1], v[2], v[3]))

    return rk4_step(rolling, 0.0, q, dt)
