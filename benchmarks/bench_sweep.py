"""Benchmark section: a sweep on a 2-worker LocalCluster against the same points serially."""

from __future__ import annotations

import os
import time

from harness import Settings, median

from drake_control import load_scenario
from drake_control.analysis.sweep import POINTS_PER_WORKER, Vary, design, run_point, sweep

SWEEP_WORKERS = 2
SWEEP_THROUGHPUT_LIMIT = 1.7
"""Target: points per second on 2 workers / serially in one process, on 2 cores."""


def _points(count: int, duration: float):
    """`count` force-direct points on planar2 (forces 5-15 N)."""
    base = load_scenario("force-direct", robot="planar2", duration=duration)
    forces = tuple(5.0 + 10.0 * i / max(count - 1, 1) for i in range(count))
    return base, [Vary("force_reference", forces)]


def bench_sweep(settings: Settings) -> dict:
    count, duration = (40, 3.0) if settings.mode == "full" else (4, 0.3)
    base, varies = _points(count, duration)
    configs = [p.config for p in design(base, varies)]
    run_point(configs[0])  # warm-up: imports, the first build
    start = time.perf_counter()
    serial_rows = [run_point(c) for c in configs]
    serial = time.perf_counter() - start

    start = time.perf_counter()
    rows = sweep(base, varies, workers=SWEEP_WORKERS)
    cold = time.perf_counter() - start
    per_point = median([r["point_wall_time_s"] for r in serial_rows])

    from distributed import Client, LocalCluster

    # Warm: a running cluster whose workers have imported the library and built once.
    with LocalCluster(
        n_workers=SWEEP_WORKERS, threads_per_worker=1, processes=True, dashboard_address=":0"
    ) as cluster:
        with Client(cluster.scheduler_address) as client:
            client.gather(client.map(run_point, configs[:SWEEP_WORKERS], pure=False))
        start = time.perf_counter()
        warm_rows = sweep(base, varies, scheduler=cluster.scheduler_address)
        parallel = time.perf_counter() - start

    # Memory: the workers' resident memory over many short points, as the
    # scheduler last heard it from each worker's heartbeat, asked through the
    # sweep's own client (a second Client in this process broke the sweep's
    # event loop; asking the workers themselves stalls while one restarts).
    memory_points = 300 if settings.mode == "full" else 10
    samples = []
    clients = []
    mem_base, mem_varies = _points(memory_points, 0.05)

    def sample(done, total, failed, left):
        if done % max(total // 6, 1) == 0 or done == total:
            workers = clients[0].scheduler_info(n_workers=-1)["workers"].values()
            rss = sorted(w["metrics"]["memory"] / 1024 for w in workers)
            samples.append({"points": done, "worker_rss_kib": rss})

    sweep(mem_base, mem_varies, workers=SWEEP_WORKERS, progress=sample, on_cluster=clients.append)
    return {
        "points": count,
        "duration_s": duration,
        "serial_s": serial,
        "parallel_s": parallel,
        "cold_s": cold,
        "throughput_ratio": serial / parallel,
        "cold_throughput_ratio": serial / cold,
        "serial_point_s": per_point,
        "overhead_per_point_s": parallel * SWEEP_WORKERS / count - per_point,
        "all_ok": all(r["status"] == "ok" for r in rows + warm_rows),
        "points_per_worker_before_restart": POINTS_PER_WORKER,
        "memory_points": memory_points,
        "memory": samples,
        "cores": os.cpu_count(),
    }


def print_sweep(r: dict):
    print(
        f"\n== Sweep: {r['points']} force-direct points ({r['duration_s']:g} s each, planar2) "
        f"on {SWEEP_WORKERS} workers vs serially in one process ({r['cores']} cores)"
    )
    print(
        f"  serial {r['serial_s']:.2f} s; on a running cluster {r['parallel_s']:.2f} s: "
        f"throughput x{r['throughput_ratio']:.2f}; one point {r['serial_point_s']:.3f} s "
        f"serially, overhead per point on the cluster {r['overhead_per_point_s']:+.3f} s"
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
