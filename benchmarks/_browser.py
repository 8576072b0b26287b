"""Headless Chromium driven through its DevTools protocol (a websocket): load a page, run script, take screenshots.

Used by benchmarks/view_page.py and view_live.py, and by the viewer's browser test (tests/test_view.py).
WebGL draws on the CPU (SwiftShader), so the page needs time to draw: callers poll `screenshot()`.
"""

from __future__ import annotations

import base64
import glob
import io
import itertools
import json
import os
import shutil
import signal
import subprocess
import tempfile
import threading
import time

import numpy as np

FLAGS = (
    "--headless",
    "--no-sandbox",  # as root, in a container
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",  # WebGL on the CPU
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--remote-debugging-port=0",  # the port it picks is printed on stderr
)
"""What Chromium needs here: headless, as root, WebGL drawn on the CPU, nothing fetched from outside."""


def executable() -> str | None:
    """Debian's chromium (`apt-get install chromium`), if installed."""
    return shutil.which("chromium") or shutil.which("chromium-browser")


class Chromium:
    """One headless Chromium with one page; `close()` ends it and every process it started."""

    def __init__(self, width: int = 1280, height: int = 800, timeout: float = 60.0) -> None:
        import websockets.sync.client  # viser's own dependency

        exe = executable()
        if exe is None:
            raise FileNotFoundError("chromium is not installed (apt-get install chromium)")
        self.profile = tempfile.mkdtemp(prefix="pushplan-chromium-")
        self.proc = subprocess.Popen(
            [exe, *FLAGS, f"--user-data-dir={self.profile}", f"--window-size={width},{height}", "about:blank"],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
            start_new_session=True,  # its own process group, ended as one
        )
        self._endpoint: str | None = None
        found = threading.Event()
        threading.Thread(target=self._drain, args=(found,), daemon=True).start()
        try:
            if not found.wait(timeout) or self._endpoint is None:
                raise RuntimeError("chromium did not open its DevTools port")
            self.ws = websockets.sync.client.connect(self._endpoint, max_size=None)
            self._ids = itertools.count(1)
            self._session = None
            target = self.call("Target.createTarget", url="about:blank")["targetId"]
            self._session = self.call("Target.attachToTarget", targetId=target, flatten=True)["sessionId"]
        except BaseException:
            self.close()
            raise

    def _drain(self, found: threading.Event) -> None:
        # Chromium logs a lot on stderr; read it all, so that it never blocks on a full pipe.
        for line in self.proc.stderr:
            if self._endpoint is None and "DevTools listening on " in line:
                self._endpoint = line.split("DevTools listening on ", 1)[1].strip()
                found.set()
        found.set()

    def call(self, method: str, *, to_browser: bool = False, **params) -> dict:
        """One DevTools command to the page (to the browser itself, or before there is a page); its result.

        Events that arrive meanwhile are dropped.
        """
        ident = next(self._ids)
        message = {"id": ident, "method": method, "params": params}
        if self._session is not None and not to_browser:
            message["sessionId"] = self._session
        self.ws.send(json.dumps(message))
        while True:
            message = json.loads(self.ws.recv(timeout=120))
            if message.get("id") == ident:
                if "error" in message:
                    raise RuntimeError(f"{method}: {message['error']}")
                return message["result"]

    def open(self, url: str, before_load: str | None = None, timeout: float = 60.0) -> float:
        """Navigate to `url` and wait for its load event; the seconds that took.

        `before_load`: script run in the page before its own.
        """
        self.call("Page.enable")
        if before_load is not None:
            self.call("Page.addScriptToEvaluateOnNewDocument", source=before_load)
        clock = time.perf_counter()
        self.call("Page.navigate", url=url)
        end = time.monotonic() + timeout
        while json.loads(self.ws.recv(timeout=max(0.1, end - time.monotonic()))).get("method") != "Page.loadEventFired":
            pass
        return time.perf_counter() - clock

    def save_downloads(self, folder: str) -> None:
        """Files the page downloads go to `folder`."""
        self.call("Browser.setDownloadBehavior", to_browser=True, behavior="allow", downloadPath=str(folder))

    def evaluate(self, expression: str):
        """The value of a JavaScript expression in the page (a promise is awaited)."""
        result = self.call("Runtime.evaluate", expression=expression, returnByValue=True, awaitPromise=True)
        if "exceptionDetails" in result:
            raise RuntimeError(f"{expression}: {result['exceptionDetails']}")
        return result["result"].get("value")

    def click(self, label: str) -> None:
        """Click the page's button labelled `label`."""
        find = f"[...document.querySelectorAll('button')].find(b => b.textContent.trim() === {json.dumps(label)})"
        self.evaluate(f"{find}.click()")

    def screenshot(self) -> np.ndarray:
        """The page as it is drawn now, `(height, width, 3)` uint8."""
        import imageio.v3 as iio

        data = self.call("Page.captureScreenshot", format="png")["data"]
        return iio.imread(io.BytesIO(base64.b64decode(data)))[..., :3]

    def wait_for(self, check, timeout: float = 90.0, every: float = 0.5) -> np.ndarray:
        """Screenshots until `check(image)` holds; the image (raises TimeoutError after `timeout` [s])."""
        end = time.monotonic() + timeout
        while True:
            image = self.screenshot()
            if check(image):
                return image
            if time.monotonic() > end:
                raise TimeoutError("the page did not draw what was expected")
            time.sleep(every)

    def close(self) -> None:
        """End the browser and all its processes; remove its profile."""
        ws = getattr(self, "ws", None)
        if ws is not None:
            ws.close()
        for sig in (signal.SIGTERM, signal.SIGKILL):
            if not self.alive():
                break
            os.killpg(self.proc.pid, sig)
            end = time.monotonic() + 10
            while self.alive() and time.monotonic() < end:
                self.proc.poll()  # reaps the main process once it has exited
                time.sleep(0.1)
        self.proc.poll()
        shutil.rmtree(self.profile, ignore_errors=True)

    def alive(self) -> list[int]:
        """The browser's processes still running (its process group; zombies awaiting their parent are not)."""
        return living_in_group(self.proc.pid)


def living_in_group(pgid: int) -> list[int]:
    """Processes of process group `pgid` that are not zombies (from /proc)."""
    found = []
    for stat in glob.glob("/proc/[0-9]*/stat"):
        try:
            with open(stat) as f:
                state, _, group = f.read().rsplit(")", 1)[1].split()[:3]
        except (OSError, IndexError, ValueError):
            continue  # it ended meanwhile
        if int(group) == pgid and state != "Z":
            found.append(int(stat.split("/")[2]))
    return found


def colour_pixels(image: np.ndarray, rgb) -> int:
    """How many pixels have the hue of `rgb` `(3,)` (0-255), within 10 degrees, however lit (not grey, not black)."""
    from matplotlib.colors import rgb_to_hsv

    target = rgb_to_hsv(np.asarray(rgb, dtype=float) / 255.0)
    hsv = rgb_to_hsv(image.reshape(-1, 3) / 255.0)
    hue = np.abs(hsv[:, 0] - target[0])
    hue = np.minimum(hue, 1.0 - hue) * 360.0
    return int(np.count_nonzero((hue < 10.0) & (hsv[:, 1] > 0.4 * target[1]) & (hsv[:, 2] > 0.25)))


def distinct_colours(image: np.ndarray) -> int:
    """Distinct colours at 16 levels a channel."""
    return len(np.unique((image.reshape(-1, 3) // 16).astype(np.int32) @ np.array([256, 16, 1])))
