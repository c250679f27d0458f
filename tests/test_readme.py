"""The README is a front page whose claims hold, and what moved from it into
the user guide still holds there.

The README: at most 200 lines, its Python example runs, its test command is
the one CI runs, its docs command is the documented one, its links lead to
files that exist, and its table of laws is the laws page's. The guide: its
Python and YAML examples run, every configuration key and metric is
explained in the tables the docs build generates, the table of third-party
arms has the shape its generator prints, and the results page's numbers are
what `drake-control compare joint` prints.
"""

from __future__ import annotations

import ast
import contextlib
import importlib.util
import io
import logging
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
GUIDE = DOCS / "guide"
README = (ROOT / "README.md").read_text()
MAX_README_LINES = 200

TEST_COMMAND = "python -m pytest -q -n auto"
"""The README's test command: `.ci/run` runs exactly this line."""
FAST_COMMAND = 'python -m pytest -q -n auto -m "not slow"'
DOCS_COMMAND = 'pip install -e ".[docs]" && python -m sphinx -W --keep-going docs docs/_build/html'


def _blocks(text: str, language: str) -> list[str]:
    return re.findall(rf"```{language}\n(.*?)```", text, re.DOTALL)


def _command_lines(text: str) -> list[str]:
    """The lines of the text's ```sh blocks."""
    return [line.strip() for block in _blocks(text, "sh") for line in block.splitlines()]


def _page(name: str) -> str:
    return (DOCS / name).read_text()


def _table_rows(text: str, first_cell: str) -> list[list[str]]:
    """The rows of the Markdown table whose first row starts with `| first_cell |`."""
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(f"| {first_cell} |"))
    rows = []
    for line in lines[start:]:
        if not line.startswith("|"):
            break
        rows.append([cell.strip() for cell in line.strip().strip("|").split("|")])
    return rows


