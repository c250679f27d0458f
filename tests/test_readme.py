"""The README's Python examples run as written, and its test command is the one CI runs."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
README = (ROOT / "README.md").read_text()


def test_python_examples_run():
    blocks = re.findall(r"```python\n(.*?)```", README, re.DOTALL)
    assert len(blocks) >= 2
    for block in blocks:
        namespace = {}
        exec(compile(block, "README.md", "exec"), namespace)  # noqa: S102
    assert abs(namespace["result"].metrics["steady_contact_force_N"] - 10.0) < 0.2


def test_ci_runs_the_readme_test_command():
    command = "python -m pytest -q -n auto"
    assert f'pip install -e ".[test]" && {command}' in README
    assert f"\n{command}\n" in (ROOT / ".ci" / "run").read_text()


def test_every_config_key_and_metric_is_explained():
    from drake_control import ScenarioConfig
    from drake_control.scenarios.keys import ALIASES, _walk
    from drake_control.scenarios.results import METRICS

    for key, _ in _walk(ScenarioConfig):
        if not key.startswith(("simulation.plant.", "simulation.simulator.")):
            assert f"| `{key}` |" in README, key
    for old, (new, _) in ALIASES.items():
        assert f"| `{old}` | `{new}` |" in README, old
    for name in METRICS:
        assert f"| `{name}` |" in README, name


def test_the_yaml_example_loads(tmp_path):
    from drake_control import load_scenario_file

    (block,) = re.findall(r"```yaml\n(.*?)```", README, re.DOTALL)
    path = tmp_path / "example.yaml"
    path.write_text(block)
    config = load_scenario_file(str(path))
    assert config.controller == "force-parallel" and config.wall.offset == 0.02


def _table_rows(text: str, first_law: str) -> list[list[str]]:
    """The rows of the Markdown table whose first row starts with `first_law`."""
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(f"| {first_law} |"))
    rows = []
    for line in lines[start:]:
        if not line.startswith("|"):
            break
        rows.append([cell.strip() for cell in line.strip("|").split("|")])
    return rows


def test_the_joint_table_is_what_compare_prints(capsys):
    """The README's joint-space table, regenerated: every number but the
    machine-dependent real-time factor is what `drake-control compare joint` prints."""
    from drake_control.cli import main

    assert main(["compare", "joint", "--quiet"]) == 0
    printed = _table_rows(capsys.readouterr().out, "joint-pd")
    documented = _table_rows(README, "joint-pd")
    assert len(printed) == len(documented) == 4
    for ours, theirs in zip(printed, documented, strict=True):
        assert ours[:-1] == theirs[:-1], (ours, theirs)
