"""The keys of a ScenarioConfig and the one parser of their values.

A key is a field's dotted path (``force_reference``, ``wall.offset``,
``simulation.plant.contact_model``); today's flat names of the fields that
moved into sections (``sensor_noise``, ``natural_frequency``, ...) stay valid
aliases, and each use says its new key once, in one line. A value is YAML:
``0.02``, ``[100, 50]``, ``true``, ``null``. YAML files, ``--set`` and
``--vary`` go through `with_settings`, which applies values with Drake's
own typed YAML loader (`yaml_load_typed`) and then checks the config
(`drake_control.scenarios.config.check`); the Python API's typed values go
through `with_values`, which assigns them and makes the same check.
"""

from __future__ import annotations

import copy
import dataclasses
import difflib
import logging
from collections.abc import Iterable, Mapping

import yaml
from pydrake.common.yaml import yaml_dump, yaml_dump_typed, yaml_load, yaml_load_typed

from drake_control.errors import InputError
from drake_control.scenarios.config import CONFIG_SECTIONS, ScenarioConfig, SimulationConfig, check

_LOG = logging.getLogger("drake_control")


def _zero_is_none(value):
    """The old spelling of "the default" for a number: 0."""
    return None if value == 0 else value


def _negative_is_none(value):
    """The old spelling of "never" for a time: a negative one."""
    return None if isinstance(value, int | float) and value < 0 else value


def _empty_is_none(value):
    """The old spelling of "the default" for a name: ""."""
    return None if value == "" else value


ALIASES: dict[str, tuple[str, object]] = {
    "flange": ("robot_options.flange", None),
    "natural_frequency": ("gains.natural_frequency", _zero_is_none),
    "damping_ratio": ("gains.damping_ratio", None),
    "compensate_implicit_damping": ("gains.compensate_implicit_damping", None),
    "model_payload_mass": ("model.payload_mass", None),
    "model_mass_scale": ("model.mass_scale", None),
    "initial_offset": ("motion.initial_offset", None),
    "slide_speed": ("motion.slide_speed", None),
    "position_depth": ("motion.position_depth", None),
    "admittance_mass": ("force.admittance_mass", None),
    "admittance_damping": ("force.admittance_damping", None),
    "approach_speed": ("force.approach_speed", None),
    "force_ramp_time": ("force.ramp_time", None),
    "admittance_continuous": ("force.continuous", None),
    "sensor_filter_time_constant": ("sensor.filter_time_constant", None),
    "sensor_noise": ("sensor.noise", None),
    "sensor_delay_steps": ("sensor.delay_steps", None),
    "sensor_tare_time": ("sensor.tare_time", _negative_is_none),
    "tip_resolution_hint": ("simulation.tip_resolution_hint", _zero_is_none),
}
"""Today's flat keys of the fields that moved: (the new key, how an old
default marker reads now, or None)."""

_OLD_MARKERS = {"reference": _empty_is_none, "control_period": _zero_is_none}
"""Keys that stayed, whose old default marker ("" or 0) now reads None."""

_NOTED: set[str] = set()


def _note(message: str):
    """Says `message` once per process, in one line."""
    if message not in _NOTED:
        _NOTED.add(message)
        _LOG.warning(message)


# --------------------------------------------------------------------------
# The keys


def _struct_fields(kind) -> list[str] | None:
    """The field names of a dataclass or a pydrake config struct, else None."""
    if dataclasses.is_dataclass(kind):
        return [field.name for field in dataclasses.fields(kind)]
    if hasattr(kind, "__fields__") and isinstance(kind, type):
        return [field.name for field in kind.__fields__]
    return None


def _field_types(kind) -> dict[str, object]:
    """Each field of `kind` and the section type it holds (None for a value)."""
    if dataclasses.is_dataclass(kind):
        default = kind()
        return {
            name: type(getattr(default, name))
            if _struct_fields(type(getattr(default, name)))
            else None
            for name in _struct_fields(kind)
        }
    return {name: None for name in _struct_fields(kind)}


def _walk(kind, prefix: str = "") -> Iterable[tuple[str, bool]]:
    """(dotted key, is a section) of every field of `kind`, depth first."""
    for name, section in _field_types(kind).items():
        yield prefix + name, section is not None
        if section is not None:
            yield from _walk(section, f"{prefix}{name}.")


