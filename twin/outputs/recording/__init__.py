"""The archive: every run to MCAP, and MCAP back to arrays (a sink: it only consumes rows).

One message per topic per sample; message times are simulation time in nanoseconds, so the
same run gives a byte-identical file. JSON messages with JSON schemas: the `nipstwin.*`
topics carry the signals, `/tf` (foxglove.FrameTransforms) and `/scene`
(foxglove.SceneUpdate) the 3-D scene, in Foxglove's well-known schemas so that its 3-D and
Plot panels show a run without setup. One chunk per block of samples, zstd-compressed, indexed,
with CRCs.

- `twin.outputs.recording.schema`: the topics, their JSON schemas;
- `twin.engine.blocks`: samples many at a time (the unit the recorder writes), and their
  bytes for the writer's pipe;
- `twin.outputs.recording.chunks`: `ChunkWriter`, the MCAP file a chunk (a block's messages) at a
  time;
- `twin.outputs.recording.writer`: `McapRecorder`, which writes a run as it happens;
- `twin.outputs.recording.server`: the process every writer process is forked from;
- `twin.outputs.recording.reader`: `read_recording`, which reads every intact message back.

Off the hot path: the recorder opens the file and has a writer process forked from the
writer server (`twin.outputs.recording.server`: a small process spawned once, so that the writer
shares no memory with the twin), which writes the header; the loop hands it a block of
`BLOCK_SAMPLES` samples at a time (halving at the run's end: `blocks.block_samples`; the
rows of its table), and the writer encodes them (the numbers of a block to
JSON at once, in C), writes them as one chunk and flushes it, block by block. The replay is
built from the blocks (`McapRecorder.recording`), not from the file.

Crash safety: `McapRecorder` is a context manager that finishes the file on any exception;
SIGINT and SIGTERM end the run at the next sample (`twin.engine.stop`), which then writes its
outputs and closes the file like any failed run. At most one block is in flight (the one
before it is on disk first). A twin process killed outright loses only the block it was
filling: its writer finishes what it was sent as a valid, closed file that reads as
incomplete ("failure" metadata). Both processes killed lose at most the block being filled
and the block being written; `read_recording` reads every message up to the last complete
chunk of such a file and says it was incomplete.
"""

from twin.outputs.recording.reader import Recording, read_recording
from twin.outputs.recording.schema import FOXGLOVE_SCHEMAS, TOPICS, RecordingError
from twin.outputs.recording.writer import McapRecorder

__all__ = ["FOXGLOVE_SCHEMAS", "TOPICS", "McapRecorder", "Recording", "RecordingError",
           "read_recording"]  # fmt: skip
