"""The archive: every run to MCAP, and MCAP back to arrays (a sink: it only consumes rows).

One message per topic per sample; message times are simulation time in nanoseconds, so the
same run gives a byte-identical file. JSON messages with JSON schemas: the `nipstwin.*`
topics carry the signals, `/tf` (foxglove.FrameTransforms) and `/scene`
(foxglove.SceneUpdate) the 3-D scene, in Foxglove's well-known schemas so that its 3-D and
Plot panels show a run without setup. Chunked (64 KiB), zstd-compressed, indexed, with CRCs.

- `twin.recording.schema`: the topics, their JSON schemas and message templates;
- `twin.recording.writer`: `McapRecorder`, which writes a run as it happens;
- `twin.recording.reader`: `read_recording`, which reads every intact message back.

Crash safety: `McapRecorder` is a context manager that finishes the file on any exception;
SIGINT and SIGTERM end the run at the next sample (`twin.stop`), which then writes its
outputs and closes the file like any failed run. A process killed outright leaves its chunks
so far; `read_recording` reads every message up to the last complete chunk of such a file and
says it was incomplete.
"""

from twin.recording.reader import Recording, read_recording
from twin.recording.schema import FOXGLOVE_SCHEMAS, TOPICS, RecordingError
from twin.recording.writer import McapRecorder

__all__ = ["FOXGLOVE_SCHEMAS", "TOPICS", "McapRecorder", "Recording", "RecordingError",
           "read_recording"]  # fmt: skip
