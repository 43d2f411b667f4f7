"""A worked example of a controller of your own (docs/controllers.md, "Write your own controller").

It rolls both wheels at the reference speed and steers them together towards x = x_d: the
sheet is centred laterally, its skew and buckle are left alone (both wheels steer alike, so
no material flows into or out of the span). Run it with this directory on PYTHONPATH and
``kind = "steer_to_centre:SteerToCentre"`` in the scenario's ``[controller]`` table.
"""

from __future__ import annotations

import numpy as np

from controllers import Command, NipModel, Observation, Reference


class SteerToCentre:
    """Steering angle target gain * (x_d - x), clipped to +-max_steer_rad; each wheel's
    steering and rolling follow their targets as critically damped second-order servos of
    time constant servo_s (the commands are the wheel accelerations u of eq 14)."""

    def __init__(self, model: NipModel, reference: Reference, gain_rad_per_m: float = 50.0,
                 max_steer_rad: float = 0.2, servo_s: float = 0.01) -> None:  # fmt: skip
        if not gain_rad_per_m > 0.0 or not servo_s > 0.0:
            raise ValueError("gain_rad_per_m and servo_s must be > 0")
        self.radius_m = model.wheel_radius_m
        self.reference = reference
        self.gain, self.max_steer, self.servo = gain_rad_per_m, max_steer_rad, servo_s

    def reset(self, observation: Observation) -> None:
        pass  # no internal state

    def step(self, observation: Observation, period_s: float) -> Command:
        p, pdot = observation.p, observation.pdot
        error = self.reference.x_m - p[0]  # a positive steer carries the sheet to +x
        target = float(np.clip(self.gain * error, -self.max_steer, self.max_steer))
        w = 1.0 / self.servo
        steer = w * w * (target - p[6:8]) - 2.0 * w * pdot[6:8]
        roll = (self.reference.speed_m_s / self.radius_m - pdot[4:6]) * w
        return Command(
            u=np.concatenate([roll, steer]),
            signals={"lateral_error": error, "steer_target": target},
        )
