"""Prints the table of the third-party arms (docs/guide/robots.md): every fixed-base arm of
example-robot-data (tests/arms.py), every law of the chapter with the
scenario's defaults. `python docs/make_arms_table.py` (about 8 minutes)."""

import logging
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from arms import ARMS  # noqa: E402

from drake_control import load_scenario, scenario_names, simulate  # noqa: E402
from drake_control.errors import InputError, SimulationDiverged  # noqa: E402
from drake_control.scenarios.registry import SCENARIOS  # noqa: E402

SHORT = {
    "joint-pd": "7.2",
    "joint-pd-refvel": "7.4",
    "joint-pd-gravity": "7.7",
    "joint-inverse-dynamics": "7.14",
    "task-transposed-jacobian": "7.23",
    "task-inverse-jacobian": "7.27",
    "task-pd-gravity": "7.30",
    "task-inverse-dynamics": "7.40",
    "force-direct": "7.51",
    "force-parallel": "7.50",
}


def cell(name: str, arm) -> tuple[str, int]:
    """What the law does on the arm: its headline number, or why it failed."""
    try:
        result = simulate(
            load_scenario(name, robot=arm.file, flange=arm.flange, robot_options=arm.options())
        )
    except SimulationDiverged:
        return "diverges", 0
    except InputError as error:
        return f"refused: {error}"[:40], 0
    metrics = result.metrics
    n = result.q.shape[1]
    if SCENARIOS[name].family == "force":
        return f"{metrics['steady_contact_force_N']:.2f} N", n
    if SCENARIOS[name].family == "joint":
        return f"{metrics['max_joint_error_rad']:.3f} rad", n
    return f"{metrics['max_position_error_mm']:.1f} mm", n


def main():
    logging.getLogger("drake").setLevel(logging.ERROR)
    logging.getLogger("drake_control").setLevel(logging.ERROR)
    names = scenario_names()
    print("| arm (example-robot-data) | n | " + " | ".join(SHORT[n] for n in names) + " |")
    print("|---|---:|" + "---:|" * len(names))
    for path, arm in ARMS.items():
        cells, n = [], 0
        for name in names:
            text, joints = cell(name, arm)
            cells.append(text)
            n = n or joints
        axes = f" ({' '.join(arm.axes)})" if arm.axes else ""
        print(f"| `{path.split('/')[-1]}` | {n}{axes} | " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
