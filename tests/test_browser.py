"""The MeshCat playback page of `drake-control run --html` in a real browser.

The page is written by the CLI (`drake_control.cli.commands`); headless Debian
Chromium renders it with WebGL through SwiftShader (docs/design-facts.md,
"Rendering the MeshCat page headless").

Chromium is driven over ``--remote-debugging-pipe`` (the DevTools protocol on
file descriptors 3 and 4) with the flags of that section, instead of the one-shot
``--virtual-time-budget=8000 --screenshot=...`` command: on this machine that
command hung (never exited) in about 1 run out of 5, a race in Chromium
between virtual time and the page's ``fetch("data:...")`` of the scene
commands (the same page without those fetches never hung). Driving the page
also lets the test wait for the real condition (the robot's meshes are in the
three.js scene and the recorded animation has played to its end) and ask the
live scene where the robot is.

The test is skipped only if Chromium is missing outside CI; in CI (``CI`` set)
a missing Chromium is a failure.
"""

from __future__ import annotations

import base64
import functools
import json
import os
import re
import select
import shutil
import struct
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest

from drake_control import make_controller_model
from drake_control.cli import main
from drake_control.reports.playback import CHROMIUM_FLAGS as HEADLESS_FLAGS

ROBOT = "arm6"
DURATION = 0.5
"""Simulated time [s] of the recorded run."""
FPS = 30.0
"""Frames per second of the CLI's recording."""
WIDTH, HEIGHT = 1024, 768
BODIES = {
    "arm6": {
        "base_link",
        "shoulder_link",
        "upper_arm_link",
        "forearm_link",
        "wrist_1_link",
        "wrist_2_link",
        "wrist_3_link",
        "tool",
    },
    "planar2": {"base_link", "link1", "link2", "tool"},
}
"""The robot's bodies (models/*.sdf); each one carries visual geometry."""

CHROMIUM_FLAGS = [*HEADLESS_FLAGS, f"--window-size={WIDTH},{HEIGHT}"]
"""docs/design-facts.md, "Rendering the MeshCat page headless" (without the one-shot
--virtual-time-budget/--screenshot)."""
TIMEOUT = 120.0
"""Limit [s] of the whole browser session."""


# --------------------------------------------------------------------------
# The page's embedded scene: base64 msgpack commands


def _unpack(data: bytes, i: int = 0):
    """Decodes one msgpack value at data[i:]; returns (value, next index).

    Enough of msgpack (https://github.com/msgpack/msgpack/blob/master/spec.md)
    for MeshCat's commands; ext values come back as (type, bytes).
    """
    b = data[i]
    i += 1
    if b <= 0x7F:
        return b, i
    if b >= 0xE0:
        return b - 0x100, i
    if b <= 0x8F:
        return _unpack_map(data, i, b & 0x0F)
    if b <= 0x9F:
        return _unpack_array(data, i, b & 0x0F)
    if b <= 0xBF:
        n = b & 0x1F
        return data[i : i + n].decode(), i + n
    constants = {0xC0: None, 0xC2: False, 0xC3: True}
    if b in constants:
        return constants[b], i
    numbers = {0xCA: ">f", 0xCB: ">d", 0xCC: ">B", 0xCD: ">H", 0xCE: ">I", 0xCF: ">Q"}
    numbers.update({0xD0: ">b", 0xD1: ">h", 0xD2: ">i", 0xD3: ">q"})
    if b in numbers:
        return struct.unpack_from(numbers[b], data, i)[0], i + struct.calcsize(numbers[b])
    if 0xD4 <= b <= 0xD8:  # fixext 1, 2, 4, 8, 16
        n = 1 << (b - 0xD4)
        return (data[i], bytes(data[i + 1 : i + 1 + n])), i + 1 + n
    sized = {0xC4: (1, "bin"), 0xC5: (2, "bin"), 0xC6: (4, "bin"), 0xC7: (1, "ext")}
    sized.update({0xC8: (2, "ext"), 0xC9: (4, "ext"), 0xD9: (1, "str"), 0xDA: (2, "str")})
    sized.update({0xDB: (4, "str"), 0xDC: (2, "array"), 0xDD: (4, "array")})
    sized.update({0xDE: (2, "map"), 0xDF: (4, "map")})
    width, kind = sized[b]
    n = int.from_bytes(data[i : i + width], "big")
    i += width
    if kind == "bin":
        return bytes(data[i : i + n]), i + n
    if kind == "ext":
        return (data[i], bytes(data[i + 1 : i + 1 + n])), i + 1 + n
    if kind == "str":
        return data[i : i + n].decode(), i + n
    if kind == "array":
        return _unpack_array(data, i, n)
    return _unpack_map(data, i, n)


