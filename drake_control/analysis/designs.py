"""The designs of a sweep: which points a study runs, from grids and seeded random draws.

A `Vary` is a grid axis: one config key (dotted, as ``--set`` takes it) and its
values. A `Draw` is a key drawn at random, ``uniform(LO,HI)`` or
``loguniform(LO,HI)`` (Monte Carlo). A `Design` crosses them: every
combination of the grid's values, times `samples` random draws, times `seeds`
values of the config key ``seed`` (the scenario's noise seed, 0..seeds-1), in
that order. The draws are the same for every grid combination (common random
numbers: two laws meet the same uncertain walls); they come from
``numpy.random.default_rng(sample_seed)``, one key after the other in the
order given, so the same `sample_seed` gives the same points bit for bit.
`sample_seed` is the design's own seed (``--seed``), never the config key
``seed``.

Every value goes through the one parser of config values
(`drake_control.scenarios.keys`): each grid value, and each draw's bounds, is
read and checked by `with_settings` on the base; a point's config is then
assembled from those typed values by `with_values` (the same keys, default
markers and check, without a YAML round trip of about 20 ms per point). An
axis of floats (``LO:HI:N``) whose first value the parser keeps as that float
is a float field: its other values are taken as they are and checked with
their points. A grid whose values are only valid together (``time_step``
with ``control_period``) is read combination by combination instead. Each
point's config is also resolved against its scenario, so a bad design is
refused, one line, before anything runs.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import json
import math
import re
from collections.abc import Sequence

import numpy as np
import yaml
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed

from drake_control.errors import InputError
from drake_control.scenarios.config import ScenarioConfig
from drake_control.scenarios.keys import (
    canonical_key,
    flatten,
    parse_value,
    with_settings,
    with_values,
)
from drake_control.scenarios.registry import resolve

DISTRIBUTIONS = ("uniform", "loguniform")
"""The random draws `--vary KEY=NAME(LO,HI)` takes."""

SAMPLE, SEED = "sample", "seed"
"""The row entries of a point's random sample (0..samples-1) and of its
scenario seed (0..seeds-1, with seeds > 1)."""

IDENTITY_FORMAT = 1
"""The version of `Design.identity`."""


@dataclasses.dataclass(frozen=True)
class Vary:
    """A grid axis: one ScenarioConfig key (dotted, as ``--set`` takes it) and its values."""

    key: str
    values: tuple

    def spec(self) -> str:
        """The ``--vary`` text of this axis."""
        return f"{self.key}={','.join(json.dumps(v) for v in self.values)}"


@dataclasses.dataclass(frozen=True)
class Draw:
    """A key drawn at random: `distribution` ("uniform" or "loguniform") from
    `low` to `high`."""

    key: str
    distribution: str
    low: float
    high: float

    def spec(self) -> str:
        """The ``--vary`` text of this draw."""
        return f"{self.key}={self.distribution}({self.low!r},{self.high!r})"

    def sample(self, rng: np.random.Generator, count: int) -> tuple[float, ...]:
        """`count` values drawn from `rng`."""
        if self.distribution == "uniform":
            values = rng.uniform(self.low, self.high, count)
        else:
            values = np.exp(rng.uniform(math.log(self.low), math.log(self.high), count))
        return tuple(float(v) for v in values)


_DRAW = re.compile(r"(?P<name>\w+)\((?P<low>[^,()]*),(?P<high>[^,()]*)\)")


def parse_vary(spec: str) -> Vary | Draw:
    """Parses ``KEY=V1,V2,...`` (YAML values, as ``--set`` reads one:
    ``kp=[100,50],[200,100]``), ``KEY=LO:HI:N`` (N numbers from LO to HI), or a
    random draw ``KEY=uniform(LO,HI)`` / ``KEY=loguniform(LO,HI)``."""
    key, sep, text = spec.partition("=")
    key, text = key.strip(), text.strip()
    usage = "write KEY=V1,V2,..., KEY=LO:HI:N, KEY=uniform(LO,HI) or KEY=loguniform(LO,HI)"
    if not sep or not key or not text:
        raise InputError(f"--vary {spec!r}: {usage}")
    canonical_key(key, "--vary ")
    draw = _DRAW.fullmatch(text.replace(" ", ""))
    if draw:
        return _draw(spec, key, draw)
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
        raise InputError(f"--vary {spec!r}: {usage}")
    return Vary(key, tuple(values))


def _draw(spec: str, key: str, match: re.Match) -> Draw:
    name = match["name"]
    if name not in DISTRIBUTIONS:
        valid = ", ".join(DISTRIBUTIONS)
        raise InputError(f"--vary {spec!r}: unknown distribution {name!r}; valid: {valid}")
    try:
        low, high = float(match["low"]), float(match["high"])
    except ValueError:
        raise InputError(f"--vary {spec!r}: {name}(LO,HI) needs two numbers") from None
    if not (math.isfinite(low) and math.isfinite(high) and low < high):
        raise InputError(f"--vary {spec!r}: {name}(LO,HI) needs finite LO < HI")
    if name == "loguniform" and low <= 0:
        raise InputError(f"--vary {spec!r}: loguniform(LO,HI) needs LO > 0")
    return Draw(key, name, low, high)


@dataclasses.dataclass(frozen=True)
class Point:
    """One point of a design: the varied values and the config that has them."""

    values: dict
    config: ScenarioConfig


def value_at(config: ScenarioConfig, key: str):
    """The value of the dotted `key` of `config` (an entry of a mapping field too)."""
    value = config
    for name in key.split("."):
        value = value[name] if isinstance(value, dict) else getattr(value, name)
    return value


@dataclasses.dataclass(frozen=True)
class Design:
    """A study's points: the grid of `varies`' `Vary` axes x `samples` draws of
    its `Draw` keys (from `sample_seed`) x `seeds` scenario seeds."""

    base: ScenarioConfig
    varies: tuple[Vary | Draw, ...]
    seeds: int = 1
    samples: int | None = None
    sample_seed: int = 0

    def __post_init__(self):
        object.__setattr__(self, "varies", tuple(self.varies))
        _check_counts(self)

    @property
    def grid(self) -> tuple[Vary, ...]:
        return tuple(v for v in self.varies if isinstance(v, Vary))

    @property
    def random(self) -> tuple[Draw, ...]:
        return tuple(v for v in self.varies if isinstance(v, Draw))

    def keys(self) -> list[str]:
        """The entries of a point's values: the varied keys as given, then
        ``sample`` (with draws) and ``seed`` (with seeds > 1)."""
        extra = ([SAMPLE] if self.samples is not None else []) + ([SEED] if self.seeds > 1 else [])
        return [v.key for v in self.varies] + extra

    def draws(self) -> dict[str, tuple[float, ...]]:
        """The random values of each drawn key, one per sample."""
        rng = np.random.default_rng(self.sample_seed)
        return {d.key: d.sample(rng, self.samples) for d in self.random}

    @functools.cached_property
    def points(self) -> list[Point]:
        """Every point, checked and resolved, in design order."""
        return _points(self)

    def identity(self) -> dict:
        """What recognizes this design again (JSON): the base config as YAML,
        the varied keys with their values or distributions, the counts and the seed."""
        varies = [
            {"key": v.key, "values": list(v.values)}
            if isinstance(v, Vary)
            else {"key": v.key, v.distribution: [v.low, v.high]}
            for v in self.varies
        ]
        identity = {
            "format": IDENTITY_FORMAT,
            "base": yaml_dump_typed(self.base),
            "vary": varies,
            "seeds": self.seeds,
            "samples": self.samples,
            "sample_seed": self.sample_seed,
        }
        return json.loads(json.dumps(identity, default=str))

    @classmethod
    def from_identity(cls, identity: dict) -> Design:
        """The design that `identity` (of `Design.identity`) describes."""
        base = yaml_load_typed(schema=ScenarioConfig, data=identity["base"])
        varies = []
        for entry in identity["vary"]:
            if "values" in entry:
                varies.append(Vary(entry["key"], tuple(entry["values"])))
            else:
                (name,) = set(entry) - {"key"}
                varies.append(Draw(entry["key"], name, *map(float, entry[name])))
        return cls(
            base, tuple(varies), identity["seeds"], identity["samples"], identity["sample_seed"]
        )


def _whole(flag: str, value, minimum: int):
    """Refuses a `value` of `flag` that is no whole number >= `minimum`."""
    number = isinstance(value, int | float) and not isinstance(value, bool)
    whole = number and math.isfinite(value) and value == int(value)
    if not whole or value < minimum:
        raise InputError(f"{flag} must be a whole number >= {minimum}, got {value!r}")


def _check_counts(design: Design):
    """Refuses bad counts, a key varied twice, and draws without samples (or
    samples without draws)."""
    samples = design.samples
    _whole("--seeds", design.seeds, 1)
    if samples is not None:
        _whole("--samples", samples, 1)
    _whole("--seed (of the random draws)", design.sample_seed, 0)
    if design.random and samples is None:
        raise InputError(f"--vary {design.random[0].spec()} draws at random: give --samples N")
    if samples is not None and not design.random:
        raise InputError("--samples needs a --vary KEY=uniform(LO,HI) or KEY=loguniform(LO,HI)")
    keys = [canonical_key(v.key, "--vary ") for v in design.varies]
    if len(set(keys)) != len(keys):
        raise InputError(f"a sweep key is varied twice: {[v.key for v in design.varies]}")


def _points(design: Design) -> list[Point]:
    grid, random = design.grid, design.random
    canonical = {v.key: canonical_key(v.key, "--vary ") for v in design.varies}
    typed = _typed_grid(design.base, grid, canonical)
    draws = design.draws() if random else {}
    samples = range(design.samples) if design.samples is not None else [None]
    points = []
    for indices in itertools.product(*(range(len(v.values)) for v in grid)):
        config = _combination(design.base, grid, indices, typed, canonical)
        for draw in random:
            _check_bounds(config, draw)
        values = {v.key: value_at(config, canonical[v.key]) for v in grid}
        for sample in samples:
            drawn = {d.key: draws[d.key][sample] for d in random}
            sampled = with_values(config, {canonical[k]: v for k, v in drawn.items()})
            for seed in range(design.seeds):
                point_values = _ordered(design, {**values, **drawn}, sample, seed)
                seeded = dataclasses.replace(sampled, seed=seed) if design.seeds > 1 else sampled
                points.append(Point(point_values, seeded))
    return points


def _ordered(design: Design, values: dict, sample: int | None, seed: int) -> dict:
    """A point's values in the order of `Design.keys`."""
    out = {v.key: values[v.key] for v in design.varies}
    if sample is not None:
        out[SAMPLE] = sample
    if design.seeds > 1:
        out[SEED] = seed
    return out


