"""What the drake_control docs build makes, and the one directive our docstrings use.

* ``.. pydrake_system::`` (Drake's own directive, in our systems' docstrings):
  the system's block with its input ports on the left and its output ports
  on the right, as Drake's documentation draws it.
* At ``builder-inited``, into ``docs/_generated/`` (not in git):

  * ``diagrams/NAME.svg``: each shipped scenario's built diagram,
    ``Diagram.GetGraphvizString(max_depth=1)`` drawn by graphviz's ``dot``;
  * ``tables/compare_SECTION.md``: what ``drake-control compare SECTION``
    prints, run now (set ``-D drake_docs_run_studies=0`` for a quick build
    with a placeholder);
  * ``tables/analyze_force-direct.txt``: what ``drake-control analyze
    force-direct`` prints (the same switch);
  * ``tables/uncertain_wall.md``: force control against position control
    on five walls (the same switch);
  * ``cli/help_COMMAND.txt``: what ``drake-control COMMAND --help`` prints;
  * ``tables/config.md``, ``tables/metrics.md``, ``tables/scenarios.md``:
    the configuration keys (``docs/make_config_table.py``), the metrics and
    the scenarios' defaults, from the code.

  and ``docs/notebooks/``: a copy of ``notebooks/*.ipynb``, which myst-nb
  executes (the notebooks in git have no outputs).
* At ``autodoc-process-docstring``: a docstring's underlined heading (a
  reStructuredText section, which Sphinx refuses inside a docstring) becomes
  a bold paragraph, and a bar outside double-backquoted literals stays a bar (our
  docstrings write absolute values, ``|x|``, which reStructuredText reads as
  substitutions).
"""

from __future__ import annotations

import contextlib
import filecmp
import io
import re
import shutil
import subprocess
from pathlib import Path

import yaml
from docutils import nodes
from docutils.parsers.rst import Directive
from sphinx.errors import ExtensionError

DOCS = Path(__file__).resolve().parents[1]
ROOT = DOCS.parent
GENERATED = DOCS / "_generated"


# -- The pydrake_system directive -------------------------------------------------------


def _port_names(entries) -> list[str]:
    return [str(entry) for entry in entries or []]


def system_block_html(name: str, inputs: list[str], outputs: list[str]) -> str:
    """An HTML table: the inputs left, the system's name in the middle, the outputs right."""
    rows = max(len(inputs), len(outputs), 1)

    def cell(ports, i, side):
        port = ports[i] if i < len(ports) else ""
        arrow = "&rarr; " if side == "in" and port else ""
        tail = " &rarr;" if side == "out" and port else ""
        align = "right" if side == "in" else "left"
        style = f"padding: 0 0.4em; text-align: {align}; border: none;"
        return f'<td class="pydrake-port-{side}" style="{style}">{arrow}{port}{tail}</td>'

    body = []
    for i in range(rows):
        style = "border: 1px solid currentColor; padding: 0.3em 0.8em; text-align: center;"
        middle = (
            f'<td class="pydrake-system-name" rowspan="{rows}" style="{style}">{name}</td>'
            if i == 0
            else ""
        )
        body.append(f"<tr>{cell(inputs, i, 'in')}{middle}{cell(outputs, i, 'out')}</tr>")
    return (
        '<table class="pydrake-system" style="margin: 0.5em 0; border-collapse: collapse;">'
        + "".join(body)
        + "</table>"
    )


class PydrakeSystem(Directive):
    """``.. pydrake_system::`` with a YAML body: name, input_ports, output_ports."""

    has_content = True

    def run(self):
        try:
            spec = yaml.safe_load("\n".join(self.content)) or {}
        except yaml.YAMLError as error:
            raise self.error(f"pydrake_system: not YAML: {error}") from error
        name = str(spec.get("name", ""))
        inputs = _port_names(spec.get("input_ports"))
        outputs = _port_names(spec.get("output_ports"))
        html = system_block_html(name, inputs, outputs)
        text = f"{name}: inputs {', '.join(inputs) or '-'}; outputs {', '.join(outputs) or '-'}"
        return [nodes.raw("", html, format="html"), nodes.raw("", text, format="latex text")]


# -- Docstrings ---------------------------------------------------------------------------

