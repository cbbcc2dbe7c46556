"""The README's Python example runs as printed."""

from __future__ import annotations

import re
from pathlib import Path

README = Path(__file__).resolve().parent.parent / "README.md"


def python_blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)


def test_readme_python_examples_run(tmp_path, monkeypatch, capsys):
    blocks = python_blocks()
    assert blocks, "the README has no Python example"
    monkeypatch.chdir(tmp_path)
    for code in blocks:
        exec(compile(code, str(README), "exec"), {"__name__": "__readme__"})
    out = capsys.readouterr().out
    assert out.startswith("completed")
    assert (tmp_path / "pfvs.npz").exists()


def test_readme_quick_start_commands_are_the_ci_commands():
    text = README.read_text()
    ci = (README.parent / ".ci" / "run").read_text()
    assert 'pip install -e ".[dev]" && flexctrl reproduce' in text
    assert 'pip install -e ".[dev]" && pytest' in text
    assert 'pip install -e ".[dev]" && pytest' in ci


def test_readme_docs_command_is_the_ci_command():
    docs = ('pip install -e ".[dev,docs]" && '
            "python -m sphinx -W --keep-going -b html docs docs/_build/html")
    assert docs in README.read_text()
    assert docs in (README.parent / ".ci" / "run").read_text()
