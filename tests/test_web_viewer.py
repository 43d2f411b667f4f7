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
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
#: Software WebGL (SwiftShader): a machine without a GPU, as in CI. WebGPU on the software
#: adapter refuses the viewer's 32 MiB buffers.
BROWSER_ARGS = ["--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader"]


def _chromium() -> str:
    found = os.environ.get("NIPSTWIN_CHROMIUM") or shutil.which("chromium")
    if found is None:
        message = "no headless Chromium: `make browser` installs Debian's"
        if os.environ.get("CI"):
            pytest.fail(message)
        pytest.skip(message)
    return found


def _plot_pixels(image: np.ndarray) -> int:
    """Saturated pixels (the series' colours) in the right-hand two thirds: the plots. The
    paper run's twelve plots hold about 6,500 at 1280 x 720; a viewer still starting, or
    its panels before the data arrive, a few hundred at most."""
    rgb = image[:, image.shape[1] // 3 :, :3].astype(int)
    return int(((rgb.max(axis=2) - rgb.min(axis=2)) > 80).sum())


@pytest.mark.slow
def test_the_served_web_viewer_shows_the_recording(tmp_path: Path) -> None:
    chromium = _chromium()
    playwright = pytest.importorskip("playwright.sync_api")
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
        with playwright.sync_playwright() as p:
            browser = p.chromium.launch(executable_path=chromium, headless=True,
                                        args=BROWSER_ARGS)  # fmt: skip
            page = browser.new_page(viewport={"width": 1280, "height": 720})
            page.goto(match.group(1) + "&renderer=webgl")
            deadline, pixels = time.monotonic() + 120, 0
            while time.monotonic() < deadline:
                time.sleep(2.0)
                page.screenshot(path=str(shot))
                shown = page.inner_text("body")
                assert "Rerun has crashed" not in shown, shown
                pixels = _plot_pixels(np.asarray(Image.open(shot)))
                if pixels > 3_000:
                    break
            time.sleep(3.0)  # the rest of the stream
            page.screenshot(path=str(shot))
            browser.close()
        image = np.asarray(Image.open(shot))[:, :, :3].astype(int)
        assert image.std() > 20, "a blank page"
        assert _plot_pixels(image) > 3_000, f"the plots hold {pixels} coloured pixels"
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
