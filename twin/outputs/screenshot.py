"""A screenshot of a recording in Rerun's web viewer, as a browser shows it: the recording is
served (`twin.outputs.rerun_view.serve`), a headless Chromium (Debian's, `make browser`) driven by
playwright opens the viewer with software WebGL, waits until the plots are drawn, and saves
the page. `make screenshot` writes docs/rerun_layout.png with it; the web viewer's test
checks a served recording the same way.

    python -m twin.outputs.screenshot recordings/paper/paper.mcap docs/rerun_layout.png
"""

from __future__ import annotations

import os
import shutil
import sys
import time
from pathlib import Path

import numpy as np

#: Software WebGL (SwiftShader): a machine without a GPU, as in CI. WebGPU on the software
#: adapter refuses the viewer's 32 MiB buffers.
BROWSER_ARGS = ("--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader")
WIDTH, HEIGHT = 1280, 720
#: Saturated pixels in the plots' part of the page once the paper run's plots are drawn
#: (about 6,500 at 1280 x 720); a viewer still starting, or its empty panels, a few hundred.
DRAWN_PIXELS = 3000


def chromium() -> str | None:
    """The Chromium to drive: $NIPSTWIN_CHROMIUM, or `chromium` on PATH."""
    return os.environ.get("NIPSTWIN_CHROMIUM") or shutil.which("chromium")


def plot_pixels(image: np.ndarray) -> int:
    """Saturated pixels (the series' colours) in the right-hand two thirds: the plots."""
    rgb = image[:, image.shape[1] // 3 :, :3].astype(int)
    return int(((rgb.max(axis=2) - rgb.min(axis=2)) > 80).sum())


def shoot(url: str, png: Path, browser: str, timeout_s: float = 120.0) -> int:
    """Open the served viewer at `url`, wait until its plots are drawn (or `timeout_s`),
    save the page to `png`; returns the plots' coloured pixels. Raises RuntimeError when the
    viewer crashed."""
    from PIL import Image
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        chrome = p.chromium.launch(executable_path=browser, headless=True, args=BROWSER_ARGS)
        page = chrome.new_page(viewport={"width": WIDTH, "height": HEIGHT})
        page.goto(url + "&renderer=webgl")
        deadline, pixels = time.monotonic() + timeout_s, 0
        while time.monotonic() < deadline and pixels <= DRAWN_PIXELS:
            time.sleep(2.0)
            shown = page.inner_text("body")
            if "Rerun has crashed" in shown:
                raise RuntimeError(f"the web viewer crashed: {shown[:500]}")
            page.screenshot(path=str(png))
            pixels = plot_pixels(np.asarray(Image.open(png)))
        time.sleep(3.0)  # the rest of the stream
        page.screenshot(path=str(png))
        chrome.close()
    return plot_pixels(np.asarray(Image.open(png)))


def main(argv: list[str]) -> int:
    from twin.outputs.recording import read_recording
    from twin.outputs.rerun_view import serve

    if len(argv) != 2:
        print("usage: python -m twin.outputs.screenshot RECORDING.mcap OUT.png", file=sys.stderr)
        return 2
    browser = chromium()
    if browser is None:
        print(
            "twin.outputs.screenshot: no Chromium: `make browser` installs Debian's",
            file=sys.stderr,
        )
        return 2
    url, stream = serve(read_recording(Path(argv[0])), web_port=0)
    pixels = shoot(url, Path(argv[1]), browser)
    stream.disconnect()
    print(f"wrote {argv[1]} ({pixels} plot pixels)")
    return 0 if pixels > DRAWN_PIXELS else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
