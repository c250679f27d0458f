"""The ``drake-control`` command: list, run and compare the chapter's scenarios.

Errors (a bad name, a bad value, an output that cannot be written) exit with
status 2 and one line naming what was wrong and the valid choices.
"""

from __future__ import annotations

import contextlib
import logging
import shlex
import sys
from collections.abc import Iterator, Sequence
from pathlib import Path

from pydrake.geometry import Meshcat

from drake_control.analysis.designs import Design, parse_vary
from drake_control.analysis.linearize import format_report, linearize
from drake_control.analysis.rows import ResultsFile, default_path, read_design
from drake_control.analysis.studies import report
from drake_control.analysis.sweep import (
    SchedulerLost,
    SweepInterrupted,
    SweepProgress,
    run,
    scheduler_address,
    start_fork_server,
)
from drake_control.cli.arguments import (
    LIVE_DURATION,
    PLOT_FORMATS,
    UsageError,
    config_from,
    config_from_settings,
    make_parser,
    settings,
    title,
    unknown_metric,
    writable,
)
from drake_control.errors import InputError, SimulationDiverged
from drake_control.live.session import LiveSession
from drake_control.reports.export import (
    comparison_table,
    metrics_path,
    write_csv,
    write_metrics_csv,
)
from drake_control.reports.playback import CAMERA
from drake_control.reports.plotting import (
    plot_comparison,
    plot_monte_carlo,
    plot_poles,
    plot_result,
    plot_sweep,
)
from drake_control.robots.robot_file import robot_label
from drake_control.scenarios.builder import build_scenario
from drake_control.scenarios.live import InputSchedule
from drake_control.scenarios.registry import COMPARE_REFERENCES, SCENARIOS, SECTIONS, resolve
from drake_control.scenarios.results import CHATTER_TOLERANCE, METRICS, STEADY_WINDOW
from drake_control.scenarios.simulation import simulate

SECTION_TITLES = {
    "joint": "7.1, joint space",
    "task": "7.2, task space",
    "force": "7.3, contact force",
}
"""The chapter's section of each `compare` section."""


def _status_line(line: str, last: bool):
    """Prints a progress line on stderr: redrawn in place on a terminal (with a
    newline after the last one), one line each otherwise."""
    if sys.stderr.isatty():
        print(f"\r{line}", end="\n" if last else "", file=sys.stderr, flush=True)
    else:
        print(line, file=sys.stderr, flush=True)


class _Progress:
    """Prints simulated time and real-time factor on stderr."""

    def __init__(self, label: str):
        self.label = label

    def __call__(self, t: float, duration: float, real_time_factor: float):
        line = f"{self.label}: t = {t:5.2f} / {duration:.2f} s ({real_time_factor:.1f}x real time)"
        _status_line(line, last=t >= duration - 1e-9)


def _progress_for(config, quiet: bool, label: str):
    return None if quiet or config.duration <= 2.0 else _Progress(label)


def format_metrics(metrics: dict[str, float]) -> str:
    """Returns the metrics as a two-column table."""
    width = max(len(k) for k in metrics)
    return "\n".join(f"{k:<{width}}  {v:12.6g}" for k, v in metrics.items())


def _warn(metrics: dict[str, float]):
    """Prints on stderr what the metrics say went wrong (nothing is hidden)."""
    if metrics.get("saturation_fraction", 0.0) > 0.2:
        print(
            f"warning: the motors were at their effort limits "
            f"{100 * metrics['saturation_fraction']:.0f}% of the time",
            file=sys.stderr,
        )
    if metrics.get("unreachable_reference_samples", 0.0) > 0:
        print(
            f"warning: {metrics['unreachable_reference_samples']:.0f} reference poses have no "
            f"inverse-kinematics solution (q_desired is NaN there)",
            file=sys.stderr,
        )
    if metrics.get("actuation_chatter_Nm", 0.0) > CHATTER_TOLERANCE:
        print(
            f"warning: the actuation chatters: joint {metrics['chatter_joint']:.0f} "
            f"alternates by +-{metrics['actuation_chatter_Nm']:.3g} N m, around "
            f"{metrics['chatter_frequency_Hz']:.0f} Hz, over the last {STEADY_WINDOW:g} s "
            f"(the loop is unstable or nearly so: 'drake-control analyze' shows its poles)",
            file=sys.stderr,
        )
    if metrics.get("force_reached", 1.0) < 1.0:
        print(
            f"warning: the force reference of {metrics['force_reference_N']:g} N was not reached: "
            f"steady contact force {metrics['steady_contact_force_N']:.3g} N "
            f"(in contact {100 * metrics['contact_fraction']:.0f}% of the time)",
            file=sys.stderr,
        )


