"""The Foxglove schemas of the recording's 3-D topics, generated from Foxglove's own definitions.

Foxglove publishes its message schemas (``foxglove.FrameTransforms``, ``foxglove.SceneUpdate``,
...) from one source as Protobuf, FlatBuffers, ROS and JSON Schema. The Python package of the
Protobuf form, ``foxglove-schemas-protobuf`` (MIT, Foxglove Technologies), is the one that
installs from PyPI; this module turns its message descriptors into the JSON Schema that
Foxglove's own generator writes for the JSON encoding (``time`` and ``duration`` as
``{sec, nsec}``, bytes as base64 strings, enums as integers with their names, repeated fields
as arrays, nested messages inline), and `main` writes the ones the recorder uses into
`SCHEMAS_FILE`, which ships with the package: a recording needs no Protobuf at run time.
`tests/test_recording.py` regenerates the file and fails where it differs, and validates
the recorder's messages against it.

Regenerate (after a new ``foxglove-schemas-protobuf``)::

    pip install foxglove-schemas-protobuf && python -m twin.outputs.recording.foxglove
"""

from __future__ import annotations

import importlib
import json
from importlib import metadata
from pathlib import Path
from typing import Any

#: The generated schemas, by name, with the package they came from.
SCHEMAS_FILE = Path(__file__).with_name("foxglove_schemas.json")
#: The schemas the recorder writes (`twin.outputs.recording.writer`).
NAMES = ("foxglove.FrameTransforms", "foxglove.SceneUpdate")
PACKAGE = "foxglove-schemas-protobuf"

#: Protobuf's scalar types (`FieldDescriptor.TYPE_*`) as JSON Schema types.
_NUMBER, _INTEGER = {"type": "number"}, {"type": "integer"}
_SCALARS: dict[int, dict[str, Any]] = {
    1: _NUMBER, 2: _NUMBER,  # double, float
    3: _INTEGER, 5: _INTEGER, 15: _INTEGER, 16: _INTEGER, 17: _INTEGER, 18: _INTEGER,  # signed
    4: {"type": "integer", "minimum": 0}, 6: {"type": "integer", "minimum": 0},  # uint64, fixed64
    7: {"type": "integer", "minimum": 0}, 13: {"type": "integer", "minimum": 0},  # fixed32, uint32
    8: {"type": "boolean"}, 9: {"type": "string"},
    12: {"type": "string", "contentEncoding": "base64"},  # bytes
}  # fmt: skip
_NSEC = {"type": "integer", "minimum": 0, "maximum": 999_999_999}
#: Protobuf's well-known time types as Foxglove's JSON encoding writes them.
_WELL_KNOWN: dict[str, dict[str, Any]] = {
    "google.protobuf.Timestamp": {"type": "object", "title": "time", "properties": {
        "sec": {"type": "integer", "minimum": 0}, "nsec": _NSEC}},
    "google.protobuf.Duration": {"type": "object", "title": "duration", "properties": {
        "sec": {"type": "integer"}, "nsec": _NSEC}},
}  # fmt: skip
_MESSAGE, _ENUM = 11, 14


def message_schema(descriptor: Any) -> dict[str, Any]:
    """The JSON Schema of a Protobuf message descriptor, in Foxglove's JSON encoding."""
    properties: dict[str, Any] = {}
    for field in descriptor.fields:
        if field.type == _MESSAGE:
            name = field.message_type.full_name
            kind = (
                dict(_WELL_KNOWN[name])
                if name in _WELL_KNOWN
                else message_schema(field.message_type)
            )
        elif field.type == _ENUM:
            enum = field.enum_type
            values = [{"title": v.name, "const": v.number} for v in enum.values]
            kind = {"title": enum.full_name, "oneOf": values}
        else:
            kind = dict(_SCALARS[field.type])
        properties[field.name] = {"type": "array", "items": kind} if field.is_repeated else kind
    return {"title": descriptor.full_name, "type": "object", "properties": properties}


def generate() -> dict[str, Any]:
    """The recorder's schemas from the installed ``foxglove-schemas-protobuf``."""
    schemas = {}
    for name in NAMES:
        short = name.removeprefix("foxglove.")
        module = importlib.import_module(f"foxglove_schemas_protobuf.{short}_pb2")
        schemas[name] = message_schema(getattr(module, short).DESCRIPTOR)
    source = f"{PACKAGE} {metadata.version(PACKAGE)} (MIT, Foxglove Technologies)"
    return {"$comment": f"Generated from {source} by twin.outputs.recording.foxglove",
            "schemas": schemas}  # fmt: skip


def encoded(generated: dict[str, Any]) -> str:
    """The file's text of `generate`'s output."""
    return json.dumps(generated, indent=1, sort_keys=True) + "\n"


def load() -> dict[str, dict[str, Any]]:
    """The shipped schemas, by name."""
    schemas: dict[str, dict[str, Any]] = json.loads(SCHEMAS_FILE.read_text())["schemas"]
    return schemas


def main() -> None:
    SCHEMAS_FILE.write_text(encoded(generate()))
    print(f"wrote {SCHEMAS_FILE}")


if __name__ == "__main__":
    main()
