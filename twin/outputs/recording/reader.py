"""`read_recording`: an MCAP file back to its messages, however it ended."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import msgspec
import numpy as np
from mcap.records import Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

from twin.core.errors import ConfigError
from twin.outputs.recording.schema import CONTROLLER_TOPIC, TOPICS, TWIN_ONLY, RecordingError
from twin.records.summary import Summary

FloatArray = np.ndarray
#: The channels every replay draws (a twin's recording also has `TWIN_ONLY`).
REPLAYED = (*(t for t in TOPICS if t not in TWIN_ONLY), "/scene")


@dataclass
class Recording:
    """An MCAP file read back: per topic, the message times (ns) and the decoded messages."""

    path: Path
    complete: bool
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    times_ns: dict[str, list[int]] = field(default_factory=dict)
    messages: dict[str, list[dict[str, Any]]] = field(default_factory=dict)
    error: str | None = None

    @property
    def foreign(self) -> bool:
        """Not written by the twin: no run metadata (the twin writes it before any sample)."""
        return "run" not in self.metadata

    def check_replayable(self) -> None:
        """`RecordingError` unless this is a recording of the twin holding every channel a
        replay draws (a foreign MCAP, or one with channels missing, is named as such)."""
        if self.foreign:
            raise RecordingError(
                f"{str(self.path)!r} is not a recording of the twin (it has no nipstwin run "
                f"metadata; channels {sorted(self.messages)}): `twin info` lists it, Foxglove "
                f"opens it"
            )
        missing = [t for t in REPLAYED if t not in self.messages]
        if missing:
            raise RecordingError(
                f"{str(self.path)!r} lacks the channels {missing} that a replay draws "
                f"(it has {sorted(self.messages)})"
            )

    def column(self, topic: str, key: str) -> FloatArray:
        """(n,) or (n, k) array of one field of a topic."""
        return np.array([m[key] for m in self.messages.get(topic, [])], dtype=float)

    def time_s(self, topic: str) -> FloatArray:
        return np.array(self.times_ns.get(topic, []), dtype=np.int64) * 1e-9

    @property
    def summary(self) -> Summary | None:
        """The run's summary, when the run wrote one that reads as a `Summary`."""
        text = self.metadata.get("summary", {}).get("json")
        if text is None or text == "null":
            return None
        try:
            return Summary.decode(text)
        except (ConfigError, msgspec.DecodeError):
            return None


def read_recording(path: Path) -> Recording:
    """Every message of an MCAP file, with CRCs checked; a file cut short (a killed process)
    yields what its complete chunks hold, with `complete = False` and the reason."""
    path = Path(path)
    if not path.is_file():
        raise RecordingError(f"no recording at {str(path)!r}")
    with path.open("rb") as f:
        magic = f.read(8)
        if magic != b"\x89MCAP0\r\n":
            raise RecordingError(
                f"{str(path)!r} is not an MCAP file (its first bytes are {magic!r})"
            )
        f.seek(0)
        rec = Recording(path=path, complete=False)
        topics: dict[int, str] = {}
        try:
            for record in StreamReader(f, validate_crcs=True).records:
                if isinstance(record, Channel):
                    topics[record.id] = record.topic
                elif isinstance(record, Message):
                    topic = topics[record.channel_id]
                    rec.times_ns.setdefault(topic, []).append(record.log_time)
                    rec.messages.setdefault(topic, []).append(json.loads(record.data))
                elif isinstance(record, Metadata):
                    rec.metadata[record.name] = dict(record.metadata)
                elif isinstance(record, Schema):
                    pass
            rec.complete = "summary" in rec.metadata or rec.foreign  # read to its end
            if not rec.complete:
                rec.error = "the file ends before its summary (the run was killed)"
        except Exception as exc:  # a cut or corrupt file: any decoder may fail, the rest is lost
            rec.error = f"unreadable from a byte on ({type(exc).__name__}: {exc})"
    if not rec.messages:
        raise RecordingError(
            f"{str(path)!r} holds no readable message ({rec.error or 'empty recording'})"
        )
    if not rec.complete:
        _whole_samples(rec)
    return rec


def _whole_samples(rec: Recording) -> None:
    """A cut file can end inside a sample (its state written, its wheels not): keep the
    samples every per-sample topic holds, so that the topics' columns line up."""
    topics = [t for t in (*TOPICS, CONTROLLER_TOPIC) if t in rec.messages and t != "/scene"]
    if not topics:
        return
    n = min(len(rec.messages[t]) for t in topics)
    cut = [t for t in topics if len(rec.messages[t]) > n]
    for t in cut:
        del rec.messages[t][n:]
        del rec.times_ns[t][n:]
    if cut:
        rec.error = f"{rec.error}; the last sample was cut in {cut}, kept {n} whole samples"
