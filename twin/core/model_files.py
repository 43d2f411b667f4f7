"""The MJCF files (`models/`) as the source of truth, read without MuJoCo: where they are, the
servo gains their default classes carry (which a scenario's `[actuation]` overrides only where
it states a key), and the contact bits their geoms use, named.

Read with the standard library's XML parser, so that the analytic path (which needs the drive
gain for the drive's compliance) never loads MuJoCo.
"""

from __future__ import annotations

import functools
import xml.etree.ElementTree as ET
from importlib import resources
from pathlib import Path

from twin.core.errors import ModelError


def _models_dir() -> Path:
    """The MJCF folder: `twin.models`, the package data an installed wheel carries
    (pyproject.toml maps it onto the repository's top-level models/), else models/ of the
    source checkout this module sits in (run without installing)."""
    try:
        # A namespace package (models/ has no __init__.py): files() is a MultiplexedPath,
        # whose children are real paths.
        scene = resources.files("twin.models") / "scene.xml"
        if scene.is_file():
            return Path(str(scene)).parent
    except ModuleNotFoundError:
        pass
    return Path(__file__).resolve().parents[2] / "models"


MODELS_DIR = _models_dir()
SCENE_XML = MODELS_DIR / "scene.xml"
MECHANISM_XML = MODELS_DIR / "nips.xml"

#: The contact bits (MuJoCo's contype / conaffinity), one per role. The model files write
#: them as numbers; `tests/test_model_files.py` checks each geom against this map.
#: Bit 1: the mechanism's surfaces (the wheels' and the platen's contype), what a flex sheet
#: (the shell, its conaffinity) touches.
SURFACE_BITS = 1
#: Bit 2: the strip sheet's support spheres (contype), what the platen (conaffinity) touches.
SUPPORT_BITS = 2
#: Bit 4: the strip sheet's boxes and the shell (contype), what the wheels and the idlers
#: (conaffinity) touch.
BOX_BITS = 4

#: The servo gains of `[actuation]`: each key's default class and attribute in nips.xml.
GAIN_DEFAULTS = {
    "drive_kv": ("drive", "velocity", "kv"),
    "steer_kp": ("steer_position", "position", "kp"),
    "steer_kv": ("steer_rate", "velocity", "kv"),
}


@functools.cache
def mechanism_gains() -> dict[str, float]:
    """The servo gains nips.xml's default classes carry, by `[actuation]` key."""
    try:
        root = ET.parse(MECHANISM_XML).getroot()
    except (OSError, ET.ParseError) as exc:
        raise ModelError(f"cannot read {MECHANISM_XML}: {exc}") from exc
    classes = {d.get("class"): d for d in root.iter("default")}
    gains = {}
    for key, (cls, element, attribute) in GAIN_DEFAULTS.items():
        node = classes.get(cls)
        found = None if node is None else node.find(element)
        if found is None or found.get(attribute) is None:
            raise ModelError(
                f"{MECHANISM_XML}: default class {cls!r} has no <{element} {attribute}=...> "
                f"(the default of [actuation] {key})"
            )
        gains[key] = float(found.get(attribute, "nan"))
    return gains
