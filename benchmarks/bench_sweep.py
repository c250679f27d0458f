"""Benchmark section: sweeps on Dask. The embedded cluster's start, the fixed
overhead of a point on a running cluster, the throughput of a 40-point sweep
on 2 workers against the same points serially, and the workers' memory."""

from __future__ import annotations

import os
import subprocess
import sys
import time

from harness import Settings, median

from drake_control import load_scenario
from drake_control.analysis.designs import Design, Vary
from drake_control.analysis.sweep import POINTS_PER_WORKER, embedded_cluster, run, run_point

SWEEP_WORKERS = 2
SWEEP_THROUGHPUT_LIMIT = 1.7
"""Target: points per second on 2 workers / serially in one process, on 2 cores."""
CLUSTER_START_LIMIT_S = 2.0
"""Target: the embedded cluster's start [s], until every worker can run a point."""
POINT_OVERHEAD_LIMIT_S = 0.05
"""Target: a point's fixed overhead on a running cluster [s]."""

_START = """
import sys, time
sys.path.insert(0, {root!r})
import drake_control.cli  # what the command has imported when it starts the cluster
from distributed import Client, LocalCluster
from drake_control.analysis.sweep import embedded_cluster

def ready(client):
    client.run(lambda: __import__("drake_control.analysis.sweep"))  # the library on every worker

if __name__ == "__main__":
    start = time.perf_counter()
    if {spawn!r}:  # the cluster as it was: spawned workers, which import the library anew
        with LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=":0") as cluster:
            with Client(cluster) as client:
                ready(client)
                print(time.perf_counter() - start)
    else:
        with embedded_cluster(2) as cluster:
            with Client(cluster) as client:
                ready(client)
                print(time.perf_counter() - start)
"""


def _cluster_start(spawn: bool) -> float:
    """[s] from the call until both workers of a new process's first embedded
    cluster can run a point (the library imported), as `drake-control sweep`
    starts it; `spawn`: the cluster as it was before the fork server."""
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    script = _START.format(root=root, spawn=spawn)
    out = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=300, check=True
    ).stdout
    return float(out.strip().splitlines()[-1])


def _study(count: int, duration: float) -> Design:
    """`count` force-direct points on planar2 (forces 5-15 N)."""
    base = load_scenario("force-direct", robot="planar2", duration=duration)
    forces = tuple(5.0 + 10.0 * i / max(count - 1, 1) for i in range(count))
    return Design(base, (Vary("force_reference", forces),))


def _overhead(address: str, count: int) -> tuple[float, float]:
    """A point's fixed overhead on a running cluster [s]: the workers' time
    not spent in a point, per point (elapsed x workers - the points' own
    wall times, over the points), for `count` short points, the design's
    checks included; and the design's share of it."""
    start = time.perf_counter()
    study = _study(count, 0.05)
    _ = study.points  # every value read by the parser, every point checked
    designed = time.perf_counter()
    rows = run(study, scheduler=address).rows
    elapsed = time.perf_counter() - start
    idle = elapsed * SWEEP_WORKERS - sum(r["point_wall_time_s"] for r in rows)
    return idle / count, (designed - start) * SWEEP_WORKERS / count