def valid_keys() -> list[str]:
    """Every value key of a ScenarioConfig (not the sections), dotted, in the
    order of the fields."""
    return [key for key, section in _walk(ScenarioConfig) if not section]


_KEYS = set(valid_keys())
_SECTION_KEYS = {key for key, section in _walk(ScenarioConfig) if section}
_MAPPING_KEYS = {"robot_options.packages", "robot_options.locked_joints"}
"""The keys whose value is a mapping: ``KEY.NAME`` sets one of its entries."""


def canonical_key(key: str, origin: str = "") -> str:
    """The dotted key that `key` names (an alias says its new key once): a
    value, a section, or an entry of a mapping; InputError with the closest
    valid key for an unknown one."""
    if key in _KEYS or key in _SECTION_KEYS or key.rpartition(".")[0] in _MAPPING_KEYS:
        return key
    if key in ALIASES:
        new = ALIASES[key][0]
        _note(f"{origin}{key!r} is now {new!r} (the old key still works)")
        return new
    close = difflib.get_close_matches(key, [*_KEYS, *ALIASES], n=1, cutoff=0.6)
    hint = f"; did you mean {close[0]}?" if close else ""
    sections = ", ".join(f"{name}.*" for name in CONFIG_SECTIONS)
    raise InputError(
        f"{origin}unknown key {key!r}{hint} (valid keys: the top-level fields, {sections})"
    )


def _marker(key: str, new_key: str, value, origin: str):
    """`value` of `key` with an old default marker read as None (said once)."""
    translate = ALIASES[key][1] if key in ALIASES else _OLD_MARKERS.get(new_key)
    if translate is None:
        return value
    translated = translate(value)
    if translated is None and value is not None:
        _note(f"{origin}{key}: {value!r} (the old spelling of the default) now reads null")
    return translated


# --------------------------------------------------------------------------
# Values: parsed text, or typed Python values


def parse_value(text: str):
    """A value written on the command line, read as YAML: ``0.02``, ``[1, 2]``,
    ``true``, ``null``, or a string."""
    try:
        return yaml.safe_load(text) if text.strip() else ""
    except yaml.YAMLError as error:
        raise InputError(f"{text!r} is not a YAML value: {' '.join(str(error).split())}") from None


def parse_assignment(text: str, flag: str = "--set") -> tuple[str, object]:
    """(key, value) of ``KEY=VALUE``; the value read as YAML."""
    key, equals, value = text.partition("=")
    if not equals or not key.strip():
        raise InputError(f"{flag} takes KEY=VALUE (e.g. wall.offset=0.02), got {text!r}")
    return key.strip(), parse_value(value)


def flatten(mapping: Mapping, prefix: str = "") -> dict[str, object]:
    """The dotted keys of a nested mapping of ScenarioConfig sections (a YAML
    file's), its leaves as values; aliases are kept as written."""
    out = {}
    sections = _sections_at(prefix)
    for key, value in mapping.items():
        dotted = f"{prefix}{key}"
        if key in sections and isinstance(value, Mapping):
            out.update(flatten(value, f"{dotted}."))
        else:
            out[dotted] = value
    return out


def _sections_at(prefix: str) -> set[str]:
    kind = ScenarioConfig
    for name in filter(None, prefix.split(".")):
        kind = _field_types(kind).get(name) or type(None)
    return (
        {name for name, section in _field_types(kind).items() if section is not None}
        if (_struct_fields(kind))
        else set()
    )


def with_settings(
    config: ScenarioConfig, settings: Mapping[str, object], origin: str = ""
) -> ScenarioConfig:
    """Returns `config` with `settings` (dotted keys or aliases, YAML values)
    applied by Drake's typed YAML loader, checked. InputError, one line,
    names the first bad key (`origin` before it: a file's name, ``--set``)."""
    changes = _canonical(settings, origin)
    if not changes:
        return check(config)
    try:
        updated = _load(config, changes)
    except (RuntimeError, ValueError, TypeError) as error:
        key, message = _culprit(config, changes, error)
        raise InputError(f"{origin}{key}: {message}") from None
    try:
        return check(updated)
    except InputError as error:
        raise InputError(f"{origin}{error}") from None


