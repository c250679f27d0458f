"""Writes docs/live.png: a live session's MeshCat page in headless Chromium.

force-parallel on arm6 runs at real time while Chromium (driven over the
DevTools pipe, as tests/test_browser.py drives it) opens the page, opens
MeshCat's control panel with the session's sliders and buttons, moves the
force reference slider to 15 N and takes the picture once the tool has
pressed and slid for a while. Run: python docs/make_live_screenshot.py
"""

from __future__ import annotations

import base64
import sys
import tempfile
import threading
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests"))

from test_browser import DevToolsPipe, Page, _chromium  # noqa: E402

from drake_control import LiveSession, MeshcatControls, load_scenario  # noqa: E402
from drake_control.reports.playback import CAMERA  # noqa: E402

SHOT_AT = 4.0
"""[s] of simulated time at which the picture is taken."""


def main():
    from pydrake.geometry import Meshcat

    meshcat = Meshcat()
    session = LiveSession(load_scenario("force-parallel", duration=SHOT_AT + 1.0), meshcat)
    meshcat.SetCameraPose(*CAMERA)
    url, context = meshcat.web_url(), session.simulator.get_context()
    force = MeshcatControls.slider(session.scenario.live.keys["force_reference"])
    errors = []

    def drive():
        try:
            with tempfile.TemporaryDirectory() as folder:
                browser = DevToolsPipe(_chromium(), url, folder, time.monotonic() + 120)
                try:
                    page = Page(browser)
                    page.wait_for("document.body.innerText.includes('Stop')", "the buttons")
                    page.evaluate("document.querySelector('.close-button').click(); true")
                    while context.get_time() < SHOT_AT:
                        time.sleep(0.1)
                    page.render()
                    shot = page.call("Page.captureScreenshot", {"format": "png"})["data"]
                    (HERE / "live.png").write_bytes(base64.b64decode(shot))
                finally:
                    browser.close()
        except BaseException as error:
            errors.append(error)

    thread = threading.Thread(target=drive, daemon=True)
    thread.start()
    moved = False

    def progress(t, duration, rate):
        nonlocal moved
        if not moved and t >= 2.0:
            meshcat.SetSliderValue(force, 15.0)
            moved = True

    session.run(progress=progress)
    thread.join(60)
    if errors:
        raise errors[0]
    print(f"wrote {HERE / 'live.png'}")


if __name__ == "__main__":
    main()
