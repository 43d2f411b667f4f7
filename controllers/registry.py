"""Controllers by name: the built-ins, or a user's class as "module:Class" (importlib).

`controller_class(kind)` resolves `[controller] kind`; `build(kind, model, reference, params)`
constructs it with the table's other keys as keyword arguments. Errors name the controller:
an unknown built-in, a module that does not import, a missing class, or a constructor that
refuses its parameters are all `ConfigError` (bad input, exit 2 at the command line).
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping
from typing import Any

from controllers.interface import Controller
from twin.errors import ConfigError
from twin.model import NipModel, Reference

#: The built-in controllers: name -> "module:Class".
BUILTIN = {
    "paper": "controllers.paper:PaperController",
    "creep-robust": "controllers.creep_robust:CreepRobustController",
    "manoeuvre": "controllers.manoeuvre:Manoeuvre",
}


def controller_class(kind: str) -> type[Controller]:
    """The class `kind` names: a built-in name or "package.module:ClassName"."""
    target = BUILTIN.get(kind, kind)
    module_name, colon, class_name = target.partition(":")
    if not colon or not module_name or not class_name:
        raise ConfigError(
            f"controller.kind = {kind!r} is neither a built-in controller {sorted(BUILTIN)} nor "
            f"'module:Class' (a class importable from the Python path)"
        )
    try:
        module = importlib.import_module(module_name)
    except Exception as exc:  # any failure to import a user's module is bad input
        raise ConfigError(
            f"controller.kind = {kind!r}: module {module_name!r} cannot be imported "
            f"({type(exc).__name__}: {exc}); is its directory on PYTHONPATH?"
        ) from exc
    cls = getattr(module, class_name, None)
    if not isinstance(cls, type):
        raise ConfigError(
            f"controller.kind = {kind!r}: module {module_name!r} has no class {class_name!r}"
        )
    missing = [f"{m}()" for m in ("reset", "step") if not callable(getattr(cls, m, None))]
    if missing:
        raise ConfigError(
            f"controller.kind = {kind!r}: {class_name} lacks {' and '.join(missing)}; a "
            f"controller implements reset(observation) and step(observation, period_s)"
        )
    return cls


def build(kind: str, model: NipModel, reference: Reference,
          params: Mapping[str, Any]) -> Controller:  # fmt: skip
    """The controller `kind`, constructed as ``cls(model, reference, **params)``."""
    cls = controller_class(kind)
    try:
        return cls(model, reference, **params)  # type: ignore[call-arg]
    except ConfigError as exc:
        raise ConfigError(f"controller {kind!r}: {exc}") from exc
    except Exception as exc:  # a user's constructor refusing its parameters
        raise ConfigError(
            f"controller {kind!r} could not be built from [controller] parameters "
            f"{sorted(params)}: {type(exc).__name__}: {exc}"
        ) from exc
