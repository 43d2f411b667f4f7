"""Typed tables: the one mechanism that turns parsed TOML into typed, frozen objects.

Every table the twin reads (scenario sections, sweep specs, controller parameters) is declared
once as a `msgspec.Struct`: its fields, their types, their bounds (`Annotated[..., Meta(...)]`)
and their defaults, in one place. `convert(data, Kind, where)` checks a table against its
declaration and raises `ConfigError` naming the key, the value and what is allowed, whatever
went wrong: an unknown key, a missing key, a wrong type (an integer stays an integer, a boolean
is not a number), a value out of bounds, NaN or infinity.

msgspec (not pydantic) because it does exactly this with types kept, is strict by default, and
costs 35 ms to import and microseconds per table: a 10k-run sweep validates each run's scenario.
"""

from __future__ import annotations

import functools
import math
import re
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any, TypeVar

import msgspec
from msgspec import Meta

from twin.core.errors import ConfigError

T = TypeVar("T")

_BIG = 1.7976931348623157e308  # the largest float: bounds at +-_BIG refuse inf and nan
#: A finite float (any sign).
Finite = Annotated[float, Meta(ge=-_BIG, le=_BIG)]
#: A finite float > 0.
Positive = Annotated[float, Meta(gt=0.0, le=_BIG)]
#: A finite float >= 0.
NonNegative = Annotated[float, Meta(ge=0.0, le=_BIG)]
#: An angle in degrees, strictly inside (-90, 90).
AngleDeg = Annotated[float, Meta(gt=-90.0, lt=90.0)]
#: A non-empty string.
Text = Annotated[str, Meta(min_length=1)]


