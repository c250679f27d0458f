"""The benchmark runs (smoke mode) and writes complete, finite results.

Only that: the performance targets are checked by the benchmark's own output
(PASS / FAIL lines), never here, because timed tests are flaky on shared
machines.
"""

import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from drake_control import ROBOTS
from drake_control.scenarios.registry import SECTIONS

BENCHMARK = Path(__file__).resolve().parents[1] / "benchmarks" / "run.py"

JOINT_PAIRS = ("pd-refvel", "pd-gravity", "inverse-dynamics")
TASK_SCENARIOS = SECTIONS["task"]
FORCE_SCENARIOS = SECTIONS["force"]
POSITIVE_JOINT = (
    "ours_median_s",
    "drake_median_s",
    "ratio",
    "ratio_to_python_floor",
    "cpu_ratio",
    "ours_us_per_eval",
    "drake_us_per_eval",
)
POSITIVE_SCENARIO = (
    "us_per_eval",
    "closed_loop_median_s",
    "plant_alone_median_s",
    "ratio_to_plant",
    "real_time_factor",
    "plant_real_time_factor",
    "plant_share",
)


def _numbers(value):
    if isinstance(value, dict):
        for v in value.values():
            yield from _numbers(v)
    elif isinstance(value, list):
        for v in value:
            yield from _numbers(v)
    elif isinstance(value, int | float) and not isinstance(value, bool):
        yield value


pytestmark = pytest.mark.slow  # the smoke run takes about 40 s


@pytest.fixture(scope="module")
def smoke(tmp_path_factory):
    out = tmp_path_factory.mktemp("benchmark") / "smoke.json"
    run = subprocess.run(
        [sys.executable, str(BENCHMARK), "--smoke", "--json", str(out)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    return run.stdout, json.loads(out.read_text())


def test_smoke_writes_every_section(smoke):
    _, document = smoke
    assert set(document) >= {"meta", "results", "targets"}
    assert document["meta"]["mode"] == "smoke"
    results = document["results"]
    assert set(results) == {
        "joint", "task", "force", "redundancy", "growth", "memory", "live", "sweep"
    }  # fmt: skip
    assert set(results["live"]) == set(ROBOTS)
    for entry in results["live"].values():
        assert entry["session_realtime"] > 0 and len(entry["share_of_the_loop"]) == 4
    assert set(results["redundancy"]["arms"]) == {"Panda (7 joints)", "UR5 (6 joints)"}
    assert results["sweep"]["all_ok"] and results["sweep"]["throughput_ratio"] > 0
    assert set(results["joint"]) == set(JOINT_PAIRS)
    assert set(results["task"]) == set(TASK_SCENARIOS)
    assert set(results["force"]) == set(FORCE_SCENARIOS)


def test_every_number_is_finite(smoke):
    _, document = smoke
    numbers = list(_numbers(document))
    assert numbers
    assert all(math.isfinite(x) for x in numbers)


def test_times_and_ratios_are_positive(smoke):
    _, document = smoke
    results = document["results"]
    for pair in JOINT_PAIRS:
        for key in POSITIVE_JOINT:
            assert results["joint"][pair][key] > 0, (pair, key)
    for family in ("task", "force"):
        for name, entry in results[family].items():
            for key in POSITIVE_SCENARIO:
                assert entry[key] > 0, (name, key)
            assert entry["breakdown"]["top"], name
    for name, entry in results["force"].items():
        for key in ("plant_weld_read_ratio", "controller_in_plants", "sensor_output_in_plants"):
            assert entry[key] > 0, (name, key)
        assert entry["plant_weld_read_ratio"] < entry["ratio_to_plant"], name
    growth = results["growth"]
    assert len(growth["wall_median_s"]) == 3
    assert all(w > 0 for w in growth["wall_median_s"])
    memory = results["memory"]["scenario_builds"]
    assert len(memory["rss_kib"]) == results["memory"]["builds"]
    assert all(kib > 0 for kib in memory["rss_kib"])


def test_the_pairs_compare_identical_laws(smoke):
    # Fairness, not speed: each pair's controllers give the same actuation.
    _, document = smoke
    assert document["unfair_comparisons"] == []
    for entry in document["results"]["joint"].values():
        assert entry["max_relative_actuation_difference"] <= 1e-9


def test_every_target_is_reported(smoke):
    stdout, document = smoke
    names = [t["name"] for t in document["targets"]]
    # Joint pairs against the one-crossing floor, the force loops in plants,
    # make_result per scenario, the redundant controller's cost, growth, memory per
    # build and per run of one build, a live session's real time per robot.
    expected = len(JOINT_PAIRS) + len(TASK_SCENARIOS) + 2 * len(FORCE_SCENARIOS) + 4
    assert len(names) == expected + len(ROBOTS)
    for target in document["targets"]:
        assert isinstance(target["passed"], bool)
        assert ("[PASS] " + target["name"]) in stdout or ("[FAIL] " + target["name"]) in stdout


@pytest.mark.skipif(
    shutil.which("valgrind") is None or shutil.which("callgrind_annotate") is None,
    reason="needs valgrind (Debian's package)",
)
def test_instruction_counts_are_split_by_place_without_loss(tmp_path):
    """benchmarks/instructions.py's reading of a callgrind file: every instruction
    of a small Python program lands in one place, most in the interpreter."""
    sys.path.insert(0, str(BENCHMARK.parent))
    try:
        import instructions
    finally:
        sys.path.remove(str(BENCHMARK.parent))
    out_file = tmp_path / "callgrind.out"
    subprocess.run(
        [
            "valgrind",
            "--tool=callgrind",
            f"--callgrind-out-file={out_file}",
            sys.executable,
            "-S",
            "-c",
            "sum(i * i for i in range(20000))",
        ],
        check=True,
        capture_output=True,
    )
    total, places = instructions._by_place(out_file)
    assert total > 1_000_000
    assert sum(places.values()) == total, places
    assert places["Python interpreter"] > 0.5 * total, places
