"""The table every loop fills: every sample of a run, preallocated, in columns declared once.

A plant's backend declares its own columns (`layout`: name and width, in order); the loop's
p (8), pdot (8) and time follow them. The compiled backend (`twin.plants.mujoco.compiled`)
indexes a row by the columns' starts, the reference backend writes its sample's fields by
name: both fill the same table, and the sinks get its rows in blocks (`SampleTable.block`).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

#: The loop's own columns of a row, after the plant's.
LOOP_LAYOUT: tuple[tuple[str, int], ...] = (("p", 8), ("pdot", 8), ("time_s", 1))


def columns_of(layout: tuple[tuple[str, int], ...],
               extra: tuple[tuple[str, int], ...] = ()) -> dict[str, tuple[int, int]]:  # fmt: skip
    """(start, stop) of each column of `layout` followed by `LOOP_LAYOUT`, then `extra` (the
    sensing's columns: after the loop's, so that a backend's indices do not move)."""
    out, start = {}, 0
    for name, width in (*layout, *LOOP_LAYOUT, *extra):
        out[name] = (start, start + width)
        start += width
    return out


class SampleTable:
    """Every sample of a run: the plant's columns and the loop's (`columns`), the command, and
    for a 3-D scene the sheet's section (allocated at the first sample that has one)."""

    def __init__(self, n_samples: int, layout: tuple[tuple[str, int], ...],
                 scene: bool, bools: tuple[str, ...] = (),
                 extra: tuple[tuple[str, int], ...] = ()) -> None:  # fmt: skip
        self.columns = columns_of(layout, extra)
        self.widths = dict(layout) | dict(LOOP_LAYOUT) | dict(extra)
        self.bools = bools
        self.values = np.zeros((n_samples, max(b for _, b in self.columns.values())))
        for name, _ in extra:  # not known until written (a failed start leaves them NaN)
            a, b = self.columns[name]
            self.values[:, a:b] = np.nan
        self.u = np.zeros((n_samples, 4))
        self.scene = scene
        self.section: FloatArray | None = None
        self.filled = 0

    def set_section(self, i: int, section: FloatArray) -> None:
        if self.section is None:
            self.section = np.zeros((len(self.u), *np.shape(section)))
        self.section[i] = section

    def section_rows(self, n_strips: int) -> FloatArray:
        """The section table for a backend that writes it in place ((n, n_strips + 1, 3), or
        (0,) without a scene)."""
        if self.section is None:
            shape = (len(self.u), n_strips + 1, 3) if self.scene else (0, n_strips + 1, 3)
            self.section = np.zeros(shape)
        return self.section

    def write(self, i: int, fields: dict[str, Any]) -> None:
        """Row i's fields by name (a reference backend's sample); a section to its table."""
        row = self.values[i]
        for name, value in fields.items():
            if name == "section":
                self.set_section(i, value)
                continue
            a, b = self.columns[name]
            row[a:b] = value

    def column(self, name: str, stop: int | None = None, start: int = 0) -> FloatArray:
        a, b = self.columns[name]
        block = self.values[start : self.filled if stop is None else stop, a:b]
        if self.widths[name] == 1:  # a scalar a sample
            return block[:, 0].copy()
        return block.astype(bool) if name in self.bools else block.copy()

    def block(self, start: int, stop: int, reference: Any, rate: FloatArray,
              signals: dict[str, FloatArray]) -> dict[str, Any]:  # fmt: skip
        """Rows start..stop as a sink's block: the keys of a loop row, each with a leading
        sample axis (`signals` a dict of them)."""
        out: dict[str, Any] = {name: self.column(name, stop, start) for name in self.columns}
        out["u"] = self.u[start:stop].copy()
        out["reference"] = reference.at(out["time_s"])
        out["reference_rate"] = np.broadcast_to(rate, (stop - start, 4)).copy()
        out["signals"] = signals
        if self.section is not None and len(self.section):
            out["section"] = self.section[start:stop].copy()
        return out
