"""The documentation site: every public name is in the API reference, no file
cites a document outside the repository, and (slow) the site builds strictly.

The full build (`python -m sphinx -W --keep-going docs docs/_build/html`) runs
in CI after the tests; the slow test here builds it without executing the
notebooks or running the studies, in a copy of docs/ (the build writes what
it generates into its source folder).
"""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import drake_control

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
API = DOCS / "api"
DIRECTIVE = re.compile(
    r"^\.\. (?:auto(?:class|function|exception|data)|py:data|py:function|py:class)::\s+(\w+)",
    re.M,
)


def _documented() -> list[str]:
    """The names the API pages document (their directives), with repeats."""
    pages = sorted(API.glob("*.md"))
    return [name for page in pages for name in DIRECTIVE.findall(page.read_text())]


def test_every_public_name_is_in_the_api_reference():
    documented = _documented()
    public = set(drake_control.__all__)
    assert sorted(public - set(documented)) == [], "public names missing from docs/api/"
    assert sorted(set(documented) - public) == [], "docs/api/ documents names outside __all__"
    repeated = sorted({name for name in documented if documented.count(name) > 1})
    assert repeated == [], "documented twice"


def test_every_api_page_is_in_the_reference_toctree():
    index = (API / "index.md").read_text()
    pages = {page.stem for page in API.glob("*.md")} - {"index"}
    assert sorted(page for page in pages if f"\n{page}\n" not in index) == []


def test_no_file_cites_design_md():
    """The design facts are a page of the site (docs/design-facts.md): no file
    of the repository cites a design document outside it."""
    files = subprocess.run(
        ["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout.split()
    retired = "DESIGN" + ".md"  # spelled in two parts: this file does not cite it either
    citing = [
        name
        for name in files
        if (ROOT / name).is_file() and retired in (ROOT / name).read_text(errors="replace")
    ]
    assert citing == []


def test_every_scenario_has_its_diagram_on_a_law_page():
    pages = "".join(path.read_text() for path in (DOCS / "laws").glob("*.md"))
    missing = [
        name
        for name in drake_control.scenario_names()
        if f"_generated/diagrams/{name}.svg" not in pages
    ]
    assert missing == []


def _inventory(path: Path) -> dict:
    from sphinx.util.inventory import InventoryFile

    inventory = InventoryFile.loads(path.read_bytes(), uri="")
    return getattr(inventory, "data", inventory)  # Sphinx >= 9 wraps the dict


@pytest.mark.slow
def test_the_site_builds_strictly_with_every_public_name(tmp_path):
    pytest.importorskip("sphinx")
    pytest.importorskip("myst_nb")
    if shutil.which("dot") is None:
        pytest.fail("graphviz's dot is missing (apt-get install graphviz): the docs need it")
    source = tmp_path / "docs"
    shutil.copytree(
        DOCS, source, ignore=shutil.ignore_patterns("_build", "_generated", "notebooks")
    )
    shutil.copytree(ROOT / "notebooks", tmp_path / "notebooks")
    out = tmp_path / "html"
    command = [
        sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q",
        "-D", "drake_docs_run_studies=0", "-D", "nb_execution_mode=off",
        str(source), str(out),
    ]  # fmt: skip
    build = subprocess.run(command, capture_output=True, text=True, timeout=600)
    assert build.returncode == 0, build.stderr[-4000:]
    inventory = _inventory(out / "objects.inv")
    objects = {name for kind, names in inventory.items() if kind[:3] == "py:" for name in names}
    missing = [name for name in drake_control.__all__ if f"drake_control.{name}" not in objects]
    assert missing == []
    for name in drake_control.scenario_names():
        assert (source / "_generated" / "diagrams" / f"{name}.svg").stat().st_size > 1000, name


def test_ci_builds_the_docs_strictly_with_the_documented_command():
    command = "python -m sphinx -W --keep-going"
    ci = (ROOT / ".ci" / "run").read_text()
    assert f"{command} -q docs docs/_build/html" in ci
    assert '".[test,docs]"' in ci and "graphviz" in ci
    install = (DOCS / "guide" / "install.md").read_text()
    assert f'pip install -e ".[docs]" && {command} docs docs/_build/html' in install
