"""Units for people: a quantity in the SI prefix its magnitude needs (`scaled`: 0.0208 m is
20.8 mm, not 2.08e4 um), for the figures and the printed summary."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

#: SI prefixes (factor, prefix): the largest whose factor the data's peak reaches is used.
PREFIXES = ((1e-21, "z"), (1e-18, "a"), (1e-15, "f"), (1e-12, "p"), (1e-9, "n"), (1e-6, "u"),
            (1e-3, "m"), (1.0, ""), (1e3, "k"))  # fmt: skip
#: Units shown as they are: none, and degrees (the paper's Figs 5 and 6 draw angles in deg).
UNPREFIXED = ("", "deg")


def scaled(values: Any, unit: str) -> tuple[np.ndarray, str]:
    """`values` (SI, in `unit`) in the prefixed unit that puts their largest magnitude in
    [1, 1000): (the scaled values, e.g. "mm"). A dimensionless or all-zero series keeps
    its unit."""
    array = np.asarray(values, dtype=float)
    finite = np.abs(array[np.isfinite(array)])
    peak = float(finite.max()) if finite.size else 0.0
    if peak == 0.0 or unit in UNPREFIXED:
        return array, unit
    factor, prefix = PREFIXES[0]
    for f, p in PREFIXES:
        if peak >= f * (1 - 1e-12):
            factor, prefix = f, p
    return array / factor, f"{prefix}{unit}"


def scaled_together(arrays: Sequence[Any], unit: str) -> tuple[list[np.ndarray], str]:
    """Several series of one quantity in one prefixed unit (the one their joint peak needs)."""
    _, prefixed = scaled(np.concatenate([np.ravel(a) for a in arrays]), unit)
    factor = factor_of(unit, prefixed)
    return [np.asarray(a, dtype=float) / factor for a in arrays], prefixed


def factor_of(unit: str, prefixed: str) -> float:
    """The factor of the prefix `prefixed` puts on `unit` ("mm" on "m": 1e-3)."""
    prefix = prefixed[: len(prefixed) - len(unit)]
    return next(f for f, p in PREFIXES if p == prefix)


def si(value: float | None, unit: str, digits: int = 4) -> str:
    """One value with its prefixed unit ("20.76 mm"); "n/a" for None or NaN."""
    if value is None or not np.isfinite(value):
        return "n/a"
    shown, prefixed = scaled(np.array([value]), unit)
    return f"{shown[0]:.{digits}g} {prefixed}".rstrip()
