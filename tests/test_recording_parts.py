"""The recorder's parts, each against an independent reading: the chunk writer against the
mcap library's own readers (indexed and streamed), a block's bytes against the block, the
scene of a diverged pose against JSON."""

from __future__ import annotations

import io
import math

import msgspec
import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader

from twin.engine.blocks import pack, unpack
from twin.outputs.recording.chunks import ChunkWriter
from twin.outputs.recording.writer import _JSON, frames


def _file(chunks: list[list[tuple[int, int, bytes]]]) -> bytes:
    out = io.BytesIO()
    writer = ChunkWriter(out, library="test")
    schema = writer.register_schema("s", "jsonschema", b"{}")
    assert [writer.register_channel(t, "json", schema) for t in ("/a", "/b", "/c")] == [1, 2, 3]
    writer.add_metadata("run", {"k": "v"})
    for chunk in chunks:
        channels, times, data = zip(*chunk, strict=True)
        writer.add_chunk(np.array(channels, dtype=np.uint16), np.array(times, dtype=np.uint64),
                         list(data))  # fmt: skip
    writer.finish()
    return out.getvalue()


def test_the_chunk_writer_writes_what_the_mcap_library_reads_back() -> None:
    """Every message, in order, with its channel, times and sequence; the summary's counts,
    times and chunk indexes; the message indexes the indexed reader seeks by; the CRCs
    checked by both readers."""
    rng = np.random.default_rng(7)
    chunks, sent = [], []
    for k in range(5):
        chunk = [(int(rng.integers(1, 4)), 1000 * k + i, rng.bytes(int(rng.integers(0, 300))))
                 for i in range(int(rng.integers(1, 40)))]  # fmt: skip
        chunks.append(chunk)
        sent += chunk
    data = _file(chunks)
    reader = make_reader(io.BytesIO(data), validate_crcs=True)
    read = [(c.id, m.log_time, m.publish_time, m.sequence, m.data)
            for _, c, m in reader.iter_messages(log_time_order=False)]  # fmt: skip
    assert read == [(c, t, t, i, d) for i, (c, t, d) in enumerate(sent)]
    summary = reader.get_summary()
    assert summary is not None and summary.statistics is not None
    stats = summary.statistics
    assert stats.message_count == len(sent) and stats.chunk_count == 5
    assert (stats.message_start_time, stats.message_end_time) == (0, max(t for _, t, _ in sent))
    assert stats.channel_message_counts == {
        c: sum(1 for m in sent if m[0] == c) for c in {m[0] for m in sent}
    }
    assert [len(i.message_index_offsets) for i in summary.chunk_indexes] == [
        len({m[0] for m in chunk}) for chunk in chunks
    ]
    only_b = [m.data for _, _, m in reader.iter_messages(topics=["/b"], log_time_order=False)]
    assert only_b == [d for c, _, d in sent if c == 2]  # through the message indexes
    assert [m.metadata for m in reader.iter_metadata()] == [{"k": "v"}]
    stream = StreamReader(io.BytesIO(data), validate_crcs=True)
    kinds = [type(r).__name__ for r in stream.records]
    assert kinds.count("Message") == len(sent)  # streamed (out of the chunks) too
    assert kinds.count("MessageIndex") == sum(len({m[0] for m in c}) for c in chunks)
    assert kinds[-1] == "Footer"


def test_a_torn_chunk_writer_file_streams_up_to_its_last_whole_chunk() -> None:
    """A file cut where its third chunk begins (a writer killed there) streams the messages
    of the first two, then ends."""
    whole = _file([[(1, 0, b"a"), (2, 0, b"b")], [(1, 1, b"c")], [(3, 2, b"d")]])
    summary = make_reader(io.BytesIO(whole)).get_summary()
    assert summary is not None
    cut = whole[: summary.chunk_indexes[2].chunk_start_offset]
    messages = []
    with pytest.raises(Exception):  # noqa: B017 - the stream ends without a footer
        for record in StreamReader(io.BytesIO(cut), validate_crcs=True).records:
            if type(record).__name__ == "Message":
                messages.append(record.data)
    assert messages == [b"a", b"b", b"c"]


