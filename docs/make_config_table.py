"""Prints the configuration keys as Markdown tables (the docs build includes them):
every key of a ScenarioConfig with its default and its field's docstring, then
today's flat keys and the nested keys they stand for.

`python docs/make_config_table.py` (`--metrics`: the metrics table)
"""

import ast
import dataclasses
import inspect
import sys
import textwrap
import typing

from drake_control.scenarios.config import ScenarioConfig
from drake_control.scenarios.keys import ALIASES, _walk


def field_docs(kind) -> dict[str, str]:
    """The docstring under each field of the dataclass `kind` (its source)."""
    tree = ast.parse(textwrap.dedent(inspect.getsource(kind)))
    body = tree.body[0].body
    docs = {}
    for node, following in zip(body, body[1:] + [None], strict=True):
        if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            if (
                isinstance(following, ast.Expr)
                and isinstance(following.value, ast.Constant)
                and isinstance(following.value.value, str)
            ):
                docs[node.target.id] = " ".join(following.value.value.split())
    return docs


def default(kind, name: str) -> str:
    for field in dataclasses.fields(kind):
        if field.name == name:
            if field.default is not dataclasses.MISSING:
                return repr(field.default).replace("'", '"') if field.default != "" else '""'
            return repr(field.default_factory()) if field.default_factory is not list else "[]"
    return ""


def section_kind(key: str):
    """The dataclass of the section `key` ("" the config; None: a pydrake struct)."""
    kind = ScenarioConfig
    for name in filter(None, key.split(".")):
        kind = typing.get_type_hints(kind).get(name) if dataclasses.is_dataclass(kind) else None
    return kind if dataclasses.is_dataclass(kind) else None


def rows() -> list[str]:
    out = []
    for key, section in _walk(ScenarioConfig):
        prefix, _, name = key.rpartition(".")
        kind = section_kind(prefix)
        if section:
            doc = inspect.getdoc(section_kind(key)) or "" if section_kind(key) else ""
            if key.startswith("simulation."):
                struct = type(getattr(ScenarioConfig().simulation, name)).__name__
                doc = f"Drake's `{struct}` (its own fields)"
            out.append(f"| `{key}` | | {doc.splitlines()[0] if doc else ''} |")
            continue
        if kind is None:  # a field of a pydrake struct: Drake documents it
            continue
        out.append(f"| `{key}` | `{default(kind, name)}` | {field_docs(kind).get(name, '')} |")
    return out


def metric_rows() -> list[str]:
    """The metrics table (`drake_control.scenarios.results.METRICS`)."""
    from drake_control.scenarios.results import METRICS

    return ["| metric | meaning |", "|---|---|"] + [f"| `{k}` | {v} |" for k, v in METRICS.items()]


def main():
    if sys.argv[1:] == ["--metrics"]:
        print("\n".join(metric_rows()))
        return
    print("| key | default | meaning |\n|---|---|---|")
    print("\n".join(rows()))
    print("\n| today's flat key | the key it stands for |\n|---|---|")
    for old, (new, _) in ALIASES.items():
        print(f"| `{old}` | `{new}` |")


if __name__ == "__main__":
    main()
