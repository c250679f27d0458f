"""Figures of a Result (drake_control.reports.plotting) and the CLI's output files.

Short runs: joint-pd and force-parallel on planar2, a task law on arm6.
"""

from __future__ import annotations

import base64
import re
import struct
import time
from pathlib import Path

import matplotlib
import numpy as np
import pytest
from matplotlib.figure import Figure

import drake_control.scenarios.builder
from drake_control import load_scenario, simulate
from drake_control.cli import main
from drake_control.reports.export import csv_columns
from drake_control.reports.plotting import plot_comparison, plot_result
from drake_control.scenarios.registry import SECTIONS

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def png_size(path: Path) -> tuple[int, int]:
    """Checks that `path` is a PNG of more than 10 kB; returns (width, height) from IHDR."""
    data = Path(path).read_bytes()
    assert data[:8] == PNG_SIGNATURE, f"{path} is not a PNG"
    assert len(data) > 10_000, f"{path} is only {len(data)} bytes"
    length, chunk = struct.unpack(">I4s", data[8:16])
    assert chunk == b"IHDR" and length == 13
    width, height = struct.unpack(">II", data[16:24])
    return width, height


def assert_reasonable_png(path: Path, panels: int, most: int | None = None):
    """Checks a figure of `panels` (to `most`) stacked panels written as PNG."""
    width, height = png_size(path)
    assert 600 <= width <= 2000
    # About 250 px per panel (2.3 in at 110 dpi) plus the title.
    assert 200 * panels <= height <= 320 * (most or panels) + 100


@pytest.fixture(scope="module")
def results():
    runs = {
        "joint-pd": ("planar2", 0.5),
        "task-pd-gravity": ("arm6", 0.5),
        "force-parallel": ("planar2", 2.0),
    }
    return {
        name: simulate(load_scenario(name, robot=robot, duration=duration))
        for name, (robot, duration) in runs.items()
    }


def _panels(figure: Figure) -> dict[str, object]:
    return {axes.get_title(loc="left"): axes for axes in figure.axes}


def test_joint_result_plots_the_joint_errors_and_the_actuation(results, tmp_path):
    result = results["joint-pd"]
    path = tmp_path / "joint.png"
    figure = plot_result(result, path, kind="joint")
    assert isinstance(figure, Figure)
    assert_reasonable_png(path, panels=2)
    panels = _panels(figure)
    assert list(panels) == ["Joint error", "Actuation (applied joint torque)"]
    error_lines = panels["Joint error"].get_lines()
    assert len(error_lines) == result.q.shape[1] == 2
    np.testing.assert_array_equal(
        error_lines[1].get_ydata(), result.q_desired[:, 1] - result.q[:, 1]
    )
    assert "[rad]" in panels["Joint error"].get_ylabel()
    assert "[N m]" in panels["Actuation (applied joint torque)"].get_ylabel()
    assert "[s]" in figure.axes[-1].get_xlabel()
    labels = [t.get_text() for t in panels["Joint error"].get_legend().get_texts()]
    assert labels == ["joint 1", "joint 2"]


def test_task_result_plots_position_in_mm_and_orientation_in_degrees(results, tmp_path):
    result = results["task-pd-gravity"]
    path = tmp_path / "task.png"
    panels = _panels(plot_result(result, path, kind="task"))
    assert_reasonable_png(path, panels=3)
    position, orientation = panels["Task position error"], panels["Task orientation error"]
    assert "[mm]" in position.get_ylabel() and "[deg]" in orientation.get_ylabel()
    assert [line.get_label() for line in position.get_lines()] == ["x", "y", "z"]
    assert [line.get_label() for line in orientation.get_lines()] == ["phi", "theta", "psi"]
    np.testing.assert_allclose(
        position.get_lines()[2].get_ydata(), 1e3 * (result.x_desired[:, 2] - result.x[:, 2])
    )
    psi_error = result.x_desired[:, 5] - result.x[:, 5]
    psi_error = (psi_error + np.pi) % (2 * np.pi) - np.pi
    np.testing.assert_allclose(orientation.get_lines()[2].get_ydata(), np.degrees(psi_error))


