"""One configuration, one parser, one set of defaults: the same scenario has the
same config however it is named, --set and --vary read the same keys and
values, today's flat files keep loading, bad input is one line before
anything runs."""

import dataclasses

import pytest
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed

from drake_control import (
    InputError,
    ScenarioConfig,
    WallConfig,
    load_scenario,
    load_scenario_file,
    resolve,
)
from drake_control.analysis.sweep import design, parse_vary
from drake_control.cli import main
from drake_control.cli.arguments import config_from, make_parser
from drake_control.scenarios.keys import ALIASES, valid_keys, with_settings
from drake_control.scenarios.registry import SCENARIOS


def _cli_config(*argv):
    return config_from(make_parser().parse_args(["run", *argv]))


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_a_scenario_has_one_config_however_it_is_named(name, tmp_path):
    """Named on the command line, in a YAML file, by a sweep and from Python:
    the same config, and resolved the same (the registry's duration)."""
    path = tmp_path / "scenario.yaml"
    path.write_text(f"controller: {name}\nforce_reference: 12.0\n")
    named = _cli_config(name, "--set", "force_reference=12")
    from_yaml = load_scenario_file(str(path))
    api = load_scenario(name, force_reference=12.0)
    (point,) = design(load_scenario(name), [parse_vary("force_reference=12")])
    assert named == from_yaml == api == point.config
    assert resolve(named).duration == SCENARIOS[name].duration
    assert resolve(from_yaml) == resolve(api)


def test_the_registrys_defaults_follow_the_controller_a_sweep_varies():
    base = load_scenario("force-direct")
    points = design(base, [parse_vary("controller=force-direct,task-transposed-jacobian")])
    durations = [resolve(p.config).duration for p in points]
    assert durations == [SCENARIOS["force-direct"].duration, 5.0]


@pytest.mark.parametrize(
    "setting",
    ["wall.offset=0.02", "kp=[100,50,20,5,5,2]", "robot_options.task_axes=[x, z]", "seed=3"],
)
def test_set_and_vary_read_the_same_keys_and_values(setting):
    key, _, value = setting.partition("=")
    via_set = _cli_config("joint-pd", "--set", setting)
    (point,) = design(load_scenario("joint-pd"), [parse_vary(f"{key}={value}")])
    assert via_set == point.config


@pytest.mark.parametrize(
    "setting, message",
    [
        ("force_referense=5", "unknown key 'force_referense'; did you mean force_reference?"),
        ("duration=abc", "duration must be a number, got 'abc'"),
        ("kp=nan", "kp must be finite, got nan"),
        ("wall.hydroelastic_modulus=-1", "hydroelastic_modulus must be > 0"),
        ("sensor.delay_steps=1.5", "sensor.delay_steps"),
        ("live.poll_period=0.0015", "a whole number of time steps"),
        ("sensor.bias=[1,2]", "sensor.bias must be empty or six numbers"),
        ("force.deadband=-0.1", "force.deadband"),
        ("wall.mount_stiffness=0", "wall.mount_stiffness must be > 0 N/m"),
        ("live.frame_rate=0", "live.frame_rate"),
    ],
)
def test_set_and_vary_refuse_the_same_values_with_the_same_line(setting, message, capsys):
    assert main(["run", "force-direct", "--no-meshcat", "--set", setting]) == 2
    set_error = capsys.readouterr().err.strip()
    assert main(["sweep", "force-direct", "--vary", setting]) == 2
    vary_error = capsys.readouterr().err.strip()
    for error in (set_error, vary_error):
        assert len(error.splitlines()) == 1 and message in error, error
    strip = lambda text: text.split("error: ")[1].replace("--set ", "").replace("--vary ", "")  # noqa: E731
    assert strip(set_error) == strip(vary_error)


