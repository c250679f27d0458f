"""What a sweep's rows say: the table of its points, and the Monte Carlo summary
of each metric over the random samples.

`summarize` groups the rows by the grid's values (every sample and seed of a
grid combination together) and gives, per group, the fraction of points that
ran ``ok`` and, per metric, the median and the 5 % and 95 % quantiles over the
ok points where the metric is finite (`numpy.quantile`, its default linear
method). `format_table` and `format_summary` are their text for the command
line.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Sequence

import numpy as np

from drake_control.analysis.designs import Design
from drake_control.analysis.rows import STATUS_OK
from drake_control.scenarios.registry import SCENARIOS
from drake_control.scenarios.results import METRICS

QUANTILES = (0.05, 0.5, 0.95)
"""The quantiles of a summary: the 5 %, the median, the 95 %."""

HEADLINE = {
    "joint": ("rms_joint_error_rad", "max_abs_actuation"),
    "task": ("rms_position_error_mm", "max_abs_actuation"),
    "force": ("steady_contact_force_N", "force_ripple_std_N", "impact_peak_force_N"),
}
"""The few metrics a sweep's table shows by the scenarios' family, after ``--metric``."""

TABLE_ROWS = 60
"""The most rows `format_table` prints (the file holds them all)."""

_STATUS_WIDTH = 40


def headline_metrics(families: Sequence[str], metric: str | None = None) -> list[str]:
    """`metric` (if given), then the headline metrics of each family, once each."""
    names = [metric] if metric else []
    for family in families:
        names += [m for m in HEADLINE.get(family, ()) if m not in names]
    return names


def _text(value) -> str:
    if isinstance(value, float):
        return f"{value:.6g}"
    if isinstance(value, str):
        return value
    return json.dumps(value, default=str)


def format_table(rows: Sequence[dict], keys: Sequence[str], metrics: Sequence[str]) -> list[str]:
    """The rows as an aligned text table: the varied `keys`, the status (cut to
    40 characters) and the `metrics` (empty where a point has none); at most
    `TABLE_ROWS` rows, then a line saying how many more."""
    header = [*keys, "status", *metrics]
    body = []
    for row in rows[:TABLE_ROWS]:
        status = row["status"]
        if len(status) > _STATUS_WIDTH:
            status = status[: _STATUS_WIDTH - 3] + "..."
        cells = [_text(row.get(k)) for k in keys] + [status]
        body.append(cells + [_text(row[m]) if m in row else "" for m in metrics])
    widths = [max(len(line[i]) for line in [header, *body]) for i in range(len(header))]
    numeric = [False] * (len(keys) + 1) + [True] * len(metrics)
    lines = [
        "  ".join(
            cell.rjust(width) if right else cell.ljust(width)
            for cell, width, right in zip(line, widths, numeric, strict=True)
        ).rstrip()
        for line in [header, *body]
    ]
    if len(rows) > TABLE_ROWS:
        lines.append(f"... {len(rows) - TABLE_ROWS} more rows")
    return lines


@dataclasses.dataclass(frozen=True)
class MetricSummary:
    """One metric over a group's ok points where it is finite."""

    count: int
    median: float
    low: float
    """The 5 % quantile."""
    high: float
    """The 95 % quantile."""


@dataclasses.dataclass(frozen=True)
class GroupSummary:
    """The points of one grid combination: their grid values, how many, the
    fraction ok, and each metric's summary."""

    values: dict
    points: int
    ok_fraction: float
    metrics: dict[str, MetricSummary]


def summarize(
    rows: Sequence[dict], grid_keys: Sequence[str], metrics: Sequence[str] | None = None
) -> list[GroupSummary]:
    """The summary of each group of `rows` with the same values of `grid_keys`
    (in the order the groups first appear), over `metrics` (default: every
    metric of `METRICS` a row has)."""
    names = list(metrics) if metrics is not None else [m for m in METRICS if _present(rows, m)]
    groups: dict[tuple, list[dict]] = {}
    for row in rows:
        key = tuple(json.dumps(row[k], sort_keys=True, default=str) for k in grid_keys)
        groups.setdefault(key, []).append(row)
    out = []
    for members in groups.values():
        ok = [row for row in members if row["status"] == STATUS_OK]
        out.append(
            GroupSummary(
                values={k: members[0][k] for k in grid_keys},
                points=len(members),
                ok_fraction=len(ok) / len(members),
                metrics={name: _summary([row.get(name, math.nan) for row in ok]) for name in names},
            )
        )
    return out


def _present(rows: Sequence[dict], metric: str) -> bool:
    return any(metric in row for row in rows)


def _summary(values: Sequence[float]) -> MetricSummary:
    finite = np.asarray([v for v in values if math.isfinite(v)], dtype=float)
    if finite.size == 0:
        return MetricSummary(0, math.nan, math.nan, math.nan)
    low, median, high = (float(q) for q in np.quantile(finite, QUANTILES))
    return MetricSummary(int(finite.size), median, low, high)


def format_summary(summaries: Sequence[GroupSummary], metrics: Sequence[str]) -> list[str]:
    """Each group's line (its grid values, points, percent ok), then a line per
    metric: median [5 %, 95 %]."""
    width = max((len(m) for m in metrics), default=0)
    lines = []
    for group in summaries:
        where = ", ".join(f"{k}={_text(v)}" for k, v in group.values.items())
        lines.append(
            f"{where + ': ' if where else ''}{group.points} points, "
            f"{100 * group.ok_fraction:.1f} % ok"
        )
        for name in metrics:
            s = group.metrics.get(name)
            if s is None or s.count == 0:
                lines.append(f"  {name:<{width}}  (no finite value)")
            else:
                lines.append(
                    f"  {name:<{width}}  median {s.median:11.5g}   5 % {s.low:11.5g}   "
                    f"95 % {s.high:11.5g}"
                )
    return lines


def shown_metrics(rows: Sequence[dict], study: Design, metric: str | None = None) -> list[str]:
    """The metrics a sweep's table and summary show: `metric`, then the
    headline metrics of the design's laws, those the rows have."""
    families = list(dict.fromkeys(SCENARIOS[p.config.controller].family for p in study.points))
    return [m for m in headline_metrics(families, metric) if m == metric or _present(rows, m)]


def report(
    rows: Sequence[dict],
    study: Design,
    metric: str | None = None,
    lost_workers: int = 0,
    reruns: int = 0,
) -> list[str]:
    """The lines a sweep prints at its end: how many points ran ok (and what
    the cluster lost), the table of the points and, for a Monte Carlo design,
    the summary of each shown metric over the samples."""
    failed = sum(row["status"] != STATUS_OK for row in rows)
    faults = (
        f"; {lost_workers} workers lost, {reruns} points rerun" if lost_workers or reruns else ""
    )
    metrics = shown_metrics(rows, study, metric)
    lines = [f"{len(rows) - failed} points ok, {failed} failed{faults}"]
    lines += format_table(rows, study.keys(), metrics)
    if study.random:
        draws = ", ".join(d.spec() for d in study.random)
        lines += [
            "",
            f"Monte Carlo over {study.samples} samples of {draws} (--seed {study.sample_seed}):",
        ]
        lines += format_summary(summarize(rows, [v.key for v in study.grid], metrics), metrics)
    return lines
