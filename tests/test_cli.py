"""The drake-control command: every scenario runs; bad input exits 2 with one line."""

import re
import subprocess
import sys

import pytest

from drake_control import SCENARIOS, scenario_names
from drake_control.cli import main


@pytest.mark.parametrize("name", scenario_names())
def test_run_each_scenario_without_meshcat(name, capsys):
    assert main(["run", name, "--no-meshcat", "--duration", "0.2", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "rms_joint_error_rad" in out and "max_abs_actuation" in out
    assert "actuation_chatter_Nm" in out and "chatter_frequency_Hz" in out


def test_list_names_every_scenario_with_its_defaults(capsys):
    assert main(["list"]) == 0
    header, *rows = capsys.readouterr().out.splitlines()
    assert header.split()[:5] == ["scenario", "family", "equations", "duration", "references"]
    assert [row.split()[0] for row in rows] == scenario_names()
    for row, spec in zip(rows, SCENARIOS.values(), strict=True):
        assert f"{spec.duration:g} s" in row and f"(default: {spec.reference})" in row, row


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["run", "no-such-law", "--no-meshcat"], "valid scenarios: joint-pd"),
        (["run", "joint-pd", "--robot", "puma", "--no-meshcat"], "valid robots: arm6, planar2"),
        (["run", "joint-pd", "--duration", "-1", "--no-meshcat"], "--duration"),
        (["compare", "everything"], "valid sections: joint, task, force"),
        (["dance"], "invalid choice"),
        (["run", "joint-pd", "--no-meshcat", "--csv", "/no/such/folder/x.csv"], "does not exist"),
        (["run", "joint-pd", "--duration", "inf", "--no-meshcat"], "--duration"),
        (["run", "--config", "/no/such/file.yaml", "--no-meshcat"], "cannot be read"),
        (["run", "--no-meshcat"], "give a scenario NAME"),
    ],
)
def test_bad_input_exits_2_with_one_line(argv, needle, capsys):
    assert main(argv) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], captured.err
    assert "Traceback" not in captured.err


def test_console_script_exit_status():
    """The installed entry point behaves like main() (a real process, no traceback)."""
    process = subprocess.run(
        [sys.executable, "-m", "drake_control.cli", "run", "nope"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert process.returncode == 2
    assert process.stderr.count("\n") == 1 and "valid scenarios" in process.stderr


def test_progress_is_printed_for_long_runs_and_silenced_by_quiet(capsys):
    argv = ["run", "joint-pd", "--robot", "planar2", "--no-meshcat", "--duration", "2.5"]
    assert main(argv) == 0
    assert "real time" in capsys.readouterr().err
    assert main([*argv, "--quiet"]) == 0
    assert capsys.readouterr().err == ""


def test_unreached_force_is_reported(capsys):
    # In 0.3 s the tool, 2.5 cm before the wall, has not touched it yet.
    argv = ["run", "force-direct", "--robot", "planar2", "--no-meshcat", "--duration", "0.3"]
    assert main(argv) == 0
    captured = capsys.readouterr()
    assert re.search(r"^force_reached +0$", captured.out, re.MULTILINE)
    assert "the force reference of 10 N was not reached" in captured.err


def test_analyze_prints_the_spectral_radius_and_plots_the_poles(tmp_path, capsys):
    plot = tmp_path / "poles.png"
    argv = ["analyze", "force-direct", "--robot", "planar2", "--duration", "2.5"]
    assert main([*argv, "--plot", str(plot)]) == 0
    out = capsys.readouterr().out
    radius = float(re.search(r"^spectral radius: ([0-9.]+)$", out, re.MULTILINE).group(1))
    assert 0.99 < radius < 1.0, out
    assert "7.48 on the wall" in out and "7.40 axis" in out
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_analyze_refuses_an_operating_time_outside_the_run(capsys):
    assert main(["analyze", "joint-pd", "--duration", "1", "--at", "2"]) == 2
    assert "--at" in capsys.readouterr().err


def test_a_chattering_run_is_reported_with_its_frequency(tmp_path, capsys):
    config = tmp_path / "light.yaml"
    config.write_text(
        "controller: force-direct\nreference: press\nduration: 2.5\nforce_reference: 25.0\n"
        "admittance_mass: 2.0\nadmittance_damping: 300.0\n"
    )
    assert main(["run", "--config", str(config), "--no-meshcat", "--quiet"]) == 0
    err = capsys.readouterr().err
    assert re.search(r"warning: the actuation chatters: joint \d alternates by .* 500 Hz", err)
    assert main(["run", "force-direct", "--no-meshcat", "--quiet", "--duration", "1.5"]) == 0
    assert "chatters" not in capsys.readouterr().err


def test_a_yaml_syntax_error_is_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("controller: force-direct\nkp: [1, 2\n")
    assert main(["run", "--config", str(bad), "--no-meshcat"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not valid YAML" in err[0] and str(bad) in err[0]


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["--plot", "/proc/nope/x.png"], "--plot"),
        (["--plot", "out.jpgg"], "unknown file type '.jpgg'"),
        (["--csv", "/proc/x.csv"], "cannot be written"),
    ],
)
def test_an_output_that_cannot_be_written_is_refused_before_simulating(
    argv, needle, capsys, monkeypatch
):
    import drake_control

    def fail(*args, **kwargs):
        raise AssertionError("the CLI simulated although the output cannot be written")

    monkeypatch.setattr(drake_control, "simulate", fail)
    assert main(["run", "joint-pd", "--no-meshcat", *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0], err


def test_plots_take_the_format_of_their_suffix(tmp_path):
    path = tmp_path / "run.pdf"
    argv = ["run", "joint-pd", "--robot", "planar2", "--duration", "0.1", "--no-meshcat"]
    assert main([*argv, "--quiet", "--plot", str(path)]) == 0
    assert path.read_bytes()[:5] == b"%PDF-"