def _load_generator(name: str):
    """A script of docs/ (docs/NAME.py) as a module."""
    spec = importlib.util.spec_from_file_location(name, DOCS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


# -- The README --------------------------------------------------------------------------


def test_the_readme_is_a_front_page():
    lines = README.splitlines()
    assert len(lines) <= MAX_README_LINES, f"README.md has {len(lines)} lines"
    assert "![" in README and "(docs/arm_at_wall.png)" in README
    assert (ROOT / "docs" / "arm_at_wall.png").stat().st_size > 10_000


def test_python_examples_run():
    """The README's example and the guide's Python page's, each in a namespace
    of its own (a block the two share runs once)."""
    readme = _blocks(README, "python")
    guide = _blocks((GUIDE / "python.md").read_text(), "python")
    assert len(readme) >= 1 and len(guide) >= 2
    results = []
    for block in dict.fromkeys(readme + guide):  # in order, without repeats
        namespace = {}
        exec(compile(block, "example", "exec"), namespace)  # noqa: S102
        if "result" in namespace:
            results.append(namespace["result"])
    assert results, "no example leaves a result"
    for result in results:  # force-direct on a wall 2 cm farther than believed
        assert abs(result.metrics["steady_contact_force_N"] - 10.0) < 0.2


def test_ci_runs_the_readme_test_command():
    commands = _command_lines(README)
    assert f'pip install -e ".[test]" && {TEST_COMMAND}' in commands
    assert FAST_COMMAND in commands
    ci = (ROOT / ".ci" / "run").read_text()
    assert f"\n{TEST_COMMAND}\n" in ci  # the README's command, exactly
    assert f"\n{FAST_COMMAND}\n" in ci  # the fast tests on the second Python


def test_the_readme_names_the_mutation_check():
    assert "python tests/mutants.py" in _command_lines(README)
    assert (ROOT / "tests" / "mutants.py").is_file()
    assert "(docs/mutants.md)" in README
    assert "killed" in _page("mutants.md")


def test_the_docs_command_is_the_documented_one():
    assert DOCS_COMMAND in _command_lines(README)
    for page in ("guide/install.md", "development.md"):
        assert DOCS_COMMAND in _command_lines(_page(page)), page


def test_the_readme_says_where_the_notebooks_are_seen():
    notebooks = sorted(path.name for path in (ROOT / "notebooks").glob("*.ipynb"))
    assert notebooks and "`notebooks/`" in README
    assert "without outputs" in README and "executes them at build time" in README
    index = _page("index.md")
    assert all(f"notebooks/{Path(name).stem}" in index for name in notebooks)


def _slug(heading: str) -> str:
    """The anchor of a Markdown heading (GitHub's and MyST's)."""
    text = re.sub(r"[^\w\- ]", "", heading.strip().lower())
    return text.replace(" ", "-")


LINK = re.compile(r"\]\(([^)\s]+)\)")
EXTERNAL = ("https://", "http://")


def _broken_links(path: Path) -> list[str]:
    broken = []
    for target in LINK.findall(path.read_text()):
        if target.startswith(EXTERNAL):
            continue
        file, _, anchor = target.partition("#")
        linked = (path.parent / file).resolve() if file else path
        if linked.parent == DOCS / "notebooks":  # the docs build copies notebooks/ there
            linked = ROOT / "notebooks" / linked.name
        if not linked.exists():
            broken.append(target)
        elif anchor and linked.suffix == ".md":
            headings = re.findall(r"^#+ (.+)$", linked.read_text(), re.M)
            labels = re.findall(r"^\((.+)\)=$", linked.read_text(), re.M)
            if anchor not in {_slug(h) for h in headings} | set(labels):
                broken.append(target)
    return broken


MOVED_TO = [
    ROOT / "README.md",
    ROOT / "benchmarks" / "README.md",
    *sorted(GUIDE.glob("*.md")),
    DOCS / "index.md",
    DOCS / "results.md",
    DOCS / "development.md",
    DOCS / "laws" / "force.md",
]
"""The README and the pages its content moved to."""


@pytest.mark.parametrize("path", MOVED_TO, ids=lambda p: str(p.relative_to(ROOT)))
def test_links_are_relative_and_true(path: Path):
    assert _broken_links(path) == []
    if path.name == "README.md" and path.parent == ROOT:  # on GitHub and PyPI alike
        external = [t for t in LINK.findall(README) if t.startswith(EXTERNAL)]
        assert external == ["https://drake.mit.edu"]


def test_the_design_facts_page_has_what_the_browser_tests_cite():
    """The project stands alone (tests/test_docs.py: no file cites a design
    document outside it); its design facts are docs/design-facts.md."""
    assert "## Rendering the MeshCat page headless" in _page("design-facts.md")


def test_the_laws_table_is_the_laws_pages():
    """The README's table of laws is the laws page's without its figure column,
    and names every scenario under the equations the registry gives it."""
    from drake_control.scenarios.registry import SCENARIOS

    readme = _table_rows(README, "chapter")
    page = _table_rows(_page("laws/index.md"), "chapter")
    assert readme == [row[:-1] for row in page]
    named = {}
    for chapter, _, _, scenario in readme[2:]:
        named.update({name: chapter for name in re.findall(r"`([a-z-]+)`", scenario)})
    assert sorted(named) == sorted(SCENARIOS)
    for name, chapter in named.items():
        assert chapter in SCENARIOS[name].equation, (name, chapter, SCENARIOS[name].equation)


# -- What moved to the user guide ---------------------------------------------------------


def test_the_yaml_examples_load(tmp_path, caplog):
    """Every YAML example of the guide and the laws' pages loads, on today's
    keys (no flat key of earlier versions: those say so in a log line)."""
    from drake_control import load_scenario_file

    pages = sorted(GUIDE.glob("*.md")) + sorted((DOCS / "laws").glob("*.md"))
    loaded = {}
    for page in pages:
        for i, block in enumerate(_blocks(page.read_text(), "yaml")):
            path = tmp_path / f"{page.stem}-{i}.yaml"
            path.write_text(block)
            with caplog.at_level(logging.INFO, logger="drake_control"):
                loaded[path.name] = load_scenario_file(str(path))
    assert not [r.getMessage() for r in caplog.records if "old key" in r.getMessage()]
    example = loaded["configuration-0.yaml"]
    assert example.controller == "force-parallel" and example.wall.offset == 0.02
    light = loaded["analysis-0.yaml"]
    assert light.force.admittance_mass == 2.0 and light.force.admittance_damping == 300.0


def test_every_config_key_and_metric_is_explained(capsys):
    """The pages include the tables the docs build generates; the generator's
    table has every key with its meaning and every flat key of earlier
    versions; `drake-control run --help` (whose text the guide shows) lists
    every metric, as the guide says."""
    from drake_control import ScenarioConfig
    from drake_control.cli import main
    from drake_control.scenarios.keys import ALIASES, _walk
    from drake_control.scenarios.results import METRICS

    assert "```{include} ../_generated/tables/config.md" in (GUIDE / "configuration.md").read_text()
    cli = (GUIDE / "cli.md").read_text()
    assert "```{include} ../_generated/tables/metrics.md" in cli
    assert "../_generated/cli/help_run.txt" in cli

    _load_generator("make_config_table").main()  # what the docs build includes
    table = capsys.readouterr().out
    for key, _ in _walk(ScenarioConfig):
        if key.startswith(("simulation.plant.", "simulation.simulator.")):
            continue  # Drake's own structs: Drake documents their fields
        row = re.search(rf"^\| `{re.escape(key)}` \|(.*)\|(.*)\|$", table, re.M)
        assert row, key
        assert row.group(2).strip(), f"{key}: no meaning"
    for old, (new, _) in ALIASES.items():
        assert f"| `{old}` | `{new}` |" in table, old

    with contextlib.redirect_stdout(io.StringIO()) as printed, contextlib.suppress(SystemExit):
        main(["run", "--help"])
    for name, meaning in METRICS.items():
        assert meaning.strip(), name
        assert re.search(rf"^\s+{name}\s", printed.getvalue(), re.M), name


def test_the_docs_build_generates_the_tables_the_pages_include(tmp_path):
    """docs/_ext/drake_docs.py writes the configuration table the generator
    prints and a metrics table with every metric."""
    pytest.importorskip("sphinx")
    import sys

    from drake_control.scenarios.results import METRICS

    sys.path.insert(0, str(DOCS / "_ext"))
    try:
        import drake_docs
    finally:
        sys.path.remove(str(DOCS / "_ext"))
    drake_docs.config_tables(tmp_path)
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        _load_generator("make_config_table").main()
    assert (tmp_path / "config.md").read_text() == printed.getvalue()
    metrics = (tmp_path / "metrics.md").read_text()
    assert all(f"| `{name}` |" in metrics for name in METRICS)


def _generator_constant(script: str, name: str):
    """A constant of a docs/ script, read from its source without running it
    (docs/make_arms_table.py takes minutes and imports what it needs to run)."""
    tree = ast.parse((DOCS / script).read_text())
    for node in tree.body:
        if isinstance(node, ast.Assign) and [t.id for t in node.targets] == [name]:
            return ast.literal_eval(node.value)
    raise AssertionError(f"{script} has no {name}")


def test_the_arms_table_is_what_its_generator_prints():
    """The guide's table of third-party arms has the header
    docs/make_arms_table.py prints (a column per law, in the registry's order,
    under its short equation number) and one row per arm of tests/arms.py, in
    its order, a cell per law."""
    from arms import ARMS  # tests/arms.py: example-robot-data, of the test extra

    from drake_control import scenario_names

    short = _generator_constant("make_arms_table.py", "SHORT")
    names = scenario_names()
    assert sorted(short) == sorted(names)
    rows = _table_rows((GUIDE / "robots.md").read_text(), "arm (example-robot-data)")
    assert rows[0] == ["arm (example-robot-data)", "n", *(short[n] for n in names)]
    assert [row[0] for row in rows[2:]] == [f"`{path.split('/')[-1]}`" for path in ARMS]
    assert all(len(row) == 2 + len(names) for row in rows[2:])


def test_the_results_page_says_what_compare_prints(capsys):
    """The results page includes each section's generated table, and the
    numbers its text quotes are what `drake-control compare joint` prints."""
    from drake_control.cli import main
    from drake_control.scenarios.registry import SECTIONS

    results = _page("results.md")
    for section in SECTIONS:
        assert f"```{{include}} _generated/tables/compare_{section}.md" in results, section
    text = " ".join(results.split())

    assert main(["compare", "joint", "--quiet"]) == 0
    printed = {row[0]: row for row in _table_rows(capsys.readouterr().out, "law")[2:]}
    assert list(printed) == [
        "joint-pd",
        "joint-pd-refvel",
        "joint-pd-gravity",
        "joint-inverse-dynamics",
    ]
    pd, gravity = printed["joint-pd"], printed["joint-pd-gravity"]
    rms = f"{float(gravity[1]):.3f} against {float(pd[1]):.3f} rad"
    largest = f"{float(gravity[2]):.3f} against {float(pd[2]):.3f} rad"
    assert f"reduces its rms ({rms})" in text
    assert f"not its largest value ({largest}" in text
