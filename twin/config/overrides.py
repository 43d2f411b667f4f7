"""Scenario overrides: the one parser of the keys that studies, sweeps and the command line
name ("name", "section.name", "section.name[i]", deeper paths such as
"sensing.sensors[0].noise"), and the TOML rewrite that applies them."""

from __future__ import annotations

import re
import tomllib
from dataclasses import dataclass
from typing import Any

import tomli_w

from twin.core.errors import ConfigError

_PART = r"[A-Za-z_][\w-]*"
_KEY = re.compile(rf"{_PART}(?:\.{_PART}|\[\d+\])*")


@dataclass(frozen=True)
class OverrideKey:
    """A key of a scenario as studies and sweeps name it: a path of table keys and list
    indices, "name" (top level), "section.name", one entry of a list, "section.name[i]", and
    deeper, "sensing.sensors[2].delay_s" or "sensing.observer_params.model_error_m"."""

    path: tuple[str | int, ...]

    @classmethod
    def parse(cls, key: str) -> OverrideKey:
        if not isinstance(key, str) or _KEY.fullmatch(key) is None:
            raise ConfigError(
                f"key {key!r} is not 'name', 'section.name', 'section.name[i]' (or a deeper "
                f"path, 'section.list[i].name') of a scenario"
            )
        parts = re.findall(rf"({_PART})|\[(\d+)\]", key)
        return cls(tuple(name if name else int(index) for name, index in parts))

    def container(self, data: dict[str, Any], create: bool) -> Any:
        """The table or list of `data` (a parsed scenario) that holds the key's last part;
        `create` adds missing tables (never list entries, which must exist). `data`'s tables
        and lists on the way are replaced by copies when `create` (so that the caller may
        change the result without changing what `data` shared with another scenario)."""
        here: Any = data
        for depth, part in enumerate(self.path[:-1]):
            nxt = self.path[depth + 1]
            child = self._child(here, part, depth)
            if child is None and create and isinstance(part, str):
                child = [] if isinstance(nxt, int) else {}
            if isinstance(nxt, int) and not isinstance(child, list):
                raise ConfigError(f"key {self}: {self._named(depth)!r} is not a list")
            if isinstance(nxt, str) and not isinstance(child, dict):
                raise ConfigError(f"key {self}: {self._named(depth)!r} is not a table of the "
                                  f"scenario")  # fmt: skip
            if create:
                child = list(child) if isinstance(child, list) else dict(child)
                here[part] = child
            here = child
        last = self.path[-1]
        if isinstance(last, int) and not (isinstance(here, list) and last < len(here)):
            raise ConfigError(f"key {self}: {self._named(len(self.path) - 2)!r} has no entry "
                              f"[{last}]")  # fmt: skip
        return here

    def _child(self, here: Any, part: str | int, depth: int) -> Any:
        if isinstance(part, int):
            if not part < len(here):
                raise ConfigError(f"key {self}: {self._named(depth - 1)!r} has no entry [{part}]")
            return here[part]
        return here.get(part)

    def _named(self, depth: int) -> str:
        return str(OverrideKey(self.path[: depth + 1]))

    @property
    def section(self) -> str | None:
        """The top-level table the key is in (None: a top-level key)."""
        return str(self.path[0]) if len(self.path) > 1 else None

    def __str__(self) -> str:
        out = ""
        for part in self.path:
            out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else part)
        return out


def apply_overrides(data: dict[str, Any], overrides: dict[str, Any]) -> dict[str, Any]:
    """A parsed scenario with {"section.key": value} (or any `OverrideKey` path) replaced or
    added; `data` is left as it was (the changed tables and lists are copies)."""
    out = dict(data)
    for key, value in overrides.items():
        where = OverrideKey.parse(key)
        where.container(out, create=True)[where.path[-1]] = value
    return out


def with_overrides(text: str, overrides: dict[str, Any]) -> str:
    """Scenario TOML text with {"section.key": value} (or {"key": value}, or one list entry
    {"controller.k[3]": value}) replaced or added, for studies and sweeps; the result is
    validated when parsed, like any scenario. Written by tomli-w: types survive (an integer
    stays an integer, inf and nan stay TOML's inf and nan)."""
    return dump_toml(apply_overrides(tomllib.loads(text), overrides), overrides)


def dump_toml(data: dict[str, Any], overrides: dict[str, Any]) -> str:
    """A scenario table as TOML (tomli-w); `overrides` name what made it, in an error."""
    try:
        return tomli_w.dumps(data)
    except TypeError as exc:
        raise ConfigError(f"overrides {overrides!r} cannot be written as TOML: {exc}") from exc
