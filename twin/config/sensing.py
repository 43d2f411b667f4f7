"""`[sensing]`: the sensors a run's controller sees the sheet through, and the observer that
turns their readings into the controller's observation.

Without the section (or with ``observer = "truth"``) the controller observes the truth, the
plant's exact p and pdot every period, as before sensing existed; sensors listed beside the
truth observer are read and recorded but not used. Each sensor is declared by what a
datasheet gives: where it sits, its noise (standard deviation, SI), its resolution
(`quantum`, or an encoder's counts per revolution), its sample rate and its latency.

Kinds, and what each reads (`twin.plants.sensing` computes them from the plant):

- ``lateral-edge``: the world x (m) of the sheet's `side` edge where it crosses the line
  y = `y_m` across the path (a laser or contact image sensor); NaN while no sheet is there.
- ``lead-edge``: 1 once the sheet's leading edge has passed y = `y_m` at x = `x_m` (an optical
  through-beam), 0 before (NaN after the trailing edge).
- ``wheel-encoder``, ``steer-encoder``: wheel `wheel`'s rolling or steering angle (rad),
  counted with `counts_per_rev` counts a revolution.
- ``wheel-rate``, ``steer-rate``: its rolling or steering rate (rad/s), as a servo drive
  reports the velocity it estimates from its motor's encoder, many times a control period.
- ``buckle-height``: the sheet's height above the platen (m) at x = `x_m` on the nip line
  (an optical distance sensor over the ruck).
"""

from __future__ import annotations

import enum
import math
import re
from typing import Annotated, Any, Literal

from msgspec import Meta

from twin.core.errors import ConfigError
from twin.core.schema import Finite, NonNegative, Positive, Table, Text


class SensorKind(enum.Enum):
    LATERAL_EDGE = "lateral-edge"
    LEAD_EDGE = "lead-edge"
    WHEEL_ENCODER = "wheel-encoder"
    STEER_ENCODER = "steer-encoder"
    WHEEL_RATE = "wheel-rate"
    STEER_RATE = "steer-rate"
    BUCKLE_HEIGHT = "buckle-height"


#: What each kind needs stated, beyond name and kind.
REQUIRED: dict[SensorKind, tuple[str, ...]] = {
    SensorKind.LATERAL_EDGE: ("y_m", "side"),
    SensorKind.LEAD_EDGE: ("x_m", "y_m"),
    SensorKind.WHEEL_ENCODER: ("wheel", "counts_per_rev"),
    SensorKind.STEER_ENCODER: ("wheel", "counts_per_rev"),
    SensorKind.WHEEL_RATE: ("wheel",),
    SensorKind.STEER_RATE: ("wheel",),
    SensorKind.BUCKLE_HEIGHT: ("x_m",),
}
#: Where-keys each kind may state (the others would be silently meaningless).
_PLACES = ("x_m", "y_m", "side", "wheel", "counts_per_rev")


class SensorConfig(Table, frozen=True):
    """One `[[sensing.sensors]]` entry."""

    name: Text
    kind: SensorKind
    x_m: Finite | None = None  # across the path (world x)
    y_m: Finite | None = None  # along the path (world y; the nip line is y = 0)
    side: Literal["left", "right"] | None = None  # the lateral edge read (left: world -x)
    wheel: Literal[1, 2] | None = None  # an encoder's wheel (1: the left one, at x = -b)
    counts_per_rev: Annotated[int, Meta(ge=1, le=1 << 40)] | None = None
    noise: NonNegative = 0.0  # standard deviation of the reading, SI
    quantum: NonNegative = 0.0  # resolution (0: none; an encoder's is 2 pi / counts_per_rev)
    rate_hz: Positive | None = None  # samples a second (None: every control period)
    delay_s: NonNegative = 0.0  # from the instant sampled to the reading's arrival

    @property
    def resolution(self) -> float:
        """The reading's step: an encoder's count, else `quantum` (0: continuous)."""
        if self.counts_per_rev is not None:
            return 2.0 * math.pi / self.counts_per_rev
        return self.quantum


class SensingConfig(Table, frozen=True):
    """`[sensing]`: the sensors, the observer (``"truth"``, ``"edge-observer"`` or
    ``"module:Class"``) and its parameters, and the noise generator's seed."""

    observer: Text = "truth"
    #: What the controller is given: the observer's estimate, or the truth with the
    #: estimate only recorded beside it (an observer judged without closing the loop on it).
    controller_sees: Literal["estimate", "truth"] = "estimate"
    seed: Annotated[int, Meta(ge=0, le=(1 << 63) - 1)] = 0
    sensors: tuple[SensorConfig, ...] = ()
    observer_params: dict[str, Any] = {}  # noqa: RUF012 (msgspec copies a mutable default)

    @property
    def senses(self) -> bool:
        """Whether the run has sensors or an observer other than the truth."""
        return bool(self.sensors) or self.observer != "truth"


def check_sensing(sensing: SensingConfig, control_period_s: float, half_span_m: float) -> None:
    """The rules `SensingConfig`'s types cannot state: each kind's keys, unique names that can
    name a field, rates no faster than the control period samples."""
    seen: set[str] = set()
    for i, s in enumerate(sensing.sensors):
        where = f"sensing.sensors[{i}] ({s.name!r})"
        if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]{0,63}", s.name):
            raise ConfigError(f"{where}: name must be an identifier (letters, digits, _): it "
                              f"names the reading's field in the recordings")  # fmt: skip
        if s.name in seen:
            raise ConfigError(f"{where}: a second sensor named {s.name!r}")
        seen.add(s.name)
        need = REQUIRED[s.kind]
        missing = [k for k in need if getattr(s, k) is None]
        if missing:
            raise ConfigError(f"{where}: kind {s.kind.value!r} needs {', '.join(missing)}")
        extra = [k for k in _PLACES if k not in need and getattr(s, k) is not None]
        if extra:
            raise ConfigError(f"{where}: kind {s.kind.value!r} takes no {', '.join(extra)} "
                              f"(it takes {', '.join(need)})")  # fmt: skip
        if s.counts_per_rev is not None and s.quantum:
            raise ConfigError(f"{where}: an encoder's resolution is its counts_per_rev; "
                              f"quantum must be 0")  # fmt: skip
        if s.rate_hz is not None and s.rate_hz * control_period_s > 1.0 + 1e-9:
            raise ConfigError(
                f"{where}: rate_hz = {s.rate_hz:g} is faster than the control period "
                f"samples ({1.0 / control_period_s:g} Hz): readings are taken at control "
                f"instants"
            )
        if s.kind is SensorKind.BUCKLE_HEIGHT and abs(s.x_m or 0.0) >= half_span_m:
            raise ConfigError(f"{where}: x_m = {s.x_m:g} m is not between the nips "
                              f"(|x| < b = {half_span_m:g} m), where the ruck stands")  # fmt: skip
