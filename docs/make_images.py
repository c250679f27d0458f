"""Regenerates the pictures of the README and the docs in docs/.

* ``arm_at_wall.png``: force-parallel on arm6 (2.5 s, 10 N on the wall while
  sliding), recorded in MeshCat as ``drake-control run --html`` does, the
  playback page rendered by headless Chromium at the end of the recording.
* ``compare_joint.png``: the four joint-space laws on arm6
  (`drake_control.plotting.plot_comparison`).
* ``force_stability.png``: force-direct at 25 N with the old and the default
  admittance (`drake_control.plotting.plot_force_ripple`).
* ``sweep_force_map.png``: the force stability map, a sweep of force
  reference x wall modulus on Dask (`drake_control.analysis.sweep`).

Usage (from the repository root; Chromium: ``apt-get install chromium``)::

    .venv/bin/python docs/make_images.py [IMAGE ...]   # default: all of them
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from drake_control import build_scenario, load_scenario, simulate
from drake_control.reports.playback import CAMERA, CHROMIUM_FLAGS
from drake_control.reports.plotting import plot_comparison, plot_force_ripple
from drake_control.scenarios.registry import SECTIONS

DOCS = Path(__file__).resolve().parent

WINDOW = (1024, 768)


def chromium_screenshot(page: Path, png: Path, attempts: int = 4, timeout: float = 90.0):
    """Screenshots `page` with headless Chromium (docs/design-facts.md, "Rendering
    the MeshCat page headless").

    The one-shot ``--virtual-time-budget`` command sometimes never exits (a
    Chromium race with the page's ``fetch("data:...")``), so each attempt has
    a timeout and a fresh profile.
    """
    chromium = shutil.which("chromium")
    if chromium is None:
        raise SystemExit("chromium is not installed (apt-get install chromium)")
    for attempt in range(1, attempts + 1):
        with tempfile.TemporaryDirectory() as profile:
            command = [
                chromium,
                *CHROMIUM_FLAGS,
                f"--user-data-dir={profile}",
                f"--window-size={WINDOW[0]},{WINDOW[1]}",
                "--virtual-time-budget=8000",
                f"--screenshot={png}",
                page.resolve().as_uri(),
            ]
            png.unlink(missing_ok=True)
            try:
                subprocess.run(command, capture_output=True, timeout=timeout, check=True)
            except subprocess.TimeoutExpired:
                print(f"chromium hung (attempt {attempt} of {attempts})", file=sys.stderr)
                continue
            if png.is_file() and png.stat().st_size > 0:
                return
    raise SystemExit(f"chromium did not write {png} in {attempts} attempts")


def arm_at_wall(out: Path = DOCS / "arm_at_wall.png"):
    """force-parallel on arm6 for 2.5 s, recorded and screenshot at its last frame."""
    from pydrake.geometry import Meshcat

    meshcat = Meshcat()
    scenario = build_scenario(load_scenario("force-parallel", robot="arm6", duration=2.5), meshcat)
    meshcat.StartRecording(frames_per_second=30.0, set_visualizations_while_recording=False)
    result = simulate(scenario)
    meshcat.StopRecording()
    meshcat.PublishRecording()
    meshcat.SetCameraPose(*CAMERA)
    force = result.metrics["steady_contact_force_N"]
    print(f"force-parallel, arm6: steady contact force {force:.2f} N")
    with tempfile.TemporaryDirectory() as folder:
        page = Path(folder) / "arm_at_wall.html"
        page.write_text(meshcat.StaticHtml())
        chromium_screenshot(page, out)
    print(f"wrote {out}")


def compare_joint(out: Path = DOCS / "compare_joint.png"):
    """The joint-space laws of section 7.1 on arm6, default scenarios (4 s)."""
    results = {name: simulate(load_scenario(name, robot="arm6")) for name in SECTIONS["joint"]}
    plot_comparison(results, out, title="Joint-space laws on arm6 (drake-control compare joint)")
    print(f"wrote {out}")


def force_stability(out: Path = DOCS / "force_stability.png"):
    """force-direct on arm6 at 25 N for 3 s: the old admittance (B_c = 2 kg,
    F_c = 300 N s/m) against the default design (B_c = Lambda_xx, F_c = f_r / v)."""
    runs = {
        "B_c = 2 kg (before)": dict(admittance_mass=2.0, admittance_damping=300.0),
        "B_c = Lambda_xx (default)": {},
    }
    results = {
        label: simulate(load_scenario("force-direct", force_reference=25.0, duration=3.0, **kw))
        for label, kw in runs.items()
    }
    for label, result in results.items():
        m = result.metrics
        print(
            f"{label}: mean {m['steady_contact_force_N']:.3f} N, std {m['force_ripple_std_N']:.4f}"
            f" N, torque chatter {m['actuation_chatter_Nm']:.3g} N m"
        )
    plot_force_ripple(
        results, out, title="force-direct on arm6, 25 N: the same mean, not the same loop"
    )
    print(f"wrote {out}")


def sweep_force_map(out: Path = DOCS / "sweep_force_map.png"):
    """The force stability map: force-direct on arm6, force reference x wall
    modulus, 6 s runs, the contact-force ripple over the last 0.5 s."""
    from drake_control.analysis.sweep import parse_vary, sweep
    from drake_control.reports.plotting import plot_sweep

    varies = [
        parse_vary("force_reference=2,10,25,50"),
        parse_vary("wall.hydroelastic_modulus=3e5,3e6,9e7"),
    ]
    rows = sweep(load_scenario("force-direct", duration=6.0), varies)
    for row in rows:
        print(
            f"{row['force_reference']:g} N, {row['wall.hydroelastic_modulus']:g} Pa: "
            f"{row['status']}, std {row.get('force_ripple_std_N', float('nan')):.4f} N"
        )
    plot_sweep(
        rows,
        [v.key for v in varies],
        out,
        metric="force_ripple_std_N",
        title="force-direct on arm6: contact-force std over the last 0.5 s of 6 s [N]",
    )
    print(f"wrote {out}")


IMAGES = {
    "arm_at_wall": arm_at_wall,
    "compare_joint": compare_joint,
    "force_stability": force_stability,
    "sweep_force_map": sweep_force_map,
}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("images", nargs="*", help=f"some of: {', '.join(IMAGES)} (default: all)")
    args = parser.parse_args(argv)
    unknown = sorted(set(args.images) - set(IMAGES))
    if unknown:
        parser.error(f"unknown image(s) {', '.join(unknown)}; valid: {', '.join(IMAGES)}")
    for name in args.images or IMAGES:
        IMAGES[name]()


if __name__ == "__main__":
    main()
