"""Parameter sweeps of a scenario on Dask: grids of ScenarioConfig values, one row a point.

`sweep` runs every point of a design (the product of the varied values,
each repeated over `seeds` seeds) through `simulate` on a ``dask.distributed``
cluster: by default an embedded ``LocalCluster`` (processes, one thread
each, as many workers as cores), started and closed by the call; with
`scheduler` (or ``DASK_SCHEDULER_ADDRESS``) an existing one. A point that
diverges or raises is a row with its status, not a crash; a worker that dies
has its points rerun elsewhere (Dask's own bookkeeping). The sweep restarts
a worker after `POINTS_PER_WORKER` points, which bounds its memory: pydrake
1.51 never frees a built Python system (about 2.5 MB a build). It first
collects every point already finished, since a restart drops the results a
worker holds and Dask would run those points again.
"""

from __future__ import annotations

import dataclasses
import itertools
import os
import time
from collections.abc import Callable, Sequence

import numpy as np

from drake_control.errors import InputError, SimulationDiverged
from drake_control.scenarios.config import ScenarioConfig
from drake_control.scenarios.keys import canonical_key, parse_value, with_settings
from drake_control.scenarios.registry import resolve
from drake_control.scenarios.simulation import simulate

POINTS_PER_WORKER = 40
"""Points a worker runs before the sweep restarts it (through its nanny): each
build keeps about 2.5 MB alive in pydrake 1.51, so this bounds a worker's
growth to about 100 MB whatever the sweep's size."""

STATUS_OK = "ok"


@dataclasses.dataclass(frozen=True)
class Vary:
    """One varied ScenarioConfig key (dotted, as ``--set`` takes it) and its values."""

    key: str
    values: tuple


def parse_vary(spec: str) -> Vary:
    """Parses ``KEY=V1,V2,...`` (YAML values, as ``--set`` reads one:
    ``kp=[100,50],[200,100]``) or ``KEY=LO:HI:N`` (N numbers from LO to HI)."""
    key, sep, text = spec.partition("=")
    key, text = key.strip(), text.strip()
    if not sep or not key or not text:
        raise InputError(f"--vary {spec!r}: write KEY=V1,V2,... or KEY=LO:HI:N")
    canonical_key(key, "--vary ")
    parts = text.split(":")
    if len(parts) == 3 and "[" not in text:
        try:
            low, high, count = float(parts[0]), float(parts[1]), int(parts[2])
        except ValueError:
            raise InputError(f"--vary {spec!r}: LO:HI:N needs two numbers and a count") from None
        if count < 1:
            raise InputError(f"--vary {spec!r}: N must be >= 1")
        return Vary(key, tuple(float(v) for v in np.linspace(low, high, count)))
    values = parse_value(f"[{text}]")
    if not isinstance(values, list):
        raise InputError(f"--vary {spec!r}: write KEY=V1,V2,... or KEY=LO:HI:N")
    return Vary(key, tuple(values))


def with_value(config: ScenarioConfig, key: str, value) -> ScenarioConfig:
    """Returns `config` with `key` (dotted, or a flat alias) set to `value` (a
    YAML value, or text to read as one), checked: the parser of ``--set``."""
    if isinstance(value, str):
        value = parse_value(value)
    return with_settings(config, {key: value}, origin="--vary ")


@dataclasses.dataclass(frozen=True)
class Point:
    """One point of a design: the varied values and the config that has them."""

    values: dict
    config: ScenarioConfig


def design(base: ScenarioConfig, varies: Sequence[Vary], seeds: int = 1) -> list[Point]:
    """The grid: the product of the varied values, each repeated over `seeds`
    values of ``seed`` (0, 1, ...); every config checked, and resolved against
    its scenario, before anything runs."""
    if int(seeds) != seeds or seeds < 1:
        raise InputError(f"--seeds must be a whole number >= 1, got {seeds}")
    keys = [canonical_key(v.key, "--vary ") for v in varies]
    if len(set(keys)) != len(keys):
        raise InputError(f"a sweep key is varied twice: {[v.key for v in varies]}")
    points = []
    for combination in itertools.product(*(v.values for v in varies)):
        config = with_settings(base, dict(zip(keys, combination, strict=True)), "--vary ")
        resolve(config)  # the reference and the controller must fit
        values = {v.key: value_at(config, key) for v, key in zip(varies, keys, strict=True)}
        for seed in range(int(seeds)):
            seeded = dataclasses.replace(config, seed=seed) if seeds > 1 else config
            points.append(Point({**values, **({"seed": seed} if seeds > 1 else {})}, seeded))
    return points


