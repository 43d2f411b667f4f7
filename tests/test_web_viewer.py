"""`twin replay --serve` in a real browser: Debian's headless Chromium (`make browser`, which
`.ci/run` runs) driven by playwright opens the served web viewer, waits until the
recording's plots are drawn, and the screenshot is checked: the viewer did not crash, the
3-D view and the plots are there, and the time line reached the end of the run.

Nothing is installed here: without a Chromium the test is skipped, except in CI (CI=true),
where it fails.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from twin.outputs.screenshot import DRAWN_PIXELS, chromium, shoot

ROOT = Path(__file__).resolve().parents[1]


def _chromium() -> str:
    found = chromium()
    if found is None:
        message = "no headless Chromium: `make browser` installs Debian's"
        if os.environ.get("CI"):
            pytest.fail(message)
        pytest.skip(message)
    return found


@pytest.mark.slow
def test_the_served_web_viewer_shows_the_recording(tmp_path: Path) -> None:
    chromium_path = _chromium()
    pytest.importorskip("playwright.sync_api")
    from PIL import Image

    env = {**os.environ, "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg"}
    twin = [sys.executable, "-m", "twin.cli"]
    out = tmp_path / "run"
    made = subprocess.run(
        [*twin, "run", "paper", "--plant", "mujoco", "--out", str(out), "--quiet",
         "--figures", "none"],
        env=env, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert made.returncode in (0, 3), made.stderr
    server = subprocess.Popen(
        [*twin, "replay", str(out / "paper.mcap"), "--serve", "--web-port", "0"],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        assert server.stdout is not None
        line = server.stdout.readline()
        match = re.search(r"open (http://localhost:\d+/\S+) in a browser", line)
        assert match, line + (server.stderr.read() if server.poll() is not None else "")
        shot = tmp_path / "viewer.png"
        pixels = shoot(match.group(1), shot, chromium_path)
        image = np.asarray(Image.open(shot))[:, :, :3].astype(int)
        assert image.std() > 20, "a blank page"
        assert pixels > DRAWN_PIXELS, f"the plots hold {pixels} coloured pixels"
        # The 3-D view (the left third, below the top bar): the platen and its grid, not
        # one flat colour.
        scene = image[60:680, : image.shape[1] // 3]
        assert len(np.unique(scene.reshape(-1, 3), axis=0)) > 200
        # The server keeps serving until it is interrupted, and then ends cleanly.
        assert server.poll() is None
        server.send_signal(2)
        assert server.wait(timeout=30) == 0
    finally:
        if server.poll() is None:
            server.kill()
        server.communicate()  # and its pipes closed
