"""Running a sweep on Dask so that no finished point is lost.

`run` runs the points of a `Design` (`designs`) through `simulate` on a
``dask.distributed`` cluster: by default an embedded ``LocalCluster``
(`embedded_cluster`: processes, one thread each, as many workers as cores),
started and closed by the call; with `scheduler` (or
``DASK_SCHEDULER_ADDRESS``) an existing one, which must answer within
`connect_timeout` seconds (else InputError, one line). Each finished point's
row goes to the results file (`rows.ResultsFile`) at once, and with `resume`
only the points the file lacks run.

What can go wrong, and what the sweep does:

* a point that diverges or raises, or that kills every worker it runs on
  (Dask's KilledWorker), is a row with its status;
* a lost worker has its points rerun elsewhere (Dask's bookkeeping); the
  sweep counts the workers lost and the points rerun, from the scheduler's
  remove-worker events;
* a lost scheduler raises `SchedulerLost`, Ctrl-C `SweepInterrupted` (a
  KeyboardInterrupt); both say how many points are saved, once the client
  and the cluster are closed without Dask's shutdown noise.

The embedded cluster's workers are forked from one fork server per process
(``multiprocessing``'s forkserver) that has imported the library: a worker
starts, and restarts, in a fraction of a second instead of importing pydrake
anew, and it ignores SIGINT, since the fork server was started with SIGINT
ignored: a Ctrl-C reaches only this process, which closes the cluster. The
sweep restarts a worker after `POINTS_PER_WORKER` points, which bounds its
memory: pydrake 1.51 never frees a built Python system (about 2.5 MB a
build). It first collects every point the worker has finished (those the
scheduler says it holds included), since a restart drops the results a
worker holds; the point it had just started runs again elsewhere.
"""

from __future__ import annotations

import collections
import contextlib
import dataclasses
import logging
import math
import multiprocessing
import os
import signal
import threading
import time
import uuid
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

from drake_control.analysis.designs import Design, Draw, Point, Vary, design, parse_vary, value_at
from drake_control.analysis.rows import POINT, STATUS, STATUS_OK, WALL_TIME, ResultsFile
from drake_control.errors import InputError, SimulationDiverged
from drake_control.scenarios.config import ScenarioConfig
from drake_control.scenarios.simulation import simulate

__all__ = [
    "CONNECT_TIMEOUT_S",
    "POINTS_PER_WORKER",
    "STATUS_OK",
    "Design",
    "Draw",
    "Point",
    "SchedulerLost",
    "SweepInterrupted",
    "SweepProgress",
    "SweepResult",
    "Vary",
    "design",
    "embedded_cluster",
    "parse_vary",
    "run",
    "run_point",
    "scheduler_address",
    "start_fork_server",
    "sweep",
    "value_at",
]

POINTS_PER_WORKER = 40
"""Points a worker runs before the sweep restarts it (through its nanny): each
build keeps about 2.5 MB alive in pydrake 1.51, so this bounds a worker's
growth to about 100 MB whatever the sweep's size."""

CONNECT_TIMEOUT_S = 5.0
"""How long an existing scheduler has to answer [s] (``--connect-timeout``)."""

SCHEDULER_VARIABLE = "DASK_SCHEDULER_ADDRESS"
"""The environment variable of the scheduler's address (Dask's own)."""

_METHOD = "distributed.worker.multiprocessing-method"
_PRELOAD = ["distributed", "drake_control.analysis.sweep"]
"""What the fork server imports once for every worker it forks."""


class SchedulerLost(RuntimeError):
    """The sweep lost its Dask scheduler; the finished points are saved."""

    def __init__(self, address: str, saved: int, total: int):
        super().__init__(f"lost the Dask scheduler at {address}: {saved} of {total} points saved")
        self.address, self.saved, self.total = address, saved, total


class SweepInterrupted(KeyboardInterrupt):
    """Ctrl-C during a sweep; the finished points are saved."""

    def __init__(self, saved: int, total: int):
        super().__init__(f"interrupted: {saved} of {total} points saved")
        self.saved, self.total = saved, total


@dataclasses.dataclass(frozen=True)
class SweepProgress:
    """Where a sweep stands, after each finished point."""

    done: int
    """Points finished, those of a resumed file included."""
    total: int
    failed: int
    """Finished points whose status is not ok."""
    lost_workers: int
    """Workers the cluster lost (not the sweep's own restarts)."""
    reruns: int
    """Points a lost worker held (running, waiting there, or finished and not
    yet collected), which Dask runs again elsewhere."""
    seconds_left: float