def test_default_kind_shows_joint_and_task_errors_of_a_motion_result(results, tmp_path):
    panels = _panels(plot_result(results["task-pd-gravity"], tmp_path / "both.png"))
    assert list(panels) == [
        "Joint error",
        "Task position error",
        "Task orientation error",
        "Actuation (applied joint torque)",
    ]
    assert_reasonable_png(tmp_path / "both.png", panels=4)


def test_force_result_plots_measured_desired_and_true_force(results, tmp_path):
    result = results["force-parallel"]
    path = tmp_path / "force.png"
    panels = _panels(plot_result(result, path))  # kind inferred from x_trajectory
    assert_reasonable_png(path, panels=3)
    force = panels["Contact force along the wall normal"]
    true, measured, desired = force.get_lines()
    assert "[N]" in force.get_ylabel()
    np.testing.assert_array_equal(true.get_ydata(), result.force_contact[:, 0])
    np.testing.assert_array_equal(measured.get_ydata(), result.force_measured[:, 0])
    np.testing.assert_array_equal(desired.get_ydata(), result.force_desired[:, 0])
    assert desired.get_ydata()[-1] == 10.0  # after the ramp
    # What the plot shows at the end: the true force within 5 % of the 10 N reference.
    assert true.get_ydata()[-1] == pytest.approx(10.0, rel=0.05)
    tangent = panels["Tangential tracking error (pose trajectory x_d)"]
    (z_error,) = tangent.get_lines()  # along z_S = z, the planar arm's one face axis
    assert z_error.get_label() == "z_S" and "[mm]" in tangent.get_ylabel()
    np.testing.assert_allclose(
        z_error.get_ydata(), 1e3 * (result.x_trajectory[:, 1] - result.x[:, 1])
    )


def test_plotting_leaves_no_pyplot_figures_and_keeps_the_backend(results, tmp_path):
    import matplotlib.pyplot as plt

    backend, before = matplotlib.get_backend(), plt.get_fignums()
    plot_result(results["joint-pd"], tmp_path / "a.png")
    plot_comparison(results, tmp_path / "b.png")
    assert plt.get_fignums() == before
    assert matplotlib.get_backend() == backend


def test_unknown_kind_is_an_error_naming_the_valid_ones(results):
    with pytest.raises(ValueError, match="joint, task, force"):
        plot_result(results["joint-pd"], kind="cartesian")


def test_comparison_has_one_line_per_law(results, tmp_path):
    path = tmp_path / "compare.png"
    figure = plot_comparison(results, path)
    panels = _panels(figure)
    assert_reasonable_png(path, panels=5)
    motion = ["joint-pd", "task-pd-gravity"]
    joint_norm = panels["Joint error norm"]
    assert [line.get_label() for line in joint_norm.get_lines()] == motion
    expected = np.linalg.norm(results["joint-pd"].q_desired - results["joint-pd"].q, axis=1)
    np.testing.assert_allclose(joint_norm.get_lines()[0].get_ydata(), expected)
    # Only arm6 has orientation axes.
    assert [line.get_label() for line in panels["Tool orientation error norm"].get_lines()] == [
        "task-pd-gravity"
    ]
    labels = [
        line.get_label() for line in panels["Contact force along the wall normal"].get_lines()
    ]
    assert labels == ["force-parallel", "f_r = 10 N"]


def test_comparison_of_nothing_is_an_error():
    with pytest.raises(ValueError):
        plot_comparison({})


# --------------------------------------------------------------------------
# The CLI's files


