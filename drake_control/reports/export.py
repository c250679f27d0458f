"""Results as text: CSV files and comparison tables."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from drake_control.kinematics.task_space import ANGLE_AXES
from drake_control.scenarios.results import Result

_UNITS = {
    "q": "rad",
    "v": "rad/s",
    "q_desired": "rad",
    "actuation": "N m",
    "force_contact": "N",
}


def _task_unit(signal: str, axis: str) -> str:
    angle = axis in ANGLE_AXES
    if signal in ("x", "x_desired"):
        return "rad" if angle else "m"
    return "N m" if angle else "N"  # a task force: E^T torque on the angle axes


def csv_columns(result: Result) -> tuple[list[str], np.ndarray]:
    """Returns the CSV header names and the (T, k) table, time first.

    Every name carries its unit: joint signals by joint number from 1, as
    the plots (``q_1 [rad]``), task signals by axis (``x_phi [rad]``), the
    measured and desired task forces by axis, as torques on the angle axes
    (``force_measured_x [N]``, ``torque_measured_phi [N m]``), the contact
    force on the wall by world axis (``force_contact_x [N]``); in the force
    scenarios also in the surface frame S (x_S the wall's normal n, y_S and
    z_S along its face: `drake_control.robots.wall.surface_frame`), the
    forces along n (``force_contact_Sn [N]``) and the tangential error
    x_d - x on y_S and z_S (``tangential_error_Sy [m]``); the live inputs
    as applied (``live_force_reference [N]``).
    """
    names, columns = [], []
    for signal, values in result.signals().items():
        values = np.asarray(values).reshape(result.t.size, -1)
        if signal == "t":
            labels = ["t [s]"]
        elif signal in ("x", "x_desired", "force_measured", "force_desired"):
            labels = []
            for axis in result.axes:
                name = signal
                if signal.startswith("force") and axis in ANGLE_AXES:
                    name = signal.replace("force", "torque")
                labels.append(f"{name}_{axis} [{_task_unit(signal, axis)}]")
        elif signal == "force_contact":
            labels = [f"{signal}_{a} [N]" for a in "xyz"]
        elif signal.endswith("_normal"):
            labels = [f"{signal.removesuffix('_normal')}_Sn [N]"]
        elif signal == "tangential_error":
            labels = [f"{signal}_S{a} [m]" for a in result.face_axes]
        elif signal in result.live:
            labels = [signal]
        else:
            labels = [f"{signal}_{i + 1} [{_UNITS[signal]}]" for i in range(values.shape[1])]
        names += labels
        columns.append(values)
    return names, np.hstack(columns)


def write_csv(result: Result, filename: str | Path):
    """Writes every signal of `result` to `filename` with a header row."""
    names, table = csv_columns(result)
    # The live inputs in full (a replay reads them back bit for bit).
    formats = ["%.17g" if name in result.live else "%.9g" for name in names]
    np.savetxt(filename, table, delimiter=",", header=",".join(names), comments="", fmt=formats)


def metrics_path(filename: str | Path) -> Path:
    """Where `write_csv` puts the metrics beside the signals: ``run.csv`` ->
    ``run.metrics.csv``."""
    path = Path(filename)
    return path.with_name(f"{path.stem}.metrics{path.suffix or '.csv'}")


def write_metrics_csv(result: Result, filename: str | Path):
    """Writes the metrics of `result` as rows ``metric,value``."""
    lines = ["metric,value", *(f"{k},{v:.9g}" for k, v in result.metrics.items())]
    Path(filename).write_text("\n".join(lines) + "\n")


_COLUMNS = (
    ("rms_joint_error_rad", "rms q~ [rad]", "{:.4f}"),
    ("max_joint_error_rad", "max q~ [rad]", "{:.4f}"),
    ("rms_position_error_mm", "rms pos [mm]", "{:.2f}"),
    ("max_position_error_mm", "max pos [mm]", "{:.2f}"),
    ("rms_orientation_error_deg", "rms ori [deg]", "{:.2f}"),
    ("max_abs_actuation", "peak torque [N m]", "{:.1f}"),
    ("steady_force_error_N", "force err [N]", "{:+.3f}"),
    ("force_ripple_std_N", "force std [N]", "{:.4f}"),
    ("actuation_chatter_Nm", "chatter [N m]", "{:.1e}"),
    ("rms_tangential_error_mm", "rms tang [mm]", "{:.2f}"),
    ("real_time_factor", "x real time", "{:.1f}"),
)


def comparison_table(results: Mapping[str, Result]) -> str:
    """Returns a Markdown table of the main metrics of several runs, one row each."""
    columns = [c for c in _COLUMNS if any(c[0] in r.metrics for r in results.values())]
    header = "| law | " + " | ".join(title for _, title, _ in columns) + " |"
    rule = "|---|" + "---:|" * len(columns)
    rows = [
        f"| {name} | "
        + " | ".join(
            fmt.format(r.metrics[key]) if key in r.metrics else "-" for key, _, fmt in columns
        )
        + " |"
        for name, r in results.items()
    ]
    return "\n".join([header, rule, *rows])
