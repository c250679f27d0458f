"""Parameter sweeps on Dask: designs refused before they run, the results file,
rows equal to serial runs, lost and restarted workers."""

import dataclasses
import math
import os
import signal
import time

import numpy as np
import pytest

from drake_control import InputError, load_scenario, simulate
from drake_control.analysis.designs import Design, Draw
from drake_control.analysis.rows import HEADER, ResultsFile, columns, read_design, read_rows
from drake_control.analysis.sweep import Vary, design, parse_vary, run, sweep
from drake_control.cli import main
from drake_control.scenarios.keys import with_settings

TIMING = {"wall_time_s", "real_time_factor", "point_wall_time_s"}
"""Row entries that measure the machine, not the run."""


def test_vary_specs_give_lists_and_ranges():
    assert parse_vary("force_reference=5,10") == Vary("force_reference", (5, 10))
    assert parse_vary("kp=[100,50],[200,100]").values == ([100, 50], [200, 100]), "YAML lists"
    assert parse_vary("wall.offset=-0.01:0.02:4").values == pytest.approx((-0.01, 0.0, 0.01, 0.02))
    with pytest.raises(InputError, match="KEY=V1,V2"):
        parse_vary("force_reference")
    assert parse_vary("wall.offset=uniform(-0.01, 0.02)") == Draw(
        "wall.offset", "uniform", -0.01, 0.02
    )
    assert parse_vary("wall.hydroelastic_modulus=loguniform(3e5,9e7)").high == 9e7


@pytest.mark.parametrize(
    "spec, match",
    [
        ("wall.offset=gauss(0,1)", "unknown distribution 'gauss'; valid: uniform, loguniform"),
        ("wall.offset=uniform(1,a)", "needs two numbers"),
        ("wall.offset=uniform(0.02,0.01)", "needs finite LO < HI"),
        ("wall.hydroelastic_modulus=loguniform(0,1e6)", "needs LO > 0"),
    ],
)
def test_bad_draws_are_refused(spec, match):
    with pytest.raises(InputError, match=match):
        parse_vary(spec)


def test_a_designs_configs_equal_the_parsers_of_each_combination():
    """The points are assembled from each value read alone (with_settings on
    the base), then with_values: every config equals with_settings of its
    whole combination, for floats, lists, names, sections and aliases."""
    base = load_scenario("force-direct", robot="planar2")
    varies = [
        parse_vary("force_reference=5,10"),
        parse_vary("kp=[100,50],[200,100]"),
        parse_vary("controller=force-direct,force-parallel"),
        parse_vary("natural_frequency=0,20"),  # an alias, whose 0 reads null
        parse_vary("wall={offset: 0.01, friction: 0.5},{offset: 0.0}"),  # a section, merged
        parse_vary("control_period=0.004:0:2"),  # floats, whose 0 reads null
    ]
    points = design(base, varies)
    assert len(points) == 64
    assert {p.config.control_period for p in points} == {0.004, None}
    assert {p.config.gains.natural_frequency for p in points} == {None, 20.0}
    for point in points:
        given = {v.key: value for v, value in zip(varies, _given(varies, point), strict=True)}
        assert point.config == with_settings(base, given), given


def _given(varies, point):
    """The values of `varies` that made `point` (its values as the parser wrote them)."""
    out = []
    for vary in varies:
        if vary.key == "wall":
            offset = point.values["wall"].offset
            out.append(next(v for v in vary.values if v["offset"] == offset))
        else:
            out.append(point.values[vary.key])
    return out


def test_values_valid_only_together_are_read_as_a_combination():
    """control_period must be >= time_step: 5e-4 alone on the base's 1 ms plant
    is refused, with time_step 5e-4 in the same point it is not."""
    base = load_scenario("force-direct", robot="planar2")
    varies = [parse_vary("time_step=0.0005"), parse_vary("control_period=0.0005,0.002")]
    points = design(base, varies)
    assert [p.config.control_period for p in points] == [0.0005, 0.002]
    assert all(p.config.time_step == 0.0005 for p in points)
    with pytest.raises(InputError, match="control_period .* must be >= time_step"):
        design(base, [parse_vary("control_period=0.0005")])


