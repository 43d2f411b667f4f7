"""nipstwin: a digital twin of a steerable-nips sheet transport.

Subpackages and modules: `twin.core.model` (the paper's equations), `twin.config` (scenarios),
`twin.plants.analytic` (eq 17 as a plant), `twin.engine.loop` (runs), `twin.pipeline` (one run from
a scenario to its outputs: `twin.run`), `twin.records.summary`, `twin.outputs.figures`,
`twin.outputs.report` (outputs)
and `twin.cli`. This file imports nothing heavy, so that
`controllers` can use `twin.core.model` without pulling in a simulator or plotting.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from twin.pipeline import Run

__version__ = "0.1.0"


def run(*args: Any, **kwargs: Any) -> Run:
    """One run: `twin.pipeline.run` (imported on the first call, so that `import twin` stays
    light for `controllers`)."""
    from twin.pipeline import run as _run

    return _run(*args, **kwargs)


def _claim_controllers() -> None:
    """The tool's `controllers` package, the one beside this one (checked out or installed
    together), bound to its name before anything imports it: a user's `controllers.py` or
    `controllers/` earlier on the path (the working directory of `python -m twin.cli`,
    PYTHONPATH) cannot stand in for it. A user's file of that name loads by its path
    (`kind = "path/controllers.py:Class"`, `controllers.registry`)."""
    init = Path(__file__).resolve().parent.parent / "controllers" / "__init__.py"
    if "controllers" in sys.modules or not init.is_file():
        return
    spec = importlib.util.spec_from_file_location(
        "controllers", init, submodule_search_locations=[str(init.parent)]
    )
    if spec is None or spec.loader is None:
        return
    module = importlib.util.module_from_spec(spec)
    sys.modules["controllers"] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules["controllers"]
        raise


_claim_controllers()
