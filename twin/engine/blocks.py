"""Blocks: a run's samples handed to a sink many at a time.

A block is a loop row (`twin.engine.loop.run_loop`'s keys: ``time_s``, ``p``, ``pdot``, ``u``,
``reference``, ...) whose every value has a leading sample axis; ``signals`` is a dict of such
arrays. The one loop fills its table (`twin.records.table`) and hands the sinks a block every
`BLOCK_SAMPLES` (smaller at the run's end: `block_samples`), whichever backend ran.
"""

from __future__ import annotations

import math
import pickle
from typing import Any

import numpy as np

#: Samples in a block: 40 ms of the paper scenario (5 kHz), the unit the recorder writes and
#: flushes (`twin.outputs.recording.writer`) as one chunk of about 0.6 MB before compression, near
#: the 1 MiB that mcap's own writer puts in a chunk. A block's hand-over and chunk cost the
#: same whatever its size (the pipe's system calls, the writer's wake-up, a topic's numpy
#: calls): 200 samples against 50 took the recorder's cost on the loop's CPU time from 8.3 %
#: to 3.2 % (median of 15 pairs each), and the writer's own from 0.066 to 0.05 ms a sample.
#: What it costs: what a SIGKILL can lose (the block being filled, and the one being written
#: when the writer dies too) is up to 40 ms of simulated time a block instead of 10.
BLOCK_SAMPLES = 200
#: The blocks at a run's end. The run ends by waiting for the writer to write the last block
#: it was handed, and a block is sent only once the one before it is on disk; the writer
#: takes 0.05-0.065 ms a sample and the loop makes one in 0.19-0.32 ms (2026-12-17's two
#: machines). So once under two whole blocks are left, each block is half of what is left
#: (the writer finishes it while the loop fills the next, half its size) down to
#: twice `TAIL_SAMPLES`: the run ends waiting for 11-20 samples, not 50 (4-8 ms) or 200.
#: A quarter-block tail, the rule before, made the loop wait for the writer at its first
#: short block once the loop ran at 0.19 ms a sample (1-2 waits of up to 4 ms a run).
TAIL_SAMPLES = 10


def block_samples(left: int) -> int:
    """The size of the next block when `left` samples of the run are still to be handed
    over: `BLOCK_SAMPLES` while at least two whole blocks are left, then half of what is
    left (rounded up), and all of it once that is at most two `TAIL_SAMPLES`."""
    if left >= 2 * BLOCK_SAMPLES:
        return BLOCK_SAMPLES
    return left if left <= 2 * TAIL_SAMPLES else -(-left // 2)


def pack(block: dict[str, Any]) -> bytes:
    """A block as bytes for the writer's pipe: its layout (each array's key, dtype and shape,
    ``signals`` flattened as ``("signals", name)``) pickled, then the arrays' bytes: half the
    cost of pickling the dict of arrays (120 against 240 us a block of the paper scenario in
    the loop, 43 against 132 us alone), and `unpack` reads the arrays in place."""
    arrays: list[tuple[Any, np.ndarray]] = [
        (key, np.asarray(value)) for key, value in block.items() if key != "signals"
    ]
    arrays += [(("signals", k), np.asarray(v)) for k, v in block.get("signals", {}).items()]
    for key, array in arrays:
        if array.dtype.hasobject:
            raise TypeError(f"block value {key!r} is not numeric (dtype {array.dtype})")
    layout = pickle.dumps([(key, a.dtype.str, a.shape) for key, a in arrays], protocol=5)
    return b"".join([len(layout).to_bytes(4, "little"), layout, *[a.tobytes() for _, a in arrays]])


def unpack(data: bytes | memoryview) -> dict[str, Any]:
    """The block `pack` packed (its arrays read-only views of `data`)."""
    size = int.from_bytes(data[:4], "little")
    at = 4 + size
    block: dict[str, Any] = {"signals": {}}
    for key, dtype, shape in pickle.loads(data[4:at]):
        kind = np.dtype(dtype)
        count = math.prod(shape)
        array = np.frombuffer(data, dtype=kind, count=count, offset=at).reshape(shape)
        at += count * kind.itemsize
        if isinstance(key, tuple):
            block["signals"][key[1]] = array
        else:
            block[key] = array
    return block