def _fake_rows(study):
    """Rows as a sweep returns them, with awkward floats (repr needs 17 digits)."""
    rows = []
    for index, point in enumerate(study.points):
        row = {"point": index, **point.values, "status": "ok", "point_wall_time_s": 0.1 * index}
        row.update(steady_contact_force_N=1 / 3 + index, force_ripple_std_N=math.nan)
        if index == 1:
            row = {
                **{k: row[k] for k in ("point", *point.values)},
                "status": "diverged: at t = 1 s",
            }
            row["point_wall_time_s"] = 0.5
        rows.append(row)
    return rows


def test_the_results_file_reads_back_every_row_bit_for_bit(tmp_path):
    base = load_scenario("force-direct", robot="planar2", duration=0.2)
    study = Design(base, (parse_vary("force_reference=5,10,15"),), seeds=2)
    rows = _fake_rows(study)
    path = tmp_path / "rows.csv"
    results = ResultsFile(path, study)
    for row in reversed(rows):  # in the order they finish
        results.append(row)
    results.close()
    lines = path.read_text().splitlines()
    assert lines[0].startswith(HEADER) and lines[1] == ",".join(columns(study))
    assert [line.split(",")[0] for line in lines[2:]] == ["0", "1", "2", "3", "4", "5"], "sorted"
    again = read_rows(path)
    assert len(again) == 6
    for row, back in zip(rows, again, strict=True):
        assert set(row) == set(back)
        for key, value in row.items():
            assert value == back[key] or (math.isnan(value) and math.isnan(back[key])), key
            assert type(value) is type(back[key]), key
    assert read_design(path) == study


def test_resume_reads_the_finished_rows_and_drops_a_cut_line(tmp_path):
    base = load_scenario("force-direct", robot="planar2", duration=0.2)
    study = Design(base, (parse_vary("force_reference=5,10,15"),))
    path = tmp_path / "rows.csv"
    results = ResultsFile(path, study)
    results.append(_fake_rows(study)[2])
    results._stream.write("1,10.0,ok,0.1")  # a line cut short by a killed client
    results.close()
    resumed = ResultsFile(path, study, resume=True)
    assert list(resumed.finished) == [2] and resumed.count == 1
    resumed.append(_fake_rows(study)[0])
    resumed.close()
    assert [row["point"] for row in read_rows(path)] == [0, 2]
    assert "1,10.0" not in path.read_text()


@pytest.mark.parametrize(
    "change, named",
    [
        ({"varies": (parse_vary("force_reference=5,10"),)}, "--vary force_reference: 3 values"),
        ({"varies": (parse_vary("force_reference=5,10,20"),)}, "value 3 is 15 there, 20 here"),
        ({"varies": (parse_vary("wall.offset=0,1"),)}, "it varies force_reference; this sweep"),
        ({"seeds": 2}, "--seeds 1 there, 2 here"),
        ({"base": "duration"}, "the base config's duration is 0.2 there, 0.3 here"),
    ],
)
def test_resume_refuses_another_design_naming_the_difference(tmp_path, change, named):
    base = load_scenario("force-direct", robot="planar2", duration=0.2)
    study = Design(base, (parse_vary("force_reference=5,10,15"),))
    path = tmp_path / "rows.csv"
    ResultsFile(path, study).close()
    if change.get("base"):
        other = dataclasses.replace(study, base=dataclasses.replace(base, duration=0.3))
    else:
        other = dataclasses.replace(study, **change)
    with pytest.raises(InputError, match="the file holds another design: ") as error:
        ResultsFile(path, other, resume=True)
    assert named in str(error.value) and "\n" not in str(error.value)


def test_the_cli_refuses_resuming_another_design_before_any_cluster(tmp_path, capsys):
    path = tmp_path / "rows.csv"
    base = ["sweep", "force-direct", "--robot", "planar2", "--duration", "0.2"]
    study = Design(
        load_scenario("force-direct", robot="planar2", duration=0.2),
        (parse_vary("force_reference=5,10"),),
    )
    ResultsFile(path, study).close()
    assert main([*base, "--vary", "force_reference=5,20", "--resume", str(path)]) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert line.endswith("another design: --vary force_reference: value 2 is 10 there, 20 here")


