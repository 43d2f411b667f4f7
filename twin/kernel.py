"""Kernels: the model's and the controllers' arithmetic, written once for floats, arrays and
numba (`twin.model`).

`@kernel` leaves a function as it is and records it; numba is told about every kernel
(`register_jitable`, so that compiled callers inline it) only by the compiled paths
(`twin.closed_loop`, `twin.plant_analytic`, `twin.fast_twin`) through `jit_kernels()`, and by
`@kernel` itself once numba is loaded. The command line and the reference plant therefore
import no numba (0.4 s of a command's start-up) until a run takes a compiled path.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import TypeVar

F = TypeVar("F", bound=Callable[..., object])

_KERNELS: list[Callable[..., object]] = []
_REGISTERED: set[int] = set()


def _register(fn: Callable[..., object]) -> None:
    from numba.extending import register_jitable

    if id(fn) not in _REGISTERED:
        register_jitable(fn)
        _REGISTERED.add(id(fn))


def kernel(fn: F) -> F:
    """Mark `fn` as a kernel (unchanged for Python callers)."""
    _KERNELS.append(fn)
    if "numba" in sys.modules:  # a compiled path is loaded: tell numba now
        _register(fn)
    return fn


def jit_kernels() -> None:
    """Register every kernel defined so far with numba (idempotent)."""
    for fn in _KERNELS:
        _register(fn)
