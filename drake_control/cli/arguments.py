"""The ``drake-control`` command line's arguments: the parser, the checks of
what it was given, and the ScenarioConfig they name.

A bad argument is a `UsageError`: one line, exit status 2.
"""

from __future__ import annotations

import argparse
import difflib
import math
import re
from collections.abc import Sequence
from pathlib import Path

from drake_control.analysis.sweep import CONNECT_TIMEOUT_S
from drake_control.errors import InputError
from drake_control.robots.models import ROBOTS
from drake_control.robots.robot_file import robot_label
from drake_control.scenarios.config import ScenarioConfig
from drake_control.scenarios.keys import parse_assignment, parse_value, with_settings
from drake_control.scenarios.registry import (
    SECTIONS,
    load_scenario_file,
    resolve,
    scenario_names,
)
from drake_control.scenarios.results import METRICS


class UsageError(InputError):
    """A user error on the command line: printed as one line, exit status 2."""


class _Parser(argparse.ArgumentParser):
    """Errors are one line; a misspelled option gets the closest valid one."""

    def error(self, message):
        unknown = re.match(r"unrecognized arguments: (\S+)", message)
        if unknown:
            option = unknown.group(1).split("=")[0]
            close = difflib.get_close_matches(option, _option_strings(self), n=1)
            if close:
                message += f"; did you mean {close[0]}?"
        raise UsageError(message)


def _option_strings(parser: argparse.ArgumentParser) -> list[str]:
    """Every option of `parser` and of its subcommands."""
    options = []
    for action in parser._actions:
        options += action.option_strings
        if isinstance(action, argparse._SubParsersAction):
            for command in action.choices.values():
                options += _option_strings(command)
    return sorted(set(options))


PLOT_FORMATS = (".png", ".pdf", ".svg", ".jpg", ".jpeg")
"""The file types --plot writes (by the file's suffix)."""


def writable(path: str | None, what: str, suffixes: Sequence[str] = ()) -> Path | None:
    """Returns `path` if a file can be written there (tried: opened for appending,
    and removed again if it did not exist), else raises UsageError before any
    simulation."""
    if path is None:
        return None
    target = Path(path)
    folder = target.parent if str(target.parent) else Path(".")
    if suffixes and target.suffix.lower() not in suffixes:
        raise UsageError(
            f"{what} {path!r}: unknown file type {target.suffix or '(none)'!r}; "
            f"valid: {', '.join(suffixes)}"
        )
    if target.is_dir():
        raise UsageError(f"{what} {path!r} is a directory; give a file name")
    if not folder.is_dir():
        raise UsageError(f"{what} {path!r}: folder {str(folder)!r} does not exist")
    existed = target.exists()
    try:
        with open(target, "a"):
            pass
    except OSError as error:
        raise UsageError(f"{what} {path!r} cannot be written ({error.strerror})") from error
    if not existed:
        target.unlink()
    return target


def make_parser() -> argparse.ArgumentParser:
    """The parser of ``drake-control`` and its commands."""
    parser = _Parser(
        prog="drake-control",
        description="Robot control laws of the chapter 'Robot control' on a simulated arm.",
    )
    commands = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    commands.add_parser("list", help="list the scenarios and their defaults")
    _add_run(commands)
    _add_live(commands)
    _add_analyze(commands)
    _add_sweep(commands)
    compare = commands.add_parser("compare", help="run the laws of one section side by side")
    compare.add_argument("section", metavar="SECTION", help=f"one of: {', '.join(SECTIONS)}")
    add_common(compare)
    compare.add_argument("--plot", metavar="FILE", help="write a PNG comparing the laws")
    return parser


def _scenario(command):
    """NAME or --config FILE, and the common options."""
    command.add_argument(
        "name", metavar="NAME", nargs="?", help="a scenario (see 'drake-control list')"
    )
    command.add_argument(
        "--config", metavar="YAML", help="a ScenarioConfig YAML file, instead of NAME"
    )
    add_common(command)


