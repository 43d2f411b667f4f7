"""Scenario overrides: the one parser of the keys that studies, sweeps and the command line
name ("name", "section.name", "section.name[i]"), and the TOML rewrite that applies them."""

from __future__ import annotations

import re
import tomllib
from dataclasses import dataclass
from typing import Any

import tomli_w

from twin.core.errors import ConfigError


@dataclass(frozen=True)
class OverrideKey:
    """A key of a scenario as studies and sweeps name it: "name" (top level), "section.name",
    or one entry of a list, "section.name[i]"."""

    section: str | None
    name: str
    index: int | None

    @classmethod
    def parse(cls, key: str) -> OverrideKey:
        match = re.fullmatch(r"(?:([A-Za-z_][\w-]*)\.)?([A-Za-z_][\w-]*)(?:\[(\d+)\])?", key)
        if match is None:
            raise ConfigError(
                f"key {key!r} is not 'name', 'section.name' or 'section.name[i]' of a scenario"
            )
        section, name, index = match.groups()
        return cls(section, name, None if index is None else int(index))

    def table(self, data: dict[str, Any], create: bool) -> dict[str, Any]:
        """The table of `data` (a parsed scenario) that holds the key; `create` adds a
        missing section. A list entry must exist."""
        if self.section is None:
            table: Any = data
        elif create:
            table = data.setdefault(self.section, {})
        else:
            table = data.get(self.section)
        if not isinstance(table, dict):
            raise ConfigError(f"key {self!s}: {self.section!r} is not a table of the scenario")
        if self.index is not None:
            entries = table.get(self.name)
            if not isinstance(entries, list) or not self.index < len(entries):
                raise ConfigError(f"key {self!s}: {self.name!r} has no entry [{self.index}]")
        return table

    def __str__(self) -> str:
        where = self.name if self.section is None else f"{self.section}.{self.name}"
        return where if self.index is None else f"{where}[{self.index}]"


def apply_overrides(data: dict[str, Any], overrides: dict[str, Any]) -> dict[str, Any]:
    """A parsed scenario with {"section.key": value} (or "key", or "section.key[i]") replaced
    or added; `data` is left as it was (the changed tables are copies)."""
    out = dict(data)
    for key, value in overrides.items():
        where = OverrideKey.parse(key)
        section = out.get(where.section) if where.section is not None else None
        if where.section is not None and isinstance(section, dict):  # copy what it changes
            out[where.section] = dict(section)
        table = where.table(out, create=True)
        if where.index is None:
            table[where.name] = value
        else:
            table[where.name] = list(table[where.name])
            table[where.name][where.index] = value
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