def _canonical(settings: Mapping[str, object], origin: str) -> dict[str, object]:
    """The settings by their dotted keys, coarse before fine (a whole section
    before a key in it), old default markers read."""
    out = {}
    for key, value in settings.items():
        new = canonical_key(key, origin)
        out[new] = _read_numbers(new, _marker(key, new, value, origin), origin)
    return dict(sorted(out.items(), key=lambda item: item[0].count(".")))


def _annotation(key: str):
    """The type annotation of the value field `key`, or None (a section, an
    entry of a mapping, a field of a pydrake struct)."""
    kind = ScenarioConfig
    *path, leaf = key.split(".")
    for name in path:
        kind = _field_types(kind).get(name)
        if kind is None or not dataclasses.is_dataclass(kind):
            return None
    fields = {field.name: field.type for field in dataclasses.fields(kind)}
    return fields.get(leaf)


def _read_numbers(key: str, value, origin: str):
    """`value` of a number field with its text read as numbers, the way Drake's
    YAML reads them (PyYAML leaves ``1e5`` and ``nan`` text); InputError,
    naming the key, for text that is no number."""
    annotation = str(_annotation(key))
    if "float" not in annotation or "str" in annotation:
        return value

    def number(item):
        if not isinstance(item, str):
            return item
        try:
            return float(item)
        except ValueError:
            kind = "a number or a list of numbers" if "list" in annotation else "a number"
            raise InputError(f"{origin}{key} must be {kind}, got {value!r}") from None

    return [number(item) for item in value] if isinstance(value, list) else number(value)


def _load(config: ScenarioConfig, changes: Mapping[str, object]) -> ScenarioConfig:
    tree = yaml_load(data=yaml_dump_typed(config)) or {}
    for key, value in changes.items():
        node, *path, leaf = [tree, *key.split(".")]
        for name in path:
            node = node.setdefault(name, {})
        if key in _SECTION_KEYS and isinstance(value, Mapping):  # a section: merged
            node[leaf] = _merged(node.get(leaf) or {}, value)
        else:
            node[leaf] = value
    return yaml_load_typed(schema=ScenarioConfig, data=yaml_dump(tree))


def _merged(base: dict, changes: Mapping) -> dict:
    """`base` with `changes` merged in, nested mappings recursively."""
    out = dict(base)
    for key, value in changes.items():
        nested = isinstance(value, Mapping) and isinstance(out.get(key), dict)
        out[key] = _merged(out[key], value) if nested else value
    return out


def _culprit(config, changes, error) -> tuple[str, str]:
    """The first of `changes` that fails alone, and why."""
    for key, value in changes.items():
        try:
            _load(config, {key: value})
        except (RuntimeError, ValueError, TypeError) as alone:
            return key, f"{value!r} is not valid here ({' '.join(str(alone).split())})"
    return ", ".join(changes), " ".join(str(error).split())


def with_values(config: ScenarioConfig, values: Mapping[str, object]) -> ScenarioConfig:
    """Returns `config` with typed Python `values` (by field, dotted key or
    alias) assigned, checked: the Python API's overrides."""
    for key, value in _canonical(values, "").items():
        config = _assign(config, key.split("."), value)
    return check(config)


def _assign(owner, path: list[str], value):
    """`owner` (a dataclass) with the field at `path` set to `value` (an entry
    of a mapping field where `path` ends in one)."""
    name, *rest = path
    if not rest:
        return dataclasses.replace(owner, **{name: value})
    if isinstance(getattr(owner, name), dict):
        return dataclasses.replace(owner, **{name: {**getattr(owner, name), rest[0]: value}})
    child = getattr(owner, name)
    if isinstance(child, SimulationConfig) or dataclasses.is_dataclass(child):
        return dataclasses.replace(owner, **{name: _assign(child, rest, value)})
    # a pydrake config struct (simulation.plant, simulation.simulator)
    struct = copy.deepcopy(child)
    setattr(struct, rest[0], value)
    return dataclasses.replace(owner, **{name: struct})
