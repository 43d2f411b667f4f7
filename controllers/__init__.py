"""Controllers: pure objects mapping observations to commands. They never import mujoco.

    from controllers import Command, Controller, Observation, Reference

`controllers.interface` defines the interface, `controllers.registry` finds a controller by
name ("paper", "creep-robust", or "module:Class"); the built-ins are `controllers.paper` and
`controllers.creep_robust`.
"""

from controllers.interface import Command, Controller, Observation
from twin.core.model import NipModel, Reference

__all__ = ["Command", "Controller", "NipModel", "Observation", "Reference"]
