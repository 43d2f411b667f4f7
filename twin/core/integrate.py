"""Classical Runge-Kutta (RK4): the method of the analytic runs, and its stability check.

Why RK4 and this step: the closed loop's fastest pole is the DSC filter's, -1/tau (tau = 1e-4 s,
eq 24), so an explicit step must stay below RK4's stability bound 2.785 tau. The step of the
shipped scenarios, 2.5e-4 s = 2.5 tau, is inside it, and the convergence study in
docs/integration.md shows the headline figures within 2.3e-6 (relative) of a 16x finer run there.
The closed loop's own RK4 loop is compiled (`twin.engine.closed_loop`); `rk4_step` here advances
the open-loop plant under a held command.

An exponential RK4 (ETDRK4-B) that integrates the filter and surface poles exactly was tried:
it stays stable at larger steps but is far less accurate here (the filter's input phibar
depends on the steering angles with a gain of about k4 ~ 600 /s, so the explicitly treated
part is itself stiff): at 5e-4 s its buckle settling time is off by 8e-3, at 1.25e-4 s still
4.5e-5, against RK4's 7e-8 at 1.25e-4 s.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from twin.core.errors import ConfigError

FloatArray = NDArray[np.float64]
Rhs = Callable[[float, FloatArray], FloatArray]

#: RK4's stability interval on the negative real axis: h |lambda| < 2.785.
RK4_STABILITY_BOUND = 2.785


def check_step(step_s: float, fastest_time_constant_s: float) -> None:
    """Reject a step outside RK4's stability bound for the fastest pole, naming both values."""
    if not (math.isfinite(step_s) and step_s > 0.0):
        raise ConfigError(f"integrator step must be a finite number > 0 s, got {step_s!r}")
    limit = RK4_STABILITY_BOUND * fastest_time_constant_s
    if step_s >= limit:
        raise ConfigError(
            f"analytic.step_s = {step_s!r} s is unstable for RK4: the fastest closed-loop time "
            f"constant is {fastest_time_constant_s!r} s (DSC filter tau), so the step must be "
            f"below {RK4_STABILITY_BOUND} * tau = {limit!r} s"
        )


def rk4_step(f: Rhs, t: float, x: FloatArray, h: float) -> FloatArray:
    k1 = f(t, x)
    k2 = f(t + 0.5 * h, x + (0.5 * h) * k1)
    k3 = f(t + 0.5 * h, x + (0.5 * h) * k2)
    k4 = f(t + h, x + h * k3)
    return x + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)