def bench_sweep(settings: Settings) -> dict:
    full = settings.mode == "full"
    starts = [_cluster_start(spawn=False) for _ in range(3 if full else 1)]
    spawn_starts = [_cluster_start(spawn=True) for _ in range(3 if full else 1)]
    count, duration = (40, 3.0) if full else (4, 0.3)
    study = _study(count, duration)
    configs = [p.config for p in study.points]
    run_point(configs[0])  # warm-up: imports, the first build
    start = time.perf_counter()
    serial_rows = [run_point(c) for c in configs]
    serial = time.perf_counter() - start

    start = time.perf_counter()
    rows = run(study, workers=SWEEP_WORKERS).rows
    cold = time.perf_counter() - start

    # Warm: a running cluster whose workers have built once.
    short = 40 if full else 8
    with embedded_cluster(SWEEP_WORKERS) as cluster:
        address = cluster.scheduler_address
        run(_study(SWEEP_WORKERS, 0.05), scheduler=address)
        measured = [_overhead(address, short) for _ in range(3 if full else 1)]
        overheads, designs = [m[0] for m in measured], [m[1] for m in measured]
        start = time.perf_counter()
        warm_rows = run(study, scheduler=address).rows
        parallel = time.perf_counter() - start
    return {
        "points": count,
        "duration_s": duration,
        "serial_s": serial,
        "parallel_s": parallel,
        "cold_s": cold,
        "throughput_ratio": serial / parallel,
        "cold_throughput_ratio": serial / cold,
        "serial_point_s": median([r["point_wall_time_s"] for r in serial_rows]),
        "cluster_start_s": median(starts),
        "cluster_starts_s": starts,
        "spawn_cluster_start_s": median(spawn_starts),
        "overhead_per_point_s": median(overheads),
        "overheads_per_point_s": overheads,
        "design_per_point_s": median(designs),
        "overhead_points": short,
        "all_ok": all(r["status"] == "ok" for r in rows + warm_rows),
        "points_per_worker_before_restart": POINTS_PER_WORKER,
        "cores": os.cpu_count(),
        **_memory(300 if full else 10),
    }


def _memory(points: int) -> dict:
    """The workers' resident memory over many short points, as the scheduler
    last heard it from each worker's heartbeat, asked through the sweep's own
    client (a second Client in this process broke the sweep's event loop;
    asking the workers themselves stalls while one restarts)."""
    samples, clients = [], []

    def sample(progress):
        if progress.done % max(progress.total // 6, 1) == 0 or progress.done == progress.total:
            workers = clients[0].scheduler_info(n_workers=-1)["workers"].values()
            rss = sorted(w["metrics"]["memory"] / 1024 for w in workers)
            samples.append({"points": progress.done, "worker_rss_kib": rss})

    run(_study(points, 0.05), workers=SWEEP_WORKERS, progress=sample, on_cluster=clients.append)
    return {"memory_points": points, "memory": samples}


def _verdict(value: float, limit: float) -> str:
    return "PASS" if value < limit else "FAIL"


def print_sweep(r: dict):
    print(
        f"\n== Sweep: {r['points']} force-direct points ({r['duration_s']:g} s each, planar2) "
        f"on {SWEEP_WORKERS} workers vs serially in one process ({r['cores']} cores)"
    )
    starts = ", ".join(f"{s:.2f}" for s in r["cluster_starts_s"])
    print(
        f"  [{_verdict(r['cluster_start_s'], CLUSTER_START_LIMIT_S)}] embedded cluster start "
        f"(a new process, until both workers can run a point) = {r['cluster_start_s']:.2f} s "
        f"({starts}; target < {CLUSTER_START_LIMIT_S:g} s); spawned workers as before: "
        f"{r['spawn_cluster_start_s']:.2f} s"
    )
    overheads = ", ".join(f"{s:.3f}" for s in r["overheads_per_point_s"])
    print(
        f"  [{_verdict(r['overhead_per_point_s'], POINT_OVERHEAD_LIMIT_S)}] fixed overhead per "
        f"point on a running cluster ({r['overhead_points']} points of 0.05 s) = "
        f"{r['overhead_per_point_s']:.3f} s ({overheads}; target < {POINT_OVERHEAD_LIMIT_S:g} s), "
        f"of which the design's checks {r['design_per_point_s']:.3f} s"
    )
    print(
        f"  serial {r['serial_s']:.2f} s; on a running cluster {r['parallel_s']:.2f} s: "
        f"throughput x{r['throughput_ratio']:.2f}; one point {r['serial_point_s']:.3f} s serially"
    )
    print(
        f"  (info) starting the embedded cluster too: {r['cold_s']:.2f} s, "
        f"x{r['cold_throughput_ratio']:.2f}"
    )
    print(
        f"  worker RSS over {r['memory_points']} short points (KiB per worker; the sweep "
        f"restarts a worker every {r['points_per_worker_before_restart']} points):"
    )
    for s in r["memory"]:
        rss = ", ".join(f"{v:.0f}" for v in s["worker_rss_kib"])
        print(f"    after {s['points']:4d} points: {rss}")
