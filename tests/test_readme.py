"""Docs that run: every ```python block of the README is executed."""

import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_python_examples_run(capsys):
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
    assert blocks, "the README has a Python example"
    for block in blocks:
        exec(compile(block, str(README), "exec"), {})
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "reliable"  # the Motorcycle pair's verdict (not "unreliable", not "weak")
    assert "True ()" in lines  # estimate_pose on the synthetic scene: a model, no warnings
    assert lines[-1].endswith(" True")  # the report is under 3 MB
