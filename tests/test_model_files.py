"""The MJCF files are the source of truth (Menagerie's habits): the physics options sit with
the mechanism, the servo gains in its default classes (a scenario's `[actuation]` overrides
only what it states), the contact bits are the named ones, and the model carries its license.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import pytest

from twin.config import load_scenario, parse_scenario, with_overrides
from twin.core.errors import ModelError
from twin.core.model_files import (
    BOX_BITS,
    MECHANISM_XML,
    MODELS_DIR,
    SCENE_XML,
    SUPPORT_BITS,
    SURFACE_BITS,
    mechanism_gains,
)
from twin.plants.mujoco.mjcf import compile_model


def _geoms(path: str) -> dict[str, ET.Element]:
    root = ET.parse(MODELS_DIR / path).getroot()
    return {g.get("name", ""): g for g in root.iter("geom") if g.get("name")}


def _bits(model: mujoco.MjModel, name: str) -> tuple[int, int]:
    geom = model.geom(name)
    return int(geom.contype[0]), int(geom.conaffinity[0])


def test_the_contact_bits_are_the_named_roles() -> None:
    """Every geom of the composed model touches what its role says: the wheels and idlers
    the sheet's boxes, the platen the support spheres, and nothing else (no wheel-platen,
    no wheel-wheel contact)."""
    model = compile_model(load_scenario("paper"))
    for side in ("left", "right"):
        assert _bits(model, f"{side}_wheel") == (SURFACE_BITS, BOX_BITS)
        assert _bits(model, f"{side}_idler") == (0, BOX_BITS)
    assert _bits(model, "platen") == (SURFACE_BITS, SUPPORT_BITS)
    strips = [i for i in range(model.ngeom) if model.geom_contype[i] == BOX_BITS]
    supports = [i for i in range(model.ngeom) if model.geom_contype[i] == SUPPORT_BITS]
    assert len(strips) == 40 and len(supports) > 40
    assert all(model.geom_conaffinity[i] == 0 for i in strips + supports)

    def touch(a: int, b: int) -> bool:
        ta, aa = int(model.geom_contype[a]), int(model.geom_conaffinity[a])
        tb, ab = int(model.geom_contype[b]), int(model.geom_conaffinity[b])
        return bool(ta & ab or tb & aa)

    wheel, platen = model.geom("left_wheel").id, model.geom("platen").id
    assert touch(wheel, strips[0]) and touch(platen, supports[0])
    assert not touch(wheel, platen) and not touch(wheel, model.geom("right_wheel").id)
    assert not touch(platen, strips[0]) and not touch(wheel, supports[0])


def test_the_physics_options_sit_with_the_mechanism() -> None:
    """nips.xml alone compiles with the options the twin was measured on (the scene adds only
    the platen, lights and cameras)."""
    model = mujoco.MjModel.from_xml_path(str(MECHANISM_XML))
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER
    assert model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    assert model.opt.solver == mujoco.mjtSolver.mjSOL_NEWTON
    assert model.opt.impratio == 1.0
    assert model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_ISLAND
    assert model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_MIDPHASE
    assert "<option" not in SCENE_XML.read_text()


def test_actuation_overrides_only_the_gains_it_states() -> None:
    """A scenario that states one gain changes that one; the others are nips.xml's."""
    paper = load_scenario("paper")
    stated = parse_scenario(with_overrides(paper.source_text, {"actuation.drive_kv": 0.08}))
    assert stated.actuation.gains() == {**mechanism_gains(), "drive_kv": 0.08}
    model = compile_model(stated)
    xml = mujoco.MjModel.from_xml_path(str(MECHANISM_XML))
    for side in ("left", "right"):
        drive = model.actuator(f"{side}_drive")
        assert drive.gainprm[0] == 0.08 and drive.biasprm[2] == -0.08
        for name in ("steer", "steer_rate"):
            ours, theirs = model.actuator(f"{side}_{name}"), xml.actuator(f"{side}_{name}")
            assert (ours.gainprm == theirs.gainprm).all() and (ours.biasprm == theirs.biasprm).all()


def test_a_model_without_a_gain_says_which(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from twin.core import model_files

    broken = tmp_path / "nips.xml"
    broken.write_text(MECHANISM_XML.read_text().replace('<velocity kv="0.05"/>', "<velocity/>"))
    monkeypatch.setattr(model_files, "MECHANISM_XML", broken)
    model_files.mechanism_gains.cache_clear()
    try:
        with pytest.raises(ModelError, match=r"default class 'drive' has no <velocity kv=\.\.\.>"):
            model_files.mechanism_gains()
    finally:
        model_files.mechanism_gains.cache_clear()


def test_the_model_carries_its_license() -> None:
    text = (MODELS_DIR / "LICENSE").read_text()
    assert "nipstwin" in text and "LicenseRef-Proprietary" in text


def _keyframe_numbers(text: str) -> tuple[str, list[float]]:
    """The file with its <key .../> numbers taken out, and the numbers."""
    import re

    numbers: list[float] = []

    def take(match: re.Match[str]) -> str:
        numbers.extend(float(v) for v in match[2].split())
        return f'{match[1]}="..."'

    line = re.compile(r'\b(qpos|qvel|act|ctrl|mpos|mquat)="([^"]*)"')
    keys = re.compile(r"<key\b[^>]*/>", re.S)
    return keys.sub(lambda m: line.sub(take, m[0]), text), numbers


def test_the_committed_home_keyframe_model_is_a_fresh_export(tmp_path: Path) -> None:
    """models/paper.xml (the paper scenario composed, with its home keyframe: the settled,
    loaded, rolling start) is what `twin model export paper` writes now, to the printed
    precision of its keyframe; it loads in MuJoCo alone and resets to that keyframe."""
    import subprocess
    import sys

    fresh = tmp_path / "paper.xml"
    subprocess.run([sys.executable, "-m", "twin.cli", "model", "export", "paper", str(fresh)],
                   check=True, capture_output=True)  # fmt: skip
    committed = MODELS_DIR / "paper.xml"
    ours, our_numbers = _keyframe_numbers(fresh.read_text())
    theirs, their_numbers = _keyframe_numbers(committed.read_text())
    assert ours == theirs, "regenerate: twin model export paper models/paper.xml"
    assert our_numbers == pytest.approx(their_numbers, rel=1e-4, abs=1e-8)
    model = mujoco.MjModel.from_xml_path(str(committed))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    assert data.qvel.any() and data.ctrl.any()  # rolling, servo targets set
