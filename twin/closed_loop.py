"""The analytic closed loop, compiled: eq 17 driven by the paper's law, plus its DSC filter.

State ``X = [p (0:8), pdot (8:16), z (16:18)]`` (z: the DSC filter state, eq 24). The
right-hand side is composed of the model's and the controller's kernels, which numba compiles
into one function (`register_jitable`); the RK4 loop over it is compiled too, so a 0.4 s run
of 1600 steps costs about a millisecond instead of the ~60 ms of the same arithmetic
interpreted by CPython.

The plant's geometry and buckle convention (`plant`) are passed apart from the controller's
parameters (`PaperController.params`), so a controller built on one convention can drive a
plant with the other.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numba.extending import register_jitable
from numpy.typing import NDArray

from controllers.paper import MIN_ROLLING_SPEED_M_S, PaperController, paper_law, singular_error
from twin.errors import SimulationError
from twin.model import DELTA, PHI1, PHI2, TH1, TH2, NipModel, eq17_top

FloatArray = NDArray[np.float64]
N_CLOSED_LOOP = 18
# The compiled functions below carry no annotations: numba infers their types from the call.

#: Status codes of the compiled functions.
OK, WHEEL1_SINGULAR, WHEEL2_SINGULAR, NON_FINITE, COLLAPSED = 0, 1, 2, 3, 4


@register_jitable
def closed_loop_derivative(plant, params, t, s, out):
    """Write dX/dt at (t, s) into out; return a status (OK, or which wheel stopped rolling).

    plant = (b, r, sigma) of the plant; params = `PaperController.params`; s: the 18 states
    (a list of floats from Python, an array in compiled code).
    """
    p, pdot = s[0:8], s[8:16]
    r_ctl = params[1]
    if not r_ctl * abs(pdot[TH1]) >= MIN_ROLLING_SPEED_M_S:  # also catches nan
        return WHEEL1_SINGULAR
    if not r_ctl * abs(pdot[TH2]) >= MIN_ROLLING_SPEED_M_S:
        return WHEEL2_SINGULAR
    if not 2.0 * plant[0] + p[DELTA] > 0.0:  # the paper between the nips has zero length
        return COLLAPSED
    c1, s1 = math.cos(p[PHI1]), math.sin(p[PHI1])
    c2, s2 = math.cos(p[PHI2]), math.sin(p[PHI2])
    law = paper_law(params, t, p, pdot, s[16], s[17], c1, s1, c2, s2)
    top = eq17_top(plant[0], plant[1], plant[2], p, pdot, law[0], law[1], c1, s1, c2, s2)
    for i in range(8):
        out[i] = pdot[i]
    for i in range(4):
        out[8 + i] = top[i]
        out[12 + i] = law[i]  # J eta_dot = u (eq 14)
    out[16] = law[10]  # the filter's rate (eq 24)
    out[17] = law[11]
    return OK


@numba.njit(cache=True)
def _derivative(plant, params, t, x):
    out = np.empty(N_CLOSED_LOOP)
    status = closed_loop_derivative(plant, params, t, x, out)
    return out, status


@numba.njit(cache=True)
def _crossed_zero(x, stage):
    """Which wheel's rolling speed changed sign between the step's start and a stage (0: none).

    N is singular at zero speed; RK4 would step across that infinity unnoticed.
    """
    for k in range(2):
        if x[8 + TH1 + k] * stage[8 + TH1 + k] <= 0.0:
            return WHEEL1_SINGULAR + k
    return OK


@numba.njit(cache=True)
def _rk4(plant, params, x0, n_steps, h):
    """Fixed-step RK4; returns (states (n_steps + 1, 18), status, steps done, t and X of the
    offending stage).

    On a non-OK status the states are valid up to the last completed step (rows
    0..steps done) and the offending stage is reported for the error message.
    """
    n = x0.shape[0]
    states = np.empty((n_steps + 1, n))
    states[0] = x0
    k = np.empty((4, n))
    stage = np.empty(n)
    x = x0.copy()
    offsets = (0.0, 0.5, 0.5, 1.0)  # c_i of the classical tableau; a_i,i-1 = c_i
    for i in range(n_steps):
        t = i * h
        for s in range(4):
            if s == 0:
                stage[:] = x
            else:
                for j in range(n):
                    stage[j] = x[j] + offsets[s] * h * k[s - 1, j]
                crossed = _crossed_zero(x, stage)
                if crossed != OK:
                    return states, crossed, i, t + offsets[s] * h, stage.copy()
            status = closed_loop_derivative(plant, params, t + offsets[s] * h, stage, k[s])
            if status != OK:
                return states, status, i, t + offsets[s] * h, stage.copy()
        finite = True
        for j in range(n):
            x[j] += h / 6.0 * (k[0, j] + 2.0 * (k[1, j] + k[2, j]) + k[3, j])
            finite = finite and math.isfinite(x[j])
        if not finite:
            return states, NON_FINITE, i, t + h, x.copy()
        crossed = _crossed_zero(states[i], x)
        if crossed != OK:
            return states, crossed, i, t + h, x.copy()
        states[i + 1] = x
    return states, OK, n_steps, n_steps * h, x.copy()


class ClosedLoop:
    """The paper's controller on the analytic plant `plant_model` (by default its own)."""

    def __init__(self, controller: PaperController, plant_model: NipModel | None = None) -> None:
        md = controller.model if plant_model is None else plant_model
        self.controller = controller
        # Arrays, not tuples: numba checks a tuple argument's type element by element at every
        # call from Python (~100 us for 20 floats), an array's in well under a microsecond.
        self.plant = np.array([md.nip_half_span_m, md.wheel_radius_m, md.sigma])
        self.params = np.array(controller.params)

    def rhs(self, t: float, x: FloatArray) -> FloatArray:
        """dX/dt (compiled), for other integrators (e.g. scipy's solve_ivp)."""
        out, status = _derivative(self.plant, self.params, t, x)
        if status != OK:
            self._raise(status, float(t), np.asarray(x, dtype=float))
        return out

    def _raise(self, status: int, t: float, x: FloatArray) -> None:
        if status in (WHEEL1_SINGULAR, WHEEL2_SINGULAR):
            wheel = 1 if status == WHEEL1_SINGULAR else 2
            speed = float(x[8 + TH1 + wheel - 1])
            raise singular_error(wheel, f"th{wheel}dot reached zero (then {speed:.3g} rad/s)", t)
        if status == COLLAPSED:
            raise SimulationError(
                f"delta = {x[DELTA]:.4g} m reached -2b: the sheet between the nips has no "
                f"length left (eqs 9-12 divide by 2b + delta)",
                time_s=t,
            )
        raise SimulationError("the closed-loop state became non-finite", time_s=t)

    def integrate_rk4(self, x0: FloatArray, n_steps: int, step_s: float) -> FloatArray:
        """States at i * step_s, i = 0..n_steps, shape (n_steps + 1, 18).

        A wheel that stops rolling raises `SingularControlError`; a non-finite state or
        delta <= -2b raises `SimulationError`; either carries the states up to the last good step as
        ``exc.partial_states``.
        """
        x0 = np.ascontiguousarray(x0, dtype=float)
        states, status, n_done, t_fail, x_fail = _rk4(
            self.plant, self.params, x0, int(n_steps), float(step_s)
        )
        if status == OK:
            return states
        try:
            self._raise(int(status), float(t_fail), x_fail)
        except SimulationError as exc:
            exc.partial_states = states[: n_done + 1].copy()  # type: ignore[attr-defined]
            raise
        raise AssertionError("unreachable")  # _raise always raises