_UNDERLINE = re.compile(r"^\s*([-=~^])\1{2,}\s*$")
_LITERAL = re.compile(r"(``.+?``)")


def _escape_bars(line: str) -> str:
    """`|` outside ``literals`` as a plain bar: our docstrings write absolute
    values, |x|, which reStructuredText would read as substitutions."""
    parts = _LITERAL.split(line)
    return "".join(part if i % 2 else part.replace("|", "\\|") for i, part in enumerate(parts))


def plain_docstrings(app, what, name, obj, options, lines: list[str]):
    """A heading underlined inside a docstring becomes a bold paragraph (Sphinx
    refuses a section there), and an absolute value |x| stays as written."""
    for i in range(len(lines) - 1, 0, -1):
        if _UNDERLINE.match(lines[i]) and lines[i - 1].strip():
            lines[i - 1] = f"**{lines[i - 1].strip()}**"
            lines[i] = ""
    lines[:] = [_escape_bars(line) for line in lines]


# -- What the build generates -----------------------------------------------------------


def copy_notebooks():
    """notebooks/*.ipynb into docs/notebooks/ (only where changed: incremental builds)."""
    target = DOCS / "notebooks"
    target.mkdir(exist_ok=True)
    for source in sorted((ROOT / "notebooks").glob("*.ipynb")):
        copy = target / source.name
        if not copy.exists() or not filecmp.cmp(source, copy, shallow=False):
            shutil.copyfile(source, copy)


def _write_if_changed(path: Path, text: str):
    path.parent.mkdir(parents=True, exist_ok=True)
    if not path.exists() or path.read_text() != text:
        path.write_text(text)


def scenario_diagrams(out: Path):
    """Every shipped scenario's diagram (arm6), drawn by graphviz's dot as SVG."""
    dot = shutil.which("dot")
    if dot is None:
        raise ExtensionError(
            "graphviz's dot is not installed (apt-get install graphviz): the docs draw "
            "each scenario's block diagram with it"
        )
    from drake_control import build_scenario, load_scenario, scenario_names

    out.mkdir(parents=True, exist_ok=True)
    for name in scenario_names():
        scenario = build_scenario(load_scenario(name))
        source = scenario.diagram.GetGraphvizString(max_depth=1)
        dot_file = out / f"{name}.dot"
        if dot_file.exists() and dot_file.read_text() == source and (out / f"{name}.svg").exists():
            continue
        dot_file.write_text(source)
        subprocess.run([dot, "-Tsvg", str(dot_file), "-o", str(out / f"{name}.svg")], check=True)


def compare_tables(out: Path, run: bool):
    """What `drake-control compare SECTION` prints, for each section, as Markdown."""
    from drake_control.cli import main
    from drake_control.scenarios.registry import SECTIONS

    for section in SECTIONS:
        if not run:
            text = f"*(not run in this build: `drake-control compare {section}` prints it)*\n"
        else:
            printed = io.StringIO()
            with contextlib.redirect_stdout(printed):
                status = main(["compare", section, "--quiet"])
            if status != 0:
                raise ExtensionError(f"drake-control compare {section} exited {status}")
            lines = printed.getvalue().splitlines()
            heading, table = lines[0], [line for line in lines[1:] if line.startswith("|")]
            rest = [line for line in lines[1:] if line and not line.startswith("|")]
            text = f"*{heading.rstrip(':')}:*\n\n" + "\n".join(table) + "\n"
            if rest:
                text += "\n" + "\n".join(f"> {line}" for line in rest) + "\n"
        _write_if_changed(out / f"compare_{section}.md", text)


COMMANDS = ("list", "run", "compare", "analyze", "sweep")


def cli_help(out: Path):
    """`drake-control COMMAND --help` of each command, as the parser prints it."""
    import os

    from drake_control.cli import main

    columns = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = "100"
    try:
        for command in COMMANDS:
            printed = io.StringIO()
            with contextlib.redirect_stdout(printed), contextlib.suppress(SystemExit):
                main([command, "--help"])
            _write_if_changed(out / f"help_{command}.txt", printed.getvalue())
    finally:
        if columns is None:
            os.environ.pop("COLUMNS", None)
        else:
            os.environ["COLUMNS"] = columns