def _sweep_progress(progress: SweepProgress):
    """Prints points done, failures, lost workers, reruns and the time left on stderr."""
    faults = (
        f", {progress.lost_workers} workers lost, {progress.reruns} points rerun"
        if progress.lost_workers or progress.reruns
        else ""
    )
    line = (
        f"sweep: {progress.done}/{progress.total} points, {progress.failed} failed{faults}, "
        f"about {progress.seconds_left:.0f} s left"
    )
    _status_line(line, last=progress.done == progress.total)


def _sweep(args) -> int:
    plot = writable(args.plot, "--plot", PLOT_FORMATS)
    if args.metric is not None and args.metric not in METRICS:
        raise UsageError(unknown_metric(args.metric))
    address, source = scheduler_address(args.scheduler)
    if args.workers is not None and address is not None:
        raise UsageError(
            f"--workers is for the embedded cluster; the scheduler at {address} "
            f"({source or '--scheduler'}) runs the points on its own workers"
        )
    if address is None:
        start_fork_server()  # its imports overlap the design's checks
    if args.resume and args.csv and Path(args.csv) != Path(args.resume):
        raise UsageError("--resume FILE appends to FILE: leave out --csv")
    if args.resume and not (args.name or args.config or args.vary):
        study = read_design(args.resume, "--resume ")  # the design the file holds
    elif not args.vary:
        raise UsageError("give at least one --vary KEY=VALUES (or --resume FILE)")
    else:
        varies = [parse_vary(spec) for spec in args.vary]
        study = Design(config_from(args), varies, args.seeds, args.samples, args.sample_seed)
    total = len(study.points)  # refuses bad keys and values before any run
    path = Path(args.resume) if args.resume else writable(args.csv or default_path(study), "--csv")
    results = ResultsFile(path, study, resume=bool(args.resume))
    done = f", {results.count} already there" if args.resume else ""
    print(f"sweep of {title(study.base)}: {total} points, rows to {path}{done}", flush=True)
    try:
        outcome = run(
            study,
            workers=args.workers,
            scheduler=args.scheduler,
            connect_timeout=args.connect_timeout,
            results=results,
            progress=None if args.quiet else _sweep_progress,
            on_cluster=lambda client: print(f"Dask dashboard: {client.dashboard_link}", flush=True),
        )
    except (SchedulerLost, SweepInterrupted) as stop:
        lost = isinstance(stop, SchedulerLost)
        again = ["--scheduler", args.scheduler] if args.scheduler else []
        print(
            f"{chr(10) if sys.stderr.isatty() else ''}drake-control: "
            f"{f'lost the Dask scheduler at {stop.address}' if lost else 'interrupted'}: "
            f"{stop.saved} of {stop.total} points saved in {path}; finish the study with: "
            f"{shlex.join(['drake-control', 'sweep', '--resume', str(path), *again])}",
            file=sys.stderr,
        )
        return 1 if lost else 130
    print("\n".join(report(outcome.rows, study, args.metric, outcome.lost_workers, outcome.reruns)))
    print(f"rows in {path}")
    if plot is not None:
        if study.random:
            random, grid = [d.key for d in study.random], [v.key for v in study.grid]
            plot_monte_carlo(outcome.rows, random, plot, args.metric, grid, title(study.base))
        else:
            plot_sweep(outcome.rows, study.keys()[:2], plot, args.metric, title(study.base))
        print(f"wrote {plot}")
    return 0


