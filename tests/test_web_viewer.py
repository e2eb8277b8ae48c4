"""The committed training recording, opened in the web viewer in a real headless browser: its views appear.

The viewer draws on a canvas (WebGL, here Chromium's software rasteriser), so the check reads pixels: once
the recording has streamed in, the screenshot must hold the detachment layer's warning colour, the archive's
and the policy cells' colour maps and the prey's green, in the amounts that the default layout's views draw
them. The viewer's own welcome page, without a recording, holds none of them (checked by hand: 0 orange,
0 viridis and 0 green pixels, and 127 magma-like ones in its dark text; the recording's last frame: 535
orange, 1,472 viridis, 2,751 magma, 28 green).

Chromium comes from Debian's ``chromium`` package (``.ci/run`` installs it when it is missing); without it
the test is skipped and says so, except where ``IGX_REQUIRE_BROWSER=1`` (``.ci/run`` sets it): there a
missing browser fails the test, so that a passing CI run means the viewer was seen.
"""

import base64
import io
import json
import os
import shutil
import subprocess
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from igx_lite.lab.files import repository_root
from igx_lite.viz.palette import PREY_COLORS
from igx_lite.viz.training_recording import ARCHIVE_COLORMAP, DETACHED_COLOR, POLICY_COLORMAP
from igx_lite.viz.viewer import free_port, serve_web

RECORDING = repository_root() / "data" / "default" / "recordings" / "training_long_igx50.rrd"
BROWSER = shutil.which("chromium") or shutil.which("chromium-browser")
REQUIRED = os.environ.get("IGX_REQUIRE_BROWSER") == "1"
SECONDS = 240
"""How long the recording may take to stream in and render (about 20-60 s on 2 idle cores)."""
TOLERANCE = 0.06
"""How far (per RGB channel, in [0, 1]) a pixel may be from a colour and still count as it."""


def colormap_colors(name: str, low: float = 0.0, n: int = 41) -> list:
    """``n`` colours of the matplotlib colour map ``name`` from ``low`` to its top: a cell's colour is near one."""
    import matplotlib

    return [matplotlib.colormaps[name](v)[:3] for v in np.linspace(low, 1.0, n)]


ENOUGH = {"detached cells (orange)": ((DETACHED_COLOR,), 300), "prey (green)": ((PREY_COLORS[0],), 15),
          "archive cells": (colormap_colors(ARCHIVE_COLORMAP), 700),
          "policy cells": (colormap_colors(POLICY_COLORMAP, low=0.1), 1500)}
"""What -> (its colours, the fewest pixels of them that show the view is drawn; a detached cell is about
5 x 5 pixels, the prey a disc of a few pixels in each arena view; the policy cells' map from 0.1 up, where
it is no longer near the viewer's own dark greys). The agents' name labels are off in these
small views, and the predators are not checked: at the frame the viewer ends on (the last), they are outside
the arena views, and a few pixels each in the zoomed-out archive views."""


def pixels_of(image: np.ndarray, colors) -> int:
    """How many pixels of ``image`` are within TOLERANCE of one of ``colors`` (each pixel counted once)."""
    near = np.zeros(image.shape[:2], dtype=bool)
    for c in colors:
        near |= np.all(np.abs(image[..., :3] - np.asarray(c)) < TOLERANCE, axis=-1)
    return int(near.sum())