def _typed_grid(base: ScenarioConfig, grid: Sequence[Vary], canonical: dict) -> list | None:
    """Each grid value as the config holds it, read alone on `base` by
    `with_settings`, by axis; None if one is only valid with the others."""
    try:
        return [_typed_axis(base, axis, canonical[axis.key]) for axis in grid]
    except InputError:
        return None


def _typed_axis(base: ScenarioConfig, axis: Vary, key: str) -> list:
    """The values of `axis` as the config holds them. An axis of floats
    (``LO:HI:N``) on a key that holds its first value as that float holds
    every one so: its values are then checked with each point (`with_values`)."""
    first, *rest = axis.values
    typed = value_at(with_settings(base, {axis.key: first}, "--vary "), key)
    floats = all(type(v) is float for v in axis.values) and type(typed) is float
    if floats and typed == first and axis.key == key:
        return list(axis.values)
    return [typed] + [value_at(with_settings(base, {axis.key: v}, "--vary "), key) for v in rest]


def _combination(base, grid, indices, typed: list | None, canonical: dict) -> ScenarioConfig:
    """The config of one grid combination (the value `indices[i]` of axis i),
    resolved: its law and reference must fit."""
    if typed is None:
        given = {axis.key: axis.values[i] for axis, i in zip(grid, indices, strict=True)}
        config = with_settings(base, given, "--vary ")
    else:
        values = {
            canonical[axis.key]: typed[a][i]
            for a, (axis, i) in enumerate(zip(grid, indices, strict=True))
        }
        try:
            config = with_values(base, values)
        except InputError as error:  # a value of a float axis, checked here
            raise InputError(f"--vary {error}") from None
    resolve(config)
    return config


