"""Monte Carlo sweeps: seeded random points, reproducible bit for bit, crossed with
a grid; the summary of each metric over the samples; its plot."""

import math

import numpy as np
import pytest

from drake_control import InputError, load_scenario
from drake_control.analysis.designs import Design, parse_vary
from drake_control.analysis.rows import read_rows
from drake_control.analysis.studies import QUANTILES, summarize
from drake_control.analysis.sweep import embedded_cluster, run
from drake_control.cli import main

TIMING = {"wall_time_s", "real_time_factor", "point_wall_time_s"}
"""Row entries that measure the machine, not the run."""

WALL = ("wall.offset=uniform(-0.005,0.01)", "wall.hydroelastic_modulus=loguniform(1e6,3e7)")
"""An uncertain wall: where it is, how stiff."""


def _study(seed: int, samples: int = 5, grid: str | None = None, duration: float = 0.2):
    base = load_scenario("force-direct", robot="planar2", duration=duration)
    varies = [parse_vary(spec) for spec in (*WALL, *([grid] if grid else []))]
    return Design(base, tuple(varies), samples=samples, sample_seed=seed)


def test_the_same_seed_gives_the_same_points_and_another_seed_others():
    first, again, other = _study(3).points, _study(3).points, _study(4).points
    assert [p.values for p in first] == [p.values for p in again]
    assert [p.config for p in first] == [p.config for p in again]
    offsets = [p.values["wall.offset"] for p in first]
    assert len(set(offsets)) == 5 and all(-0.005 <= x < 0.01 for x in offsets)
    assert all(
        a.values["wall.offset"] != b.values["wall.offset"]
        for a, b in zip(first, other, strict=True)
    )
    assert [p.values["sample"] for p in first] == [0, 1, 2, 3, 4]


def test_the_draws_are_numpys_from_the_seed_one_key_after_the_other():
    rng = np.random.default_rng(3)
    offsets = rng.uniform(-0.005, 0.01, 5)
    moduli = np.exp(rng.uniform(math.log(1e6), math.log(3e7), 5))
    points = _study(3).points
    assert [p.config.wall.offset for p in points] == offsets.tolist()
    assert [p.config.wall.hydroelastic_modulus for p in points] == moduli.tolist()


def test_draws_cross_a_grid_with_the_same_samples_for_each_value():
    points = _study(3, samples=4, grid="controller=force-direct,force-parallel").points
    assert len(points) == 8
    direct, parallel = points[:4], points[4:]
    assert {p.config.controller for p in direct} == {"force-direct"}
    assert {p.config.controller for p in parallel} == {"force-parallel"}
    assert [p.config.wall for p in direct] == [p.config.wall for p in parallel]


@pytest.mark.parametrize(
    "varies, samples, match",
    [
        (WALL, None, r"--vary wall.offset=uniform\(-0.005,0.01\) draws at random: give --samples"),
        (("force_reference=5,10",), 4, "--samples needs a --vary KEY=uniform"),
        (WALL, 0, "--samples must be a whole number >= 1, got 0"),
        (("wall.hydroelastic_modulus=uniform(-1e6,1e6)",), 3, "hydroelastic_modulus"),
        (("controller=uniform(1,2)",), 3, "--vary controller=uniform"),
    ],
)
def test_bad_random_designs_are_refused_in_one_line(varies, samples, match):
    base = load_scenario("force-direct", robot="planar2")
    with pytest.raises(InputError, match=match) as error:
        _ = Design(base, tuple(parse_vary(v) for v in varies), samples=samples).points
    assert "\n" not in str(error.value)