@dataclasses.dataclass(frozen=True)
class SweepResult:
    """A finished sweep: one row per point in design order, and what happened."""

    rows: list[dict]
    resumed: int
    """Points taken from the results file (``resume``)."""
    lost_workers: int
    reruns: int


Progress = Callable[[SweepProgress], None]


def run_point(config: ScenarioConfig) -> dict:
    """Simulates one point; returns its metrics (floats), ``status`` and ``point_wall_time_s``.

    ``status`` is "ok", "diverged: <when and what>" or "error: <type>: <message>",
    one line each.
    """
    start = time.perf_counter()
    try:
        metrics = {name: float(value) for name, value in simulate(config).metrics.items()}
        status = STATUS_OK
    except SimulationDiverged as error:
        metrics, status = {}, f"diverged: {_one_line(error)}"
    except Exception as error:  # a row says what went wrong; the sweep goes on
        metrics, status = {}, f"error: {type(error).__name__}: {_one_line(error)}"
    return {
        **metrics,
        STATUS: status,
        WALL_TIME: time.perf_counter() - start,
        _WORKER: _worker_address(),
    }


_WORKER = "_worker"
"""The row entry that says which worker ran the point (removed by the sweep)."""


def _one_line(error: BaseException) -> str:
    return " ".join(str(error).split())


def _worker_address() -> str | None:
    from distributed import get_worker

    try:
        return get_worker().address
    except ValueError:  # not on a Dask worker (a serial call)
        return None


def sweep(
    base: ScenarioConfig,
    varies: Sequence[Vary | Draw],
    *,
    seeds: int = 1,
    samples: int | None = None,
    sample_seed: int = 0,
    **options,
) -> list[dict]:
    """Runs every point of `Design(base, varies, seeds, samples, sample_seed)`
    on Dask (`run`, which takes the `options`); returns one row per point in
    design order: ``point``, the varied values, the status, the wall time and
    the metrics."""
    return run(Design(base, tuple(varies), seeds, samples, sample_seed), **options).rows


def run(
    study: Design,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    connect_timeout: float = CONNECT_TIMEOUT_S,
    results: str | Path | ResultsFile | None = None,
    resume: bool = False,
    progress: Progress | None = None,
    on_cluster: Callable[[object], None] | None = None,
) -> SweepResult:
    """Runs the points of `study` on Dask, each finished row appended to `results`.

    Args:
        study: the design.
        workers: workers of the embedded LocalCluster (default: the cores).
        scheduler: an existing scheduler's address (default:
            ``DASK_SCHEDULER_ADDRESS``, else the embedded cluster).
        connect_timeout: how long that scheduler has to answer [s].
        results: the results file (a path, or an open `rows.ResultsFile`,
            which closes with the sweep); None: none.
        resume: run only the points the file at `results` lacks (it must
            hold `study`).
        progress: called after every finished point.
        on_cluster: called with the Client once connected (e.g. to print the
            dashboard address).

    Raises:
        InputError: a results file of another design, an unreachable scheduler.
        SchedulerLost: the scheduler went away; the finished rows are saved.
        SweepInterrupted: Ctrl-C; the finished rows are saved.
    """
    if resume and results is None:
        raise InputError("resume needs the results file to resume")
    points = study.points
    file = results
    if results is not None and not isinstance(results, ResultsFile):
        file = ResultsFile(results, study, resume)
    rows: dict[int, dict] = dict(file.finished) if file is not None else {}
    resumed, runner = len(rows), None
    try:
        todo = [i for i in range(len(points)) if i not in rows]
        if todo:
            with _client(scheduler, workers, connect_timeout) as (client, address):
                if on_cluster is not None:
                    on_cluster(client)
                runner = _Runner(client, address, points, rows, file, progress)
                runner.run(todo)
    except KeyboardInterrupt:
        raise SweepInterrupted(_saved(file, rows), len(points)) from None
    except InputError:  # no cluster: no empty results file left behind
        if file is not None:
            file.close(discard_empty=True)
        raise
    finally:
        if file is not None:
            file.close()
    lost, reruns = (runner.lost_workers, runner.reruns) if runner else (0, 0)
    return SweepResult([rows[i] for i in range(len(points))], resumed, lost, reruns)


def _saved(file: ResultsFile | None, rows: dict) -> int:
    return file.count if file is not None else len(rows)


