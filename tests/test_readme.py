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
    command = "python -m pytest -q"
    assert f'pip install -e ".[test]" && {command}' in README
    assert f"\n{command}\n" in (ROOT / ".ci" / "run").read_text()
