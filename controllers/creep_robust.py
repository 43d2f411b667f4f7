"""The creep-robust controller: the paper's feedback linearisation + DSC, holding the buckle and
the sheet's pose on nips that creep through a compliant contact patch
(`twin.plants.mujoco.nip_law`).

**What the paper's law assumes, and what a rubber nip does.** The law linearises the no-slip
model: steering makes d/dt (G(p) eta) = v, so for the buckle delta'' = v4 with the toe angle
(the wheels' steering difference) the integral of v4. On a real nip the buckle answers the toe
only through the contact patches: a toe-in step turns into traction as the patch deflects and
creeps (the relaxation length sigma), and the ruck between the nips resists being filled as a
heavy mass (its height grows 47 times faster than delta at 5 um) while its push P(delta) falls
as delta^(-2/7) (Vella et al. 2009): beyond the patches' stiffness, 2 |dP/ddelta| = 1.6e5 N/m
against k_t = 1.5e4 N/m at the default roller, the settled buckle is an unstable equilibrium.
Identified on the twin (a 0.2 mrad toe step from the rolling equilibrium), the toe-to-buckle
path is k_p / (s (s - lambda)): k_p = 1.8 m/s^2 per rad and lambda = +160 1/s at the default
roller (K 47 / 36 N), k_p 4.6, 14, 61 and lambda 158, 136, 23 at K = 100, 300, 1000 N; above
100 rad/s it is 30-450 times below what the no-slip model assumes. With the toe angle the
integral of v4, the paper's structure is a PI on delta in toe terms, and against k_p / (s (s -
lambda)) its characteristic polynomial has a negative coefficient (-lambda on s^2): no gains
stabilise it. A PD on delta in toe terms does: delta'' fed back into v4.

**What this controller does** (the paper's structure, reference, DSC and gains kept):

1. **The creep's damping, measured**: w = pdot[0:4] - G(p) eta (the sheet's rates against the
   wheels' no-slip kinematics) is read from the observation itself and low-passed
   (`observer_s`); with the ruck's push P ~ delta^n, the drain w_delta = -2 V P / K gives the
   creep's damping gamma = n w_delta / delta = 2 V |dP/ddelta| / K (n = -2/7, `ruck_exponent`;
   clamped to [0, `max_damping_per_s`]): no K, sigma, mu or paper stiffness is told to it.
2. **The buckle's acceleration fed back in proportion**: v4 gets -k_a delta'' (delta'' the
   backward difference of the measured delta_dot over the period) with
   k_a = `acceleration_per_damping_s` x gamma, and the buckle gains raised with it,
   k4 + k_a `k4_per_acceleration`, q4 + k_a `q4_per_acceleration`. Where k_a |plant| >> 1 the
   buckle loop is then delta'' = (v4's PD terms) / k_a whatever the nip: a PD at
   (k4, q4)_per_acceleration = (150 1/s, 7500 1/s^2), 87 rad/s at 0.87 of critical, its
   toe angle k_a / (2 V) delta_dot + ... (a PD on delta). The rule k_a ~ gamma follows from the
   identification: stabilising lambda needs k_a > 2 V lambda / k_p (87 at the roller, 34 at
   100 N, 10 at 300 N, 0.4 at 1000 N), which falls as 1/K like gamma; on a stiff nip k_a must
   stay near or below 1 (the sampled inner loop, delta'' read a period late, diverges for
   k_a > 1 where the plant is the no-slip one), and gamma vanishes there. On the no-slip
   plant w = 0 and this is the paper's law (its run equal to round-off, 6e-17 m).
3. **Integral action** (`ki`, 4 gains on the output errors, 1/s^3), available but off: on the
   paper's step reference it winds up.

Measured on the twin (the paper scenario from the rolling equilibrium, 40 strips, h = 5e-5 s;
the no-slip study's controllers family, docs/studies.md): every requirement met on 24 of the
28 rollers of the acceptance matrix, at three discretisations (late delta peak to peak
0.001-0.013 um); missed at K = 10 N with sigma 0.5x or 3x and at the two corners combining
mu N 1.5 N, sigma 3x and K_across = 0.6 K_along. The gain trades between them: at
`acceleration_per_damping_s` = 0.06 s K = 10 N with sigma 0.5x holds and the typical roller
with sigma 3x does not; the law measures gamma but not sigma. From the unsteered start it holds
from K = 1000 N (each nip's drain time delta K / (P V) 7.2 ms), not at 700 N (5.0 ms).

Parameters: the paper's (`controllers.paper`: k, q, tau_s, c; the paper's defaults), `ki`
(4, >= 0, default zeros), `observer_s` (> 0, default 0.01 s), `ruck_exponent` (default -2/7),
`max_damping_per_s` (>= 0, default 2e4), `acceleration_per_damping_s` (>= 0, default 0.09 s),
`k4_per_acceleration` (default 150 1/s), `q4_per_acceleration` (default 7500 1/s^2). Signals:
the paper's, plus `slip_velocity` (w, 4), `slip_velocity_filtered` (4), `creep_damping`
(gamma, 1/s), `acceleration_gain` (k_a) and `error_integral` (4).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Annotated, Any, ClassVar

import numpy as np
from msgspec import Meta
from numpy.typing import NDArray

from controllers.interface import Observation
from controllers.paper import PaperController, PaperGains
from twin.core.kernel import kernel
from twin.core.model import DELTA, PHI, PHI1, PHI2, TH1, TH2, X, Y, g_entries
from twin.core.schema import Finite, NonNegative, Positive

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


#: The state `robust_update` advances: the slip velocity's low-pass (4), then the buckle rate
#: delta_dot of the last sample (the backward difference's other end).
N_OBSERVER = 5
#: `robust_update`'s parameter tuple: ki1..ki4, observer_s, ruck exponent, max damping,
#: acceleration per damping, k4 and q4 per acceleration.
N_ROBUST = 10


@kernel
def robust_start(params, p, pdot, observer, integral):
    """The observer at reset: on w(0) and delta_dot(0) (so delta'' reads 0 at t = 0)."""
    w = slip_velocity(params, p, pdot)
    for i in range(4):
        observer[i] = w[i]
        integral[i] = 0.0
    observer[4] = pdot[DELTA]


@kernel
def robust_update(params, robust, t, p, pdot, observer, integral, period):
    """One sample of what the creep-robust law adds to v: returns (a1..a4, creep damping gamma,
    acceleration gain k_a, w1..w4) and advances `observer` (`N_OBSERVER`) and `integral` (4)
    in place; `robust` as `N_ROBUST` says. The same arithmetic in Python and compiled
    (`twin.engine.closed_loop`)."""
    w = slip_velocity(params, p, pdot)
    lag = math.exp(-period / robust[4])
    for i in range(4):
        observer[i] = w[i] + (observer[i] - w[i]) * lag
    d = p[DELTA]
    # d w_delta / d delta = n w_delta / delta for w_delta ~ P(delta) ~ delta^n: the creep's
    # damping, measured through w_delta (a drain is negative, so gamma > 0).
    gamma = robust[5] * observer[3] / d if d > 0.0 else 0.0
    gamma = min(max(gamma, 0.0), robust[6])
    ka = robust[7] * gamma
    rate = pdot[DELTA]
    accel = (rate - observer[4]) / period
    observer[4] = rate
    delta_d = params[19]
    ref = (params[15], params[16] + params[17] * t, params[18], delta_d)
    a = [-robust[i] * integral[i] for i in range(4)]
    a[3] += ka * (robust[8] * (0.0 - rate) + robust[9] * (delta_d - d) - accel)
    for i in range(4):
        integral[i] += (p[i] - ref[i]) * period
    return a[0], a[1], a[2], a[3], gamma, ka, w[0], w[1], w[2], w[3]


class CreepRobustParameters(PaperGains, frozen=True):
    """`[controller]` of the creep-robust law: the paper's gains, and the creep-damping
    observer and the acceleration feedback scheduled on it (module docstring)."""

    ki: Annotated[tuple[NonNegative, ...], Meta(min_length=4, max_length=4)] = (0.0,) * 4
    observer_s: Positive = 0.01
    ruck_exponent: Finite = -2.0 / 7.0
    max_damping_per_s: NonNegative = 2e4
    acceleration_per_damping_s: NonNegative = 0.09
    k4_per_acceleration: NonNegative = 150.0
    q4_per_acceleration: NonNegative = 7500.0


class CreepRobustController(PaperController):
    """The paper's law with the buckle's acceleration fed back in proportion to the creep's
    damping it measures (module docstring), and (optional) integral action."""

    kind = "creep-robust"
    Parameters: ClassVar[type[PaperGains]] = CreepRobustParameters
    compiled_law: ClassVar[str] = "creep-robust"
    SIGNALS: ClassVar[tuple[tuple[str, int], ...]] = (
        *PaperController.SIGNALS,
        ("slip_velocity", 4), ("slip_velocity_filtered", 4), ("creep_damping", 0),
        ("acceleration_gain", 0), ("error_integral", 4),
    )  # fmt: skip

    def _start(self) -> None:
        g = self.gains
        assert isinstance(g, CreepRobustParameters)
        #: `robust_update`'s parameters (`N_ROBUST`).
        self.robust = (*g.ki, g.observer_s, g.ruck_exponent, g.max_damping_per_s,
                       g.acceleration_per_damping_s, g.k4_per_acceleration,
                       g.q4_per_acceleration)  # fmt: skip
        self._observer = np.zeros(N_OBSERVER)
        self._integral = np.zeros(4)
        self._extra = (0.0,) * 10

    def _kernel_extra(self) -> tuple[float, ...]:
        return self.robust

    def _kernel_state(self) -> dict[str, int]:
        return {"observer": N_OBSERVER, "integral": 4}

    def reset(self, observation: Observation) -> None:
        super().reset(observation)
        robust_start(self.params, observation.p.tolist(), observation.pdot.tolist(),
                     self._observer, self._integral)  # fmt: skip

    def _extra_v(self, observation: Observation, period_s: float) -> tuple[float, ...]:
        self._extra = robust_update(
            self.params, self.robust, float(observation.time_s), observation.p.tolist(),
            observation.pdot.tolist(), self._observer, self._integral, float(period_s),
        )  # fmt: skip
        return self._extra[:4]

    def _extra_signals(self) -> dict[str, FloatArray]:
        return {
            "slip_velocity": np.array(self._extra[6:10]),
            "slip_velocity_filtered": self._observer[:4].copy(),
            "creep_damping": np.array(self._extra[4]),
            "acceleration_gain": np.array(self._extra[5]),
            "error_integral": self._integral.copy(),
        }