def _add_run(commands):
    run = commands.add_parser(
        "run",
        help="simulate one scenario",
        description="Simulates one scenario and prints its metrics.",
        epilog="metrics printed:\n"
        + "\n".join(f"  {name:<30} {text}" for name, text in METRICS.items())
        + "\n\nWith MeshCat (the default) the run is recorded; on a terminal the command "
        "then waits for Enter so the page stays served (without a terminal it exits).",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    _scenario(run)
    run.add_argument("--no-meshcat", action="store_true", help="do not start MeshCat")
    run.add_argument("--html", metavar="FILE", help="write a self-contained MeshCat playback page")
    run.add_argument("--plot", metavar="FILE", help="write a PNG of the signals")
    run.add_argument("--csv", metavar="FILE", help="write the signals as CSV (time first)")
    run.add_argument("--realtime", action="store_true", help="run at wall-clock speed")
    run.add_argument(
        "--inputs",
        metavar="CSV",
        help="replay the live inputs of a session's CSV (drake-control live --csv)",
    )


LIVE_DURATION = 600.0
"""[s] How long `live` runs on a terminal without --duration (until Stop)."""


def _add_live(commands):
    live = commands.add_parser(
        "live",
        help="run a scenario at real time in MeshCat, tuned with sliders",
        description="Runs one scenario at real time in MeshCat with sliders for its live "
        "inputs (the force reference, the gains, the admittance, the wall, the slide's speed) "
        "and buttons: tare, pause / resume, reset to the start, stop.",
        epilog=f"On a terminal it runs until Stop (at most {LIVE_DURATION:g} s) unless "
        "--duration is given; without one, the scenario's duration. --csv logs the inputs as "
        "applied (live_<key> [unit] columns): 'drake-control run NAME --inputs FILE' replays "
        "the session.",
    )
    _scenario(live)
    live.add_argument("--csv", metavar="FILE", help="write the signals and live inputs as CSV")
    live.add_argument("--plot", metavar="FILE", help="write a PNG of the signals")


def _add_analyze(commands):
    analyze = commands.add_parser(
        "analyze", help="linearize a scenario's closed loop: eigenvalues, spectral radius"
    )
    _scenario(analyze)
    analyze.add_argument(
        "--at", metavar="T", type=float, help="operating point [s] (default: the duration)"
    )
    analyze.add_argument("--plot", metavar="FILE", help="write a PNG of the poles")


def _add_sweep(commands):
    sweep = commands.add_parser(
        "sweep", help="run a grid or a Monte Carlo study of parameter values on Dask"
    )
    _scenario(sweep)

    def positive(kind, minimum, what):
        def read(text):
            value = kind(text)  # a ValueError is argparse's "invalid ... value"
            if not value >= minimum or (kind is float and value == minimum):
                raise argparse.ArgumentTypeError(f"must be {what}, got {text}")
            return value

        read.__name__ = kind.__name__
        return read

    sweep.add_argument(
        "--vary",
        metavar="KEY=V1,V2|KEY=LO:HI:N|KEY=uniform(LO,HI)|KEY=loguniform(LO,HI)",
        action="append",
        default=[],
        help="a config key (as --set takes it) and its values, or a random draw of it "
        "(with --samples); repeat for a grid",
    )
    sweep.add_argument(
        "--samples", metavar="N", type=int, help="random points of the drawn keys (Monte Carlo)"
    )
    sweep.add_argument(
        "--seed",
        metavar="S",
        type=int,
        default=0,
        dest="sample_seed",
        help="the seed of the random draws (default 0); not the scenario's noise seed, "
        "which is the config key seed (--set seed=K, or --seeds N)",
    )
    sweep.add_argument(
        "--seeds",
        metavar="N",
        type=int,
        default=1,
        help="repeat every point with the scenario's noise seed (config key seed) 0..N-1",
    )
    sweep.add_argument(
        "--workers",
        metavar="N",
        type=positive(int, 1, ">= 1"),
        help="workers of the embedded cluster (default: the cores); not with --scheduler",
    )
    sweep.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="an existing Dask scheduler (default: DASK_SCHEDULER_ADDRESS, else embedded)",
    )
    sweep.add_argument(
        "--connect-timeout",
        metavar="S",
        type=positive(float, 0.0, "> 0 s"),
        default=CONNECT_TIMEOUT_S,
        help=f"how long that scheduler has to answer (default {CONNECT_TIMEOUT_S:g} s)",
    )
    sweep.add_argument(
        "--csv",
        metavar="FILE",
        help="the results file, a row per point as it finishes (default: a new "
        "sweep-LAW-DATE-TIME.csv here)",
    )
    sweep.add_argument(
        "--resume",
        metavar="FILE",
        help="run only the points FILE lacks, appending to it (FILE holds its design: "
        "give the same NAME and --vary, or neither)",
    )
    sweep.add_argument(
        "--plot", metavar="FILE", help="write a PNG (heatmap, lines, or histograms and scatters)"
    )
    sweep.add_argument("--metric", metavar="NAME", help="the metric to show first and plot")


