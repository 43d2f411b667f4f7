"""Observers: what turns a printer's sensor readings into the controller's observation.

An observer is built like a controller, from what it may know of the machine, and called once
a control period, after the plant is measured and before the controller steps:

    observer = Kind(model, sensors, sheet, prior, **params)  # params: [sensing] observer_params
    observation = observer.reset(readings)                   # once, at t = 0
    observation = observer.step(readings, period_s)          # every later period

`model` is the controller's `twin.core.model.NipModel`, `sensors` the `Sensor`s fitted (their
datasheets and where they sit), `sheet` the sheet's `twin.core.sheet_geometry.SheetShape`,
`prior` the `Observation` the run is meant to start from (the scenario's `[initial]`: a
printer knows its nominal entry, not the sheet's). `Readings` hold each sensor's latest
reading to have arrived and the command held over the period just ended. Nothing here knows a
simulator or a plant: the readings come from `twin.engine.sensing`.

The built-in `EdgeObserver` ("edge-observer") estimates the sheet's x, y, phi and delta and
their rates from edge, lead-edge, buckle-height and encoder readings.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from controllers.interface import Observation
from twin.core.contact_theory import ruck_excess_of_height_m
from twin.core.errors import ConfigError
from twin.core.model import NipModel, g_entries
from twin.core.sheet_geometry import SheetShape

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Sensor:
    """A sensor as its datasheet and its mounting give it (`[[sensing.sensors]]`): `kind` one
    of "lateral-edge", "lead-edge", "wheel-encoder", "steer-encoder", "buckle-height"."""

    name: str
    kind: str
    x_m: float | None = None
    y_m: float | None = None
    side: str | None = None
    wheel: int | None = None
    noise: float = 0.0
    resolution: float = 0.0
    rate_hz: float | None = None
    delay_s: float = 0.0

    def variance(self) -> float:
        """The reading's error variance as its datasheet gives it: its noise and its
        resolution's rounding (uniform, q^2 / 12)."""
        return self.noise**2 + self.resolution**2 / 12.0

    def interval(self, period_s: float) -> float:
        """The time between its samples (the control period when it has no rate of its own)."""
        return period_s if self.rate_hz is None else max(1.0 / self.rate_hz, period_s)


@dataclass(frozen=True)
class Readings:
    """What the sensors have delivered by `time_s`: each one's latest reading (NaN before its
    first, or where it sees no sheet), whether it arrived since the last call (`fresh`), and
    the command u (4,) held over the period that just ended (zeros at reset)."""

    time_s: float
    values: Mapping[str, float]
    fresh: Mapping[str, bool]
    u: FloatArray


@runtime_checkable
class Observer(Protocol):
    """An observer the loop can run: built as ``Kind(model, sensors, sheet, prior, **params)``."""

    def reset(self, readings: Readings) -> Observation:
        """The observation at t = 0 from the first readings (and the prior)."""
        ...

    def step(self, readings: Readings, period_s: float) -> Observation:
        """The observation now, the period since the last call having ended."""
        ...


class EdgeObserverParams:
    """`[sensing] observer_params` of the edge observer, with their defaults."""

    #: How far a wheel's or a steering's acceleration may be from the commanded one (rad/s^2,
    #: one standard deviation): the servo's tracking error, which sets the encoder observers'
    #: gains against each encoder's resolution (`alpha_beta`).
    servo_acceleration_error_rad_s2: float = 2000.0
    #: The random walk of the sheet's unmodelled rates w (the creep; m/s per sqrt(s), rad/s
    #: per sqrt(s) for phi): how fast the observer lets its estimate of them move, across
    #: (x, delta), in skew (phi) and along (y). Along, 0: only a lead edge's arrival sees y,
    #: once, so a walking w_y would drift unseen and the controller with it.
    creep_walk_m_s: float = 0.05
    creep_walk_rad_s: float = 0.2
    creep_walk_along_m_s: float = 0.0
    #: The prior's standard deviations: position (m), angle (rad), buckle (m).
    prior_position_m: float = 1e-3
    prior_angle_rad: float = 5e-3
    prior_buckle_m: float = 5e-6
    #: ... and of the creep's rates w (m/s; rad/s for phi), which start at 0.
    prior_creep_m_s: float = 0.02
    prior_creep_rad_s: float = 0.05
    #: w starts as what makes the prior's rates (the sheet's nominal entry, straight at the
    #: transport's speed) agree with the wheels as the encoders find them; false: w starts at
    #: 0, and with no sheet sensor the estimate is the encoders integrated through the no-slip
    #: kinematics.
    creep_from_prior: bool = True
    #: Readings referred back to the instant they were taken (their `delay_s`) before they
    #: correct the estimate.
    compensate_delay: bool = True
    #: How far the rigid sheet's geometry, which the observer reads the sheet sensors by, may
    #: be from the real sheet's (m): added to every sheet reading's error (a perfect sensor
    #: still reads a sheet that bends).
    model_error_m: float = 1e-6


