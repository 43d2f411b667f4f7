"""Controllers by name: the built-ins, or a user's class as "module:Class" (importlib) or
"path/to/file.py:Class" (loaded from the file, under a module name that cannot collide).

`controller_class(kind)` resolves `[controller] kind`; `build(kind, model, reference, params)`
constructs it with the table's other keys as keyword arguments. Errors name the controller:
an unknown built-in, a module that does not import, a missing class, or a constructor that
refuses its parameters are all `ConfigError` (bad input, exit 2 at the command line).
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import sys
from collections.abc import Mapping
from pathlib import Path
from types import ModuleType
from typing import Any

from controllers.interface import Controller
from twin.core.errors import USER_FAILURES, ConfigError, describe_failure
from twin.core.model import NipModel, Reference

#: The built-in controllers: name -> "module:Class".
BUILTIN = {
    "paper": "controllers.paper:PaperController",
    "creep-robust": "controllers.creep_robust:CreepRobustController",
    "manoeuvre": "controllers.manoeuvre:Manoeuvre",
}


def _from_file(path: Path, kind: str) -> ModuleType:
    """The module of a controller file, loaded under a name of its own (its resolved path's
    digest), so that the file's name cannot collide with a package (the tool's `controllers`
    or `twin`, or one of the user's); the file's directory is not put on the Python path."""
    resolved = path.expanduser().resolve()
    if not resolved.is_file():
        raise ConfigError(
            f"controller.kind = {kind!r}: {str(path)!r} is not a file (a relative path is read "
            f"from the working directory, {str(Path.cwd())!r})"
        )
    name = "nipstwin_user_" + hashlib.sha256(str(resolved).encode()).hexdigest()[:16]
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, resolved)
    if spec is None or spec.loader is None:
        raise ConfigError(f"controller.kind = {kind!r}: {str(path)!r} is not a Python file")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses and pickling look the module up by its name
    try:
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[name]
        raise
    return module


def controller_class(kind: str) -> type[Controller]:
    """The class `kind` names: a built-in name, "package.module:ClassName" (imported from the
    Python path) or "path/to/file.py:ClassName" (loaded from that file)."""
    target = BUILTIN.get(kind, kind)
    module_name, colon, class_name = target.partition(":")
    if not colon or not module_name or not class_name:
        raise ConfigError(
            f"controller.kind = {kind!r} is neither a built-in controller {sorted(BUILTIN)} nor "
            f"'module:Class' (a class importable from the Python path) nor "
            f"'path/to/file.py:Class'"
        )
    try:
        if module_name.endswith(".py"):
            module = _from_file(Path(module_name), kind)
        else:
            module = importlib.import_module(module_name)
    except ConfigError:
        raise
    except USER_FAILURES as exc:  # any failure to import a user's module is bad input
        raise ConfigError(
            f"controller.kind = {kind!r}: module {module_name!r} cannot be imported "
            f"({describe_failure(exc)})"
            + ("" if module_name.endswith(".py") else "; is its directory on PYTHONPATH?")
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
    except USER_FAILURES as exc:  # a user's constructor refusing its parameters
        raise ConfigError(
            f"controller {kind!r} could not be built from [controller] parameters "
            f"{sorted(params)}: {describe_failure(exc)}"
        ) from exc
