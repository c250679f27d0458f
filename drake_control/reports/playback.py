"""The MeshCat playback page: how a headless browser renders it.

`drake-control run --html FILE` writes ``Meshcat.StaticHtml()`` after the
recording: a self-contained page that replays the run in any browser, with no
server and no network.
"""

CHROMIUM_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--enable-unsafe-swiftshader",
    "--use-angle=swiftshader",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
)
"""Debian Chromium's flags for rendering the page headless with WebGL
(SwiftShader) on a machine without a display or network; add
``--user-data-dir`` (a fresh folder) and ``--window-size``."""

CAMERA = ([0.25, -1.0, 0.75], [0.55, 0.1, 0.42])
"""MeshCat camera position and target in world [m] for the playback page:
beside and behind the arm, looking at the tool tip on the wall's face
(x = 0.6 m), so the arm fills the frame."""
