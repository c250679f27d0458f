#!/usr/bin/env python
"""Instructions per step of a scenario's closed loop against the plant alone (callgrind).

Wall time on a shared machine varies by 16-30 % between repeats; the number
of instructions a run executes does not (valgrind's callgrind counts them,
the same whatever else the machine does). This script measures, for each
scenario named, the instructions executed inside ``Simulator.AdvanceTo``:

* the closed loop, the library's ``simulate()``;
* the plant alone: the same scene driven open loop by the loop's recorded
  actuation (run.py's replay, which repeats the loop's motion exactly);
* for a force scenario, the plant alone with the loop's one Python read of
  the reaction forces (run.py's weld-read floor);

each in its own process under callgrind, and prints their ratios (the
force loop's target, in instructions instead of seconds) and the closed
loop's instructions by where they run: the Python interpreter, numpy, the
pydrake bindings, Drake's C++ library and the C/C++ runtime (malloc,
memcpy, RTTI; shared by all). Instructions are not seconds (cache misses
cost time and no instructions): this is the load-independent half of the
measurement, run.py the timed half.

    python benchmarks/instructions.py force-direct force-parallel --duration 0.8

Needs valgrind (Debian's package); a 0.8 s run takes a few minutes.
"""

from __future__ import annotations

import argparse
import collections
import concurrent.futures
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
from bench_scenarios import _replay_loop, replay_shift
from harness import FORCE_SCENARIOS, ROBOT, run_loop, simulate

from drake_control import build_scenario, load_scenario

_COLLECT = "drake::systems::Simulator<double>::AdvanceTo*"
"""callgrind collects only inside this function (and what it calls)."""

_PLACES = (  # (label, pattern of the object file), first match wins
    ("Python interpreter", r"libpython|/bin/python|lib-dynload"),
    ("numpy", r"numpy"),
    ("Drake C++", r"pydrake/lib/|drake\.libs"),
    ("pydrake bindings", r"pydrake/"),
    ("C/C++ runtime", r"libc\.so|libstdc\+\+|libm\.so|ld-linux|libgcc"),
)


def _candidates(name: str, duration: float) -> dict[str, list[str]]:
    """The child processes' arguments, per candidate."""
    keys = ["closed_loop", "plant_alone"] + (["plant_weld_read"] if name in FORCE_SCENARIOS else [])
    return {key: ["--child", key, name, str(duration)] for key in keys}


def _run_child(key: str, name: str, duration: float, actuation_file: Path):
    """Runs one candidate (inside callgrind, from `main`)."""
    scenario = build_scenario(load_scenario(name, robot=ROBOT, duration=duration))
    if key == "closed_loop":
        result = simulate(scenario)
        np.savez(actuation_file, actuation=result.actuation, q=result.q)
        return
    recorded = np.load(actuation_file)
    shift = replay_shift(scenario, recorded["actuation"], recorded["q"])
    diagram, plant, instance, _ = _replay_loop(
        scenario, recorded["actuation"], shift, weld_read=key == "plant_weld_read"
    )
    run_loop(diagram, plant, instance, scenario.q0, duration)


def _callgrind(arguments: list[str], out_file: Path) -> None:
    command = [
        "valgrind",
        "--tool=callgrind",
        f"--toggle-collect={_COLLECT}",
        f"--callgrind-out-file={out_file}",
        sys.executable,
        str(Path(__file__).resolve()),
        *arguments,
    ]
    subprocess.run(command, check=True, capture_output=True)


def _by_place(out_file: Path) -> tuple[int, dict[str, int]]:
    """Returns (total instructions, instructions by place) of a callgrind file."""
    text = subprocess.run(
        ["callgrind_annotate", "--inclusive=no", "--threshold=100", str(out_file)],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    total = int(re.search(r"([\d,]+) \(100\.0%\)\s+PROGRAM TOTALS", text)[1].replace(",", ""))
    places = collections.Counter()
    for count, where in re.findall(r"^\s*([\d,]+) \([^)]*\)\s+(.*)$", text, re.MULTILINE):
        if "PROGRAM TOTALS" in where:
            continue
        label = next((label for label, pattern in _PLACES if re.search(pattern, where)), "other")
        places[label] += int(count.replace(",", ""))
    return total, dict(places)


def measure(names: list[str], duration: float, workdir: Path) -> dict[str, dict]:
    """Runs each candidate of each scenario under callgrind, on all cores (the
    closed loops first: the replays play their actuation); returns the counts."""
    runs = {name: _candidates(name, duration) for name in names}
    stages = [
        [(name, "closed_loop") for name in names],
        [(name, key) for name in names for key in runs[name] if key != "closed_loop"],
    ]
    counts = {}

    def run(name, key):
        out_file = workdir / f"{name}.{key}.callgrind"
        _callgrind([*runs[name][key], str(workdir / f"{name}.npz")], out_file)
        counts[name, key] = _by_place(out_file)

    with concurrent.futures.ThreadPoolExecutor(os.cpu_count()) as pool:
        for stage in stages:
            for future in [pool.submit(run, *job) for job in stage]:
                future.result()
    out = {}
    for name in names:
        steps = round(duration / load_scenario(name, robot=ROBOT).time_step)
        out[name] = {
            key: {
                "per_step": counts[name, key][0] / steps,
                "places_per_step": {
                    label: count / steps for label, count in counts[name, key][1].items()
                },
            }
            for key in runs[name]
        }
    return out


def print_measurement(name: str, duration: float, out: dict):
    loop, plant = out["closed_loop"], out["plant_alone"]
    print(f"{name} on {ROBOT}, {duration:g} s:")
    for key, entry in out.items():
        ratio = entry["per_step"] / plant["per_step"]
        print(
            f"  {key:16s} {entry['per_step'] / 1e3:9.0f} k instructions/step = {ratio:5.2f} plants"
        )
    print("  the closed loop's instructions by place (k/step, share):")
    for label, count in sorted(loop["places_per_step"].items(), key=lambda item: -item[1]):
        print(f"    {label:20s} {count / 1e3:8.0f}  {count / loop['per_step']:6.1%}")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenarios", nargs="*", default=["force-direct", "force-parallel"])
    parser.add_argument("--duration", type=float, default=0.8, help="simulated seconds")
    parser.add_argument(
        "--child", nargs=4, metavar=("KEY", "NAME", "DURATION", "FILE"), help=argparse.SUPPRESS
    )
    args = parser.parse_args(argv)
    if args.child:
        key, name, duration, actuation_file = args.child
        _run_child(key, name, float(duration), Path(actuation_file))
        return 0
    if shutil.which("valgrind") is None or shutil.which("callgrind_annotate") is None:
        parser.error("needs valgrind and callgrind_annotate on PATH (Debian: apt install valgrind)")
    with tempfile.TemporaryDirectory() as workdir:
        results = measure(args.scenarios, args.duration, Path(workdir))
    for name, out in results.items():
        print_measurement(name, args.duration, out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
