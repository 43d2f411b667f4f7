"""The controller interface: what every controller sees, what it answers, and how it is built.

A controller is a sampled-data object with its state inside it. The loop, whichever plant it
drives (the analytic model or the MuJoCo twin), calls

    controller = Kind(model, reference, **params)   # params: the [controller] table's keys
    controller.reset(observation)                   # once, at t = 0
    command = controller.step(observation, period_s)  # every control period

and holds `command.u` (the four wheel accelerations of eq 14) over the period. An
`Observation` is what a real paper path's sensors would give: time, the paper's coordinates
p and their rates pdot, in SI units (`twin.core.model` names the indices). `Command.signals` are the
controller's own diagnostics, named by it (scalars or 1-D arrays, the same names and sizes
every step); the loop records them without knowing what they mean.

`model` is the analytic model of the mechanism (`twin.core.model.NipModel`: nip half-span b, wheel
radius r, the buckle sign), `reference` the task (`twin.core.model.Reference`). Nothing here knows
a simulator, a plant or a scenario file.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from twin.core.model import TH1

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Observation:
    """What the controller sees at one sample: time (s), p (8,) and pdot (8,), SI.

    p = [x, y, phi, delta, th1, th2, phi1, phi2]; eta = pdot[4:8] are the wheel rates.
    """

    time_s: float
    p: FloatArray
    pdot: FloatArray

    @property
    def eta(self) -> FloatArray:
        return self.pdot[..., TH1:]


@dataclass(frozen=True)
class Command:
    """What the controller asks for: u (4,) = [th1dd, th2dd, phi1dd, phi2dd] in rad/s^2 (eq 14),
    held over the control period, and the diagnostic signals it wants recorded."""

    u: ArrayLike
    signals: Mapping[str, ArrayLike] = field(default_factory=dict)


@dataclass(frozen=True)
class KernelSpec:
    """What a compiled loop needs to run a controller's law without calling it (the one loop
    on the twin's compiled backend and the analytic sampled loop,
    `twin.engine.closed_loop.law_sample`): the law's name
    (one the compiled loops implement: "paper", "creep-robust"), its parameter tuples, the
    sizes of the state it advances, and the signals it records, in order, each with its
    width (0: a scalar), named as the controller's own `step` names them. A controller offers
    one through `kernel()`; one that does not (or returns None) is called every period."""

    law: str
    params: tuple[float, ...]
    extra: tuple[float, ...] = ()
    state_sizes: Mapping[str, int] = field(default_factory=dict)
    signals: tuple[tuple[str, int], ...] = ()

    @property
    def signal_width(self) -> int:
        return sum(max(width, 1) for _, width in self.signals)


@runtime_checkable
class Controller(Protocol):
    """A controller the loop can run: built as ``Kind(model, reference, **params)``."""

    def reset(self, observation: Observation) -> None:
        """Start (or restart) from the observation at t = 0: set the internal state."""
        ...

    def step(self, observation: Observation, period_s: float) -> Command:
        """The command to hold from `observation.time_s` for `period_s` seconds."""
        ...
