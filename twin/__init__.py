"""nipstwin: a digital twin of a steerable-nips sheet transport.

Subpackages and modules: `twin.model` (the paper's equations), `twin.config` (scenarios),
`twin.plant_analytic` (eq 17 as a plant), `twin.loop` (runs), `twin.pipeline` (one run from a
scenario to its outputs: `twin.run`), `twin.summary`, `twin.figures`, `twin.report` (outputs)
and `twin.cli`. This file imports nothing heavy, so that
`controllers` can use `twin.model` without pulling in a simulator or plotting.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from twin.pipeline import Run

__version__ = "0.1.0"


def run(*args: Any, **kwargs: Any) -> Run:
    """One run: `twin.pipeline.run` (imported on the first call, so that `import twin` stays
    light for `controllers`)."""
    from twin.pipeline import run as _run

    return _run(*args, **kwargs)