def test_todays_flat_yaml_files_load_into_the_same_config(tmp_path, caplog):
    flat = tmp_path / "flat.yaml"
    flat.write_text(
        "controller: force-parallel\nflange: ''\nnatural_frequency: 30.0\ndamping_ratio: 0.8\n"
        "model_payload_mass: 0.2\nmodel_mass_scale: 1.1\ninitial_offset: []\n"
        "slide_speed: 0.04\nposition_depth: 0.004\nadmittance_mass: 12.0\n"
        "admittance_damping: 400.0\napproach_speed: 0.02\nforce_ramp_time: 0.2\n"
        "admittance_continuous: false\nsensor_filter_time_constant: 0.002\n"
        "sensor_noise: 0.01\nsensor_delay_steps: 1\nsensor_tare_time: -1.0\n"
        "tip_resolution_hint: 0.0\nreference: ''\ncontrol_period: 0.0\n"
    )
    nested = tmp_path / "nested.yaml"
    nested.write_text(
        "controller: force-parallel\n"
        "gains: {natural_frequency: 30.0, damping_ratio: 0.8}\n"
        "model: {payload_mass: 0.2, mass_scale: 1.1}\n"
        "motion: {slide_speed: 0.04, position_depth: 0.004}\n"
        "force: {admittance_mass: 12.0, admittance_damping: 400.0, approach_speed: 0.02,"
        " ramp_time: 0.2}\n"
        "sensor: {filter_time_constant: 0.002, noise: 0.01, delay_steps: 1}\n"
    )
    with caplog.at_level("WARNING", logger="drake_control"):
        old = load_scenario_file(str(flat))
    assert old == load_scenario_file(str(nested))
    notes = [record.getMessage() for record in caplog.records]
    assert any("'sensor_noise' is now 'sensor.noise'" in note for note in notes), notes
    assert any("sensor_tare_time: -1.0" in note and "null" in note for note in notes), notes
    assert all("\n" not in note for note in notes)


def test_every_flat_key_is_an_alias_of_a_key():
    keys = set(valid_keys())
    assert all(new in keys for new, _ in ALIASES.values())
    assert not keys & set(ALIASES), "an alias shadows no key"


def test_check_never_changes_its_argument():
    config = load_scenario("force-direct", sensor_tare_time=None)
    before = yaml_dump_typed(config)
    resolve(config)
    with_settings(config, {"wall.offset": 0.01})
    assert yaml_dump_typed(config) == before and config.duration is None


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_a_config_round_trips_through_yaml(name):
    config = load_scenario(name, kp=2.0, wall=WallConfig(offset=0.01), **{"posture.kd": [1.0]})
    again = yaml_load_typed(schema=ScenarioConfig, data=yaml_dump_typed(config))
    assert again == config


def test_a_misspelled_option_gets_its_suggestion(capsys):
    assert main(["run", "force-direct", "--durration", "2"]) == 2
    error = capsys.readouterr().err.strip()
    assert "did you mean --duration?" in error and len(error.splitlines()) == 1


def test_a_sweep_refuses_bad_input_before_any_cluster_starts(monkeypatch, capsys):
    import distributed

    def no_cluster(*args, **kwargs):
        raise AssertionError("a cluster was started")

    monkeypatch.setattr(distributed, "LocalCluster", no_cluster)
    monkeypatch.setattr(distributed, "Client", no_cluster)
    assert main(["sweep", "force-direct", "--vary", "kp=1,nan"]) == 2
    assert "kp must be finite" in capsys.readouterr().err
    assert main(["sweep", "force-direct", "--vary", "kp=1,2", "--metric", "steady_forse"]) == 2
    error = capsys.readouterr().err
    assert "unknown --metric 'steady_forse'; did you mean" in error


def test_sections_are_replaced_or_merged_as_written():
    config = load_scenario("force-direct", wall=WallConfig(offset=0.01))
    merged = with_settings(config, {"wall": {"hydroelastic_modulus": 1e7}})
    assert (merged.wall.offset, merged.wall.hydroelastic_modulus) == (0.01, 1e7)
    assert dataclasses.replace(config, seed=1).seed == 1, "dataclasses.replace works"


def test_an_unknown_key_in_python_names_the_closest():
    with pytest.raises(InputError, match="did you mean sensor.noise"):
        load_scenario("force-direct", **{"sensor.nosie": 0.1})
