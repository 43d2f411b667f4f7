"""MuJoCo's step called from compiled code: the engine's own `mj_step1` and `mj_step2` (from the
library the bindings load) and the MjData fields that move every step (the contacts and the
constraint rows), read through their addresses, so that a whole control period runs in one
numba call (`twin.plants.mujoco.compiled.period`) with no Python between its physics steps.

Nothing here is a layout copied from a header: the offsets of the fields the period reads
(`DataLayout`) are found at run time, on the model's own data, by where the bindings' views
of those fields point (each pointer field holds the address of its view's first element) and
by which integer follows the contact and row counts across states where they differ. They are
checked before use (`DataLayout.check`), so a MuJoCo whose layout differs is refused, not
misread.

The calls bypass the bindings' error interception: a MuJoCo error (`mju_error`, not a
warning) inside them would end the process with MuJoCo's message, as its default handler
does (measured: an arena too small for the solver, exit 1). In a step that error is its arena
or stack running out, so the compiled backend steps from Python once they have held half of it
(`twin.plants.mujoco.compiled.ARENA_SHARE`; the paper scenario holds 1 %). Warnings (an
unstable step) are read from `MjData.warning` as before.
"""

from __future__ import annotations

import copy
import ctypes
import glob
import os
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

from twin.core.errors import ModelError

# The offsets a period reads, in `DataLayout.offsets` (bytes from the MjData's address, or for
# the contact fields from a contact's): the data's fields, then one contact's.
(O_NCON, O_NEFC, O_CONTACT, O_EFC_J, O_EFC_VEL, O_EFC_AREF, O_EFC_R, O_EFC_D, O_EFC_FORCE,
 C_SIZE, C_DIST, C_POS, C_FRAME, C_FRICTION, C_MU, C_DIM, C_GEOM,
 C_EFC_ADDRESS) = range(18)  # fmt: skip
N_OFFSETS = 18
#: The row arrays read by address, (offset name, binding attribute).
_ROWS = ((O_EFC_J, "efc_J"), (O_EFC_VEL, "efc_vel"), (O_EFC_AREF, "efc_aref"),
         (O_EFC_R, "efc_R"), (O_EFC_D, "efc_D"), (O_EFC_FORCE, "efc_force"))  # fmt: skip
#: One contact's fields read by address, (offset name, field).
_CONTACT = ((C_DIST, "dist"), (C_POS, "pos"), (C_FRAME, "frame"), (C_FRICTION, "friction"),
            (C_MU, "mu"), (C_DIM, "dim"), (C_GEOM, "geom"),
            (C_EFC_ADDRESS, "efc_address"))  # fmt: skip
#: How far into an MjData the fields are looked for (its info header and pointers: 0.3 MB in
#: MuJoCo 4.2, most of it the solver's statistics).
_SCAN_BYTES = 1 << 21


def _library() -> ctypes.CDLL:
    """The MuJoCo library the bindings load (the same handle: one engine, one set of
    callbacks)."""
    found = sorted(glob.glob(os.path.join(os.path.dirname(mujoco.__file__), "libmujoco.so*")))
    found = [p for p in found if "filament" not in p]
    if not found:
        raise ModelError("the MuJoCo library beside the bindings was not found")
    return ctypes.CDLL(found[0])


_LIB: ctypes.CDLL | None = None


def step_functions() -> tuple[int, int]:
    """The addresses of `mj_step1` and `mj_step2`."""
    global _LIB
    if _LIB is None:
        _LIB = _library()
    return (ctypes.cast(_LIB.mj_step1, ctypes.c_void_p).value or 0,
            ctypes.cast(_LIB.mj_step2, ctypes.c_void_p).value or 0)  # fmt: skip


def address(struct: mujoco.MjModel | mujoco.MjData) -> int:
    """The raw pointer behind a bindings' MjModel or MjData: the bindings' own attribute for it,
    which MuJoCo's `rollout` module passes to C the same way (the one place it is read)."""
    return int(struct._address)


def _words(at: int, n_bytes: int, dtype: type) -> np.ndarray:
    return np.frombuffer(ctypes.string_at(at, n_bytes), dtype=dtype)


def _pointer_offsets(d: mujoco.MjData, targets: dict[int, int]) -> dict[int, int]:
    """Where in `d` each target address is stored (8-byte words read in growing pieces, so
    that little past the last field found is read). Where several words hold it, the first
    (a later field that holds the same address is its alias: the islands' copy of a row
    array where there are no islands), but for the contacts the first after the arena's own
    pointer (they are the first thing the arena holds); `DataLayout.check` confirms it on data
    of other sizes."""
    found: dict[int, int] = {}
    size = 4096
    while len(found) < len(targets) and size <= _SCAN_BYTES:
        words = _words(address(d), size, np.uint64)
        for name, value in targets.items():
            at = np.flatnonzero(words == np.uint64(value))
            skip = 1 if name == O_CONTACT else 0
            if at.size > skip:
                found[name] = int(at[skip]) * 8
        size *= 2
    missing = sorted(set(targets) - set(found))
    if missing:
        raise ModelError(f"MjData's layout: pointer fields {missing} not found (MuJoCo "
                         f"{mujoco.__version__})")  # fmt: skip
    return found


def _count_offset(states: list[mujoco.MjData], values: list[int], before: int) -> int:
    """The one int32 offset below `before` whose value in every state is that state's count."""
    candidates = None
    for d, value in zip(states, values, strict=True):
        ints = _words(address(d), before, np.int32)
        here = set(np.flatnonzero(ints == value).tolist())
        candidates = here if candidates is None else candidates & here
    if candidates is None or len(candidates) != 1:
        raise ModelError(f"MjData's layout: a count field is ambiguous ({candidates}; MuJoCo "
                         f"{mujoco.__version__})")  # fmt: skip
    return 4 * candidates.pop()