def scheduler_address(scheduler: str | None = None) -> tuple[str | None, str | None]:
    """The scheduler a sweep uses, and where it came from: (`scheduler`, None),
    (``DASK_SCHEDULER_ADDRESS``'s value, that name), or (None, None): the
    embedded cluster."""
    if scheduler:
        return scheduler, None
    address = os.environ.get(SCHEDULER_VARIABLE)
    return (address, SCHEDULER_VARIABLE) if address else (None, None)


@contextlib.contextmanager
def _client(scheduler: str | None, workers: int | None, timeout: float) -> Iterator[tuple]:
    """(Client, the scheduler's address): of an existing scheduler, or of an
    embedded cluster; closed afterwards without Dask's shutdown noise."""
    address, source = scheduler_address(scheduler)
    if address is not None:
        client = _connect(address, source, timeout)
        try:
            yield client, address
        finally:
            with _silenced():
                client.close(timeout=timeout)
        return
    from distributed import Client

    with embedded_cluster(workers) as cluster:
        client, interrupted = _started(lambda: Client(cluster))
        try:
            if interrupted:
                raise KeyboardInterrupt
            yield client, cluster.scheduler_address
        finally:
            with _silenced():
                client.close()


def _connect(address: str, source: str | None, timeout: float):
    from distributed import Client

    whence = f" (from {source})" if source else ""
    try:
        return Client(address, timeout=timeout)
    except OSError:
        raise InputError(
            f"no Dask scheduler answers at {address}{whence} within {timeout:g} s: "
            f"is `dask scheduler` running there? (a slow network: --connect-timeout S)"
        ) from None
    except (ValueError, TypeError) as error:
        raise InputError(
            f"{address!r}{whence} is not a Dask scheduler address ({_one_line(error)}); "
            f"write tcp://HOST:PORT"
        ) from None


@contextlib.contextmanager
def embedded_cluster(workers: int | None = None) -> Iterator[object]:
    """A LocalCluster for sweeps: `workers` processes (default: the cores), one
    thread each, forked from the library's fork server (see the module), the
    dashboard on a free port, Dask's log at errors only; closed afterwards
    without Dask's shutdown noise."""
    import dask
    from distributed import LocalCluster

    with dask.config.set({_METHOD: start_fork_server()}):
        cluster, interrupted = _started(
            lambda: LocalCluster(
                n_workers=workers or os.cpu_count() or 1,
                threads_per_worker=1,
                processes=True,
                dashboard_address=":0",
                silence_logs=logging.ERROR,
            )
        )
        try:
            if interrupted:
                raise KeyboardInterrupt
            yield cluster
        finally:
            with _silenced():
                cluster.close()


def _started(make: Callable[[], object]) -> tuple[object, bool]:
    """(`make()`, whether Ctrl-C came meanwhile): Ctrl-C is held back until
    `make` returns, since a half-started cluster or client cannot be closed
    (its processes would print their tracebacks)."""
    if threading.current_thread() is not threading.main_thread():
        return make(), False
    caught = []
    previous = signal.signal(signal.SIGINT, lambda *_: caught.append(True))
    try:
        return make(), bool(caught)
    finally:
        signal.signal(signal.SIGINT, previous)


def start_fork_server() -> str:
    """Starts multiprocessing's fork server for the embedded cluster's workers,
    once per process and without waiting for it (a caller that knows early
    that it will start the cluster saves the server's imports, about 1 s): it
    imports the library, runs with SIGINT ignored (so do the workers it forks)
    and with the environment Dask's nanny sets before it starts a worker.
    Returns the start method for Dask: "forkserver", or "spawn" where there
    is none."""
    if "forkserver" not in multiprocessing.get_all_start_methods():
        return "spawn"
    import dask
    from distributed.utils import get_mp_context

    with dask.config.set({_METHOD: "forkserver"}):
        context = get_mp_context()  # Dask sets its preload list once; then ours
    context.set_forkserver_preload(_PRELOAD)
    for name, value in (dask.config.get("distributed.nanny.pre-spawn-environ") or {}).items():
        if value is not None:
            os.environ.setdefault(name, str(value))
    from multiprocessing import forkserver

    main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
    try:
        forkserver.ensure_running()  # spawned now: it inherits SIGINT ignored
    finally:
        if main:
            signal.signal(signal.SIGINT, previous)
    return "forkserver"


@contextlib.contextmanager
def _silenced() -> Iterator[None]:
    """No log records at all for a while (Dask's while it shuts down)."""
    previous = logging.root.manager.disable
    logging.disable(logging.CRITICAL)
    try:
        yield
    finally:
        logging.disable(previous)


