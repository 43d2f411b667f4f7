"""`ChunkWriter`: an MCAP file written a chunk at a time, the chunk's messages encoded at once.

The mcap library's `Writer` takes one message a call (a `Message` record built, statistics and
the chunk's index updated, six small writes): 11 us a message, 4 ms of a block's 6.5 in the
writer process, and the writer's CPU slows the loop on the other core (a process busy 40 % of
the time there slows the paper scenario's loop by 4.6 % on this machine). Here a block's
messages are one chunk: their record headers one numpy array, the records one join, the
chunk's message indexes one array each. Every other record (header, schemas, channels,
metadata, the chunk and its index, statistics, the summary and footer) is the library's own
record type, written in the layout its `Writer` writes (tested: the library's reader reads
every message and index back, and `rerun mcap check` accepts the files).
"""

from __future__ import annotations

import struct
import zlib
from typing import IO

import numpy as np
import zstandard
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)
from mcap.writer import MCAP0_MAGIC

#: A message record's header (opcode, record length, channel, sequence, log and publish
#: times), packed as the format lays it out: 31 bytes, then the message's data.
_HEADER = np.dtype([("opcode", "u1"), ("length", "<u8"), ("channel", "<u2"),
                    ("sequence", "<u4"), ("log_time", "<u8"), ("publish_time", "<u8")])  # fmt: skip
_FIXED = _HEADER.itemsize - 9  # the record's length counts what follows opcode and length
#: zstd level 1, one compressor reused: 0.69 ms a block's chunk (150 KB) and a ratio of 3.6,
#: against 1.40 ms and 3.2 for `zstandard.compress` (level 3, a new context each call), which
#: mcap's `Writer` uses (measured on the paper scenario's chunks).
_LEVEL = 1