def _check_bounds(config: ScenarioConfig, draw: Draw):
    """Both bounds of `draw` must be valid values of its key (the parser's check)."""
    for bound in (draw.low, draw.high):
        with_settings(config, {draw.key: bound}, f"--vary {draw.spec()}: ")


def difference(there: dict, here: dict) -> str | None:
    """The first difference between two design identities, in words; None if equal."""
    if there.get("format") != here.get("format"):
        return f"its design format is {there.get('format')!r}, this sweep's {here['format']!r}"
    keys_there = [v["key"] for v in there["vary"]]
    keys_here = [v["key"] for v in here["vary"]]
    if keys_there != keys_here:
        return f"it varies {', '.join(keys_there)}; this sweep varies {', '.join(keys_here)}"
    for a, b in zip(there["vary"], here["vary"], strict=True):
        if a != b:
            return _vary_difference(a, b)
    for name, flag in (("seeds", "--seeds"), ("samples", "--samples"), ("sample_seed", "--seed")):
        if there[name] != here[name]:
            return f"{flag} {there[name]} there, {here[name]} here"
    return _config_difference(there["base"], here["base"])


def _vary_difference(there: dict, here: dict) -> str:
    """How two entries of the same varied key differ, in a few words."""
    key, a, b = there["key"], there.get("values"), here.get("values")
    if a is None or b is None:
        return f"--vary {_spec(there)} there, {_spec(here)} here"
    if len(a) != len(b):
        return f"--vary {key}: {len(a)} values there, {len(b)} here"
    i = next(i for i, (x, y) in enumerate(zip(a, b, strict=True)) if x != y)
    return f"--vary {key}: value {i + 1} is {a[i]!r} there, {b[i]!r} here"


def _spec(entry: dict) -> str:
    if "values" in entry:
        return Vary(entry["key"], tuple(entry["values"])).spec()
    (name,) = set(entry) - {"key"}
    return Draw(entry["key"], name, *entry[name]).spec()


def _config_difference(there: str, here: str) -> str | None:
    a, b = flatten(yaml.safe_load(there) or {}), flatten(yaml.safe_load(here) or {})
    for key in [*a, *(k for k in b if k not in a)]:
        value_there, value_here = a.get(key, "unset"), b.get(key, "unset")
        if value_there != value_here:
            return f"the base config's {key} is {value_there!r} there, {value_here!r} here"
    return None


def design(
    base: ScenarioConfig,
    varies: Sequence[Vary | Draw],
    seeds: int = 1,
    samples: int | None = None,
    sample_seed: int = 0,
) -> list[Point]:
    """The points of `Design(base, varies, seeds, samples, sample_seed)`."""
    return Design(base, tuple(varies), seeds, samples, sample_seed).points