def _params(params: Mapping[str, Any]) -> dict[str, Any]:
    """The edge observer's parameters: its defaults, those stated checked by name and type."""
    known = {k: v for k, v in vars(EdgeObserverParams).items() if not k.startswith("_")}
    unknown = sorted(set(params) - set(known))
    if unknown:
        raise ConfigError(f"edge-observer: unknown parameter(s) {unknown} (it takes "
                          f"{sorted(known)})")  # fmt: skip
    out = dict(known)
    for key, value in params.items():
        if isinstance(known[key], bool):
            if not isinstance(value, bool):
                raise ConfigError(f"edge-observer: {key} must be true or false, got {value!r}")
        elif (
            isinstance(value, bool)
            or not isinstance(value, int | float)
            or not (math.isfinite(value) and value >= 0)
        ):
            raise ConfigError(f"edge-observer: {key} must be a number >= 0, got {value!r}")
        out[key] = value
    return out


def alpha_beta(acceleration_sd: float, interval_s: float, reading_sd: float) -> tuple[float, float]:
    """The steady-state Kalman gains of a double integrator driven by white acceleration of
    `acceleration_sd`, read every `interval_s` with error `reading_sd`: the alpha-beta filter
    of tracking index lambda = sigma_a T^2 / sigma_v (P. R. Kalata, "The tracking index: a
    generalized parameter for alpha-beta and alpha-beta-gamma target trackers", IEEE Trans.
    AES 20(2), 1984). A fine encoder (large lambda) is trusted, alpha -> 1, beta -> 2."""
    lam = acceleration_sd * interval_s**2 / reading_sd
    r = (4.0 + lam - math.sqrt(8.0 * lam + lam * lam)) / 4.0
    alpha = 1.0 - r * r
    return alpha, 2.0 * (2.0 - alpha) - 4.0 * math.sqrt(1.0 - alpha)


#: The wheel channels (th1, th2, phi1, phi2) an encoder or a drive's rate reads, by wheel.
_CHANNEL = {("wheel-encoder", 1): 0, ("wheel-encoder", 2): 1,
            ("steer-encoder", 1): 2, ("steer-encoder", 2): 3}  # fmt: skip
_RATE = {("wheel-rate", 1): 0, ("wheel-rate", 2): 1, ("steer-rate", 1): 2, ("steer-rate", 2): 3}
_SHEET_KINDS = ("lateral-edge", "lead-edge", "buckle-height")


