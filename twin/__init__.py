"""nipstwin: a digital twin of a steerable-nips sheet transport.

Subpackages and modules: `twin.model` (the paper's equations), `twin.config` (scenarios),
`twin.plant_analytic` (eq 17 as a plant), `twin.loop` (runs), `twin.summary`, `twin.figures`,
`twin.report` (outputs) and `twin.cli`. This file imports nothing heavy, so that
`controllers` can use `twin.model` without pulling in a simulator or plotting.
"""

__version__ = "0.1.0"