def analysis_report(out: Path, run: bool):
    """What `drake-control analyze force-direct` prints."""
    from drake_control.cli import main

    text = "(not run in this build: drake-control analyze force-direct prints it)\n"
    if run:
        printed = io.StringIO()
        with contextlib.redirect_stdout(printed):
            status = main(["analyze", "force-direct"])
        if status != 0:
            raise ExtensionError(f"drake-control analyze force-direct exited {status}")
        text = printed.getvalue()
    _write_if_changed(out / "analyze_force-direct.txt", text)


UNCERTAIN_WALLS = {
    "nominal": {},
    "2 cm farther": {"offset": 0.02},
    "1 cm nearer": {"offset": -0.01},
    "30x stiffer (glass)": {"hydroelastic_modulus": 9.0e7},
    "5x softer (sponge)": {"hydroelastic_modulus": 6.0e5},
}
"""The walls of the uncertain-wall table (those of tests/test_force_control.py)."""


def uncertain_wall_table(out: Path, run: bool):
    """force-direct (10 N) against stiff position control, on each of `UNCERTAIN_WALLS`."""
    from drake_control import GainsConfig, MotionConfig, WallConfig, load_scenario, simulate

    def steady(result) -> float:  # the contact force along x over the last 0.5 s
        return float(result.force_contact[result.t >= result.t[-1] - 0.5, 0].mean())

    if not run:
        _write_if_changed(out / "uncertain_wall.md", "*(not run in this build)*\n")
        return
    rows = [
        "| wall | force control (7.46-7.51), 10 N commanded | its ripple (std) "
        "| stiff position control aimed 2 mm inside the nominal face |",
        "|---|---:|---:|---:|",
    ]
    for name, wall in UNCERTAIN_WALLS.items():
        force = simulate(load_scenario("force-direct", wall=WallConfig(**wall)))
        position = simulate(
            load_scenario(
                "task-inverse-dynamics",
                reference="position",
                motion=MotionConfig(position_depth=0.002),
                gains=GainsConfig(natural_frequency=60.0),
                duration=2.5,
                wall=WallConfig(**wall),
            )
        )
        rows.append(
            f"| {name} | {steady(force):.2f} N "
            f"| {force.metrics['force_ripple_std_N']:.4f} N | {steady(position):.2f} N |"
        )
    _write_if_changed(out / "uncertain_wall.md", "\n".join(rows) + "\n")


def config_tables(out: Path):
    """The configuration keys (docs/make_config_table.py), the metrics, the scenarios."""
    import importlib.util

    from drake_control.scenarios.registry import SCENARIOS
    from drake_control.scenarios.results import METRICS

    script = DOCS / "make_config_table.py"
    spec = importlib.util.spec_from_file_location("make_config_table", script)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        module.main()
    _write_if_changed(out / "config.md", printed.getvalue())
    metrics = ["| metric | meaning |", "|---|---|"]
    metrics += [f"| `{name}` | {text} |" for name, text in METRICS.items()]
    _write_if_changed(out / "metrics.md", "\n".join(metrics) + "\n")
    rows = ["| scenario | section | equation | references (first: default) | duration [s] |"]
    rows.append("|---|---|---|---|---:|")
    for name, spec_ in SCENARIOS.items():
        references = ", ".join(f"`{r}`" for r in spec_.references)
        rows.append(
            f"| `{name}` | {spec_.family} | {spec_.equation} | {references} | {spec_.duration:g} |"
        )
    _write_if_changed(out / "scenarios.md", "\n".join(rows) + "\n")


def generate(app):
    copy_notebooks()
    scenario_diagrams(GENERATED / "diagrams")
    config_tables(GENERATED / "tables")
    cli_help(GENERATED / "cli")
    run = bool(app.config.drake_docs_run_studies)
    compare_tables(GENERATED / "tables", run)
    analysis_report(GENERATED / "tables", run)
    uncertain_wall_table(GENERATED / "tables", run)


def setup(app):
    app.add_config_value("drake_docs_run_studies", True, "env", types=[bool, int])
    app.add_directive("pydrake_system", PydrakeSystem)
    app.connect("builder-inited", generate)
    app.connect("autodoc-process-docstring", plain_docstrings)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