class ChunkWriter:
    """Writes an indexed, chunked, zstd-compressed MCAP with CRCs to `stream`: `add_chunk`
    writes one chunk and its message indexes and returns once they are in the stream."""

    def __init__(self, stream: IO[bytes], library: str) -> None:
        self._stream = stream
        self._records = RecordBuilder()
        self._schemas: list[Schema] = []
        self._channels: list[Channel] = []
        self._chunk_indexes: list[ChunkIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._counts: dict[int, int] = {}
        self._messages = 0
        self._times: tuple[int, int] | None = None
        self._compressor = zstandard.ZstdCompressor(level=_LEVEL)
        stream.write(MCAP0_MAGIC)
        Header(profile="", library=library).write(self._records)
        self._flush()

    def _flush(self) -> None:
        self._stream.write(self._records.end())

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        schema = Schema(id=len(self._schemas) + 1, name=name, encoding=encoding, data=data)
        self._schemas.append(schema)
        schema.write(self._records)
        self._flush()
        return schema.id

    def register_channel(self, topic: str, message_encoding: str, schema_id: int) -> int:
        channel = Channel(id=len(self._channels) + 1, topic=topic, schema_id=schema_id,
                          message_encoding=message_encoding, metadata={})  # fmt: skip
        self._channels.append(channel)
        channel.write(self._records)
        self._flush()
        return channel.id

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        offset = self._stream.tell()
        Metadata(name=name, metadata=data).write(self._records)
        self._metadata_indexes.append(
            MetadataIndex(offset=offset, length=self._records.count, name=name)
        )
        self._flush()

    def add_chunk(self, channels: np.ndarray, times_ns: np.ndarray, data: list[bytes]) -> None:
        """One chunk of messages, in this order: `channels[i]` and `times_ns[i]` (log and
        publish time) of `data[i]`; sequence numbers count the file's messages from 0."""
        n = len(data)
        if n == 0:
            return
        lengths = np.fromiter(map(len, data), dtype=np.uint64, count=n)
        headers = np.empty(n, dtype=_HEADER)
        headers["opcode"] = Opcode.MESSAGE
        headers["length"] = lengths + _FIXED
        headers["channel"] = channels
        headers["sequence"] = np.arange(self._messages, self._messages + n, dtype=np.uint32)
        headers["log_time"] = headers["publish_time"] = times_ns
        offsets = np.zeros(n, dtype=np.uint64)
        np.cumsum(lengths[:-1] + _HEADER.itemsize, out=offsets[1:])
        view, size = memoryview(headers.tobytes()), _HEADER.itemsize
        parts: list[bytes | memoryview] = [b""] * (2 * n)
        parts[0::2] = [view[i : i + size] for i in range(0, n * size, size)]
        parts[1::2] = data
        records = b"".join(parts)
        start, end = int(times_ns.min()), int(times_ns.max())
        compressed = self._compressor.compress(records)
        chunk = Chunk(compression="zstd", data=compressed, message_start_time=start,
                      message_end_time=end, uncompressed_crc=zlib.crc32(records),
                      uncompressed_size=len(records))  # fmt: skip
        chunk_offset = self._stream.tell()
        chunk.write(self._records)
        chunk_length = self._records.count
        self._flush()
        index_offset = self._stream.tell()
        indexes: list[bytes] = []
        offsets_by_channel: dict[int, int] = {}
        for channel in dict.fromkeys(channels.tolist()):  # in order of first appearance
            mine = channels == channel
            pairs = np.column_stack((times_ns[mine], offsets[mine])).astype("<u8").tobytes()
            offsets_by_channel[channel] = index_offset + sum(map(len, indexes))
            indexes.append(struct.pack("<BQHI", Opcode.MESSAGE_INDEX, 6 + len(pairs), channel,
                                       len(pairs)) + pairs)  # fmt: skip
            self._counts[channel] = self._counts.get(channel, 0) + int(mine.sum())
        index = b"".join(indexes)
        self._stream.write(index)
        self._chunk_indexes.append(ChunkIndex(
            message_start_time=start, message_end_time=end, chunk_start_offset=chunk_offset,
            chunk_length=chunk_length, message_index_offsets=offsets_by_channel,
            message_index_length=len(index), compression="zstd",
            compressed_size=len(compressed), uncompressed_size=len(records)))  # fmt: skip
        self._messages += n
        if self._times is not None:
            start, end = min(self._times[0], start), max(self._times[1], end)
        self._times = (start, end)

    def flush(self) -> None:
        self._stream.flush()

    def finish(self) -> None:
        """The data section's end, the summary (schemas, channels, statistics, chunk and
        metadata indexes, the groups' offsets), the footer with the summary's CRC."""
        DataEnd(data_section_crc=0).write(self._records)
        self._flush()
        summary_start, summary = self._stream.tell(), RecordBuilder()
        start, end = self._times or (0, 0)
        statistics = Statistics(
            message_count=self._messages, schema_count=len(self._schemas),
            channel_count=len(self._channels), attachment_count=0,
            metadata_count=len(self._metadata_indexes), chunk_count=len(self._chunk_indexes),
            message_start_time=start, message_end_time=end,
            channel_message_counts=dict(self._counts))  # fmt: skip
        groups = ((Opcode.SCHEMA, self._schemas), (Opcode.CHANNEL, self._channels),
                  (Opcode.STATISTICS, [statistics]), (Opcode.CHUNK_INDEX, self._chunk_indexes),
                  (Opcode.METADATA_INDEX, self._metadata_indexes))  # fmt: skip
        offsets = []
        for opcode, records in groups:
            group_start = summary.count
            for record in records:
                record.write(summary)
            offsets.append(SummaryOffset(group_opcode=opcode,
                                         group_start=summary_start + group_start,
                                         group_length=summary.count - group_start))  # fmt: skip
        offsets_start = summary_start + summary.count
        for offset in offsets:
            offset.write(summary)
        data = summary.end()
        crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 20, summary_start, offsets_start),
                         zlib.crc32(data))  # fmt: skip
        self._stream.write(data)
        Footer(summary_start=summary_start, summary_offset_start=offsets_start,
               summary_crc=crc).write(self._records)  # fmt: skip
        self._flush()
        self._stream.write(MCAP0_MAGIC)