def test_a_pose_that_is_not_finite_is_written_as_null() -> None:
    """A diverged run's last sample: its angles' quaternions are null in the /tf message
    (JSON has no NaN), the finite ones kept; sin and cos of an infinite angle used to raise a
    math domain error in the writer, which lost the run's recording."""
    p = np.array([0.1, math.nan, math.inf, 0.0, -math.inf, 0.2, math.nan, 0.3])
    sent = msgspec.json.decode(_JSON.encode(frames(5, p, 0.1, 0.02)))["transforms"]
    rotation = {t["child_frame_id"]: t["rotation"] for t in sent}
    assert sent[0]["translation"] == {"x": 0.1, "y": None, "z": 0.0}
    assert rotation["sheet"] == {"x": 0.0, "y": 0.0, "z": None, "w": None}
    assert rotation["left_wheel"]["x"] is None and rotation["left_fork"]["w"] is None
    assert rotation["right_wheel"] == {"x": math.sin(0.1), "y": 0.0, "z": 0.0, "w": math.cos(0.1)}
    assert rotation["right_fork"] == {"x": 0.0, "y": 0.0, "z": math.sin(-0.15),
                                      "w": math.cos(-0.15)}  # fmt: skip


def test_a_block_goes_through_the_pipe_unchanged() -> None:
    """Every array with its dtype and shape, signals included, views of a larger table too;
    a value that is not numeric is refused, named."""
    table = np.arange(60.0).reshape(10, 6)
    block = {"time_s": table[2:7, 0], "p": table[2:7, 1:5], "sliding": table[2:7, 5:6] > 30,
             "section": np.zeros((0, 31, 3)), "steps": np.arange(5, dtype=np.int32),
             "signals": {"v": table[2:7, 2],
                         "gain": np.ones((5, 2), dtype=np.float32)}}  # fmt: skip
    back = unpack(pack(block))
    assert back.keys() == block.keys() and back["signals"].keys() == block["signals"].keys()
    for key, value in [*block.items(), *block["signals"].items()]:
        if key == "signals":
            continue
        got = back[key] if key in back else back["signals"][key]
        assert got.dtype == value.dtype and got.shape == value.shape and np.array_equal(got, value)
    with pytest.raises(TypeError, match="'note'"):
        pack({**block, "note": np.array(["x", None], dtype=object)})


def test_the_foxglove_schemas_are_generated_from_foxglove_s_definitions() -> None:
    """The shipped file is what the generator writes from the installed
    foxglove-schemas-protobuf (a dev dependency): no schema written by hand."""
    from twin.outputs.recording import foxglove

    assert foxglove.SCHEMAS_FILE.read_text() == foxglove.encoded(foxglove.generate())


def _undeclared(message: object, schema: dict, at: str = "") -> list[str]:  # type: ignore[type-arg]
    """The keys of a message its schema does not declare, at any depth."""
    if isinstance(message, list):
        return [k for i, m in enumerate(message) for k in _undeclared(m, schema["items"], at)]
    if not isinstance(message, dict):
        return []
    props = schema.get("properties", {})
    out = [f"{at}.{k}" for k in message if k not in props]
    return out + [x for k, v in message.items() if k in props
                  for x in _undeclared(v, props[k], f"{at}.{k}")]  # fmt: skip


def test_the_scene_and_frames_are_valid_foxglove_messages() -> None:
    """/tf and /scene, as the recorder writes them (JSON, null for a non-finite number
    aside), are instances of Foxglove's schemas: every value of the right type, every key
    one the schema declares (Foxglove reads a message by its schema; a field it does not
    declare is dropped, as five of the entity's were from the hand-written schema once)."""
    import jsonschema

    from twin.outputs.recording.schema import FOXGLOVE_SCHEMAS
    from twin.outputs.recording.writer import scene

    p = np.array([1e-3, 0.02, 0.01, 5e-6, 0.3, 0.4, 0.01, -0.01])
    section = np.column_stack([np.linspace(-0.1, 0.1, 5), np.zeros(5), np.zeros(5)])
    messages = {"foxglove.FrameTransforms": frames(1_500_000, p, 0.1, 0.02),
                "foxglove.SceneUpdate": scene(1_500_000, section, 0.1, 0.02)}  # fmt: skip
    for name, message in messages.items():
        schema = FOXGLOVE_SCHEMAS[name]
        decoded = msgspec.json.decode(_JSON.encode(message))
        jsonschema.validate(decoded, schema)
        assert _undeclared(decoded, schema) == [], name
    # The validation can fail: a string where Foxglove has a number, a key it does not know.
    bad = frames(0, p, 0.1, 0.02)
    bad["transforms"][0]["translation"]["x"] = "1"
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(bad, FOXGLOVE_SCHEMAS["foxglove.FrameTransforms"])
    bad = scene(0, section, 0.1, 0.02)
    bad["entities"][0]["lines"][0]["width"] = 2.0
    assert _undeclared(bad, FOXGLOVE_SCHEMAS["foxglove.SceneUpdate"]) == [".entities.lines.width"]
