"""The creep-robust controller: the paper's feedback linearisation + DSC, holding the buckle and
the sheet's pose on nips that creep.

Why the paper's law loses the buckle on a creeping nip. The law linearises the no-slip model:
it makes d/dt (G(p) eta) = v. On a real nip the sheet moves at G(p) eta + w, w the output
velocity the nips' creep adds (the ruck's push P makes each nip creep outwards, draining the
buckle at w_delta = -2 V P(delta) / K). So each output obeys yddot = v + w_dot. For the buckle
w_dot is a feedback: P falls as the buckle grows (P ~ delta^(-2/7) for a ruck, Vella et al.
2009), so w_dot_delta = gamma delta_dot with gamma = (2 V / K) |dP/ddelta|, a *negative
damping*: 1590 1/s at K = 50 N, 790 at 100, 79 at 1000, against the paper's k4 = 600 1/s.

What this controller changes, keeping the paper's structure (FL + DSC), reference, DSC
filters and the x, y, phi gains:

1. **The creep's damping loss given back, measured**: with w_delta ~ P ~ delta^n,
   gamma = n w_delta / delta. w = pdot[0:4] - G(p) eta is measured every sample from the
   observation itself (the sheet's rates against the wheels' no-slip kinematics), low-passed
   (`observer_s`), and gamma delta_dot is added to the buckle channel's damping (clamped to
   [0, `max_damping_per_s`]). Only the ruck's exponent n = -2/7 is assumed (`ruck_exponent`):
   no K, no mu, no sheet stiffness, which an engineer does not know and which change with
   wear, humidity and paper grade. On the no-slip plant w = 0 and nothing is added.
2. **A buckle loop above the ruck's own dynamics**: k4 = 3000 1/s, q4 = k4^2 / 4 (critically
   damped at 1500 rad/s) instead of 600 and 9e4. The ruck is not a spring: its slowest mode is
   about 15 Hz, and with the paper's 300 rad/s buckle loop its lag grows a 33 Hz oscillation of
   delta on the twin (measured at K = 100 N with (1) alone: delta swings 0 to 9 um and the nips
   slide 48 % of the time), which the quasi-static analytic creep plant does not show.
3. **Integral action**, available (`ki`, 4 gains on the output errors, 1/s^3) but off by
   default: on the paper's step reference it winds up (ki = 5000 on x, y, phi leaves x 839 um
   off at 0.4 s on the twin).

A disturbance observer differentiating w was tried first and rejected: the twin's measured w
jumps when a wheel crosses a strip hinge (450 um/s in one sample on delta), and the
differentiated jump kicked the buckle loop unstable even at K = 1000 N.

Parameters: the paper's (`controllers.paper`: k, q, tau_s, c; defaults as above), `ki`
(4, >= 0, default zeros), `observer_s` (> 0, default 2e-3 s), `ruck_exponent` (default -2/7),
`max_damping_per_s` (>= 0, default 5000). Signals: the paper's, plus `slip_velocity` (w, 4),
`slip_velocity_filtered` (4), `damping_added` (gamma, 1/s) and `error_integral` (4).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Annotated, Any, ClassVar

import numpy as np
from msgspec import Meta
from numpy.typing import NDArray

from controllers.interface import Observation
from controllers.paper import Gains4, PaperController, PaperGains
from twin.kernel import kernel
from twin.model import DELTA, PHI, PHI1, PHI2, TH1, TH2, X, Y, g_entries
from twin.schema import Finite, NonNegative, Positive

FloatArray = NDArray[np.float64]


@kernel
def slip_velocity(params: Sequence[float], p: Any, pdot: Any) -> tuple[float, ...]:
    """w = pdot[0:4] - G(p) eta (eqs 9-12) on floats; params: `PaperController.params`."""
    b, r, sg = params[0], params[1], params[2]
    c1, s1 = math.cos(p[PHI1]), math.sin(p[PHI1])
    c2, s2 = math.cos(p[PHI2]), math.sin(p[PHI2])
    g = g_entries(b, r, sg, p[X], p[Y], p[DELTA], c1, s1, c2, s2)
    w1, w2 = pdot[TH1], pdot[TH2]
    return (pdot[X] - (g[0] * w1 + g[1] * w2), pdot[Y] - (g[2] * w1 + g[3] * w2),
            pdot[PHI] - (g[4] * w1 + g[5] * w2), pdot[DELTA] - (g[6] * w1 + g[7] * w2))  # fmt: skip


@kernel
def robust_update(params, robust, t, p, pdot, filtered, integral, period):
    """One sample of what the creep-robust law adds to v: returns (a1..a4, damping added,
    w1..w4) and updates `filtered` (the slip velocity's low-pass, 4) and `integral` (the
    error integral, 4) in place. robust = (ki1..ki4, observer_s, ruck exponent, max damping).
    The same arithmetic in Python and compiled (`twin.closed_loop`)."""
    w = slip_velocity(params, p, pdot)
    lag = math.exp(-period / robust[4])
    for i in range(4):
        filtered[i] = w[i] + (filtered[i] - w[i]) * lag
    d = p[DELTA]
    # d w_delta / d delta = n w_delta / delta for w_delta ~ P(delta) ~ delta^n: the creep's
    # damping loss, measured through w_delta (a drain is negative, so gamma > 0).
    gamma = robust[5] * filtered[3] / d if d > 0.0 else 0.0
    damping = min(max(gamma, 0.0), robust[6])
    ref = (params[15], params[16] + params[17] * t, params[18], params[19])
    a = [-robust[i] * integral[i] for i in range(4)]
    a[3] -= damping * pdot[DELTA]
    for i in range(4):
        integral[i] += (p[i] - ref[i]) * period
    return a[0], a[1], a[2], a[3], damping, w[0], w[1], w[2], w[3]


class CreepRobustParameters(PaperGains, frozen=True):
    """`[controller]` of the creep-robust law: the paper's gains with the buckle loop above the
    ruck's dynamics, and the creep-damping observer's own parameters."""

    k: Gains4 = (60.0, 60.0, 60.0, 3000.0)
    q: Gains4 = (900.0, 900.0, 900.0, 2.25e6)
    ki: Annotated[tuple[NonNegative, ...], Meta(min_length=4, max_length=4)] = (0.0,) * 4
    observer_s: Positive = 2e-3
    ruck_exponent: Finite = -2.0 / 7.0
    max_damping_per_s: NonNegative = 5000.0


class CreepRobustController(PaperController):
    """The paper's law with a buckle loop above the ruck's dynamics, the creep's damping loss
    given back, and (optional) integral action."""

    kind = "creep-robust"
    Parameters: ClassVar[type[PaperGains]] = CreepRobustParameters

    def _start(self) -> None:
        g = self.gains
        assert isinstance(g, CreepRobustParameters)
        #: (ki1..ki4, observer_s, ruck exponent, max damping): `robust_update`'s parameters.
        self.robust = (*g.ki, g.observer_s, g.ruck_exponent, g.max_damping_per_s)
        self._filtered = np.zeros(4)
        self._integral = np.zeros(4)
        self._extra = (0.0,) * 9

    def reset(self, observation: Observation) -> None:
        super().reset(observation)
        self._filtered = np.array(
            slip_velocity(self.params, observation.p, observation.pdot), dtype=float
        )
        self._integral = np.zeros(4)

    def _extra_v(self, observation: Observation, period_s: float) -> tuple[float, ...]:
        self._extra = robust_update(
            self.params, self.robust, float(observation.time_s), observation.p.tolist(),
            observation.pdot.tolist(), self._filtered, self._integral, float(period_s),
        )  # fmt: skip
        return self._extra[:4]

    def _extra_signals(self) -> dict[str, FloatArray]:
        return {
            "slip_velocity": np.array(self._extra[5:9]),
            "slip_velocity_filtered": self._filtered.copy(),
            "damping_added": np.array(self._extra[4]),
            "error_integral": self._integral.copy(),
        }
