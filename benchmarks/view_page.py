"""The viewer's page in headless Chromium: load time and frames per second while a plan plays.

    python benchmarks/view_page.py [--seed 5] [--robot finger] [--seconds 10] [--screenshots docs/view]

Plans the default problem (finger, seed 5: 30 pushes), serves it with `pushplan view`,
opens the page in headless Chromium (WebGL drawn on the CPU by SwiftShader: a lower
bound for a browser with a GPU) and prints: the time to the page's load event, the time
until the scene is drawn (the object's colour on screen), and while it plays at 1x the
frames the page drew per second (WebGL frames with draw calls, counted in the page). With
--screenshots, it also writes the viewer page's pictures there (docs/view): `plan_tree.png` (the plan with
its tree, at the start) and `middle_push.png` (stepped to the middle push, after it).
"""

from __future__ import annotations

import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Literal

import tyro

from _browser import Chromium, colour_pixels  # beside this script
from pushplan import Problem, SceneConfig, TwoLevelRRT

COUNT_FRAMES = """
window.__frames = 0;
let drew = false;
for (const C of [WebGLRenderingContext, WebGL2RenderingContext]) {
  for (const name of ["drawArrays", "drawElements", "drawArraysInstanced", "drawElementsInstanced"]) {
    const f = C.prototype[name];
    if (f) C.prototype[name] = function (...args) { drew = true; return f.apply(this, args); };
  }
}
(function tick() { if (drew) { window.__frames++; drew = false; } requestAnimationFrame(tick); })();
"""
"""Counts animation frames in which WebGL drew something (viser draws on demand, not every frame)."""
TICK = """(() => {{
  let e = [...document.querySelectorAll("*")].find(e => !e.childElementCount && e.textContent.trim() === "{}");
  while (!e.querySelector("input[type=checkbox]")) e = e.parentElement;
  e.querySelector("input[type=checkbox]").click();
}})()"""
"""Ticks the checkbox labelled {}."""
DISMISS = "document.querySelectorAll('.mantine-Notification-closeButton').forEach(b => b.click())"
PINK = (217, 89, 153)
"""The polyflap's flange a."""


def main(
    seed: int = 5,
    robot: Literal["finger", "katana"] = "finger",
    seconds: float = 10.0,
    screenshots: Path | None = None,
    width: int = 1280,
    height: int = 800,
) -> None:
    """Args:
    seed: Seed of the default problem.
    robot: The pusher.
    seconds: How long to count frames while playing.
    screenshots: Folder for the viewer page's two pictures (none: no pictures).
    width: Browser window width [pixels].
    height: Browser window height [pixels].
    """
    result = TwoLevelRRT(Problem(scene=SceneConfig(robot=robot), seed=seed), workers=1).plan()
    n = len(result.pushes)
    print(f"plan: {n} pushes, {result.stats.nodes} nodes")
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "plan.json"
        result.save(path)
        server = subprocess.Popen(
            [sys.executable, "-m", "pushplan.cli", "view", str(path), "--port", "0"], stdout=subprocess.PIPE, text=True
        )
        browser = None
        try:
            address = re.search(r"http://\S+", server.stdout.readline()).group(0)
            browser = Chromium(width, height)
            clock = time.perf_counter()
            loaded = browser.open(address, before_load=COUNT_FRAMES)
            browser.wait_for(lambda im: colour_pixels(im, PINK) > 200, every=0.1)
            drawn = time.perf_counter() - clock
            print(f"page load event {loaded:.2f} s; scene drawn {drawn:.2f} s after navigating")
            browser.evaluate(DISMISS)
            time.sleep(1.0)
            if screenshots is not None:
                screenshots.mkdir(parents=True, exist_ok=True)
                save(browser, screenshots / "plan_tree.png")
            browser.click("play")
            time.sleep(1.0)
            start = browser.evaluate("window.__frames")
            time.sleep(seconds)
            frames = browser.evaluate("window.__frames") - start
            print(f"playing at 1x: {frames / seconds:.1f} frames/s drawn over {seconds:.0f} s ({frames} frames)")
            browser.click("pause")
            time.sleep(1.0)  # the page handles clicks on several threads: let this one land first
            if screenshots is not None:
                browser.click("first")
                for _ in range(n // 2 - 1):
                    browser.click("next")
                    time.sleep(0.2)
                browser.evaluate(TICK.format("after the push"))
                time.sleep(3.0)
                save(browser, screenshots / "middle_push.png")
                print(f"wrote {screenshots / 'plan_tree.png'} and {screenshots / 'middle_push.png'}")
        finally:
            if browser is not None:
                browser.close()
            server.terminate()
            server.wait()


def save(browser: Chromium, path: Path) -> None:
    import imageio.v3 as iio

    iio.imwrite(path, browser.screenshot())


if __name__ == "__main__":
    tyro.cli(main)