def test_a_design_is_the_validated_product_of_the_values_times_the_seeds():
    base = load_scenario("force-direct", robot="planar2")
    varies = [parse_vary("force_reference=5,10"), parse_vary("wall.hydroelastic_modulus=3e5,3e6")]
    points = design(base, varies, seeds=2)
    assert len(points) == 8
    assert points[0].values == {
        "force_reference": 5.0,
        "wall.hydroelastic_modulus": 3e5,
        "seed": 0,
    }
    assert points[-1].config.wall.hydroelastic_modulus == 3e6 and points[-1].config.seed == 1
    assert points[0].config.wall.distance == base.wall.distance  # the rest untouched
    assert points[0].config.duration is None, "the scenario's duration, as for a named one"


@pytest.mark.parametrize(
    "spec, match",
    [
        ("force_referense=5", "unknown key 'force_referense'; did you mean force_reference?"),
        ("wall.modulus=1e6", "unknown key 'wall.modulus'; did you mean wall.hydroelastic_modulus"),
        ("duration=-1", "--vary duration must be > 0"),
        ("wall.hydroelastic_modulus=soft", "hydroelastic_modulus must be a number, got 'soft'"),
        ("kp=nan", "kp must be finite, got nan"),
        ("kp=[100,abc]", "kp must be a number or a list of numbers"),
        ("robot=puma", "valid robots"),
        ("reference=circle", "valid references: press, slide"),
    ],
)
def test_bad_keys_and_values_are_refused_naming_the_key(spec, match):
    with pytest.raises(InputError, match=match) as error:
        design(load_scenario("force-direct"), [parse_vary(spec)])
    assert "\n" not in str(error.value)