class Table(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """Base of every declared table: frozen, unknown keys refused, fields by keyword."""


_MISSING = object()


def value_at(data: Any, path: list[str | int], missing: Any = _MISSING) -> Any:
    """The value at `path` (keys and indices) in plain data, or `missing` when it is not
    there."""
    for step in path:
        try:
            data = data[step]
        except (KeyError, IndexError, TypeError):
            return missing
    return data


def _split(path: str) -> list[str | int]:
    """ "$.sheet.width_m" or "$.vary[2].key" -> ["sheet", "width_m"] / ["vary", 2, "key"]."""
    steps: list[str | int] = []
    for name, index in re.findall(r"\.([^.\[]+)|\[(\d+)\]", path):
        steps.append(int(index) if index else name)
    return steps


def _dotted(prefix: str, steps: list[str | int]) -> str:
    text = prefix
    for step in steps:
        text = f"{text}[{step}]" if isinstance(step, int) else (f"{text}.{step}" if text else step)
    return text


def within_bounds(kind: type, dotted: str) -> Callable[[float], bool]:
    """A test of a number against the bounds `kind` declares for the key `dotted`
    ("sheet.width_m", "controller.k[3]"); keys without declared bounds accept any number."""
    info = declared_type(kind, _split("$." + dotted))
    bounds = [(getattr(info, name, None), name) for name in ("gt", "ge", "lt", "le")]
    tests = {"gt": float.__gt__, "ge": float.__ge__, "lt": float.__lt__, "le": float.__le__}
    active = [(tests[name], float(bound)) for bound, name in bounds if bound is not None]
    return lambda x: math.isfinite(x) and all(test(float(x), b) for test, b in active)


@functools.cache
def _type_info(kind: type) -> Any:
    """msgspec's description of a declaration (5 ms to build for the summary: built once)."""
    return msgspec.inspect.type_info(kind)


def declared_type(kind: type, steps: list[str | int]) -> Any:
    """The declared type (msgspec.inspect) at `steps` inside `kind`; None when unknown."""
    info: Any = _type_info(kind)
    for step in [*steps, None]:
        while isinstance(info, msgspec.inspect.UnionType):  # X | None: the non-None side
            rest = [t for t in info.types if not isinstance(t, msgspec.inspect.NoneType)]
            if len(rest) != 1:
                return None
            info = rest[0]
        if step is None:
            return info
        if isinstance(info, msgspec.inspect.StructType):
            match = [f for f in info.fields if f.encode_name == step]
            if not match:
                return None
            info = match[0].type
        elif isinstance(info, msgspec.inspect.ListType | msgspec.inspect.VarTupleType):
            info = info.item_type
        elif isinstance(info, msgspec.inspect.TupleType) and isinstance(step, int):
            info = info.item_types[step] if step < len(info.item_types) else None
        elif isinstance(info, msgspec.inspect.DictType):
            info = info.value_type
        else:
            return None
    return info


_NOUNS = {"float": "a number", "int": "an integer", "str": "a string", "bool": "a boolean",
          "array": "a list", "object": "a table", "null": "absent"}  # fmt: skip


def _phrase(message: str, declared: Any) -> str:
    """msgspec's "Expected `float` > 0.0, got `str`" as "must be a number > 0.0"."""
    if message.startswith("Invalid enum value"):
        if isinstance(declared, msgspec.inspect.EnumType):
            return f"must be one of {[m.value for m in declared.cls]}"
        if isinstance(declared, msgspec.inspect.LiteralType):
            return f"must be one of {list(declared.values)}"
        return "is not one of the allowed values"
    exact = getattr(declared, "min_length", None)
    if message.startswith("Expected `array` of length") and exact == getattr(
        declared, "max_length", None
    ):
        return f"must be a list of {exact} entries"
    message = re.sub(r", got `[^`]+`$", "", message)
    message = re.sub(r"`([^`|]+)( \| [^`]+)?`",
                     lambda m: " or ".join(_NOUNS.get(w, w) for w in m.group(0)[1:-1].split(" | ")),
                     message)  # fmt: skip
    return "must be " + message.removeprefix("Expected ")


def describe(exc: msgspec.ValidationError, data: Any, kind: type, prefix: str = "") -> str:
    """msgspec's message as the twin words it: the dotted key first, then what is wrong, then
    the value as written ("sheet.n_strips: expected `int`, got `float` (15.0)")."""
    text = str(exc)
    message, _, path = text.rpartition(" - at `")
    if not message:
        message, path = text, "$`"
    steps = _split(path.rstrip("`"))
    unknown = re.fullmatch(r"Object contains unknown field `(.+)`", message)
    if unknown:
        declared = declared_type(kind, steps)
        fields = (
            sorted(f.encode_name for f in declared.fields)
            if isinstance(declared, msgspec.inspect.StructType)
            else None
        )
        key = _dotted(_dotted(prefix, steps), [unknown.group(1)])
        return f"unknown key {key}" + (f"; allowed: {fields}" if fields is not None else "")
    missing = re.fullmatch(r"Object missing required field `(.+)`", message)
    if missing:
        return f"missing key {_dotted(_dotted(prefix, steps), [missing.group(1)])}"
    key = _dotted(prefix, steps) or "the table"
    value = value_at(data, steps)
    if isinstance(value, float) and not math.isfinite(value):
        return f"{key} must be finite, got {value!r}"
    phrase = _phrase(message, declared_type(kind, steps))
    if value is _MISSING or isinstance(value, dict):
        return f"{key} {phrase}"
    return f"{key} {phrase}, got {value!r}"


#: The largest text file an input may be (a scenario, a spec, requirements): far above any
#: real one, far below what would take a while to read (`--require /dev/zero`).
MAX_TEXT_BYTES = 16 * 2**20


def read_text(path: Path, what: str) -> str:
    """A UTF-8 text file's contents (a byte-order mark dropped), or `ConfigError` naming the
    file and why it cannot be read: missing, a directory, not a regular file (a FIFO, a
    device), larger than `MAX_TEXT_BYTES`, unreadable, not UTF-8."""
    shown = str(path)
    if not path.exists():
        raise ConfigError(f"{what} {shown!r} does not exist")
    if path.is_dir():
        raise ConfigError(f"{what} {shown!r} is a directory, not a file")
    if not path.is_file():
        raise ConfigError(f"{what} {shown!r} is not a regular file (a FIFO, device or socket)")
    try:
        size = path.stat().st_size
        if size > MAX_TEXT_BYTES:
            raise ConfigError(
                f"{what} {shown!r} is {size / 2**20:.0f} MiB: not a text file of the twin's "
                f"(at most {MAX_TEXT_BYTES // 2**20} MiB)"
            )
        return path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ConfigError(
            f"{what} {str(path)!r} is not UTF-8 text (byte {exc.start}: {exc.reason})"
        ) from None
    except OSError as exc:
        raise ConfigError(f"{what} {str(path)!r} cannot be read: {exc.strerror}") from None


def parse_toml(text: str, origin: str) -> dict[str, Any]:
    """TOML text as a table, or `ConfigError` naming `origin` and where the syntax broke."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{origin}: not valid TOML: {exc}") from exc
    except ValueError as exc:  # an integer literal of thousands of digits
        raise ConfigError(
            f"{origin}: not valid TOML for the twin: a number of more digits than Python reads "
            f"({str(exc).split(':')[0]})"
        ) from exc


def convert(data: Any, kind: type[T], prefix: str = "") -> T:
    """`data` (a parsed table) as a `kind`, or `ConfigError` naming the key and the value;
    `prefix` is the table's own dotted name in messages ("controller")."""
    if not isinstance(data, dict):
        raise ConfigError(f"[{prefix or 'table'}] must be a table, got {data!r}")
    try:
        return msgspec.convert(data, kind)
    except msgspec.ValidationError as exc:
        raise ConfigError(describe(exc, data, kind, prefix)) from None


def nulls_as_nan(data: Any, kind: type) -> Any:
    """`data` with null read as NaN wherever `kind` declares a plain float (JSON has no NaN:
    an undefined figure is written as null)."""

    def walk(value: Any, info: Any) -> Any:
        if value is None and isinstance(info, msgspec.inspect.FloatType):
            return math.nan
        if isinstance(info, msgspec.inspect.UnionType):
            structs = [t for t in info.types if isinstance(t, msgspec.inspect.StructType)]
            info = structs[0] if len(structs) == 1 else info
        if isinstance(value, dict) and isinstance(info, msgspec.inspect.StructType):
            types = {f.encode_name: f.type for f in info.fields}
            return {k: walk(v, types.get(k)) for k, v in value.items()}
        if isinstance(value, dict) and isinstance(info, msgspec.inspect.DictType):
            return {k: walk(v, info.value_type) for k, v in value.items()}
        if isinstance(value, list) and hasattr(info, "item_type"):
            return [walk(v, info.item_type) for v in value]
        if isinstance(value, list) and isinstance(info, msgspec.inspect.TupleType):
            return [walk(v, t) for v, t in zip(value, info.item_types, strict=False)]
        return value

    return walk(data, _type_info(kind))


def to_builtins(value: Any) -> Any:
    """A table (or any Struct) as plain dicts, lists and scalars (enums as their values)."""
    return msgspec.to_builtins(value)


def json_text(value: Any, indent: int | None = 2) -> str:
    """JSON of plain data or tables, keys sorted, NaN and infinity as null (JSON has neither:
    an undefined figure, a nip that let go). `indent=None`: one line (a journal's)."""
    data = msgspec.json.encode(value, order="sorted")
    return (data if indent is None else msgspec.json.format(data, indent=indent)).decode()
