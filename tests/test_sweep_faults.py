"""Sweeps that lose nothing, against a real cluster: ``dask scheduler`` and
``dask worker`` processes (the console scripts Dask installs) on localhost, a
worker and the scheduler killed mid-sweep, a mistyped address, Ctrl-C.

Every cluster process is started in its own session, logs to a file, and is
terminated (then killed) by the fixture's finalizer, whatever the test did.
"""

import contextlib
import os
import re
import shlex
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from drake_control.analysis.rows import read_design, read_rows
from drake_control.analysis.sweep import run_point
from drake_control.cli import main

BIN = Path(sys.executable).parent
DASK, DRAKE_CONTROL = BIN / "dask", BIN / "drake-control"
TIMING = {"wall_time_s", "real_time_factor", "point_wall_time_s"}
"""Row entries that measure the machine, not the run."""

STUDY = ["force-direct", "--robot", "planar2", "--duration", "0.6"]
"""A scenario whose points take about 0.2 s each (on an idle machine)."""


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


class LocalDask:
    """A ``dask scheduler`` and ``dask worker`` processes on 127.0.0.1."""

    def __init__(self, folder: Path):
        self.folder, self.port = folder, _free_port()
        self.address = f"tcp://127.0.0.1:{self.port}"
        self.scheduler: subprocess.Popen | None = None
        self.workers: list[subprocess.Popen] = []
        self.logs: list = []

    def _start(self, name: str, *arguments: str) -> subprocess.Popen:
        log = open(self.folder / f"{name}.log", "a")
        self.logs.append(log)
        return subprocess.Popen(
            [str(DASK), *arguments, "--dashboard-address", "127.0.0.1:0"],
            stdout=log,
            stderr=subprocess.STDOUT,
            start_new_session=True,  # a killpg takes a worker's nanny and process
        )

    def start(self, workers: int = 2) -> "LocalDask":
        self.scheduler = self._start(
            "scheduler", "scheduler", "--host", "127.0.0.1", "--port", str(self.port)
        )
        for _ in range(workers):
            self.workers.append(
                self._start(
                    f"worker{len(self.workers)}",
                    "worker",
                    self.address,
                    "--nthreads",
                    "1",
                    "--host",
                    "127.0.0.1",
                    "--death-timeout",
                    "30",
                )
            )
        self.wait_for_workers(workers)
        return self

    def wait_for_workers(self, count: int):
        from distributed import Client

        with Client(self.address, timeout=30) as client:
            client.wait_for_workers(count, timeout=60)

    def kill(self, process: subprocess.Popen):
        """SIGKILL to `process` and everything it started."""
        with contextlib.suppress(ProcessLookupError):  # already gone
            os.killpg(process.pid, signal.SIGKILL)
        process.wait(10)

    def stop(self):
        processes = [p for p in [self.scheduler, *self.workers] if p is not None]
        for process in processes:
            with contextlib.suppress(ProcessLookupError):  # already gone
                os.killpg(process.pid, signal.SIGTERM)
        for process in processes:
            try:
                process.wait(10)
            except subprocess.TimeoutExpired:
                self.kill(process)
        self.scheduler, self.workers = None, []
        for log in self.logs:
            log.close()


@pytest.fixture
def dask_cluster(tmp_path, request):
    cluster = LocalDask(tmp_path)
    request.addfinalizer(cluster.stop)
    return cluster.start()


def _rows_in(path: Path) -> int:
    """The complete rows in a results file (0 before it exists)."""
    try:
        return max(path.read_text().count("\n") - 2, 0)
    except OSError:
        return 0


def _sweep(arguments: list[str], cwd: Path) -> subprocess.Popen:
    """``drake-control sweep`` in its own session, its output in files."""
    return subprocess.Popen(
        [str(DRAKE_CONTROL), "sweep", *arguments],
        cwd=cwd,
        stdout=open(cwd / "stdout.txt", "w"),
        stderr=open(cwd / "stderr.txt", "w"),
        start_new_session=True,
    )


def _wait_for_rows(path: Path, count: int, process: subprocess.Popen, timeout: float = 120):
    start = time.monotonic()
    while _rows_in(path) < count:
        assert process.poll() is None, "the sweep ended before the fault"
        assert time.monotonic() - start < timeout, f"fewer than {count} rows in {timeout} s"
        time.sleep(0.02)
    return _rows_in(path)


def _assert_serial_rows(path: Path):
    """The file holds every point of its design, in order, and each row equals a
    serial run of its point bit for bit (apart from the wall times)."""
    study, rows = read_design(path), read_rows(path)
    assert [row["point"] for row in rows] == list(range(len(study.points)))
    for point, row in zip(study.points, rows, strict=True):
        serial = run_point(point.config)
        del serial["_worker"]
        assert {k: v for k, v in row.items() if k not in TIMING} == {
            "point": row["point"],
            **point.values,
            **{k: v for k, v in serial.items() if k not in TIMING},
        }


def _stderr_lines(folder: Path) -> list[str]:
    """The lines of stderr that are not progress lines."""
    text = (folder / "stderr.txt").read_text()
    assert "Traceback" not in text, text
    return [line for line in text.splitlines() if not line.startswith("sweep: ")]


