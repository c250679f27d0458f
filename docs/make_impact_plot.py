"""Regenerates docs/impact_peaks.png: the first contact's peak at every point of
the force-stability grid (tests/force_grid.py), measured from the true
contact force, beside the design's estimate, the physical bound and the target
(`drake_control.analysis.impact`); prints the points as a table.

Each point runs 3 s (its first contact's transient ends by 2.8 s: contact
by 1.5 s, the 0.3 s rise, the 1 s window of `impact_peak_force_N`), on two
processes: about 2 minutes.

Usage (from the repository root)::

    python docs/make_impact_plot.py
"""

from __future__ import annotations

import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

DOCS = Path(__file__).resolve().parent
sys.path.insert(0, str(DOCS.parent / "tests"))

from force_grid import POINTS, config  # noqa: E402

DURATION = 3.0


def measure(point) -> tuple[str, dict[str, float]]:
    from drake_control import build_scenario, simulate
    from drake_control.analysis.impact import impact_peaks

    name, robot, force, modulus, extra, label = point
    scenario = build_scenario(config(name, robot, force, modulus, extra, duration=DURATION))
    peaks = impact_peaks(scenario)
    result = simulate(scenario)
    return label, {
        "reference": peaks.reference,
        "peak": result.metrics["impact_peak_force_N"],
        "design": peaks.design,
        "floor": peaks.floor,
        "target": peaks.target,
        "time_to_contact": result.metrics["time_to_contact_s"],
    }


def main():
    from drake_control.reports.plotting import plot_impact_peaks

    with ProcessPoolExecutor(2) as pool:
        points = dict(pool.map(measure, POINTS))
    plot_impact_peaks(points, DOCS / "impact_peaks.png")
    print("| point | f_r [N] | peak [N] | design [N] | floor [N] | target [N] | contact [s] |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    for label, p in points.items():
        print(
            f"| {label} | {p['reference']:g} | {p['peak']:.3f} | {p['design']:.3f} | "
            f"{p['floor']:.3f} | {p['target']:.2f} | {p['time_to_contact']:.3f} |"
        )
    label, worst = min(points.items(), key=lambda item: item[1]["target"] - item[1]["peak"])
    print(f"smallest margin to the target: {label}, {worst['target'] - worst['peak']:.3f} N")


if __name__ == "__main__":
    main()
