"""The reference backend: any plant's own Python (`start`, `step`, `sample`, `finish`) as the
one loop drives a backend (`twin.engine.loop.Backend`): measure into a table row, hold a
command, step a period. The analytic plant runs on it, and the MuJoCo plant when its compiled
backend cannot (the shell sheet) or is not asked for (`fast=False`, the specification the
compiled backend is tested equal to)."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from twin.records.table import SampleTable

FloatArray = NDArray[np.float64]


class ReferenceBackend:
    """A plant stepped and measured by its own methods; its sample's fields written into the
    table by name (`layout`: the plant's columns, `flags`: those that are booleans)."""

    #: A built-in law runs through its controller's Python `step`, not compiled.
    compiles = False

    def __init__(self, plant: Any, layout: tuple[tuple[str, int], ...],
                 flags: tuple[str, ...], period_s: float) -> None:  # fmt: skip
        self.plant, self.layout, self.flags, self.period_s = plant, layout, flags, period_s
        self._measurement: Any = None

    def warm_up(self) -> None:
        """Nothing to load: the plant's Python runs as it is."""

    def whole_run(self) -> Any:
        """None: the plant runs period by period."""
        return None

    def measure(self, i: int, table: SampleTable, advance: bool) -> None:
        """Row i: the start (i = 0) or the measurement the last `step` ended on."""
        meas = self.plant.start() if i == 0 else self._measurement
        table.write(i, {"p": meas.p, "pdot": meas.pdot, "time_s": meas.time_s,
                        **self.plant.sample(meas, scene=table.scene)})  # fmt: skip

    def sheet_geometry(self, p: FloatArray) -> Any:
        """The plant's sheet as `[sensing]`'s sensors see it at pose p."""
        return self.plant.sheet_geometry(p)

    def hold(self, u: FloatArray) -> None:
        """Nothing to do before the step: the plant's `step` applies u itself."""

    def step(self, u: FloatArray) -> None:
        self._measurement = self.plant.step(u, self.period_s)

    def finish(self, own: dict[str, Any], wall_s: float) -> Any:
        return self.plant.finish(own, wall_s)
