"""The analytic plant: the paper's 16-state model (eq 17) as a simulated mechanism.

State ``[p (8), pdot (8)]``; input u = wheel accelerations (J eta_dot = u, eq 14). It offers
the plant interface the loop uses with any plant (`initial_state`, `derivative`, `step` under
a held command). The command is a value handed in by the loop; this module imports no
controller. The continuous-time closed loop (the controller inside the ODE, as the paper
simulates it) is composed in `twin.closed_loop`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from twin.config import InitialState
from twin.integrate import rk4_step
from twin.model import DELTA, PHI, NipModel, X, Y

FloatArray = NDArray[np.float64]
N_STATE = 16


class AnalyticPlant:
    """Eq 17 for one mechanism and buckle convention."""

    def __init__(self, model: NipModel) -> None:
        self.model = model

    def initial_state(self, initial: InitialState) -> FloatArray:
        """[p, pdot] at t = 0: wheels unsteered (phi_k = phi_k_dot = 0) and rolling at V/r.

        pdot = G(p) eta (eq 13), so the state starts on the constraint manifold.
        """
        p = np.zeros(8)
        p[X], p[Y], p[PHI], p[DELTA] = initial.x_m, initial.y_m, initial.phi_rad, initial.delta_m
        w = initial.speed_m_s / self.model.wheel_radius_m
        pdot = self.model.velocities(p, np.array([w, w, 0.0, 0.0]))
        return np.concatenate([p, pdot])

    def derivative(self, state: FloatArray, u: FloatArray) -> FloatArray:
        return self.model.state_derivative(state, u)

    def step(self, state: FloatArray, u: FloatArray, dt: float) -> FloatArray:
        """Advance by dt with u held (a sampled-data loop): one classical RK4 step of eq 17.

        Without the controller in the loop eq 17 is not stiff: its time scales are those of
        the wheel motion, so one RK4 step per control period is accurate.
        """
        return rk4_step(lambda _t, x: self.derivative(x, u), 0.0, state, dt)