class _Runner:
    """Runs points on a client and records each finished row at once: in the
    rows, in the results file, in the progress."""

    def __init__(self, client, address: str, points: list[Point], rows: dict, file, progress):
        self.client, self.address, self.points = client, address, points
        self.rows, self.file, self.progress = rows, file, progress
        self.pending: dict[str, int] = {}  # the key of each point still out
        self.runs: collections.Counter = collections.Counter()  # points since a restart
        self.restarting: set[str] = set()  # workers the sweep itself restarts
        self.events: collections.deque = collections.deque()  # the scheduler's, as they come
        self.lost_workers = self.reruns = 0
        self.failed = sum(row[STATUS] != STATUS_OK for row in rows.values())
        self.started, self.finished_here = time.perf_counter(), 0

    def run(self, todo: Sequence[int]):
        """Runs the points `todo` (indices) to the end."""
        from distributed import as_completed

        token = uuid.uuid4().hex[:12]
        try:
            self.client.subscribe_topic("all", self.events.append)
            futures = self.client.map(
                run_point,
                [self.points[i].config for i in todo],
                key=[f"drake-control-point-{i}-{token}" for i in todo],
                pure=False,
            )
        except OSError:
            raise self._lost() from None
        self.pending = {future.key: i for future, i in zip(futures, todo, strict=True)}
        try:
            self._collect(as_completed(futures, with_results=True))
            self._count_losses()  # events after the last point
        finally:
            with contextlib.suppress(Exception):  # else the scheduler logs its event of
                self.client.unsubscribe_topic("all")  # this client's leaving to it, closed

    def _collect(self, completed):
        for future, result in completed:
            worker = self._record(future, result)
            if worker is not None and self.runs[worker] >= POINTS_PER_WORKER and self.pending:
                self._collect_held(completed, worker)
                self._restart(worker)

    def _collect_held(self, completed, worker: str):
        """Collects the points `worker` has finished: a restart drops the results
        a worker holds, and Dask would run those points again. First those
        already here, then those the scheduler says it holds (on their way)."""
        for future, result in completed.next_batch(block=False):
            self._record(future, result)
        try:
            while {str(k) for k in self.client.has_what([worker]).get(worker, ())} & set(
                self.pending
            ):
                self._record(*next(completed))
        except OSError:
            raise self._lost() from None

    def _lost(self) -> SchedulerLost:
        return SchedulerLost(self.address, _saved(self.file, self.rows), len(self.points))

    def _record(self, future, result) -> str | None:
        """Keeps a finished point's row (and frees it on the cluster); returns
        the worker that ran it."""
        index = self.pending.pop(future.key, None)
        if index is None:
            return None
        if future.status == "cancelled":  # the client lost its scheduler
            raise self._lost()
        if future.status == "error":  # e.g. KilledWorker: the point killed its workers
            result = {STATUS: f"error: {type(result).__name__}: {_one_line(result)}"}
            result[WALL_TIME] = math.nan
        future.release()
        worker = result.pop(_WORKER, None)
        row = {POINT: index, **self.points[index].values, **result}
        self.rows[index] = row
        if self.file is not None:
            self.file.append(row)
        self.finished_here += 1
        self.failed += row[STATUS] != STATUS_OK
        self.runs[worker] += 1
        self._count_losses()
        self._report()
        return worker

    def _restart(self, worker: str):
        self.restarting.add(worker)
        try:
            _, interrupted = _started(
                lambda: self.client.restart_workers([worker], raise_for_error=False)
            )
        except OSError:
            raise self._lost() from None
        self.runs[worker] = 0  # a nanny may restart it at the same address
        if interrupted:
            raise KeyboardInterrupt

    def _count_losses(self):
        """Counts the lost workers and their points from the scheduler's events."""
        while self.events:
            _, message = self.events.popleft()
            if not isinstance(message, dict) or message.get("action") != "remove-worker":
                continue
            worker = message.get("worker")
            if worker in self.restarting:
                self.restarting.discard(worker)
                continue
            if message.get("expected"):
                continue
            self.lost_workers += 1
            keys = {*message.get("processing-tasks", ()), *message.get("lost-computed-tasks", ())}
            self.reruns += len(keys & self.pending.keys())

    def _report(self):
        if self.progress is None:
            return
        done, total = len(self.rows), len(self.points)
        elapsed = time.perf_counter() - self.started
        left = elapsed / self.finished_here * (total - done)
        self.progress(SweepProgress(done, total, self.failed, self.lost_workers, self.reruns, left))
