"""Matplotlib figures of a `Result`: tracking errors, actuation and contact forces.

The figures are made with `matplotlib.figure.Figure` directly (no pyplot, so
no global figure state and no GUI backend); `Figure.savefig` writes PNG
through Agg.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from drake_control.errors import InputError
from drake_control.kinematics.task_space import ANGLE_AXES, wrap_angle
from drake_control.scenarios.results import Result

KINDS = ("joint", "task", "force")
"""What `plot_result` shows: joint errors, task errors, or the force loop."""

_PANEL_HEIGHT = 2.3
"""Height of one panel [in]."""
_WIDTH = 9.0
"""Width of a figure [in]."""
_DPI = 110


def is_force_result(result: Result) -> bool:
    """True if `result` comes from a force scenario (7.46-7.51)."""
    return result.family == "force"


def _axis_masks(result: Result) -> tuple[np.ndarray, np.ndarray]:
    axes = _axes(result)
    is_angle = np.array([a in ANGLE_AXES for a in axes], bool)
    return ~is_angle, is_angle


def _axes(result: Result) -> tuple[str, ...]:
    m = result.x.shape[1]
    return tuple(result.axes) if len(result.axes) == m else tuple(f"x{i}" for i in range(m))


def task_error(result: Result, reference: np.ndarray | None = None) -> np.ndarray:
    """Returns reference - x (T, m), angles wrapped to (-pi, pi]; default reference x_desired."""
    reference = result.x_desired if reference is None else reference
    error = np.asarray(reference, float) - result.x
    _, is_angle = _axis_masks(result)
    error[:, is_angle] = wrap_angle(error[:, is_angle])
    return error


def _finish(axes, ylabel: str, title: str, legend: bool = True, above: bool = False):
    """Labels a panel; its legend inside (best place), or `above` it, where it
    covers no data (comparisons of several laws)."""
    axes.set_ylabel(ylabel)
    axes.set_title(title, fontsize="medium", loc="left", pad=22 if above else None)
    axes.grid(True, alpha=0.3)
    if legend and axes.get_legend_handles_labels()[0]:
        if above:
            axes.legend(
                fontsize="small",
                loc="lower right",
                bbox_to_anchor=(1.0, 1.0),
                ncol=4,
                frameon=False,
            )
        else:
            axes.legend(fontsize="small", loc="best", ncol=3)


def _joint_error_panel(ax, result: Result):
    error = result.q_desired - result.q
    for i in range(error.shape[1]):
        ax.plot(result.t, error[:, i], label=f"joint {i + 1}")
    _finish(ax, "q_r - q [rad]", "Joint error")


def _task_error_panels(result: Result, position_ax, angle_ax):
    error = task_error(result)
    axes = _axes(result)
    is_position, is_angle = _axis_masks(result)
    for i in np.flatnonzero(is_position):
        position_ax.plot(result.t, 1e3 * error[:, i], label=axes[i])
    _finish(position_ax, "x_r - x [mm]", "Task position error")
    if angle_ax is not None:
        for i in np.flatnonzero(is_angle):
            angle_ax.plot(result.t, np.degrees(error[:, i]), label=axes[i])
        _finish(angle_ax, "x_r - x [deg]", "Task orientation error")


def _force_panels(result: Result, force_ax, tangent_ax):
    surface = result.surface_signals()
    force_ax.plot(result.t, surface["force_contact_normal"], label="true (contact results)", lw=2.2)
    force_ax.plot(result.t, surface["force_measured_normal"], "--", label="measured (wrist sensor)")
    force_ax.plot(result.t, surface["force_desired_normal"], "k:", label="desired f_r")
    _finish(force_ax, f"force along {_normal(result)} [N]", "Contact force along the wall normal")
    error = surface.get("tangential_error")
    if error is not None:
        for i, axis in enumerate(result.face_axes):
            tangent_ax.plot(result.t, 1e3 * error[:, i], label=f"{axis}_S")
    along = ", ".join(f"{axis}_S" for axis in result.face_axes)
    _finish(
        tangent_ax, f"x_d - x along {along} [mm]", "Tangential tracking error (pose trajectory x_d)"
    )


def _normal(result: Result) -> str:
    """n in words: "n = [1, 0, 0]" (rounded)."""
    return "n = [" + ", ".join(f"{c:.3g}" for c in result.normal + 0.0) + "]"


def _actuation_panel(ax, result: Result):
    for i in range(result.actuation.shape[1]):
        ax.plot(result.t, result.actuation[:, i], label=f"joint {i + 1}")
    _finish(ax, "u [N m]", "Actuation (applied joint torque)")


def _save(figure: Figure, filename: str | Path | None) -> Figure:
    if filename is not None:
        figure.savefig(filename, dpi=_DPI)  # the format from the file's suffix
    return figure


def plot_result(
    result: Result,
    filename: str | Path | None = None,
    *,
    kind: str | None = None,
    title: str | None = None,
) -> Figure:
    """Plots one run over time and, if `filename` is given, writes it as PNG.

    Panels: the joint error q_r - q [rad] (kind "joint"), the task errors
    x_r - x, position [mm] and orientation [deg] (kind "task"), or for force
    scenarios the true, measured and desired contact force along the wall
    normal x [N] and the tangential tracking error x_d - x [mm] (kind
    "force"); a motion law that touched the wall also gets the contact
    force [N]; then the actuation [N m].

    Args:
        result: the Result of `simulate`.
        filename: where to write the PNG; None: only return the figure.
        kind: "joint", "task" or "force"; None: "force" for force results,
            otherwise both the joint and the task errors (a Result does not
            say which space its reference was given in).
        title: the figure's title; None: a summary of the run.

    Returns:
        The matplotlib Figure.
    """
    if kind is not None and kind not in KINDS:
        raise InputError(f"unknown kind {kind!r}; valid kinds: {', '.join(KINDS)}")
    if kind is None:
        kind = "force" if is_force_result(result) else "motion"
    _, is_angle = _axis_masks(result)
    panels = []
    if kind in ("joint", "motion"):
        panels.append("joint")
    if kind in ("task", "motion"):
        panels.append("position")
        if is_angle.any():
            panels.append("angle")
    if kind == "force":
        panels += ["force", "tangent"]
    elif np.any(result.force_contact):
        panels.append("contact")  # a motion law that touched the wall
    panels.append("actuation")

    figure = Figure(figsize=(_WIDTH, _PANEL_HEIGHT * len(panels) + 0.6), layout="constrained")
    axes = dict(
        zip(panels, figure.subplots(len(panels), 1, sharex=True, squeeze=False)[:, 0], strict=True)
    )
    if "joint" in axes:
        _joint_error_panel(axes["joint"], result)
    if "position" in axes:
        _task_error_panels(result, axes["position"], axes.get("angle"))
    if "force" in axes:
        _force_panels(result, axes["force"], axes["tangent"])
    if "contact" in axes:
        axes["contact"].plot(result.t, result.force_normal, label="true (contact results)")
        _finish(
            axes["contact"],
            f"force along {_normal(result)} [N]",
            "Contact force along the wall normal",
        )
    _actuation_panel(axes["actuation"], result)
    axes["actuation"].set_xlabel("time t [s]")
    if title is None:
        n, m = result.q.shape[1], result.x.shape[1]
        title = f"{n}-joint robot, task axes ({', '.join(_axes(result))}), {m} components"
    figure.suptitle(title)
    return _save(figure, filename)


def error_norms(result: Result) -> dict[str, np.ndarray]:
    """Returns the norms over time of the joint [rad], position [mm], orientation [deg] errors."""
    is_position, is_angle = _axis_masks(result)
    error = task_error(result)
    norms = {
        "joint": np.linalg.norm(result.q_desired - result.q, axis=1),
        "position": 1e3 * np.linalg.norm(error[:, is_position], axis=1),
    }
    if is_angle.any():
        norms["orientation"] = np.degrees(np.linalg.norm(error[:, is_angle], axis=1))
    return norms


_NORM_LABELS = {
    "joint": ("|q_r - q| [rad]", "Joint error norm"),
    "position": ("|p_r - p| [mm]", "Tool position error norm"),
    "orientation": ("|angle error| [deg]", "Tool orientation error norm"),
}


def plot_comparison(
    results: Mapping[str, Result],
    filename: str | Path | None = None,
    *,
    title: str | None = None,
) -> Figure:
    """Plots several laws side by side and, if `filename` is given, writes a PNG.

    For motion results: the norm of the joint error [rad] and of the tool's
    position [mm] and orientation [deg] errors over time, one line per law.
    For force results: the true contact force along the wall normal [N]
    (with the reference) and the norm of the tangential tracking error [mm].

    Args:
        results: Results by law name (e.g. scenario names), in legend order.
        filename: where to write the PNG; None: only return the figure.
        title: the figure's title.

    Returns:
        The matplotlib Figure.
    """
    if not results:
        raise InputError("plot_comparison needs at least one result")
    force = {k: r for k, r in results.items() if is_force_result(r)}
    motion = {k: r for k, r in results.items() if k not in force}
    norms = {name: error_norms(r) for name, r in motion.items()}
    norm_panels = [p for p in _NORM_LABELS if any(p in n for n in norms.values())]
    panels = norm_panels + (["force", "tangent"] if force else [])

    figure = Figure(figsize=(_WIDTH, _PANEL_HEIGHT * len(panels) + 0.6), layout="constrained")
    axes = dict(
        zip(panels, figure.subplots(len(panels), 1, sharex=True, squeeze=False)[:, 0], strict=True)
    )
    for panel in norm_panels:
        for name, r in motion.items():
            if panel in norms[name]:
                axes[panel].plot(r.t, norms[name][panel], label=name)
        # One legend per group of panels: the lines are the same laws.
        _finish(axes[panel], *_NORM_LABELS[panel], legend=panel == norm_panels[0], above=True)
    if force:
        references = set()
        for name, r in force.items():
            surface = r.surface_signals()
            axes["force"].plot(r.t, surface["force_contact_normal"], label=name)
            reference = r.x_trajectory if r.x_trajectory is not None else r.x_desired
            error = r.tangential(reference - r.x)
            axes["tangent"].plot(r.t, 1e3 * np.linalg.norm(error, axis=1), label=name)
            references.add(float(surface["force_desired_normal"][-1, 0]))
        for value in sorted(references):
            axes["force"].axhline(value, color="k", ls=":", label=f"f_r = {value:g} N")
        _finish(axes["force"], "force along n [N]", "Contact force along the wall normal")
        _finish(
            axes["tangent"], "|x_d - x| [mm]", "Tangential tracking error norm (along the face)",
            legend=False,
        )  # fmt: skip
    axes[panels[-1]].set_xlabel("time t [s]")
    figure.suptitle(title or f"Comparison of {len(results)} control laws")
    return _save(figure, filename)


def plot_poles(linearization, filename: str | Path | None = None, title: str = "") -> Figure:
    """Plots the closed loop's eigenvalues in the z-plane with the unit circle.

    Left: the whole circle (a pole outside it grows; one near -1 is period-2
    chatter). Right: the neighbourhood of z = 1, where a loop sampled at
    1 kHz keeps its slow modes, with the chapter's predicted poles beside
    the computed ones.

    Args:
        linearization: a `drake_control.analysis.Linearization`.
        filename: where to write the PNG; None: only return the figure.
        title: the figure's title.
    """
    lin = linearization
    figure = Figure(figsize=(_WIDTH, 4.4), layout="constrained")
    whole, near_one = figure.subplots(1, 2)
    circle = np.exp(1j * np.linspace(0, 2 * np.pi, 400))
    predicted = np.array([p.eigenvalue for p in lin.predictions], complex)
    near = np.abs(lin.eigenvalues - 1) < 0.1
    for axes in (whole, near_one):
        axes.plot(circle.real, circle.imag, color="0.6", lw=1, label="|z| = 1")
        axes.plot(
            lin.eigenvalues.real, lin.eigenvalues.imag, "x", color="C3", ms=7, label="computed"
        )
        if predicted.size:
            axes.plot(
                predicted.real,
                predicted.imag,
                "o",
                mfc="none",
                color="C0",
                ms=9,
                label="chapter (exp(s P))",
            )
        axes.axhline(0, color="0.85", lw=0.8)
        axes.axvline(0, color="0.85", lw=0.8)
        axes.set_xlabel("Re z")
        axes.set_aspect("equal", adjustable="box")
    whole.set_ylabel("Im z")
    whole.set_title(f"spectral radius {lin.spectral_radius:.6f}")
    whole.legend(loc="lower left", fontsize=8)
    zoom = np.concatenate([lin.eigenvalues[near], predicted[np.abs(predicted - 1) < 0.1]])
    half = max(0.01, 1.15 * float(np.max(np.abs(zoom - 1)))) if zoom.size else 0.1
    near_one.set_xlim(1 - 2 * half, 1 + 0.5 * half)
    near_one.set_ylim(-1.25 * half, 1.25 * half)
    near_one.set_title(f"near z = 1 (period P = {1e3 * lin.period:g} ms)")
    figure.suptitle(title or "Closed-loop poles")
    return _save(figure, filename)


def plot_force_ripple(
    results: Mapping[str, Result],
    filename: str | Path | None = None,
    zoom: float = 0.02,
    title: str = "",
) -> Figure:
    """Compares force runs by what a mean hides: the contact force over the run
    and, over the last `zoom` seconds, the force and the torque of each run's
    most chattering joint, sample by sample.

    Args:
        results: force-scenario Results by label.
        filename: where to write the PNG; None: only return the figure.
        zoom: length [s] of the close-up at the end of the runs.
        title: the figure's title.
    """
    if not results:
        raise InputError("plot_force_ripple needs at least one result")
    figure = Figure(figsize=(_WIDTH, 3 * _PANEL_HEIGHT + 0.6), layout="constrained")
    whole, close, torque = figure.subplots(3, 1)
    for name, r in results.items():
        (line,) = whole.plot(r.t, r.force_normal, label=name, lw=0.8)
        end = r.t >= r.t[-1] - zoom
        close.plot(r.t[end], r.force_normal[end], ".-", color=line.get_color(), label=name)
        joint = int(r.metrics.get("chatter_joint", 1)) - 1  # numbered from 1
        torque.plot(r.t[end], r.actuation[end, joint], ".-", color=line.get_color())
    _finish(whole, "force along n [N]", "Contact force along the wall normal")
    _finish(close, "force along n [N]", f"The last {1e3 * zoom:g} ms, every sample", legend=False)
    joints = ", ".join(
        f"{name}: joint {int(r.metrics.get('chatter_joint', 1))}" for name, r in results.items()
    )
    _finish(torque, "torque [N m]", f"The most chattering joint's torque ({joints})", legend=False)
    whole.set_xlabel("time t [s]")
    torque.set_xlabel("time t [s]")
    figure.suptitle(title or "Contact force and torque, sample by sample")
    return _save(figure, filename)


def default_sweep_metric(rows: list[dict]) -> str:
    """The metric a sweep plot shows unless told: the force ripple for force
    scenarios, else the rms position error."""
    names = {k for row in rows for k in row}
    return "force_ripple_std_N" if "force_ripple_std_N" in names else "rms_position_error_mm"


def plot_sweep(
    rows: list[dict],
    keys: list[str],
    filename: str | Path | None = None,
    metric: str | None = None,
    title: str = "",
) -> Figure:
    """Plots a sweep: for one varied key the metric against it, for two a
    heatmap of the metric over the grid; failed points are marked with x.

    Args:
        rows: the rows of `drake_control.sweep.sweep`.
        keys: the one or two varied keys to plot against (the first two if more).
        filename: where to write the PNG; None: only return the figure.
        metric: the metric (default: `default_sweep_metric`).
        title: the figure's title.
    """
    metric = metric or default_sweep_metric(rows)
    if not any(metric in row for row in rows):
        valid = sorted({k for row in rows for k in row if isinstance(row[k], int | float)})
        raise InputError(f"unknown metric {metric!r}; valid metrics: {', '.join(valid)}")
    ok = [row.get("status") == "ok" for row in rows]
    figure = Figure(figsize=(_WIDTH * 0.8, 4.8), layout="constrained")
    axes = figure.subplots()
    if len(keys) == 1:
        (key,) = keys
        groups: dict = {}
        for row, good in zip(rows, ok, strict=True):
            groups.setdefault(row[key], []).append(row.get(metric, np.nan) if good else np.nan)
        xs = sorted(groups)
        axes.plot(xs, [np.nanmean(groups[x]) for x in xs], "o-", label=metric)
        bad = [x for x in xs if np.isnan(groups[x]).any()]
        axes.plot(bad, [0.0] * len(bad), "rx", ms=10, label="failed")
        axes.set_xlabel(key)
        axes.set_ylabel(metric)
        axes.legend()
    else:
        x_key, y_key = keys[:2]
        xs = sorted({row[x_key] for row in rows})
        ys = sorted({row[y_key] for row in rows})
        cells: dict = {}
        for row, good in zip(rows, ok, strict=True):
            cell = cells.setdefault((ys.index(row[y_key]), xs.index(row[x_key])), [])
            cell.append(row.get(metric, np.nan) if good else np.nan)
        grid = np.full((len(ys), len(xs)), np.nan)
        for (i, j), values in cells.items():
            grid[i, j] = np.mean(values)  # NaN where any seed of the point failed
        image = axes.imshow(grid, origin="lower", aspect="auto", cmap="viridis")
        figure.colorbar(image, ax=axes, label=metric)
        middle = np.nanmean(grid) if np.isfinite(grid).any() else 0.0
        for (i, j), value in np.ndenumerate(grid):
            if np.isfinite(value):
                color = "black" if value > middle else "white"
                axes.text(j, i, f"{value:.3g}", ha="center", va="center", color=color, fontsize=9)
        for i, j in zip(*np.nonzero(~np.isfinite(grid)), strict=True):
            axes.plot(j, i, "rx", ms=12, mew=2)
        axes.set_xticks(range(len(xs)), [f"{x:g}" if isinstance(x, float) else str(x) for x in xs])
        axes.set_yticks(range(len(ys)), [f"{y:g}" if isinstance(y, float) else str(y) for y in ys])
        axes.set_xlabel(x_key)
        axes.set_ylabel(y_key)
    figure.suptitle(title or f"Sweep: {metric}")
    return _save(figure, filename)


def plot_monte_carlo(
    rows: list[dict],
    random_keys: list[str],
    filename: str | Path | None = None,
    metric: str | None = None,
    groups: list[str] | tuple = (),
    title: str = "",
) -> Figure:
    """Plots a Monte Carlo sweep: the histogram of the metric over the samples
    that ran ok, then its scatter against each randomly drawn key (on a log
    axis where its values span more than a factor 100); failed samples are
    marked with x at the bottom of each scatter. One colour per combination
    of the grid keys `groups`.

    Args:
        rows: the rows of `drake_control.analysis.sweep.sweep`.
        random_keys: the drawn keys (``--vary KEY=uniform(LO,HI)``).
        filename: where to write the PNG; None: only return the figure.
        metric: the metric (default: `default_sweep_metric`).
        groups: the grid keys the samples are crossed with.
        title: the figure's title.
    """
    metric = metric or default_sweep_metric(rows)
    if not any(metric in row for row in rows):
        valid = sorted({k for row in rows for k in row if isinstance(row[k], int | float)})
        raise InputError(f"unknown metric {metric!r}; valid metrics: {', '.join(valid)}")
    grouped: dict[str, list[dict]] = {}
    for row in rows:
        label = ", ".join(
            f"{k}={row[k]:g}" if isinstance(row[k], float) else f"{k}={row[k]}" for k in groups
        )
        grouped.setdefault(label, []).append(row)
    figure = Figure(figsize=(_WIDTH, 3.6), layout="constrained")
    panels = figure.subplots(1, 1 + len(random_keys), squeeze=False)[0]
    good = [row.get(metric, np.nan) for row in rows if row.get("status") == "ok"]
    floor = float(np.nanmin(good)) if np.isfinite(good).any() else 0.0
    for index, (label, members) in enumerate(grouped.items()):
        color = f"C{index % 10}"
        ok = [
            row
            for row in members
            if row.get("status") == "ok" and np.isfinite(row.get(metric, np.nan))
        ]
        failed = [row for row in members if row.get("status") != "ok"]
        values = [row[metric] for row in ok]
        panels[0].hist(values, bins="auto", alpha=0.6, color=color, label=label or None)
        for axes, key in zip(panels[1:], random_keys, strict=True):
            axes.plot([row[key] for row in ok], values, "o", ms=3, color=color)
            axes.plot([row[key] for row in failed], [floor] * len(failed), "rx", ms=8)
    panels[0].set_xlabel(metric)
    panels[0].set_ylabel("samples")
    if groups:
        panels[0].legend(fontsize=8)
    for axes, key in zip(panels[1:], random_keys, strict=True):
        axes.set_xlabel(key)
        axes.set_ylabel(metric)
        drawn = np.array([row[key] for row in rows], dtype=float)
        if drawn.min() > 0 and drawn.max() > 100 * drawn.min():  # e.g. loguniform
            axes.set_xscale("log")
    figure.suptitle(title or f"Monte Carlo: {metric}")
    return _save(figure, filename)


def plot_impact_peaks(
    points: Mapping[str, Mapping[str, float]], filename: str | Path | None = None, title: str = ""
) -> Figure:
    """Plots first-contact peaks against their bounds, over the reference.

    Args:
        points: by label, the `reference` [N] and the measured `peak`
            (`impact_peak_force_N`), the `design` estimate, the `floor` (the
            physical bound) and the `target` of
            `drake_control.analysis.impact.ImpactPeaks` [N].
        filename: where to write the image; None: only return the figure.
        title: the figure's title.
    """
    if not points:
        raise InputError("plot_impact_peaks needs at least one point")
    labels = list(points)
    x = np.arange(len(labels))
    figure = Figure(figsize=(_WIDTH, 2 * _PANEL_HEIGHT + 1.6), layout="constrained")
    axes = figure.subplots()

    def share(key):
        return np.array([points[k][key] / points[k]["reference"] for k in labels])

    axes.plot(x, share("target"), "_", color="tab:red", ms=14, mew=2, label="target 1.25 f_r + 1 N")
    axes.plot(x, share("design"), "s", mfc="none", color="tab:blue", label="the design's estimate")
    axes.plot(x, share("floor"), "_", color="k", ms=10, label="the physical bound")
    axes.plot(x, share("peak"), "o", color="tab:green", ms=4, label="measured (true contact force)")
    axes.set_xticks(x, labels, rotation=90, fontsize="x-small")
    axes.set_xlim(-1, len(labels))
    axes.set_ylim(top=float(share("target").max()) + 0.3)  # room for the legend
    _finish(axes, "peak / f_r", "First-contact peak over the reference, per grid point")
    figure.suptitle(title or "The first contact: measured peaks and their bounds")
    return _save(figure, filename)