def test_the_cli_refuses_a_bad_key_at_once(capsys):
    start = time.perf_counter()
    assert main(["sweep", "force-direct", "--vary", "nope=1,2"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "unknown key 'nope'" in err[0]
    assert time.perf_counter() - start < 5.0, "refused before any cluster starts"


@pytest.mark.slow
def test_rows_equal_serial_runs_and_a_diverging_point_is_a_row():
    """On a 2-worker LocalCluster: every point's metrics are those of a serial
    simulate() of the same config, to the bit; the unstable one is a row with
    status diverged."""
    base = load_scenario(
        "joint-inverse-dynamics", robot="planar2", duration=1.0, control_period=0.02
    )
    varies = [parse_vary("natural_frequency=6,150")]
    rows = sweep(base, varies, workers=2)
    assert [row["natural_frequency"] for row in rows] == [6.0, 150.0]
    assert rows[0]["status"] == "ok"
    assert rows[1]["status"].startswith("diverged: ") and "unstable" in rows[1]["status"]
    serial = simulate(design(base, varies)[0].config).metrics
    for key, value in serial.items():
        if key not in TIMING:
            assert rows[0][key] == value or (np.isnan(value) and np.isnan(rows[0][key])), key


@pytest.mark.slow
def test_a_killed_worker_has_its_points_rerun_and_is_counted():
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True) as cluster:
        with Client(cluster) as client:
            pids = list(client.run(os.getpid).values())
        killed, seen = [], []

        def kill_one(progress):
            seen.append(progress)
            if not killed:
                os.kill(pids[0], signal.SIGKILL)
                killed.append(pids[0])

        base = load_scenario("force-direct", robot="planar2", duration=0.4)
        study = Design(base, (parse_vary("force_reference=4:10:8"),))
        outcome = run(study, scheduler=cluster.scheduler_address, progress=kill_one)
    assert killed, "a worker was killed mid-sweep"
    rows = outcome.rows
    assert len(rows) == 8 and all(row["status"] == "ok" for row in rows)
    assert [row["force_reference"] for row in rows] == pytest.approx(np.linspace(4, 10, 8))
    assert outcome.lost_workers == 1, "the SIGKILLed worker, counted once"
    assert outcome.reruns >= 1, "it held a point (each worker holds one or two)"
    assert seen[-1].lost_workers <= 1 and seen[-1].reruns <= outcome.reruns


def _completed_runs(dask_scheduler) -> dict[str, int]:
    """How often each task's run finished on a worker (processing -> memory)."""
    counts: dict[str, int] = {}
    for key, start, finish, *_ in dask_scheduler.transition_log:
        if (start, finish) == ("processing", "memory"):
            counts[str(key)] = counts.get(str(key), 0) + 1
    return counts


@pytest.mark.slow
def test_worker_restarts_lose_no_finished_point(monkeypatch):
    """The sweep restarts a worker every POINTS_PER_WORKER points (here 3, over
    16 short points on 2 workers). A restart drops the results the worker
    still holds; the sweep collects them first (those on their way too), so
    a point runs to the end again only if it finished in the moment between
    that check and the restart: at most once per restart (before, 16 points
    took 38 runs)."""
    import drake_control.analysis.sweep as sweep_module

    monkeypatch.setattr(sweep_module, "POINTS_PER_WORKER", 3)
    clients, runs, restarts = [], {}, []
    restart = sweep_module._Runner._restart

    def counted(runner, worker):
        restarts.append(worker)
        restart(runner, worker)

    monkeypatch.setattr(sweep_module._Runner, "_restart", counted)

    def at_the_end(progress):
        if progress.done == progress.total:
            runs.update(clients[0].run_on_scheduler(_completed_runs))

    base = load_scenario("force-direct", robot="planar2", duration=0.05)
    rows = sweep(
        base,
        [parse_vary("force_reference=5:15:16")],
        workers=2,
        progress=at_the_end,
        on_cluster=clients.append,
    )
    assert len(rows) == 16 and all(row["status"] == "ok" for row in rows)
    assert len(restarts) >= 3, restarts
    assert len(runs) == 16 and sum(runs.values()) <= 16 + len(restarts), (runs, restarts)


def _rows(keys):
    """Synthetic sweep rows: metric = x + 10 y, the point (x=2, y=1) failed."""
    rows = []
    for x in (1.0, 2.0, 3.0):
        for y in (0.0, 1.0) if len(keys) == 2 else (None,):
            row = {keys[0]: x, "status": "ok", "m": x + 10 * (y or 0.0)}
            if len(keys) == 2:
                row[keys[1]] = y
                if (x, y) == (2.0, 1.0):
                    row = {keys[0]: x, keys[1]: y, "status": "diverged: at t = 1 s"}
            rows.append(row)
    return rows


def test_sweep_plots_show_the_metric_and_mark_failed_points(tmp_path):
    from drake_control.reports.plotting import plot_sweep

    figure = plot_sweep(_rows(["a", "b"]), ["a", "b"], tmp_path / "map.png", metric="m")
    (axes, _) = figure.axes  # the heatmap and its colour bar
    grid = axes.images[0].get_array()
    assert grid.shape == (2, 3)
    assert grid[0, 0] == 1.0 and grid[1, 2] == 13.0
    assert not np.isfinite(grid[1, 1]), "the failed point has no colour"
    marks = [line for line in axes.get_lines() if line.get_marker() == "x"]
    assert len(marks) == 1 and tuple(marks[0].get_xydata()[0]) == (1.0, 1.0)
    assert (tmp_path / "map.png").read_bytes()[:4] == b"\x89PNG"
    lines = plot_sweep(_rows(["a"]), ["a"], metric="m").axes[0]
    np.testing.assert_array_equal(lines.get_lines()[0].get_ydata(), [1.0, 2.0, 3.0])
    with pytest.raises(InputError, match="unknown metric 'nope'"):
        plot_sweep(_rows(["a"]), ["a"], metric="nope")


def test_the_end_table_shows_the_keys_the_status_and_the_headline_metrics():
    from drake_control.analysis.studies import TABLE_ROWS, report

    base = load_scenario("force-direct", robot="planar2", duration=0.2)
    study = Design(base, (parse_vary("force_reference=5,10,15"),), seeds=2)
    rows = _fake_rows(study)
    lines = report(rows, study, metric="max_contact_force_N", lost_workers=1, reruns=2)
    assert lines[0] == "5 points ok, 1 failed; 1 workers lost, 2 points rerun"
    header = lines[1].split()
    assert header == [
        "force_reference",
        "seed",
        "status",
        "max_contact_force_N",  # --metric first, though no row has it
        "steady_contact_force_N",
        "force_ripple_std_N",
    ]
    assert lines[2].split() == ["5", "0", "ok", "0.333333", "nan"]
    assert lines[3].split()[:3] == ["5", "1", "diverged:"], "a failed row has no metrics"
    assert len(lines) == 2 + 6
    many = Design(base, (parse_vary(f"force_reference=1:100:{TABLE_ROWS + 5}"),))
    long = report(_fake_rows(many), many)
    assert len(long) == 2 + TABLE_ROWS + 1 and long[-1] == "... 5 more rows"
