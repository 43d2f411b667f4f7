"""The analytic plant: the paper's 16-state model (eq 17) as a simulated mechanism.

State ``[p (8), pdot (8)]``; input u = wheel accelerations (J eta_dot = u, eq 14). It offers
the plant interface the loop uses with any plant (`initial_state`, `observe`, `step` under a
held command) and the closed-loop right-hand side `closed_loop_rhs`, which evaluates the
controller's law inside the ODE as the paper's own (continuous-time) simulation does. The
command is a value handed in by the loop; this module imports no controller.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from twin.config import InitialState
from twin.model import DELTA, PHI, PHI1, PHI2, NipModel, Num, X, Y, eq17_top

FloatArray = NDArray[np.float64]
N_STATE = 16


class ControlLaw(Protocol):
    """What the closed loop needs of a controller: its law as a kernel (see `twin.model`)."""

    def law(self, t: float, p: Sequence[Num], pdot: Sequence[Num], z1: Num, z2: Num,
            c1: Num, s1: Num, c2: Num, s2: Num) -> tuple[Num, ...]: ...  # fmt: skip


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
        """Advance by dt with u held (a sampled-data loop): classical RK4 on eq 17.

        Without the controller in the loop eq 17 is not stiff: its time scales are those of
        the wheel motion, so one RK4 step per control period is accurate.
        """
        f = self.derivative
        k1 = f(state, u)
        k2 = f(state + 0.5 * dt * k1, u)
        k3 = f(state + 0.5 * dt * k2, u)
        k4 = f(state + dt * k3, u)
        return state + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)

    @staticmethod
    def split(state: FloatArray) -> tuple[FloatArray, FloatArray]:
        """(p, pdot) views of a state (..., 16)."""
        return state[..., :8], state[..., 8:]

    def closed_loop_rhs(self, law: ControlLaw) -> Callable[[float, FloatArray], FloatArray]:
        """f(t, X) for X = [p, pdot, z1, z2]: eq 17 under the law's u, plus the law's filter.

        The hot path of the analytic run: Python floats and the model's kernels, no small
        numpy arrays (a numpy-array evaluation costs about 80 us, this about 15 us).
        """
        md = self.model
        b, r, sg = md.nip_half_span_m, md.wheel_radius_m, md.sigma
        cos, sin = math.cos, math.sin

        def rhs(t: float, state: FloatArray) -> FloatArray:
            s = state.tolist()
            p, pdot = s[:8], s[8:16]
            c1, s1 = cos(p[PHI1]), sin(p[PHI1])
            c2, s2 = cos(p[PHI2]), sin(p[PHI2])
            out = law.law(t, p, pdot, s[16], s[17], c1, s1, c2, s2)
            top = eq17_top(b, r, sg, p, pdot, out[0], out[1], c1, s1, c2, s2)
            return np.array([*pdot, *top, out[0], out[1], out[2], out[3], out[10], out[11]])

        return rhs
