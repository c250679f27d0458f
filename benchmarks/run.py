#!/usr/bin/env python
"""Performance benchmark of drake_control: our Python controllers against their anchors.

One process, one command::

    python benchmarks/run.py            # full (a few minutes)
    python benchmarks/run.py --smoke    # short CI mode (< 60 s)
    python benchmarks/run.py --json out.json

Anchors are Drake's C++ controllers and the bare plant. Every comparison
runs its candidates side by side in this process, alternating (A B, B A, ...)
after one untimed warm-up each, and reports medians. Wall time is
``time.perf_counter`` around ``Simulator.AdvanceTo`` after ``Initialize``
(for scenarios: the library's own ``simulate()``, whose ``wall_time_s`` is
exactly that, with its post-processing into a Result skipped).

Sections:

joint
    JointPdController 7.4 vs PidController, JointPdGravityController 7.7 vs
    JointStiffnessController, JointInverseDynamicsController vs
    InverseDynamicsController: the same plant, gains, reference, 1 kHz. Each
    pair is first checked to give the same actuation on the same inputs and
    the same closed-loop trajectory. For information, three more anchors:
    the law from stateless C++ primitives, the leanest Python LeafSystem of
    the law, and Drake's controller followed by a Python pass-through (what
    one Python system in the loop costs by itself).
task / force
    Each task-space scenario and force-direct / force-parallel: microseconds
    per controller evaluation, the closed loop against the plant alone on the
    same scene, the real-time factor, the plant's share of the time, and an
    cProfile run that says which of the library's Python functions the
    rest goes to.
redundancy
    The force loop's controller (7.40 + 7.46) per evaluation on a 7-joint
    arm (J# and the null-space posture) against a 6-joint one, and the
    7-joint arm's force loop in plants.
growth
    Wall time for 1, 4 and 16 simulated seconds (force-parallel pressing on
    the wall), and per-second chunks of the longest run.
live
    force-parallel with each part of a live session added (the live inputs,
    MeshCat, the sliders, the recording): each part's share of the loop's
    time; and a 10 s session at real time on each robot.
memory
    Resident memory over 50 ``build_scenario`` + short ``simulate`` calls,
    growth per build in the first and second half.

The targets are checked here, in the printed output (PASS / FAIL per target
with its value) and the JSON, never by timed tests. The exit status is 0
unless a comparison turned out to be unfair (the pair's controllers differ)
or ``--strict`` is given and a target fails.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import json
import os
import platform
import sys
import time
from pathlib import Path

from bench_growth import bench_growth, print_growth
from bench_joint import bench_joint, print_joint
from bench_live import LIVE_REALTIME_LIMIT, bench_live, print_live
from bench_memory import bench_memory, print_memory
from bench_redundancy import NULL_SPACE_COST_LIMIT, bench_redundancy, print_redundancy
from bench_scenarios import bench_scenario, print_scenarios
from bench_sweep import SWEEP_THROUGHPUT_LIMIT, bench_sweep, print_sweep
from harness import (
    CONTACT_PLANT_RATIO_AIM,
    CONTACT_PLANT_RATIO_LIMIT,
    EQUIVALENCE_TOLERANCE,
    FORCE_SCENARIOS,
    FULL,
    JOINT_FLOOR_RATIO_LIMIT,
    LINEARITY_LIMIT,
    MAKE_RESULT_SHARE_LIMIT,
    MEMORY_GROWTH_LIMIT_KIB,
    SECTIONS,
    SMOKE,
    TASK_SCENARIOS,
    _check_finite,
    machine,
)

import drake_control

# --------------------------------------------------------------------------
# Targets, machine, main


def evaluate_targets(results: dict) -> list[dict]:
    targets = []

    def add(name, value, limit, aim, passed, aim_met, unit=""):
        targets.append(
            dict(
                name=name,
                value=value,
                limit=limit,
                aim=aim,
                unit=unit,
                passed=bool(passed),
                aim_met=None if aim_met is None else bool(aim_met),
            )
        )

    for key, r in results.get("joint", {}).items():
        v = r["ratio_to_python_floor"]
        add(
            f"joint {key}: ours / (C++ controller + one Python pass-through) time",
            v,
            f"<= {JOINT_FLOOR_RATIO_LIMIT}",
            None,
            v <= JOINT_FLOOR_RATIO_LIMIT,
            None,
        )
    for name, r in results.get("force", {}).items():
        v = r["ratio_to_plant"]
        add(
            f"{name}: closed loop / plant alone time",
            v,
            f"<= {CONTACT_PLANT_RATIO_LIMIT}",
            f"<= {CONTACT_PLANT_RATIO_AIM}",
            v <= CONTACT_PLANT_RATIO_LIMIT,
            v <= CONTACT_PLANT_RATIO_AIM,
            " plants",
        )
    for family in ("task", "force"):
        for name, r in results.get(family, {}).items():
            v = r["make_result_share"]
            add(
                f"{name}: make_result / simulate() time",
                v,
                f"<= {MAKE_RESULT_SHARE_LIMIT}",
                None,
                v <= MAKE_RESULT_SHARE_LIMIT,
                None,
            )
    if "redundancy" in results:
        v = results["redundancy"]["cost_ratio"]
        add(
            "redundancy: controller per evaluation, 7-joint arm / 6-joint arm",
            v,
            f"<= {NULL_SPACE_COST_LIMIT}",
            None,
            v <= NULL_SPACE_COST_LIMIT,
            None,
        )
    if "growth" in results:
        v = results["growth"]["nonlinearity"]
        add(
            "wall time linear in simulated time (cost per simulated s, trend over 16 s)",
            v,
            f"|.| <= {LINEARITY_LIMIT}",
            None,
            abs(v) <= LINEARITY_LIMIT,
            None,
        )
    for robot, r in results.get("live", {}).items():
        v = r["session_realtime"]
        add(
            f"live {r['scenario']} on {robot} with MeshCat, sliders and recording: real time",
            v,
            f">= {LIVE_REALTIME_LIMIT}",
            None,
            v >= LIVE_REALTIME_LIMIT,
            None,
        )
    if "sweep" in results and results["sweep"]["points"] >= 40:
        v = results["sweep"]["throughput_ratio"]
        add(
            f"sweep of {results['sweep']['points']} points on 2 workers: throughput / serial",
            v,
            f">= {SWEEP_THROUGHPUT_LIMIT}",
            None,
            v >= SWEEP_THROUGHPUT_LIMIT,
            None,
        )
    if "memory" in results:
        memory = results["memory"]
        python = platform.python_version()
        for what, v, unit in (
            (f"builds (Python {python})", memory["per_build_kib"], "KiB/build"),
            (f"runs of one build (Python {python})", memory["reuse_per_run_kib"], "KiB/run"),
        ):
            add(
                f"no memory growth over {memory['builds']} {what}",
                v,
                f"<= {MEMORY_GROWTH_LIMIT_KIB:g} {unit}",
                None,
                v <= MEMORY_GROWTH_LIMIT_KIB,
                None,
                f" {unit}",
            )
    return targets


def print_targets(targets: list[dict], mode: str):
    print("\n== Targets" + (" (smoke mode: too short to judge)" if mode == "smoke" else ""))
    for t in targets:
        aim = ""
        if t["aim"] is not None:
            aim = f"; aim {t['aim']}: {'met' if t['aim_met'] else 'missed'}"
        print(
            f"  [{'PASS' if t['passed'] else 'FAIL'}] {t['name']} = {t['value']:.3f}{t['unit']} "
            f"(target {t['limit']}{aim})"
        )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--smoke", action="store_true", help="short CI mode (< 60 s)")
    parser.add_argument("--json", metavar="FILE", help="write the results as JSON")
    parser.add_argument(
        "--only", metavar="SECTION", nargs="+", choices=SECTIONS, help="run only these sections"
    )
    parser.add_argument("--repeats", type=int, help="timed runs per candidate")
    parser.add_argument("--strict", action="store_true", help="exit 1 if a target fails")
    args = parser.parse_args(argv)
    settings = SMOKE if args.smoke else FULL
    if args.repeats:
        settings = dataclasses.replace(settings, repeats=args.repeats)
    sections = args.only or SECTIONS

    started = time.perf_counter()
    info = machine()
    print(
        f"drake_control benchmark ({settings.mode}) {datetime.datetime.now():%Y-%m-%d %H:%M} | "
        f"{info['cpu']}, {info['nproc']} CPUs | Python {info['python']}, drake {info['drake']} "
        f"| load {info['load_average_start'][0]:.2f} | drake_control {info['library_commit']}"
    )
    results: dict = {}
    if "joint" in sections:
        results["joint"] = bench_joint(settings)
        print_joint(results["joint"])
    if "task" in sections:
        results["task"] = {name: bench_scenario(name, settings) for name in TASK_SCENARIOS}
        print_scenarios("Task space: closed loop vs the plant alone", results["task"], False)
    if "force" in sections:
        results["force"] = {name: bench_scenario(name, settings) for name in FORCE_SCENARIOS}
        print_scenarios("Force control (contact)", results["force"], True)
        if settings.mode == "full":
            # For information (not a target): the same scenario at 500 Hz, the
            # control rate of UR-class arms such as arm6.
            results["force_500_hz"] = {
                "force-parallel, time_step 2 ms": bench_scenario(
                    "force-parallel", settings, time_step=2e-3
                )
            }
            print_scenarios("Force control at 500 Hz (information)", results["force_500_hz"], True)
    if "redundancy" in sections:
        results["redundancy"] = bench_redundancy(settings)
        print_redundancy(results["redundancy"])
    if "growth" in sections:
        results["growth"] = bench_growth(settings)
        print_growth(results["growth"])
    if "memory" in sections:
        results["memory"] = bench_memory(settings)
        print_memory(results["memory"])
    if "live" in sections:
        results["live"] = bench_live(settings)
        print_live(results["live"])
    if "sweep" in sections:
        results["sweep"] = bench_sweep(settings)
        print_sweep(results["sweep"])

    targets = evaluate_targets(results)
    print_targets(targets, settings.mode)
    info["load_average_end"] = list(os.getloadavg())
    info["benchmark_s"] = time.perf_counter() - started
    unfair = [
        key
        for key, r in results.get("joint", {}).items()
        if r["max_relative_actuation_difference"] > EQUIVALENCE_TOLERANCE
    ]
    print(
        f"\n{settings.mode} benchmark took {info['benchmark_s']:.0f} s; load average "
        f"{info['load_average_start'][0]:.2f} -> {info['load_average_end'][0]:.2f} "
        f"({info['nproc']} CPUs; other work on the machine makes the numbers noisy)"
    )
    document = {
        "meta": {
            "date": datetime.datetime.now().isoformat(timespec="seconds"),
            "mode": settings.mode,
            "settings": dataclasses.asdict(settings),
            "machine": info,
            "drake_control": str(Path(drake_control.__file__).resolve().parent),
        },
        "results": results,
        "targets": targets,
        "unfair_comparisons": unfair,
    }
    _check_finite(document)
    if args.json:
        Path(args.json).write_text(json.dumps(document, indent=1) + "\n")
        print(f"wrote {args.json}")
    if unfair:
        print(
            f"error: the controllers of {', '.join(unfair)} do not give the same actuation "
            "on the same inputs; the comparison is not fair",
            file=sys.stderr,
        )
        return 1
    if args.strict and not all(t["passed"] for t in targets):
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