class Browser:
    """Headless Chromium driven over the DevTools protocol (websocket-client)."""

    def __init__(self, profile):
        import websocket

        self.port = free_port()
        self.process = subprocess.Popen(
            [BROWSER, "--headless", "--no-sandbox", "--disable-dev-shm-usage", "--use-angle=swiftshader",
             "--enable-unsafe-swiftshader", "--window-size=1500,950", f"--remote-debugging-port={self.port}",
             f"--user-data-dir={profile}", "about:blank"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        deadline = time.monotonic() + 60
        while True:
            try:
                tabs = json.loads(urllib.request.urlopen(f"http://127.0.0.1:{self.port}/json", timeout=2).read())
                page = next(t for t in tabs if t["type"] == "page")
                break
            except (OSError, StopIteration, ValueError):
                if time.monotonic() > deadline:
                    raise RuntimeError("headless Chromium did not start")
                time.sleep(0.5)
        self.socket = websocket.create_connection(page["webSocketDebuggerUrl"], timeout=60)
        self.calls = 0

    def call(self, method: str, **params) -> dict:
        self.calls += 1
        self.socket.send(json.dumps({"id": self.calls, "method": method, "params": params}))
        while True:
            message = json.loads(self.socket.recv())
            if message.get("id") == self.calls:
                return message.get("result", {})

    def screenshot(self) -> np.ndarray:
        import matplotlib.image

        png = base64.b64decode(self.call("Page.captureScreenshot", format="png")["data"])
        return matplotlib.image.imread(io.BytesIO(png), format="png")  # (H, W, 4) floats in [0, 1]

    def close(self):
        self.socket.close()
        self.process.kill()
        self.process.wait(timeout=10)


def watch(recording, tmp_path, measure, enough, failure) -> None:
    """Open ``recording`` in the web viewer in headless Chromium and take a screenshot every 5 s until
    ``enough(measure(image), image)``; after SECONDS fail with ``failure(value, image)``, the last screenshot saved."""
    assert BROWSER is not None, "IGX_REQUIRE_BROWSER=1 but Chromium is missing (apt-get install chromium)"
    assert Path(recording).is_file(), f"{recording} is missing: python -m igx_lite reproduce"
    with serve_web(recording) as url:
        browser = Browser(tmp_path / "profile")
        try:
            browser.call("Page.navigate", url=url)
            deadline = time.monotonic() + SECONDS
            while time.monotonic() < deadline:
                time.sleep(5)
                image = browser.screenshot()
                value = measure(image)
                if enough(value, image):
                    return
            import matplotlib.image

            matplotlib.image.imsave(tmp_path / "last.png", image)
            pytest.fail(f"after {SECONDS} s {failure(value, image)}; last screenshot: {tmp_path / 'last.png'}")
        finally:
            browser.close()


@pytest.mark.skipif(BROWSER is None and not REQUIRED, reason="Chromium is missing (apt-get install chromium; .ci/run installs it)")
def test_the_training_recording_shows_its_views_in_the_web_viewer(tmp_path):
    watch(RECORDING, tmp_path,
          lambda image: {what: pixels_of(image, colors) for what, (colors, _) in ENOUGH.items()},
          lambda counts, image: all(counts[what] >= n for what, (_, n) in ENOUGH.items()),
          lambda counts, image: f"the viewer shows {counts} pixels, expected at least "
                                f"{ {w: n for w, (_, n) in ENOUGH.items()} }")


EPISODES = repository_root() / "data" / "default" / "recordings" / "long_igx50.rrd"
ARENA_GREY = (128 / 255,) * 3
"""The arena's border (igx_lite.viz.recording.log_arena)."""
ARENA_SHARE = 0.25
"""The arena's border must span at least this share of the screenshot's width (1500 px): its view, about as
wide as it is tall, holds 2/5 of the width once the side panels are collapsed, and the arena, [-1, 1] in
bounds of [-1.5, 1.5], spans 2/3 of it. Bounded to every agent's reach instead (about +-10), as the
recordings were before, it spanned about a twentieth."""


def longest_run(image: np.ndarray, color) -> int:
    """The longest horizontal run of pixels within TOLERANCE of ``color``, over every row: a drawn line."""
    near = np.all(np.abs(image[..., :3] - np.asarray(color)) < TOLERANCE, axis=-1)
    best = 0
    for row in near:
        edges = np.diff(np.concatenate([[0], row.astype(np.int8), [0]]))
        starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
        if len(starts):
            best = max(best, int((ends - starts).max()))
    return best


@pytest.mark.skipif(BROWSER is None and not REQUIRED, reason="Chromium is missing (apt-get install chromium; .ci/run installs it)")
def test_an_episode_recordings_arena_fills_its_view_in_the_web_viewer(tmp_path):
    watch(EPISODES, tmp_path, lambda image: longest_run(image, ARENA_GREY),
          lambda run, image: run >= ARENA_SHARE * image.shape[1],
          lambda run, image: f"the arena's border spans {run} of {image.shape[1]} pixels, expected at least "
                             f"{ARENA_SHARE:.0%}")


def test_the_viewer_helpers_name_a_missing_recording(tmp_path):
    from igx_lite.viz.viewer import show_inline, web_url

    assert web_url(9090, 9876) == "http://127.0.0.1:9090/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A9876%2Fproxy"
    for opener in (lambda p: serve_web(p).__enter__(), show_inline):
        with pytest.raises(FileNotFoundError, match="no such recording"):
            opener(tmp_path / "none.rrd")
