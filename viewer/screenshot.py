"""Save a PNG of the episode viewer as a browser shows it (the README's picture is made this way).

Serves the viewer on a free local port, opens it in Debian's chromium through Playwright (the
`test` extra), moves to the asked frame and screenshots the page.

Usage: python -m warp_nutbolt.viewer.screenshot EPISODE.npz OUT.png [--frame K] [--trial K]
"""

from __future__ import annotations

import argparse
import socket
import threading
import time
from pathlib import Path

CHROMIUM = "/usr/bin/chromium"


def screenshot(episode: Path, out: Path, frame: int, trial: int = 0, size: tuple[int, int] = (1200, 800)) -> Path:
    from playwright.sync_api import sync_playwright

    from warp_nutbolt.io.atomic_write import atomic_file
    from warp_nutbolt.viewer.app import EpisodeViewer

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    viewer = EpisodeViewer(episode, port=port, verbose=False)
    viewer.trial = trial
    viewer.show(frame)
    threading.Thread(target=viewer.run, kwargs={"seconds": 120}, daemon=True).start()
    try:
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=CHROMIUM, headless=True, args=["--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--no-sandbox"])
            page = browser.new_page(viewport={"width": size[0], "height": size[1]})
            page.goto(viewer.url)
            page.wait_for_selector("canvas", timeout=60_000)
            time.sleep(6)  # the scene and meshes stream in after the canvas appears
            for close in page.locator(".mantine-Notification-closeButton").all():  # viser's notices (software WebGL)
                close.click()
            time.sleep(0.5)
            png = page.screenshot()
            browser.close()
    finally:
        viewer.stop()
    with atomic_file(out, "wb") as f:
        f.write(png)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("episode", type=Path)
    ap.add_argument("out", type=Path)
    ap.add_argument("--frame", type=int, default=0)
    ap.add_argument("--trial", type=int, default=0)
    args = ap.parse_args()
    print(screenshot(args.episode, args.out, args.frame, args.trial))


if __name__ == "__main__":
    main()