def test_cli_run_writes_plot_csv_and_self_contained_html(tmp_path, capsys):
    png, csv, html = tmp_path / "run.png", tmp_path / "run.csv", tmp_path / "run.html"
    argv = ["run", "joint-pd", "--robot", "planar2", "--duration", "0.5", "--no-meshcat"]
    status = main([*argv, "--plot", str(png), "--csv", str(csv), "--html", str(html)])
    assert status == 0, capsys.readouterr().err
    # Joint and task errors and actuation (2 panels if the CLI passes kind="joint").
    assert_reasonable_png(png, panels=2, most=4)

    # The CSV: the header of export.csv_columns, one row per logged sample,
    # and the values of the same (deterministic) run to the printed precision.
    result = simulate(load_scenario("joint-pd", robot="planar2", duration=0.5))
    names, table = csv_columns(result)
    lines = csv.read_text().splitlines()
    assert lines[0].startswith("t [s],") and lines[0].split(",") == names
    assert len(lines) - 1 == result.t.size == 501
    written = np.loadtxt(csv, delimiter=",", skiprows=1)
    assert written.shape == (result.t.size, len(names))
    np.testing.assert_allclose(written, table, rtol=1e-8, atol=1e-12)
    # Beside it, the run's metrics (the same deterministic run), one row each.
    metrics = dict(
        line.split(",") for line in (tmp_path / "run.metrics.csv").read_text().splitlines()[1:]
    )
    assert set(metrics) == set(result.metrics)
    for key in ("rms_joint_error_rad", "actuation_chatter_Nm", "max_abs_actuation"):
        assert float(metrics[key]) == pytest.approx(result.metrics[key], rel=1e-8, abs=1e-15)

    # The HTML: no script, stylesheet or image from the network, and it
    # carries the recording (MeshCat's set_animation command, base64 msgpack)
    # of the robot's bodies.
    page = html.read_text()
    assert len(page) > 100_000
    assert not re.search(
        r"""<(script|link|img)\b[^>]*\b(src|href)\s*=\s*["']?https?:""", page, re.I
    )
    assert not re.search(r"""\bimport\s*\(\s*["']https?:""", page)
    commands = [
        base64.b64decode(blob)
        for blob in re.findall(r"data:application/octet-binary;base64,([A-Za-z0-9+/=]+)", page)
    ]
    animations = [c for c in commands if b"set_animation" in c[:40]]
    assert len(animations) == 1
    for body in ("base_link", "link1", "link2", "tool"):
        assert f"/drake/visualizer/planar2/{body}".encode() in animations[0]


def test_cli_rejects_an_unwritable_plot_before_simulating(monkeypatch, capsys):
    def fail(*args, **kwargs):
        raise AssertionError("the CLI simulated although --plot cannot be written")

    monkeypatch.setattr(drake_control, "simulate", fail)
    monkeypatch.setattr(drake_control, "build_scenario", fail)
    start = time.perf_counter()
    status = main(
        [
            "run",
            "joint-pd",
            "--robot",
            "planar2",
            "--duration",
            "0.5",
            "--no-meshcat",
            "--plot",
            "/nonexistent/dir/x.png",
        ]
    )
    elapsed = time.perf_counter() - start
    assert status == 2
    error = capsys.readouterr().err.strip()
    assert len(error.splitlines()) == 1 and "--plot" in error and "/nonexistent/dir" in error
    assert elapsed < 5.0


def test_cli_compare_writes_a_comparison_png(tmp_path, capsys):
    png = tmp_path / "compare.png"
    status = main(
        ["compare", "joint", "--robot", "planar2", "--duration", "0.5", "--plot", str(png)]
    )
    out = capsys.readouterr().out
    assert status == 0
    assert_reasonable_png(png, panels=2)  # planar2: joint and position error norms
    for name in SECTIONS["joint"]:
        assert f"| {name} |" in out


def test_the_csv_header_names_units_and_numbers_joints_from_one():
    result = simulate(load_scenario("force-direct", robot="arm6", duration=0.02))
    names, table = csv_columns(result)
    assert names[0] == "t [s]" and table.shape == (result.t.size, len(names))
    for name in (
        "q_1 [rad]",
        "v_6 [rad/s]",
        "x_x [m]",
        "x_phi [rad]",
        "force_measured_x [N]",
        "torque_measured_psi [N m]",
        "force_contact_z [N]",
        "actuation_6 [N m]",
    ):
        assert name in names, name
    assert not any(name.startswith(("q_0", "force_measured_phi")) for name in names)