def _analyze(args) -> int:
    plot = writable(args.plot, "--plot", PLOT_FORMATS)
    config = resolve(config_from(args))
    if args.at is not None and not (0 <= args.at <= config.duration):
        raise UsageError(f"--at must be a time from 0 to the duration {config.duration:g} s")
    linearization = linearize(config, at=args.at)
    print(title(config))
    print(format_report(linearization))
    if plot is not None:
        plot_poles(linearization, plot, title=title(config))
        print(f"wrote {plot}")
    return 0


def _meshcat(shown: bool) -> Meshcat:
    """A MeshCat server (its URL printed where `shown`), without Drake's own
    "Meshcat listening..." line."""
    logger = logging.getLogger("drake")  # pydrake's C++ log, to Python's logging
    level = logger.level
    logger.setLevel(logging.WARNING)
    try:
        meshcat = Meshcat()
    finally:
        logger.setLevel(level)
    if shown:
        print(f"MeshCat: {meshcat.web_url()}", flush=True)
    return meshcat


def _run(args) -> int:
    html, plot, csv = (
        writable(args.html, "--html"),
        writable(args.plot, "--plot", PLOT_FORMATS),
        writable(args.csv, "--csv"),
    )
    config = resolve(config_from(args))
    inputs = None if args.inputs is None else InputSchedule.from_csv(args.inputs)
    meshcat = None
    if not args.no_meshcat or html is not None:
        meshcat = _meshcat(shown=not args.no_meshcat)
    scenario = build_scenario(config, meshcat=meshcat, inputs=inputs)
    if meshcat is not None:
        meshcat.StartRecording(frames_per_second=30.0, set_visualizations_while_recording=False)
    result = simulate(
        scenario,
        realtime=args.realtime,
        progress=_progress_for(
            config, args.quiet, f"{config.controller} ({robot_label(config.robot)})"
        ),
    )
    if meshcat is not None:
        meshcat.StopRecording()
        meshcat.PublishRecording()
    _report(result, config, csv, plot)
    if html is not None:
        meshcat.SetCameraPose(*CAMERA)
        html.write_text(meshcat.StaticHtml())
        print(f"wrote {html}")
    if meshcat is not None and not args.no_meshcat and sys.stdin.isatty():
        input(f"The recording is published at {meshcat.web_url()}; press Enter to quit. ")
    return 0


def _report(result, config, csv: Path | None, plot: Path | None):
    """The metrics and warnings of a run, and its CSV and plot where asked."""
    print(f"{title(config)}, {result.t[-1]:g} s")
    print(format_metrics(result.metrics))
    _warn(result.metrics)
    if csv is not None:
        write_csv(result, csv)
        write_metrics_csv(result, metrics_path(csv))
        print(f"wrote {csv} (signals) and {metrics_path(csv)} (metrics)")
    if plot is not None:
        plot_result(result, plot, kind=SCENARIOS[config.controller].family, title=title(config))
        print(f"wrote {plot}")


def _live(args) -> int:
    plot, csv = writable(args.plot, "--plot", PLOT_FORMATS), writable(args.csv, "--csv")
    terminal = sys.stdin.isatty()
    given = settings(args)
    if terminal and "duration" not in given:
        args.duration = LIVE_DURATION
    config = resolve(config_from(args))
    meshcat = _meshcat(shown=True)
    session = LiveSession(config, meshcat)
    print(
        "Live: the sliders and buttons are in MeshCat's control panel; "
        + ("Stop (or Ctrl-C) ends the session." if terminal else f"{config.duration:g} s."),
        flush=True,
    )
    meshcat.StartRecording(frames_per_second=30.0, set_visualizations_while_recording=True)
    result = session.run(
        progress=_progress_for(config, args.quiet, f"live {config.controller}"),
    )
    meshcat.StopRecording()
    meshcat.PublishRecording()
    _report(result, session.scenario.config, csv, plot)
    if csv is not None:
        again = shlex.join(["drake-control", "run", *_replay_arguments(args), "--inputs", str(csv)])
        print(f"replay: {again}")
    if terminal:
        input(f"The recording is published at {meshcat.web_url()}; press Enter to quit. ")
    return 0


