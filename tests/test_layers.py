"""The package's layers: each folder imports only from those below it, no module
imports the package face, and no two modules import each other (directly or
around a circle). Read from the code's own import statements."""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "drake_control"
LAYERS = (
    "errors",
    "_moved",
    "_systems",
    "kinematics",
    "references",
    "controllers",
    "robots",
    "sensors",
    "scenarios",
    "analysis",
    "reports",
    "live",
    "cli",
)
"""From the bottom: a module may import its own layer's and the ones before."""


def _modules() -> dict[str, Path]:
    return {
        ".".join(("drake_control", *path.relative_to(PACKAGE).with_suffix("").parts)): path
        for path in PACKAGE.rglob("*.py")
    }


def _imports(path: Path) -> set[str]:
    """The drake_control modules `path` imports (any import statement)."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            modules = _modules()
            for alias in node.names:
                child = f"{node.module}.{alias.name}"
                names.add(child if child in modules else node.module)
    return {name for name in names if name.split(".")[0] == "drake_control"}


def _layer(module: str) -> int:
    return LAYERS.index(module.split(".")[1].removesuffix(".py"))


def _is_face(module: str) -> bool:
    return module == "drake_control" or module.endswith(".__init__")


def test_every_folder_and_module_has_a_layer():
    for module in _modules():
        if module != "drake_control.__init__":
            _layer(module)  # raises ValueError for a module outside the layers


@pytest.mark.parametrize("module", sorted(m for m in _modules() if not _is_face(m)))
def test_a_module_imports_only_its_layer_and_those_below(module):
    path = _modules()[module]
    for imported in _imports(path):
        assert imported != "drake_control", f"{module} imports the package face"
        assert _layer(imported) <= _layer(module), f"{module} imports {imported}, above it"


def test_no_modules_import_each_other_around_a_circle():
    modules = _modules()
    graph = {
        module: {
            m if m in modules else f"{m}.__init__"
            for m in _imports(path)
            if (m in modules or f"{m}.__init__" in modules)
        }
        for module, path in modules.items()
        if module != "drake_control.__init__"
    }
    state: dict[str, int] = {}

    def visit(module, trail):
        if state.get(module) == 2:
            return
        assert state.get(module) != 1, "import circle: " + " -> ".join([*trail, module])
        state[module] = 1
        for imported in sorted(graph.get(module, ())):
            visit(imported, [*trail, module])
        state[module] = 2

    for module in sorted(graph):
        visit(module, [])


def test_the_wheel_lists_every_subpackage():
    """pyproject.toml lists the packages (the model files' folder lies outside
    drake_control/, so no finder is used): every subpackage must be there."""
    tomllib = pytest.importorskip("tomllib")  # Python 3.11 on
    pyproject = tomllib.loads((PACKAGE.parent / "pyproject.toml").read_text())
    listed = set(pyproject["tool"]["setuptools"]["packages"])
    found = {
        ".".join(("drake_control", *init.parent.relative_to(PACKAGE).parts))
        for init in PACKAGE.rglob("__init__.py")
    }
    assert found - listed == set(), "add these to [tool.setuptools] packages"
    assert listed - found == {"drake_control.model_files"}
