"""MuJoCo's step called from compiled code: the engine's own `mj_step1` and `mj_step2` (from the
library the bindings load) and the MjData fields that move every step (the contacts and the
constraint rows), read through their addresses, so that a whole control period runs in one
numba call (`twin.plants.mujoco.compiled.period`) with no Python between its physics steps.

Nothing here is a layout copied from a header: the offsets of the fields the period reads
(`DataLayout`) are found at run time, on a copy of the model's own data. Each candidate is a
word that holds the field's value (a row array's address, the contacts' address, the count)
up to the struct's end (the model's signature, its last field); as several fields can hold one
value (an empty array starts where the next allocation will), each candidate is moved by one
element and put back, and the field is the one whose move changes what is read through it:
the bindings' view of a row array or a count, MuJoCo's own contact force for the contacts.
The offsets are checked on every data they are used on (`DataLayout.check`); where they cannot
be found or do not read back, the backend steps from Python, as before. Memory is read through
/proc/self/mem, where reading past a mapping is an error, not a fault.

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
import functools
import glob
import os
import struct
from collections.abc import Callable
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
#: How far into memory from an MjData's address its end (the model's signature) is looked for
#: (0.16 MB in MuJoCo 4.2, most of it the solver's statistics).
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


def address(mj: mujoco.MjModel | mujoco.MjData) -> int:
    """The raw pointer behind a bindings' MjModel or MjData: the bindings' own attribute for it,
    which MuJoCo's `rollout` module passes to C the same way (the one place it is read)."""
    return int(mj._address)


def _words(at: int, n_bytes: int, dtype: type) -> np.ndarray:
    """`n_bytes` of this process's memory from `at`, as words of `dtype`, read through
    /proc/self/mem: a read past the end of a mapping is an error there (the piece read so far
    is returned), never a fault, since the scan for the fields may pass the end of MjData
    (its row pointers lie at its end). Where /proc/self/mem is not there, a `ModelError`."""
    try:
        with open("/proc/self/mem", "rb", buffering=0) as mem:
            data = b""
            while len(data) < n_bytes:
                try:
                    piece = os.pread(mem.fileno(), n_bytes - len(data), at + len(data))
                except OSError:
                    break
                if not piece:
                    break
                data += piece
    except OSError as exc:
        raise ModelError(f"MjData's layout: this process's memory cannot be read ({exc})") from exc
    usable = len(data) - len(data) % np.dtype(dtype).itemsize
    return np.frombuffer(data[:usable], dtype=dtype)


def _view_address(d: mujoco.MjData, attribute: str) -> int:
    return int(getattr(d, attribute).ctypes.data)


def _force(m: mujoco.MjModel, d: mujoco.MjData) -> tuple[float, ...]:
    """The force of `d`'s contact 0 as MuJoCo reads it (through `d->contact`)."""
    out = np.zeros(6)
    mujoco.mj_contactForce(m, d, 0, out)
    return tuple(out.tolist())


def _poke(at: int, value: int, fmt: str) -> None:
    data = struct.pack(fmt, value)
    ctypes.memmove(at, data, len(data))


def _identify(d: mujoco.MjData, candidates: list[int], fmt: str, seen: Callable[[], Any],
              step: int) -> int:  # fmt: skip
    """Which of the `candidates` (offsets into `d`, a scratch copy) is the field read for
    `seen()`: each in turn moved by `step` and put back; the one that changes what `seen`
    reports. Several fields can hold the same value (an empty array starts where the next
    allocation will, the contacts where the arena does), so a field is told by what reading
    it gives, not by its value."""
    base, before = address(d), seen()
    size = struct.calcsize(fmt)
    found = []
    for offset in candidates:
        (old,) = struct.unpack(fmt, ctypes.string_at(base + offset, size))
        _poke(base + offset, old + step, fmt)
        try:
            moved = seen() != before
        finally:
            _poke(base + offset, old, fmt)
        if moved:
            found.append(offset)
    if len(found) != 1:
        raise ModelError(f"MjData's layout: a field is not told apart ({found} of "
                         f"{candidates}; MuJoCo {mujoco.__version__})")  # fmt: skip
    return found[0]


@dataclass(frozen=True)
class DataLayout:
    """The offsets (`N_OFFSETS`, int64) of the fields a compiled period reads."""

    offsets: np.ndarray

    @classmethod
    def of(cls, m: mujoco.MjModel, d: mujoco.MjData) -> DataLayout:
        """Found on `d` (a settled plant's data: with contacts and rows), and checked."""
        if d.ncon < 2 or d.nefc < 2:
            raise ModelError("MjData's layout is found on data with contacts and rows")
        scratch = copy.copy(d)  # poked and put back (`_identify`); `d` is only read
        base = address(scratch)
        # The struct ends with the model's signature (a 64-bit hash): no field lies past it.
        words = _words(base, _SCAN_BYTES, np.uint64)
        at = np.flatnonzero(words == np.uint64(m.signature))
        if not at.size:
            raise ModelError(f"MjData's layout: its end not found (MuJoCo {mujoco.__version__})")
        words = words[: int(at[0])]
        ints = words.view(np.int32)
        out = np.zeros(N_OFFSETS, dtype=np.int64)
        c = scratch.contact
        # The row arrays: the bindings' views read their pointers anew at each access. The
        # contacts' view does not (it is kept), so MuJoCo itself tells: the contact force it
        # reports for contact 0, where the pointer moved by one contact reads another's.
        for name, attribute in _ROWS:
            seen = functools.partial(_view_address, scratch, attribute)
            where = (8 * np.flatnonzero(words == np.uint64(seen()))).tolist()
            out[name] = _identify(scratch, where, "<Q", seen, 8)
        where = (8 * np.flatnonzero(words == np.uint64(c.dist.ctypes.data))).tolist()
        out[O_CONTACT] = _identify(scratch, where, "<Q", functools.partial(_force, m, scratch),
                                   c.dist.strides[0])  # fmt: skip
        for name, count in ((O_NCON, "ncon"), (O_NEFC, "nefc")):
            counted = functools.partial(getattr, scratch, count)
            where = (4 * np.flatnonzero(ints == counted())).tolist()
            out[name] = _identify(scratch, where, "<i", counted, 1)
        out[C_SIZE] = c.dist.strides[0]
        for name, field in _CONTACT:
            out[name] = getattr(c, field).ctypes.data - c.dist.ctypes.data
        layout = cls(out)
        stepped = copy.copy(d)
        for _ in range(3):
            mujoco.mj_step(m, stepped)
        for state in (d, stepped):
            layout.check(state)
        return layout

    @classmethod
    def for_data(cls, m: mujoco.MjModel, d: mujoco.MjData) -> DataLayout | None:
        """The layout for `d`: the one this process found already (the offsets are the
        library's, whatever the model), checked on `d` (0.2 ms), else found on it (6 ms);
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