def _replay_arguments(args) -> list[str]:
    """The scenario arguments of a live session, for its replay with `run`."""
    out = [args.name] if args.name else ["--config", args.config]
    for flag, values in (("--robot", [args.robot]), ("--set", args.set), ("--lock", args.lock)):
        for value in values:
            if value is not None:
                out += [flag, value]
    return [*out, "--duration", f"{args.duration:.17g}"] if args.duration else out


def _compare(args) -> int:
    if args.section not in SECTIONS:
        raise UsageError(f"unknown section {args.section!r}; valid sections: {', '.join(SECTIONS)}")
    plot = writable(args.plot, "--plot", PLOT_FORMATS)
    results = {}
    reference = COMPARE_REFERENCES[args.section]
    given = settings(args)
    # The same reference and the same duration for every law of the section.
    given.setdefault("duration", max(SCENARIOS[n].duration for n in SECTIONS[args.section]))
    given["reference"] = reference
    for name in SECTIONS[args.section]:
        config = config_from_settings(name, given)
        results[name] = simulate(config, progress=_progress_for(config, args.quiet, name))
    first = next(iter(results.values()))
    robot, duration = robot_label(str(given.get("robot", "arm6"))), float(first.t[-1])
    heading = (
        f"Section {args.section} ({SECTION_TITLES[args.section]}) on {robot}, "
        f"reference {reference!r}, {duration:g} s"
    )
    print(f"{heading}:")
    print(comparison_table(results))
    for result in results.values():
        _warn(result.metrics)
    if plot is not None:
        plot_comparison(results, plot, title=heading)
        print(f"wrote {plot}")
    return 0


@contextlib.contextmanager
def _library_log(verbose: bool) -> Iterator[None]:
    """Prints the library's log on stderr, one bare line each: its warnings
    (e.g. the summary of Drake's warnings on a robot file), and with
    `verbose` also its INFO lines (each of those warnings). Leaves the
    logger as it was."""
    logger = logging.getLogger("drake_control")
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("%(message)s"))
    level, propagate = logger.level, logger.propagate
    logger.addHandler(handler)
    logger.setLevel(logging.INFO if verbose else logging.WARNING)
    logger.propagate = False  # not again through a handler pydrake gives the root logger
    try:
        yield
    finally:
        logger.removeHandler(handler)
        logger.setLevel(level)
        logger.propagate = propagate


def _command(args) -> int:
    if args.command == "list":
        print(f"{'scenario':<26} {'family':<6} {'equations':<17} {'duration':>8}  references")
        for name, spec in SCENARIOS.items():
            references = ", ".join(spec.references)
            print(
                f"{name:<26} {spec.family:<6} {spec.equation:<17} {spec.duration:>6g} s  "
                f"{references} (default: {spec.reference})"
            )
        return 0
    if args.command == "run":
        return _run(args)
    if args.command == "live":
        return _live(args)
    if args.command == "analyze":
        return _analyze(args)
    if args.command == "sweep":
        return _sweep(args)
    return _compare(args)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``drake-control``; returns the exit status."""
    try:
        args = make_parser().parse_args(argv)
        with _library_log(getattr(args, "verbose", False)):
            return _command(args)
    except InputError as error:
        print(f"drake-control: error: {' '.join(str(error).split())}", file=sys.stderr)
        return 2
    except SimulationDiverged as error:
        print(f"drake-control: simulation diverged: {error}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("drake-control: interrupted", file=sys.stderr)
        return 130