@pytest.mark.slow
def test_an_external_cluster_gives_the_serial_rows_and_counts_a_lost_worker(dask_cluster, tmp_path):
    """8 points on two ``dask worker``s; the first worker is SIGKILLed (with its
    nanny) after the second row: the other one finishes the sweep, the rows
    equal a serial run's, and the lost worker is counted."""
    path = tmp_path / "rows.csv"
    arguments = [*STUDY, "--vary", "force_reference=4:12:8", "--scheduler", dask_cluster.address]
    sweep = _sweep([*arguments, "--csv", str(path)], tmp_path)
    _wait_for_rows(path, 2, sweep)
    dask_cluster.kill(dask_cluster.workers[0])
    assert sweep.wait(120) == 0, (tmp_path / "stderr.txt").read_text()
    out = (tmp_path / "stdout.txt").read_text()
    assert re.search(r"^8 points ok, 0 failed; 1 workers lost, \d points rerun$", out, re.M), out
    assert re.search(r"1 workers lost", (tmp_path / "stderr.txt").read_text()), "progress"
    assert _stderr_lines(tmp_path) == []
    _assert_serial_rows(path)


@pytest.mark.slow
def test_a_lost_scheduler_keeps_the_rows_and_its_resume_command_completes_them(
    dask_cluster, tmp_path
):
    """The scheduler is SIGKILLed after two rows: the sweep exits 1 with one
    line naming the rows saved and the command that finishes the study; that
    command, on a new scheduler at the same address, completes the design to
    the rows of a serial run, bit for bit."""
    path = tmp_path / "rows.csv"
    arguments = [*STUDY, "--vary", "force_reference=4:12:12", "--scheduler", dask_cluster.address]
    sweep = _sweep([*arguments, "--csv", str(path)], tmp_path)
    before = _wait_for_rows(path, 2, sweep)
    dask_cluster.kill(dask_cluster.scheduler)
    start = time.monotonic()
    assert sweep.wait(60) == 1
    assert time.monotonic() - start < 10
    (line,) = _stderr_lines(tmp_path)
    saved = _rows_in(path)
    assert saved >= before
    assert line == (
        f"drake-control: lost the Dask scheduler at {dask_cluster.address}: {saved} of 12 "
        f"points saved in {path}; finish the study with: drake-control sweep --resume "
        f"{path} --scheduler {dask_cluster.address}"
    )
    dask_cluster.stop()
    dask_cluster.start()  # the same port: the command as printed
    command = shlex.split(line.partition("finish the study with: ")[2])
    assert command[0] == "drake-control"
    resumed = subprocess.run(
        [str(DRAKE_CONTROL), *command[1:], "--quiet"], capture_output=True, text=True, timeout=300
    )
    assert resumed.returncode == 0, resumed.stderr
    assert f"12 points, rows to {path}, {saved} already there" in resumed.stdout
    _assert_serial_rows(path)


def test_a_mistyped_scheduler_exits_2_in_one_line_within_10_s(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    address = f"tcp://127.0.0.1:{_free_port()}"  # nothing listens there
    start = time.perf_counter()
    assert main(["sweep", "force-direct", "--vary", "kp=1,2", "--scheduler", address]) == 2
    assert time.perf_counter() - start < 10
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert line == (
        f"drake-control: error: no Dask scheduler answers at {address} within 5 s: is "
        f"`dask scheduler` running there? (a slow network: --connect-timeout S)"
    )
    monkeypatch.setenv("DASK_SCHEDULER_ADDRESS", address)
    arguments = ["sweep", "force-direct", "--vary", "kp=1,2", "--connect-timeout", "0.5"]
    assert main(arguments) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert f"at {address} (from DASK_SCHEDULER_ADDRESS) within 0.5 s" in line
    assert main([*arguments, "--workers", "2"]) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert line.endswith(
        "the scheduler at " + address + " (DASK_SCHEDULER_ADDRESS) runs the "
        "points on its own workers"
    )
    assert list(tmp_path.iterdir()) == [], "no empty results file left behind"


@pytest.mark.slow
def test_ctrl_c_keeps_the_finished_rows_without_a_traceback(tmp_path):
    """SIGINT to the whole process group (what a terminal's Ctrl-C sends) of an
    embedded sweep without --csv: exit 130, one line, the rows finished before
    the signal in the default file named first; --resume completes them."""
    sweep = _sweep([*STUDY, "--vary", "force_reference=4:12:10", "--workers", "2"], tmp_path)
    start = time.monotonic()
    while not (tmp_path / "stdout.txt").read_text():
        assert time.monotonic() - start < 60 and sweep.poll() is None
        time.sleep(0.02)
    first = (tmp_path / "stdout.txt").read_text().splitlines()[0]
    name = re.fullmatch(r"sweep of force-direct on planar2: 10 points, rows to (\S+)", first)[1]
    path = tmp_path / name
    assert re.fullmatch(r"sweep-force-direct-\d{8}-\d{6}\.csv", name)
    before = _wait_for_rows(path, 2, sweep)
    os.killpg(sweep.pid, signal.SIGINT)
    assert sweep.wait(60) == 130
    saved = _rows_in(path)
    assert saved >= before
    assert _stderr_lines(tmp_path) == [
        f"drake-control: interrupted: {saved} of 10 points saved in {name}; finish the study "
        f"with: drake-control sweep --resume {name}"
    ]
    kept = read_rows(path)
    resumed = subprocess.run(
        [str(DRAKE_CONTROL), "sweep", "--resume", name, "--workers", "2", "--quiet"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert resumed.returncode == 0, resumed.stderr
    rows = read_rows(path)
    assert len(rows) == 10 and all(row["status"] == "ok" for row in rows)
    for row in kept:
        assert rows[row["point"]] == row, "the kept rows stay as they were"
