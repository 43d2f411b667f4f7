"""Open-loop manoeuvres as a controller: the wheels follow a fixed programme, whatever the sheet
does. The no-slip study (`twin.experiments.studies.noslip`, family "open loop") runs them on the
twin to measure
how far a creeping nip carries the sheet from the no-slip kinematics of its own wheels.

Every manoeuvre keeps both wheels rolling at the rate they start with (u1 = u2 = 0) and
steers both wheels alike, as a programme of steering accelerations held over whole control
periods (period T; the loop holds u over each, as for any controller):

- ``straight``: no steering (u = 0).
- ``steer``: to ``steer_rad`` and held there, as fast as a held-acceleration programme can:
  +A / T^2 for one period, -A / T^2 for the next. The wheels' commanded angle is A, at rest,
  from t = 2T on.
- ``steer-rate``: a ramp at ``steer_rate_rad_s`` (R) up to ``steer_rad`` (A): +R / T for one
  period, then the rate R held, then -R / T for one period. The ramp covers A when A / (R T)
  is a whole number; otherwise it stops at round(A / (R T)) R T, the nearest whole number of
  periods (the signal ``steer_programme`` is the commanded angle).

Parameters (`[controller]`, kind = "manoeuvre"): manoeuvre ("straight"), steer_rad (0),
steer_rate_rad_s (10 rad/s, the paper scenario's peak steering rate). Signals:
``steer_programme`` (the commanded steering angle at the end of the period, rad).
"""

from __future__ import annotations

from typing import ClassVar, Literal

import numpy as np

from controllers.interface import Command, Observation
from twin.core.model import PHI1, PHI2, NipModel, Reference
from twin.core.schema import Finite, Positive, Table, convert


class ManoeuvreParameters(Table, frozen=True):
    manoeuvre: Literal["straight", "steer", "steer-rate"] = "straight"
    steer_rad: Finite = 0.0
    steer_rate_rad_s: Positive = 10.0


class Manoeuvre:
    """A fixed programme of wheel accelerations (module docstring)."""

    kind = "manoeuvre"
    Parameters: ClassVar[type[ManoeuvreParameters]] = ManoeuvreParameters

    def __init__(self, model: NipModel, reference: Reference, **params: object) -> None:
        self.params = convert(params, self.Parameters, "controller")
        self._start = np.zeros(2)
        self._period = 0

    def reset(self, observation: Observation) -> None:
        self._start = np.array(observation.p[[PHI1, PHI2]], dtype=float)
        self._period = 0

    def _acceleration(self, period_s: float) -> tuple[float, float]:
        """(steering acceleration over this period, commanded angle at its end), both wheels."""
        p, i, t = self.params, self._period, period_s
        a, rate = p.steer_rad, p.steer_rate_rad_s
        if p.manoeuvre == "steer":
            accel = (a / t**2, -a / t**2, 0.0)[min(i, 2)]
            angle = (0.5 * a, a, a)[min(i, 2)]
            return accel, angle
        if p.manoeuvre == "steer-rate":
            sign = 1.0 if a >= 0.0 else -1.0
            n = max(round(abs(a) / (rate * t)), 1)  # periods at rate R (ends half-weighted)
            if i == 0:
                return sign * rate / t, sign * 0.5 * rate * t
            if i < n:
                return 0.0, sign * (i + 0.5) * rate * t
            if i == n:
                return -sign * rate / t, sign * n * rate * t
            return 0.0, sign * n * rate * t
        return 0.0, 0.0

    def step(self, observation: Observation, period_s: float) -> Command:
        accel, angle = self._acceleration(period_s)
        self._period += 1
        return Command(
            u=np.array([0.0, 0.0, accel, accel]),
            signals={"steer_programme": self._start + angle},
        )
