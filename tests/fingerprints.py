"""Fingerprints of every shipped scenario's result, to show that a change leaves
results bitwise as they were.

`python tests/fingerprints.py` writes tests/data/fingerprints.json from the
package it imports (run it on the code before a change: the test then
compares the code after it). Each scenario runs briefly on arm6, planar2
and the UR5 of example-robot-data; a fingerprint is the SHA-256 of the
logged arrays' bytes, beside a few sums for a comparison with a tolerance
where the environment differs (another CPU, numpy or drake can round the
last bits differently).
"""

import hashlib
import json
import platform
import sys
from pathlib import Path

import numpy as np

FILE = Path(__file__).parent / "data" / "fingerprints.json"
ARRAYS = ("q", "v", "actuation", "force_contact", "force_measured", "x")


def ur5() -> str:
    import importlib.metadata

    robots = importlib.metadata.distribution("example-robot-data").locate_file(
        "cmeel.prefix/share/example-robot-data/robots"
    )
    return str(Path(robots) / "ur_description/urdf/ur5_robot.urdf")


def cases() -> dict[str, dict]:
    """Every shipped scenario on arm6, planar2 and the UR5, by a name."""
    from drake_control import scenario_names

    robots = {"arm6": dict(robot="arm6"), "planar2": dict(robot="planar2")}
    robots["ur5"] = {"robot": ur5(), "robot_options.flange": "tool0"}
    return {
        f"{robot}/{name}": dict(
            name=name, duration=1.2 if name.startswith("force") else 0.6, **settings
        )
        for robot, settings in robots.items()
        for name in scenario_names()
    }


def environment() -> str:
    """What decides the last bits: the interpreter, numpy, drake and the CPU."""
    import importlib.metadata

    cpu = ""
    cpuinfo = Path("/proc/cpuinfo")
    if cpuinfo.is_file():
        lines = cpuinfo.read_text().splitlines()
        cpu = next((line.split(":", 1)[1].strip() for line in lines if "model name" in line), "")
        flags = next((line for line in lines if line.startswith("flags")), "")
        cpu += " " + hashlib.sha256(flags.encode()).hexdigest()[:12]
    versions = [importlib.metadata.version(p) for p in ("numpy", "drake")]
    return f"python {platform.python_version()}, numpy {versions[0]}, drake {versions[1]}, {cpu}"


def fingerprint(result) -> dict:
    """The SHA-256 of `result`'s arrays and their sums."""
    digest = hashlib.sha256()
    for name in ARRAYS:
        digest.update(np.ascontiguousarray(getattr(result, name), dtype=float).tobytes())
    sums = {name: float(np.nansum(np.abs(getattr(result, name)))) for name in ARRAYS}
    return {"sha256": digest.hexdigest(), "sums": sums, "samples": int(result.t.size)}


def run(case: dict):
    from drake_control import load_scenario, simulate

    settings = dict(case)
    return simulate(load_scenario(settings.pop("name"), **settings))


def main():
    import logging

    logging.getLogger("drake").setLevel(logging.ERROR)
    import drake_control

    print(f"fingerprints of {drake_control.__file__}", file=sys.stderr)
    prints = {key: fingerprint(run(case)) for key, case in cases().items()}
    FILE.write_text(json.dumps({"environment": environment(), "results": prints}, indent=1))
    print(f"wrote {FILE} ({len(prints)} results)", file=sys.stderr)


if __name__ == "__main__":
    main()