@dataclass(frozen=True)
class DataLayout:
    """The offsets (`N_OFFSETS`, int64) of the fields a compiled period reads."""

    offsets: np.ndarray

    @classmethod
    def of(cls, m: mujoco.MjModel, d: mujoco.MjData) -> DataLayout:
        """Found on `d` (a settled plant's data: with contacts and rows), and checked."""
        if d.ncon < 2 or d.nefc < 2:
            raise ModelError("MjData's layout is found on data with contacts and rows")
        c = d.contact
        targets = {O_CONTACT: c.dist.ctypes.data}
        for name, attribute in _ROWS:
            targets[name] = getattr(d, attribute).ctypes.data
        if len(set(targets.values())) != len(targets):
            raise ModelError("MjData's layout: two fields share an address")
        found = _pointer_offsets(d, targets)
        # The counts: the int that follows d.ncon (d.nefc) across states where they differ,
        # which the largest count since a reset (a statistic beside them) does not: the data,
        # the data reset, the data reset and put back where it was (its contacts found), and
        # that taken forward once more without contacts (a copy of the model without them).
        fresh, again, back = copy.copy(d), copy.copy(d), copy.copy(d)
        for state in (fresh, again, back):
            mujoco.mj_resetData(m, state)
        for state in (again, back):
            state.qpos[:] = d.qpos
            mujoco.mj_forward(m, state)
        without = copy.copy(m)
        without.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
        mujoco.mj_forward(without, back)
        states = [d, fresh, again, back]
        ncon, nefc = [s.ncon for s in states], [s.nefc for s in states]
        first = min(found.values())
        out = np.zeros(N_OFFSETS, dtype=np.int64)
        out[O_NCON] = _count_offset(states, ncon, first)
        out[O_NEFC] = _count_offset(states, nefc, first)
        for name, offset in found.items():
            out[name] = offset
        out[C_SIZE] = c.dist.strides[0]
        for name, field in _CONTACT:
            out[name] = getattr(c, field).ctypes.data - c.dist.ctypes.data
        layout = cls(out)
        stepped = copy.copy(d)
        for _ in range(3):
            mujoco.mj_step(m, stepped)
        for state in (d, back, stepped):
            layout.check(state)
        return layout

    @classmethod
    def for_data(cls, m: mujoco.MjModel, d: mujoco.MjData) -> DataLayout | None:
        """The layout for `d`: the one this process found already (the offsets are the
        library's, whatever the model), checked on `d` (0.2 ms), else found on it (13 ms);
        None where it cannot be found or does not read back (a MuJoCo laid out otherwise)."""
        global _FOUND
        if _FOUND is not None:
            try:
                _FOUND.check(d)
                return _FOUND
            except ModelError:
                pass
        try:
            _FOUND = cls.of(m, d)
        except ModelError:
            return None
        return _FOUND

    def check(self, d: mujoco.MjData) -> None:
        """Every field read through the layout equals the bindings' view of it on `d`."""
        o, base = self.offsets, address(d)
        ints = _words(base, int(max(o[O_NCON], o[O_NEFC])) + 4, np.int32)
        ok = ints[o[O_NCON] // 4] == d.ncon and ints[o[O_NEFC] // 4] == d.nefc
        words = _words(base, int(max(o[n] for n in (O_CONTACT, *(n for n, _ in _ROWS)))) + 8,
                       np.uint64)  # fmt: skip
        if d.nefc:  # (empty arrays' addresses say nothing)
            for name, attribute in _ROWS:
                ok = ok and words[o[name] // 8] == getattr(d, attribute).ctypes.data
        if d.ncon:
            ok = ok and words[o[O_CONTACT] // 8] == d.contact.dist.ctypes.data
            c = d.contact
            for name, field in _CONTACT:
                ok = ok and getattr(c, field).ctypes.data - c.dist.ctypes.data == o[name]
            ok = ok and c.dist.strides[0] == o[C_SIZE]
        if not ok:
            raise ModelError(f"MjData's layout as found does not read back (MuJoCo "
                             f"{mujoco.__version__})")  # fmt: skip


_FOUND: DataLayout | None = None


# ------------------------------------------------------------------ compiled primitives
_VOID_P = ir.IntType(8).as_pointer()


def _call_step(typingctx, function, model, data):
    """`function(model, data)`: an mj_step1 or mj_step2 by its address, on raw pointers."""
    sig = types.void(types.int64, types.int64, types.int64)

    def codegen(context, builder, signature, args):
        fn_address, m, d = args
        fnty = ir.FunctionType(ir.VoidType(), [_VOID_P, _VOID_P])
        fn = builder.inttoptr(fn_address, fnty.as_pointer())
        builder.call(fn, [builder.inttoptr(m, _VOID_P), builder.inttoptr(d, _VOID_P)])
        return context.get_dummy_value()

    return sig, codegen


#: (compiled code only) `call_step(function, model, data)`.
call_step: Any = intrinsic(_call_step)


def _pointer_intrinsic(to: Any) -> Any:
    def pointer(typingctx, address):
        sig = types.CPointer(to)(types.int64)

        def codegen(context, builder, signature, args):
            return builder.inttoptr(args[0], context.get_value_type(types.CPointer(to)))

        return sig, codegen

    return intrinsic(pointer)


#: A typed pointer from an address (for `numba.carray`).
f64_at = _pointer_intrinsic(types.float64)
i32_at = _pointer_intrinsic(types.int32)
i64_at = _pointer_intrinsic(types.int64)