def _unpack_array(data, i, n):
    out = []
    for _ in range(n):
        value, i = _unpack(data, i)
        out.append(value)
    return out, i


def _unpack_map(data, i, n):
    out = {}
    for _ in range(n):
        key, i = _unpack(data, i)
        out[key], i = _unpack(data, i)
    return out, i


def embedded_commands(html: str) -> list[dict]:
    """Returns the MeshCat commands that a StaticHtml page replays on load."""
    commands = []
    for blob in re.findall(
        r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]+)"', html
    ):
        data = base64.b64decode(blob)
        command, end = _unpack(data)
        assert end == len(data), "trailing bytes after a msgpack command"
        commands.append(command)
    return commands


# --------------------------------------------------------------------------
# Chromium over the DevTools pipe


def _chromium() -> str:
    path = shutil.which("chromium")
    if path is not None:
        return path
    if os.environ.get("CI"):
        pytest.fail("chromium is not installed; CI must install it (apt-get install chromium)")
    pytest.skip("chromium is not installed (apt-get install chromium)")


class DevToolsPipe:
    """A headless Chromium controlled through --remote-debugging-pipe (fds 3 and 4)."""

    def __init__(self, chromium: str, url: str, user_data_dir: str, deadline: float):
        self.deadline = deadline
        to_read, self._to_write = os.pipe()
        self._from_read, from_write = os.pipe()

        def dup_to_3_and_4():  # in the child, before exec
            read_end, write_end = os.dup(to_read), os.dup(from_write)
            os.dup2(read_end, 3)
            os.dup2(write_end, 4)

        self.process = subprocess.Popen(
            [
                chromium,
                *CHROMIUM_FLAGS,
                f"--user-data-dir={user_data_dir}",
                "--remote-debugging-pipe",
                url,
            ],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            close_fds=False,
            preexec_fn=dup_to_3_and_4,
        )
        os.close(to_read)
        os.close(from_write)
        self._buffer = b""
        self._id = 0

    def call(self, method: str, params: dict | None = None, session: str | None = None) -> dict:
        """Sends one DevTools command and returns its result (events are skipped)."""
        self._id += 1
        message = {"id": self._id, "method": method, "params": params or {}}
        if session is not None:
            message["sessionId"] = session
        os.write(self._to_write, json.dumps(message).encode() + b"\0")
        while True:
            while b"\0" in self._buffer:
                raw, self._buffer = self._buffer.split(b"\0", 1)
                reply = json.loads(raw)
                if reply.get("id") == self._id:
                    if "error" in reply:
                        raise RuntimeError(f"{method}: {reply['error']}")
                    return reply["result"]
            left = self.deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError(f"chromium did not answer {method} in time")
            if select.select([self._from_read], [], [], left)[0]:
                chunk = os.read(self._from_read, 1 << 20)
                if not chunk:
                    raise RuntimeError(f"chromium exited (status {self.process.poll()})")
                self._buffer += chunk

    def close(self):
        try:
            self.call("Browser.close")
        except (RuntimeError, TimeoutError, OSError):
            pass
        try:
            self.process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()
        os.close(self._to_write)
        os.close(self._from_read)


