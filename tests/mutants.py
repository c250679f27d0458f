#!/usr/bin/env python
"""Mutation check: does the fast suite catch a wrong line in the laws, the
sensor, the admittance and the analysis?

Each mutant changes one line of a copy of ``drake_control/`` (never the
working tree): the copy, with ``models/``, ``tests/`` and ``pyproject.toml``
as committed at ``--ref`` (default HEAD; ``--worktree`` takes the working
tree's files), goes into a temporary folder, which comes first on the import
path of a pytest run of `SUITE` (the fast tests of those parts,
``-m "not slow"``, stopping at the first failure). A mutant is killed when
that run fails, and survives when it passes. The unmutated copy runs first
and must pass.

    python tests/mutants.py                      # every mutant, a table on stdout
    python tests/mutants.py --markdown docs/mutants.md
    python tests/mutants.py --only sensor-delay-off-by-one

Each mutant names the exact text it replaces, which must occur once in its
file: a mutant whose line has changed is reported as stale, not run.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

SUITE = [
    "tests/test_sensor_timing.py",
    "tests/test_joint_control.py",
    "tests/test_task_control.py",
    "tests/test_force_control.py",
    "tests/test_contact_transitions.py",
    "tests/test_analysis.py",
    "tests/test_modes.py",
    "tests/test_robustness.py",
]
"""The fast tests run against each mutant (the laws', the sensor's, the force
loop's, the first contact's and the analysis's)."""


@dataclasses.dataclass(frozen=True)
class Mutant:
    name: str
    path: str
    """The file, relative to the repository."""
    old: str
    new: str
    what: str


MUTANTS = [
    Mutant(
        "pd-drops-reference-velocity",
        "drake_control/controllers/joint.py",
        "return x_r * self._positions_only - x",
        "return x_r - x",
        "7.2 becomes 7.4: the reference velocity used where it is not",
    ),
    Mutant(
        "pd-gravity-sign",
        "drake_control/controllers/joint.py",
        "return self._gain_matrix(context) @ e + self._gravity()",
        "return self._gain_matrix(context) @ e - self._gravity()",
        "7.7 with the gravity compensation's sign flipped",
    ),
    Mutant(
        "joint-inverse-dynamics-feedback-sign",
        "drake_control/controllers/joint.py",
        "self._desired_acceleration.Eval(context) + self._gain_matrix(context) @ e",
        "self._desired_acceleration.Eval(context) - self._gain_matrix(context) @ e",
        "7.18 with its PD terms' sign flipped",
    ),
    Mutant(
        "task-pd-damping-sign",
        "drake_control/controllers/task.py",
        "f = kp * self._pose_error(context, x) - kd * (J @ v)\n"
        "        return J.T @ f + self._gravity()",
        "f = kp * self._pose_error(context, x) + kd * (J @ v)\n"
        "        return J.T @ f + self._gravity()",
        "7.29 as printed (positive velocity feedback)",
    ),
    Mutant(
        "task-inverse-dynamics-drops-bias",
        "drake_control/controllers/task.py",
        "y = self._inverse.solve(J, x_ddot - Jdot_v)",
        "y = self._inverse.solve(J, x_ddot)",
        "7.40 without its Jdot q' term",
    ),
    Mutant(
        "measured-force-sign",
        "drake_control/controllers/task.py",
        "u = u + J.T @ self._measured_force.Eval(context)",
        "u = u - J.T @ self._measured_force.Eval(context)",
        "7.46 subtracting J^T f",
    ),
    Mutant(
        "sensor-delay-off-by-one",
        "drake_control/sensors/wrist.py",
        "d, eye = self.delay_steps, np.eye(6)",
        "d, eye = self.delay_steps + 1, np.eye(6)",
        "the reading one step older than designed",
    ),
    Mutant(
        "sensor-rest-reading-sign",
        "drake_control/sensors/wrist.py",
        "force = [-w for w in weight]  # holds the weight",
        "force = [w for w in weight]  # holds the weight",
        "the initial held reading with its sign flipped",
    ),
    Mutant(
        "sensor-filter-gain",
        "drake_control/sensors/wrist.py",
        "-np.expm1(-self.period / self.filter_time_constant)",
        "np.exp(-self.period / self.filter_time_constant)",
        "the low-pass's gain alpha replaced by 1 - alpha",
    ),
    Mutant(
        "sensor-noise-sample-index",
        "drake_control/sensors/wrist.py",
        "step = int(round(context.get_time() / self._period))",
        "step = int(round(context.get_time() / self._period)) + 1",
        "the noise drawn for the next sample",
    ),
    Mutant(
        "sensor-tare-a-sample-late",
        "drake_control/sensors/wrist.py",
        "sample = math.ceil(tare_time / period - 1e-9) * period",
        "sample = math.ceil(tare_time / period - 1e-9) * period + period",
        "the tare taken one sample after its time",
    ),
    Mutant(
        "admittance-error-sign",
        "drake_control/controllers/force.py",
        "to_error = np.hstack([eye, -eye])  # f~ = f_r - f",
        "to_error = np.hstack([-eye, eye])  # f~ = f_r - f",
        "7.47 as f - f_r",
    ),
    Mutant(
        "admittance-damping-sign",
        "drake_control/controllers/force.py",
        "[[eye, np.diag(self.period - g2 * rate)], [zero, np.diag(1.0 - g1 * rate)]]",
        "[[eye, np.diag(self.period - g2 * rate)], [zero, np.diag(1.0 + g1 * rate)]]",
        "7.49's damping added instead of subtracted in the discrete step",
    ),
    Mutant(
        "parallel-composition-outputs-swapped",
        "drake_control/controllers/force.py",
        "for quantity, adder in zip(self._QUANTITIES, adders, strict=True):\n"
        "            builder.ExportOutput(",
        "for quantity, adder in zip(self._QUANTITIES, adders[::-1], strict=True):\n"
        "            builder.ExportOutput(",
        "7.50's sums on the wrong outputs (x_r is the sum of the accelerations)",
    ),
    Mutant(
        "approach-sudden-brake",
        "drake_control/controllers/approach.py",
        "BRAKE_RISE = 0.005",
        "BRAKE_RISE = 0.001",
        "the approach's braking at full deceleration within one step (a sudden stop)",
    ),
    Mutant(
        "analysis-damping-ratio-sign",
        "drake_control/analysis/linearize.py",
        "return frequency, (-s.real / magnitude if magnitude > 0 else 1.0)",
        "return frequency, (s.real / magnitude if magnitude > 0 else 1.0)",
        "a mode's damping ratio with its sign flipped",
    ),
    Mutant(
        "analysis-one-sided-difference",
        "drake_control/analysis/linearize.py",
        "A[:, i] = (step(plus) - step(minus)) / (2 * delta)",
        "A[:, i] = (step(plus) - step(minus)) / delta",
        "the central difference without its factor 2",
    ),
]


COPIED = ("drake_control", "models", "tests", "pyproject.toml")


def _copy_tree(target: Path, ref: str | None):
    """The package, its models, the tests and pyproject.toml into `target`: as
    committed at `ref` (git archive), or as they are in the working tree (None)."""
    target.mkdir(parents=True)
    if ref is not None:
        archive = subprocess.run(
            ["git", "archive", "--format=tar", ref, *COPIED],
            cwd=ROOT, capture_output=True, check=True,
        ).stdout  # fmt: skip
        subprocess.run(["tar", "-x", "-C", str(target)], input=archive, check=True)
        return
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    for name in COPIED:
        if (ROOT / name).is_dir():
            shutil.copytree(ROOT / name, target / name, ignore=ignore)
        else:
            shutil.copy(ROOT / name, target / name)


def _run_suite(tree: Path, workers: str, timeout: float) -> tuple[str, str, float]:
    """Runs SUITE in `tree` (its drake_control first on the path). Returns the
    outcome ("passed", "failed", or "error": the run broke before a test could
    fail, e.g. a module that does not import), the first failure and the time."""
    env = dict(os.environ, PYTHONPATH=str(tree), PYTHONDONTWRITEBYTECODE="1")
    command = [
        sys.executable, "-m", "pytest", "-q", "-x", "-m", "not slow", "-n", workers,
        "-p", "no:cacheprovider", *SUITE,
    ]  # fmt: skip
    start = time.perf_counter()
    try:
        run = subprocess.run(
            command, cwd=tree, env=env, capture_output=True, text=True, timeout=timeout
        )
    except subprocess.TimeoutExpired:
        return "error", "timed out", time.perf_counter() - start
    lines = [line for line in run.stdout.splitlines() if line.strip()]
    failed = [line for line in lines if line.startswith("FAILED ")]
    failed = failed or [line for line in lines if line.startswith("ERROR ")]
    tail = failed[0] if failed else (lines[-1] if lines else run.stderr[-300:])
    # A failed test is a kill, whatever the exit status (-x under xdist stops
    # with "interrupted"); a run that broke without any failed test is not.
    if run.returncode == 0:
        outcome = "passed"
    elif any(line.startswith("FAILED ") for line in lines):
        outcome = "failed"
    else:
        outcome = "error"
    return outcome, tail, time.perf_counter() - start


def _imports_the_copy(tree: Path) -> bool:
    env = dict(os.environ, PYTHONPATH=str(tree))
    out = subprocess.run(
        [sys.executable, "-c", "import drake_control; print(drake_control.__file__)"],
        cwd=tree, env=env, capture_output=True, text=True, check=True,
    ).stdout.strip()  # fmt: skip
    return Path(out).resolve().is_relative_to(tree.resolve())


def _log(line: str):
    print(line, flush=True)


def run(mutants, workers: str, timeout: float, ref: str | None, log=_log) -> list[dict]:
    rows = []
    with tempfile.TemporaryDirectory(prefix="drake_control_mutants_") as scratch:
        # One snapshot of the checkout: every mutant starts from it, whatever
        # changes in the working tree meanwhile.
        base = Path(scratch) / "base"
        _copy_tree(base, ref)
        if not _imports_the_copy(base):
            raise SystemExit("the copy of drake_control is not the one imported: cannot mutate")
        outcome, tail, seconds = _run_suite(base, workers, timeout)
        log(f"unmutated: {outcome} in {seconds:.0f} s ({tail})")
        if outcome != "passed":
            raise SystemExit("the unmutated copy fails the suite: fix that first")
        for mutant in mutants:
            tree = Path(scratch) / mutant.name
            shutil.copytree(base, tree)
            path = tree / mutant.path
            text = path.read_text()
            if text.count(mutant.old) != 1:
                rows.append(dict(mutant=mutant, result="stale", detail="its line changed", s=0))
                log(f"{mutant.name}: stale (the line is not in {mutant.path} once)")
                shutil.rmtree(tree)
                continue
            path.write_text(text.replace(mutant.old, mutant.new))
            outcome, tail, seconds = _run_suite(tree, workers, timeout)
            result = {"passed": "survived", "failed": "killed", "error": "error"}[outcome]
            rows.append(dict(mutant=mutant, result=result, detail=tail, s=seconds))
            log(f"{mutant.name}: {result} in {seconds:.0f} s ({tail})")
            shutil.rmtree(tree)
    return rows


def markdown(rows: list[dict], seconds: float) -> str:
    killed = sum(row["result"] == "killed" for row in rows)
    lines = [
        "# Mutants",
        "",
        "Made by `python tests/mutants.py --markdown docs/mutants.md` "
        f"({killed} of {len(rows)} killed, {seconds / 60:.1f} min on 2 cores, "
        f"{datetime.date.today().isoformat()}).",
        "",
        "Each mutant changes one line of a copy of the package; the fast tests of",
        "the laws, the sensor, the force loop and the analysis run against it",
        f'(`{" ".join(Path(p).name for p in SUITE)}`, `-m "not slow"`,',
        "stopping at the first failure). Killed: a test failed, named here;",
        "error: the run broke before any test could fail (not a kill).",
        "",
        "| mutant | file | what it breaks | result | the first test that failed |",
        "|---|---|---|---|---|",
    ]
    for row in rows:
        mutant = row["mutant"]
        detail = row["detail"].replace("FAILED ", "").replace("ERROR ", "").replace("|", "/")
        detail = detail.split(" - ")[0]
        lines.append(
            f"| `{mutant.name}` | `{mutant.path.removeprefix('drake_control/')}` "
            f"| {mutant.what} | {row['result']} | `{detail}` |"
        )
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--only", action="append", help="run only this mutant (repeatable)")
    parser.add_argument("--markdown", help="write the report as a Markdown page here")
    parser.add_argument("--workers", default="2", help="pytest-xdist workers (default 2)")
    parser.add_argument("--timeout", type=float, default=900.0, help="[s] per suite run")
    parser.add_argument(
        "--ref",
        default="HEAD",
        help="the commit whose package and tests are mutated and run (default HEAD)",
    )
    parser.add_argument(
        "--worktree",
        action="store_true",
        help="mutate the working tree's files instead of a commit's (uncommitted changes)",
    )
    args = parser.parse_args(argv)
    chosen = [m for m in MUTANTS if not args.only or m.name in args.only]
    if args.only and len(chosen) != len(args.only):
        known = ", ".join(m.name for m in MUTANTS)
        parser.error(f"unknown mutant in {args.only}; the mutants: {known}")
    start = time.perf_counter()
    rows = run(chosen, args.workers, args.timeout, None if args.worktree else args.ref)
    report = markdown(rows, time.perf_counter() - start)
    if args.markdown:
        Path(args.markdown).write_text(report)
    print(report, flush=True)
    return 0 if all(row["result"] == "killed" for row in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