def value_at(config: ScenarioConfig, key: str):
    """The value of the dotted `key` of `config`."""
    value = config
    for name in key.split("."):
        value = getattr(value, name)
    return value


def run_point(config: ScenarioConfig) -> dict:
    """Simulates one point; returns its metrics, ``status`` and ``point_wall_time_s``.

    ``status`` is "ok", "diverged: <when and what>" or "error: <type>: <message>".
    """

    start = time.perf_counter()
    try:
        metrics = dict(simulate(config).metrics)
        status = STATUS_OK
    except SimulationDiverged as error:
        metrics, status = {}, f"diverged: {error}"
    except Exception as error:  # a row says what went wrong; the sweep goes on
        metrics, status = {}, f"error: {type(error).__name__}: {' '.join(str(error).split())}"
    return {
        **metrics,
        "status": status,
        "point_wall_time_s": time.perf_counter() - start,
        _WORKER: _worker_address(),
    }


_WORKER = "_worker"
"""The row entry that says which worker ran the point (removed by `sweep`)."""


def _worker_address() -> str | None:
    from distributed import get_worker

    try:
        return get_worker().address
    except ValueError:  # not on a Dask worker (a serial call)
        return None


Progress = Callable[[int, int, int, float], None]
"""progress(done, total, failed, seconds_left)."""


def sweep(
    base: ScenarioConfig,
    varies: Sequence[Vary],
    *,
    seeds: int = 1,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: Progress | None = None,
    on_cluster: Callable[[object], None] | None = None,
) -> list[dict]:
    """Runs every point of `design(base, varies, seeds)` on Dask; returns one row
    per point, in design order: the varied values, the metrics, the status.

    Args:
        base: the scenario whose fields are varied.
        varies: the varied keys and values.
        seeds: repeats of every point with seed 0, 1, ...
        workers: workers of the embedded LocalCluster (default: the cores).
        scheduler: an existing scheduler's address (default:
            ``DASK_SCHEDULER_ADDRESS``, else the embedded cluster).
        progress: called after every finished point.
        on_cluster: called with the Client once connected (e.g. to print the
            dashboard address).
    """
    from distributed import Client, LocalCluster, as_completed

    points = design(base, varies, seeds)
    scheduler = scheduler or os.environ.get("DASK_SCHEDULER_ADDRESS")
    cluster = None
    if scheduler is None:
        cluster = LocalCluster(
            n_workers=workers or os.cpu_count() or 1,
            threads_per_worker=1,
            processes=True,
            dashboard_address=":0",
        )
    client = Client(cluster if cluster is not None else scheduler)
    try:
        if on_cluster is not None:
            on_cluster(client)
        futures = client.map(run_point, [p.config for p in points], pure=False)
        index = {future.key: i for i, future in enumerate(futures)}
        rows: list[dict | None] = [None] * len(points)
        start, done, failed = time.perf_counter(), 0, 0
        runs: dict[str, int] = {}

        def record(future, row: dict) -> str | None:
            """Keeps a point's row and frees its result on the cluster; returns
            the worker that ran it."""
            nonlocal done, failed
            future.release()
            worker = row.pop(_WORKER, None)
            rows[index[future.key]] = row
            done += 1
            failed += row["status"] != STATUS_OK
            runs[worker] = runs.get(worker, 0) + 1
            if progress is not None:
                elapsed = time.perf_counter() - start
                progress(done, len(points), failed, elapsed / done * (len(points) - done))
            return worker

        completed = as_completed(futures, with_results=True)
        for future, row in completed:
            worker = record(future, row)
            if worker is not None and runs[worker] >= POINTS_PER_WORKER and done < len(points):
                # First the points already finished: a restart drops the results a
                # worker holds, and Dask would run those points again.
                for other, other_row in completed.next_batch(block=False):
                    record(other, other_row)
                if done < len(points):
                    client.restart_workers([worker], raise_for_error=False)
                    runs[worker] = 0  # a nanny may restart it at the same address
        return [{**p.values, **row} for p, row in zip(points, rows, strict=True)]
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def write_csv(rows: list[dict], keys: Sequence[str], filename):
    """Writes `rows`: the varied `keys` first, then status and wall time, then
    every metric under its own name (empty where a point has none)."""
    import csv

    metrics = sorted({k for row in rows for k in row} - set(keys) - {"status", "point_wall_time_s"})
    columns = [*keys, "status", "point_wall_time_s", *metrics]
    with open(filename, "w", newline="") as stream:
        writer = csv.DictWriter(stream, columns, restval="")
        writer.writeheader()
        writer.writerows(rows)