class Page:
    """The one tab of a DevToolsPipe, attached in flat mode."""

    def __init__(self, browser: DevToolsPipe):
        self.browser = browser
        targets = browser.call("Target.getTargets")["targetInfos"]
        target = next(t for t in targets if t["type"] == "page")
        self.session = browser.call(
            "Target.attachToTarget", {"targetId": target["targetId"], "flatten": True}
        )["sessionId"]
        self.call(
            "Emulation.setDeviceMetricsOverride",
            {"width": WIDTH, "height": HEIGHT, "deviceScaleFactor": 1, "mobile": False},
        )

    def call(self, method: str, params: dict | None = None) -> dict:
        return self.browser.call(method, params, self.session)

    def evaluate(self, expression: str, *, await_promise: bool = False):
        """Evaluates a JavaScript expression in the page; returns its JSON value."""
        reply = self.call(
            "Runtime.evaluate",
            {"expression": expression, "returnByValue": True, "awaitPromise": await_promise},
        )
        if "exceptionDetails" in reply:
            raise RuntimeError(f"{expression}: {reply['exceptionDetails']}")
        return reply["result"].get("value")

    def wait_for(self, expression: str, what: str):
        """Polls `expression` until it is truthy (errors count as not yet: the page loads)."""
        value = None
        while True:
            try:
                value = self.evaluate(expression)
            except RuntimeError as error:
                value = error
            if value and not isinstance(value, Exception):
                return value
            if time.monotonic() > self.browser.deadline:
                raise TimeoutError(f"the page never got {what}; last: {str(value)[-300:]}")
            time.sleep(0.2)

    def render(self):
        """Marks MeshCat's viewer dirty and waits two animation frames (one render)."""
        self.evaluate(
            "viewer.set_dirty(); new Promise(done => requestAnimationFrame("
            "() => requestAnimationFrame(() => done(true))))",
            await_promise=True,
        )

    def screenshot(self) -> np.ndarray:
        """Returns the rendered viewport as an (H, W, 3) float array in [0, 1]."""
        from matplotlib.image import imread

        data = base64.b64decode(self.call("Page.captureScreenshot", {"format": "png"})["data"])
        assert data.startswith(b"\x89PNG\r\n\x1a\n")
        path = Path(tempfile.mkstemp(suffix=".png")[1])
        try:
            path.write_bytes(data)
            return imread(path)[..., :3]
        finally:
            path.unlink()


_SCENE_STATE = """(() => {
  const node = viewer.scene_tree.find(%(path)s);
  let meshes = 0;
  node.object.traverse(o => { if (o.isMesh) meshes += 1; });
  const animator = viewer.animator;
  // MeshCat's Animator stops playing once every clip has reached its end.
  const finished = animator.duration > 0 && !animator.playing;
  viewer.scene.updateMatrixWorld(true);
  const tool = viewer.scene_tree.find(%(tool)s).object
    .getWorldPosition(new MeshCat.THREE.Vector3());
  return {meshes, finished, visible: node.object.visible, duration: animator.duration,
          tool: [tool.x, tool.y, tool.z]};
})()"""


# --------------------------------------------------------------------------
# The run


@pytest.fixture(scope="module")
def playback(tmp_path_factory):
    """Runs the CLI with --html and --csv; returns the page, its text and the logged q."""
    folder = tmp_path_factory.mktemp("playback")
    page, csv = folder / "page.html", folder / "run.csv"
    argv = ["run", "joint-pd", "--robot", ROBOT, "--duration", str(DURATION), "--no-meshcat"]
    assert main([*argv, "--quiet", "--html", str(page), "--csv", str(csv)]) == 0
    header = csv.read_text().splitlines()[0].split(",")
    table = np.loadtxt(csv, delimiter=",", skiprows=1)
    joints = [i for i, name in enumerate(header) if re.fullmatch(r"q_\d+ \[rad\]", name)]
    assert header[0] == "t [s]" and header[joints[0]] == "q_1 [rad]"
    return page, page.read_text(), table[:, 0], table[:, joints]


@functools.cache
def _model_and_context():
    model = make_controller_model(ROBOT)
    return model, model.CreateDefaultContext()


def _tool_origin(q: np.ndarray) -> np.ndarray:
    """World position [m] of the origin of body "tool" at configuration q."""
    model, context = _model_and_context()
    model.SetPositions(context, q)
    return model.EvalBodyPoseInWorld(context, model.GetBodyByName("tool")).translation().copy()