def add_common(parser):
    parser.add_argument(
        "--robot", metavar="R", help=f"one of: {', '.join(ROBOTS)}, or a .urdf or .sdf file"
    )
    parser.add_argument(
        "--flange", metavar="FRAME", help="the robot file's frame that carries sensor and tool"
    )
    parser.add_argument(
        "--lock",
        metavar="JOINT=VALUE",
        action="append",
        default=[],
        help="weld a joint of the robot file at a position [rad or m] (fingers); repeatable",
    )
    parser.add_argument(
        "--package",
        metavar="NAME=FOLDER",
        action="append",
        default=[],
        help="the folder of the robot file's package://NAME URIs; repeatable",
    )
    parser.add_argument("--duration", metavar="S", type=float, help="simulated time [s]")
    parser.add_argument(
        "--set",
        metavar="KEY=VALUE",
        action="append",
        default=[],
        help="set a config key (dotted: wall.offset=0.02; YAML values: kp=[100,50]); repeatable",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress lines")
    parser.add_argument(
        "--verbose",
        action="store_true",
        help="also list each warning of Drake's parser on the robot file (file:line)",
    )


def settings(args) -> dict[str, object]:
    """What `args` sets, as dotted keys and YAML values (the parser of YAML
    files and --vary): the shorthands --robot, --flange, --lock, --package
    and --duration, then every --set KEY=VALUE."""
    out: dict[str, object] = {}
    if args.robot is not None:
        out["robot"] = args.robot
    if args.flange is not None:
        out["robot_options.flange"] = args.flange
    for joint, value in _pairs("--lock", args.lock):
        out[f"robot_options.locked_joints.{joint}"] = parse_value(value)
    for name, folder in _pairs("--package", args.package):
        out[f"robot_options.packages.{name}"] = folder
    if args.duration is not None:
        if not (math.isfinite(args.duration) and args.duration > 0):
            raise UsageError(f"--duration must be a finite time > 0 s, got {args.duration}")
        out["duration"] = args.duration
    for text in args.set:
        key, value = parse_assignment(text)
        out[key] = value
    return out


def title(config) -> str:
    """ "LAW on ROBOT", as titles and headings name a run."""
    return f"{config.controller} on {robot_label(config.robot)}"


def _pairs(flag: str, values: list[str]) -> list[tuple[str, str]]:
    pairs = []
    for value in values:
        key, equals, rest = value.partition("=")
        if not key or not equals:
            raise UsageError(f"{flag} takes NAME=VALUE, got {value!r}")
        pairs.append((key, rest))
    return pairs


def config_from(args) -> ScenarioConfig:
    """The ScenarioConfig that `args` names (NAME, or --config FILE), with its
    settings; checked, its scenario's defaults left to `resolve`."""
    if getattr(args, "config", None):
        return load_scenario_file(args.config, settings(args))
    if not args.name:
        raise UsageError(
            f"give a scenario NAME (one of: {', '.join(scenario_names())}) or --config FILE"
        )
    return config_from_settings(args.name, settings(args))


def config_from_settings(name: str, given: dict[str, object]) -> ScenarioConfig:
    """The config of scenario `name` with the settings `given` (dotted keys, YAML values)."""
    if name not in scenario_names():
        raise UsageError(
            f"unknown scenario {name!r}; valid scenarios: {', '.join(scenario_names())}"
        )
    config = with_settings(ScenarioConfig(controller=name), given)
    resolve(config)
    return config


def unknown_metric(name: str) -> str:
    """The one line for an unknown --metric: the closest metric, and all."""
    close = difflib.get_close_matches(name, list(METRICS), n=1)
    hint = f"; did you mean {close[0]}?" if close else ""
    return f"unknown --metric {name!r}{hint} (valid metrics: {', '.join(METRICS)})"