def test_the_summary_quantiles_are_numpys_over_the_ok_finite_samples():
    rng = np.random.default_rng(0)
    rows = []
    for group in ("a", "b"):
        for index in range(40):
            row = {"law": group, "status": "ok", "m": float(rng.normal()), "n": float(index)}
            if index % 10 == 3:
                row = {"law": group, "status": "diverged: at t = 1 s"}  # no metrics
            elif index % 10 == 5:
                row["m"] = math.nan
            rows.append(row)
    summaries = summarize(rows, ["law"], ["m", "n"])
    assert [s.values for s in summaries] == [{"law": "a"}, {"law": "b"}]
    for summary, group in zip(summaries, ("a", "b"), strict=True):
        ok = [r for r in rows if r["law"] == group and r["status"] == "ok"]
        assert summary.points == 40 and summary.ok_fraction == 36 / 40
        for name in ("m", "n"):
            values = [r[name] for r in ok if math.isfinite(r[name])]
            low, median, high = np.quantile(values, QUANTILES)
            got = summary.metrics[name]
            assert (got.low, got.median, got.high, got.count) == (low, median, high, len(values))


@pytest.mark.slow
def test_a_monte_carlo_sweep_is_reproducible_and_its_summary_is_numpys(tmp_path, capsys):
    """The CLI's run with --seed 7 and two library runs on one cluster: the same
    seed gives the same rows bit for bit (file and memory), another seed other
    points; the printed summary is numpy's quantiles of the file's rows; --plot
    draws a histogram and a scatter per random key."""
    path, plot = tmp_path / "mc.csv", tmp_path / "mc.png"
    arguments = ["sweep", "force-direct", "--robot", "planar2", "--duration", "0.6"]
    for spec in WALL:
        arguments += ["--vary", spec]
    arguments += ["--samples", "6", "--seed", "7", "--workers", "2", "--quiet"]
    arguments += ["--metric", "max_contact_force_N", "--csv", str(path), "--plot", str(plot)]
    assert main(arguments) == 0
    out = capsys.readouterr().out
    rows = read_rows(path)
    study = _study(7, samples=6, duration=0.6)
    with embedded_cluster(2) as cluster:
        same = run(study, scheduler=cluster.scheduler_address).rows
        other = run(_study(8, samples=6, duration=0.6), scheduler=cluster.scheduler_address).rows
    strip = [{k: v for k, v in row.items() if k not in TIMING} for row in rows]
    assert strip == [{k: v for k, v in row.items() if k not in TIMING} for row in same]
    assert all(a["wall.offset"] != b["wall.offset"] for a, b in zip(rows, other, strict=True))
    (summary,) = summarize(rows, [], ["max_contact_force_N"])
    values = [r["max_contact_force_N"] for r in rows if r["status"] == "ok"]
    low, median, high = np.quantile(values, QUANTILES)
    assert (summary.metrics["max_contact_force_N"].median, summary.ok_fraction) == (median, 1.0)
    assert (
        f"max_contact_force_N     median {median:11.5g}   5 % {low:11.5g}   95 % {high:11.5g}"
        in out
    ), out
    assert "Monte Carlo over 6 samples of wall.offset=uniform(-0.005,0.01)" in out
    assert plot.read_bytes()[:4] == b"\x89PNG"


def test_the_monte_carlo_plot_shows_each_random_key():
    from drake_control.reports.plotting import plot_monte_carlo

    rows = [
        {"k": float(i), "j": 2.0 * i, "g": g, "status": "ok", "m": 10.0 * i + (g == "b")}
        for g in ("a", "b")
        for i in range(5)
    ]
    rows[3] = {"k": 3.0, "j": 6.0, "g": "a", "status": "diverged: at t = 1 s"}
    figure = plot_monte_carlo(rows, ["k", "j"], metric="m", groups=["g"])
    histogram, by_k, by_j = figure.axes
    assert by_k.get_xlabel() == "k" and by_j.get_xlabel() == "j"
    ok_a = by_k.get_lines()[0]
    np.testing.assert_array_equal(ok_a.get_xdata(), [0.0, 1.0, 2.0, 4.0])
    np.testing.assert_array_equal(ok_a.get_ydata(), [0.0, 10.0, 20.0, 40.0])
    (failed,) = [
        line for line in by_k.get_lines() if len(line.get_xdata()) and line.get_marker() == "x"
    ]
    assert tuple(failed.get_xydata()[0]) == (3.0, 0.0), "at the bottom: the smallest ok value"
    assert sum(patch.get_height() for patch in histogram.patches) == 9
    with pytest.raises(InputError, match="unknown metric 'nope'"):
        plot_monte_carlo(rows, ["k"], metric="nope")