def test_page_embeds_the_robot_and_its_recorded_motion(playback):
    _, html, t, q = playback
    commands = embedded_commands(html)
    prefix = f"/drake/visualizer/{ROBOT}/"
    objects = [c["path"] for c in commands if c["type"] == "set_object"]
    drawn_bodies = {p[len(prefix) :].split("/")[0] for p in objects if p.startswith(prefix)}
    assert drawn_bodies == BODIES[ROBOT]
    assert any(p.startswith("/drake/visualizer/wall/") for p in objects)

    (animation,) = [c for c in commands if c["type"] == "set_animation"]
    tracks = {
        a["path"][len(prefix) :]: {track["name"]: track["keys"] for track in a["clip"]["tracks"]}
        for a in animation["animations"]
        if a["path"].startswith(prefix)
    }
    assert set(tracks) == BODIES[ROBOT]
    keys = tracks["tool"][".position"]
    frames = np.array([k["time"] for k in keys])
    # 30 frames per second over the whole run, frame 0 at t = 0.
    assert frames[0] == 0 and frames[-1] == round(DURATION * FPS)
    # Every frame shows the tool where the simulation had it (forward
    # kinematics of the CSV's q, independent of the visualizer) to 1 mm, at a
    # logged time within one frame of the frame's time; the last frame is the
    # final state.
    tool = np.array([k["value"] for k in keys])
    simulated = np.array([_tool_origin(qk) for qk in q])
    for frame, p_WT in zip(frames, tool, strict=True):
        near = np.abs(t - frame / FPS) <= 1.0 / FPS + 1e-9
        assert np.linalg.norm(simulated[near] - p_WT, axis=1).min() < 1e-3, frame
    np.testing.assert_allclose(tool[-1], simulated[-1], atol=1e-3)
    # joint-pd without gravity compensation sags: the recording shows motion.
    assert np.linalg.norm(tool[-1] - tool[0]) > 0.01


def test_chromium_renders_the_robot_at_its_final_pose(playback):
    page, html, _, q = playback
    chromium = _chromium()
    commands = embedded_commands(html)
    robot_meshes = sum(
        c["type"] == "set_object" and c["path"].startswith(f"/drake/visualizer/{ROBOT}/")
        for c in commands
    )
    state_js = _SCENE_STATE % {
        "path": json.dumps(["drake", "visualizer", ROBOT]),
        "tool": json.dumps(["drake", "visualizer", ROBOT, "tool"]),
    }
    with tempfile.TemporaryDirectory() as profile:
        browser = DevToolsPipe(
            chromium, page.resolve().as_uri(), profile, time.monotonic() + TIMEOUT
        )
        try:
            view = Page(browser)
            state = view.wait_for(
                f"document.readyState === 'complete' && (() => {{ const s = {state_js};"
                f" return s.meshes >= {robot_meshes} && s.finished && s; }})()",
                "the robot's meshes and the end of the recording",
            )
            view.render()
            with_robot = view.screenshot()
            view.evaluate(
                f"viewer.set_property({json.dumps(['drake', 'visualizer', ROBOT])}, "
                "'visible', false); true"
            )
            view.render()
            without_robot = view.screenshot()
        finally:
            browser.close()

    # The live three.js scene holds every visual of the robot, shown.
    assert state["meshes"] == robot_meshes and state["visible"] is True
    assert state["duration"] == pytest.approx(DURATION, abs=1.5 / FPS)
    # MeshCat's three.js world is y-up: (x, y, z)_three = (x, z, -y)_Drake.
    x, y, z = state["tool"]
    np.testing.assert_allclose([x, -z, y], _tool_origin(q[-1]), atol=1e-3)

    # A real picture: the viewport size, not one flat colour.
    assert with_robot.shape == (HEIGHT, WIDTH, 3)
    colors = np.unique((with_robot * 255).astype(np.uint8).reshape(-1, 3), axis=0)
    assert with_robot.std() > 0.05 and len(colors) > 200
    # Hiding the robot changes a robot-sized patch of pixels: it was drawn.
    changed = np.abs(with_robot - without_robot).max(axis=2) > 0.1
    rows, cols = np.nonzero(changed)
    assert changed.sum() > 500, f"only {changed.sum()} pixels show the robot"
    assert np.ptp(rows) < HEIGHT / 2 and np.ptp(cols) < WIDTH / 2