class EdgeObserver:
    """An extended Kalman filter on the paper's kinematics for the sheet, fed by Luenberger
    observers of the wheels.

    - Wheels: each of th1, th2, phi1, phi2 is a double integrator driven by its commanded
      acceleration (J eta_dot = u, eq 14), corrected by its encoder with the steady-state
      Kalman gains of that model (`alpha_beta`: the servo's acceleration error against the
      encoder's resolution), or set by a drive's rate; a channel without either runs on the
      command alone.
    - Sheet: the state (x, y, phi, delta) and the rates the kinematics do not explain,
      w = pdot - G(p) eta (the nips' creep), a random walk; predicted by pdot = G(p) eta + w
      (eq 13 plus w), corrected by each fresh edge, lead-edge (at its 0 -> 1 arrival) and
      buckle-height reading through the rigid sheet's geometry
      (`twin.core.sheet_geometry`), each weighted by its stated noise and resolution.
      An EKF, not a fixed-gain Luenberger observer, because the set of readings changes during
      a run (an edge sensor sees the sheet only once it arrives, the lead edge only at its
      arrival, the buckle sensor may not be fitted) and their accuracies differ by orders of
      magnitude; the filter weights whatever has arrived.

    The observation's p is the estimate, its pdot = G(p) eta + w: the creep-robust law's
    w = pdot - G(p) eta is the filter's w, which only the sheet's sensors can reveal (the
    encoders alone give G(p) eta: the no-slip kinematics, which drift on a creeping nip)."""

    def __init__(self, model: NipModel, sensors: Sequence[Sensor], sheet: SheetShape,
                 prior: Observation, **params: Any) -> None:  # fmt: skip
        self.model, self.sensors, self.sheet, self.prior = model, tuple(sensors), sheet, prior
        self.params = _params(params)
        self.encoders = [s for s in self.sensors if (s.kind, s.wheel) in _CHANNEL]
        self.drives = [s for s in self.sensors if (s.kind, s.wheel) in _RATE]
        self.sheet_sensors = [s for s in self.sensors if s.kind in _SHEET_KINDS]
        self.angle, self.rate = np.zeros(4), np.zeros(4)
        self.s = np.zeros(8)  # x, y, phi, delta, then w of each
        self.cov = np.eye(8)
        self._last: dict[str, float] = {}

    # ---------------------------------------------------------------- the observation
    def reset(self, readings: Readings) -> Observation:
        p, pdot = self.prior.p, self.prior.pdot
        self.angle, self.rate = p[4:8].astype(float).copy(), pdot[4:8].astype(float).copy()
        self.s = np.concatenate([p[:4], np.zeros(4)]).astype(float)
        pr = self.params
        along = 1.0 if pr["creep_walk_along_m_s"] > 0.0 else 0.0
        sd = (pr["prior_position_m"], pr["prior_position_m"], pr["prior_angle_rad"],
              pr["prior_buckle_m"], pr["prior_creep_m_s"], along * pr["prior_creep_m_s"],
              pr["prior_creep_rad_s"], pr["prior_creep_m_s"])  # fmt: skip
        self.cov = np.diag(np.square(sd))
        self._last = {}
        self._correct(readings, 0.0)
        # The prior's rates are the sheet's (its nominal entry), not the kinematics': w starts
        # as what makes them agree with the wheels as the encoders found them (a transport
        # toed in at its rolling equilibrium starts with the creep that balances the toe-in).
        self.s[4:] = 0.0
        if self.params["creep_from_prior"]:
            self.s[4:] = pdot[:4] - self._rates(self.s)
        return self._observation(readings.time_s)

    def step(self, readings: Readings, period_s: float) -> Observation:
        self._predict(readings.u, period_s)
        self._correct(readings, period_s)
        return self._observation(readings.time_s)

    def _rates(self, s: FloatArray) -> FloatArray:
        """The sheet's rates G(p) eta + w at sheet state s with the wheels' estimate."""
        b, r = self.model.nip_half_span_m, self.model.wheel_radius_m
        phi1, phi2 = self.angle[2], self.angle[3]
        g = g_entries(b, r, self.model.sigma, s[0], s[1], s[3], math.cos(phi1),
                      math.sin(phi1), math.cos(phi2), math.sin(phi2))  # fmt: skip
        w1, w2 = self.rate[0], self.rate[1]
        return np.array([g[2 * i] * w1 + g[2 * i + 1] * w2 + s[4 + i] for i in range(4)])

    def _observation(self, time_s: float) -> Observation:
        p = np.concatenate([self.s[:4], self.angle])
        pdot = np.concatenate([self._rates(self.s), self.rate])
        return Observation(time_s, p, pdot)

    # ------------------------------------------------------------------- prediction
    def _predict(self, u: FloatArray, h: float) -> None:
        u = np.asarray(u, dtype=float)
        s0 = self.s.copy()
        f = self._rates(s0)
        # The sheet first, on the wheels' rates over the period (held by the servos at u).
        jac = np.zeros((8, 8))
        for j in range(4):
            step = 1e-7 if j != 2 else 1e-8
            ds = s0.copy()
            ds[j] += step
            jac[:4, j] = (self._rates(ds) - f) / step
        jac[:4, 4:] = np.eye(4)
        self.s[:4] = s0[:4] + h * f
        big_f = np.eye(8) + h * jac
        pr = self.params
        walk = np.array([pr["creep_walk_m_s"], pr["creep_walk_along_m_s"],
                         pr["creep_walk_rad_s"], pr["creep_walk_m_s"]])  # fmt: skip
        q = np.zeros((8, 8))
        q[4:, 4:] = np.diag(walk**2 * h)
        self.cov = big_f @ self.cov @ big_f.T + q
        self.angle += self.rate * h + 0.5 * u * h * h
        self.rate += u * h

    # ------------------------------------------------------------------- correction
    def _correct(self, readings: Readings, period_s: float) -> None:
        comp, model = self.params["compensate_delay"], self.params["model_error_m"] ** 2
        for sensor in self.encoders:
            if not readings.fresh.get(sensor.name, False):
                continue
            z = readings.values[sensor.name]
            if not math.isfinite(z):
                continue
            k = _CHANNEL[(sensor.kind, int(sensor.wheel or 0))]
            if period_s == 0.0:  # reset: the encoder, not the prior, says where the wheel is
                self.angle[k] = z + 0.5 * sensor.resolution
                continue
            expected = self.angle[k] - (self.rate[k] * sensor.delay_s if comp else 0.0)
            # Encoder counts truncate: the count's middle is the best guess of the angle.
            residual = z + 0.5 * sensor.resolution - expected
            interval = sensor.interval(period_s)
            alpha, beta = alpha_beta(self.params["servo_acceleration_error_rad_s2"], interval,
                                     math.sqrt(sensor.variance() + 1e-30))  # fmt: skip
            self.angle[k] += alpha * residual
            self.rate[k] += beta / interval * residual
        for sensor in self.drives:  # a drive's rate replaces the encoder's estimate of it
            z = readings.values[sensor.name]
            if readings.fresh.get(sensor.name, False) and math.isfinite(z):
                k = _RATE[(sensor.kind, int(sensor.wheel or 0))]
                # Referred forward by its delay on the commanded acceleration.
                self.rate[k] = z + (float(readings.u[k]) * sensor.delay_s if comp else 0.0)
        for sensor in self.sheet_sensors:
            if not readings.fresh.get(sensor.name, False):
                continue
            z = float(readings.values[sensor.name])
            last = self._last.get(sensor.name)
            self._last[sensor.name] = z
            if not math.isfinite(z):
                continue
            if sensor.kind == "lead-edge":
                if not (z >= 0.5 and last is not None and last < 0.5):
                    continue  # only the arrival tells where the leading edge is
                # The arrival lies anywhere in the last sample interval: uniform over the
                # travel in it.
                travel = float(self.prior.pdot[1]) * sensor.interval(max(period_s, 1e-9))
                self._update(sensor, 0.0, sensor.variance() + model + travel**2 / 12.0, comp)
            elif sensor.kind == "buckle-height":
                self._update_buckle(sensor, z, comp, model)
            else:
                self._update(sensor, z, sensor.variance() + model, comp)

    def _expected(self, sensor: Sensor, s: FloatArray) -> float:
        sheet = self.sheet.at(s[:4])
        if sensor.kind == "lateral-edge":
            return sheet.edge_x(str(sensor.side), float(sensor.y_m))  # type: ignore[arg-type]
        if sensor.kind == "lead-edge":
            return sheet.lead_past(float(sensor.x_m), float(sensor.y_m))  # type: ignore[arg-type]
        return sheet.height_at(float(sensor.x_m))  # type: ignore[arg-type]

    def _update_buckle(self, sensor: Sensor, z: float, compensate: bool, model: float) -> None:
        """The distance sensor's height as the buckle it means: delta for which the ruck
        law's profile stands z high at the sensor (from the crest's closed form, then Newton
        on the profile), its variance the height's through the law's slope. A linear
        correction of delta: the height grows as delta^(4/7), too curved for one EKF step
        from a poor estimate."""
        sh, x = self.sheet, float(sensor.x_m or 0.0)
        delta = ruck_excess_of_height_m(max(z, 0.0), sh.rigidity_n_m, sh.weight_n_m2)
        slope = math.inf
        for _ in range(4):
            if delta <= 0.0:
                return  # a flat sheet under the sensor says nothing of the ruck's size
            here = sh.at((0.0, 0.0, 0.0, delta)).height_at(x)
            up = sh.at((0.0, 0.0, 0.0, delta * 1.001)).height_at(x)
            slope = (up - here) / (delta * 1e-3)
            if not slope > 0.0:
                return
            delta = max(delta - (here - z) / slope, 0.5 * delta)
        var = (sensor.variance() + model) / slope**2
        jac = np.zeros(8)
        jac[3] = 1.0
        back = sensor.delay_s if compensate else 0.0
        expected = float(self.s[3] - back * self._rates(self.s)[3])
        self._correct_with(jac, delta - expected, var)

    def _update(self, sensor: Sensor, z: float, var: float, compensate: bool) -> None:
        """One scalar EKF correction; the state referred back by the reading's delay."""
        back = sensor.delay_s if compensate else 0.0
        s = self.s.copy()
        s[:4] -= back * self._rates(s)
        expected = self._expected(sensor, s)
        if not math.isfinite(expected):
            return
        jac = np.zeros(8)
        for j in range(4):
            step = (1e-7, 1e-7, 1e-8, 1e-9)[j]
            ds = s.copy()
            ds[j] += step
            value = self._expected(sensor, ds)
            if not math.isfinite(value):
                return
            jac[j] = (value - expected) / step
        self._correct_with(jac, z - expected, var)

    def _correct_with(self, jac: FloatArray, innovation_m: float, var: float) -> None:
        """The Kalman correction of a scalar reading with Jacobian `jac` and variance `var`."""
        ph = self.cov @ jac
        gain = ph / (float(jac @ ph) + var)
        self.s += gain * innovation_m
        self.cov -= np.outer(gain, ph)
        self.cov = 0.5 * (self.cov + self.cov.T)
