"""The documentation's sources (docs/), checked without building them: every name of
``flexctrl.__all__`` has its page in the API reference, the README stays short, and the
Python examples of the guide pages run as printed."""

from __future__ import annotations

import importlib.metadata
import re
from pathlib import Path

import pytest

import flexctrl

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
API = DOCS / "api" / "flexctrl.rst"
README = ROOT / "README.md"


def autosummary_entries(text: str) -> list[str]:
    """The names listed in every ``.. autosummary::`` block of an RST text."""
    names = []
    for block in re.findall(r"^\.\. autosummary::\n((?:[ \t]+.*\n|\n)*)", text, flags=re.M):
        for line in block.splitlines():
            line = line.strip()
            if line and not line.startswith(":"):
                names.append(line)
    return names


def test_autosummary_entries_are_read():
    text = ".. autosummary::\n   :toctree: generated\n\n   PIVS\n   RLVS\n\nafter\n   x\n"
    assert autosummary_entries(text) == ["PIVS", "RLVS"]


def test_every_exported_name_has_a_page_in_the_api_reference():
    listed = autosummary_entries(API.read_text())
    missing = sorted(set(flexctrl.__all__) - set(listed))
    assert not missing, f"names of flexctrl.__all__ without a page in {API.name}: {missing}"


def test_the_api_reference_lists_only_names_flexctrl_has_once():
    # the exported names, and flexctrl.paper (an attribute imported on first use)
    listed = autosummary_entries(API.read_text())
    assert [name for name in listed if not hasattr(flexctrl, name)] == []
    assert len(listed) == len(set(listed))


def test_the_api_reference_generates_a_page_per_name():
    # the stubs are generated at build time (docs/api/generated/, gitignored)
    text = API.read_text()
    assert text.count(".. autosummary::") == text.count(":toctree: generated")
    conf = (DOCS / "conf.py").read_text()
    assert "autosummary_generate = True" in conf
    assert "intersphinx_mapping: dict = {}" in conf  # no inventories fetched: no network


def test_the_readme_is_at_most_200_lines():
    lines = README.read_text().splitlines()
    assert len(lines) <= 200, f"README.md has {len(lines)} lines"


def test_the_readme_links_to_pages_that_exist():
    links = re.findall(r"\]\((docs/[^)#]+)", README.read_text())
    assert links
    assert [link for link in links if not (ROOT / link).exists()] == []


def python_blocks(page: Path) -> list[str]:
    return re.findall(r"^```python\n(.*?)^```", page.read_text(), flags=re.S | re.M)


def run_page(page: Path, tmp_path, monkeypatch) -> None:
    blocks = python_blocks(page)
    assert blocks, f"{page.name} has no Python example"
    monkeypatch.chdir(tmp_path)
    namespace = {"__name__": "__docs__"}
    for code in blocks:
        exec(compile(code, str(page), "exec"), namespace)


def test_getting_started_example_runs(tmp_path, monkeypatch, capsys):
    run_page(DOCS / "getting_started.md", tmp_path, monkeypatch)
    assert capsys.readouterr().out.startswith("completed")
    assert (tmp_path / "pfvs.npz").exists() and (tmp_path / "pfvs.html").exists()


def test_the_controllers_page_prints_what_it_shows(tmp_path, monkeypatch, capsys):
    page = DOCS / "controllers.md"
    run_page(page, tmp_path, monkeypatch)
    shown = re.search(r"^```python\n.*?^```\n\n```text\n(.*?)^```", page.read_text(),
                      flags=re.S | re.M).group(1)
    assert capsys.readouterr().out == shown


def test_your_robot_example_runs(tmp_path, monkeypatch, capsys):
    try:  # the Panda's URDF and meshes (the dev extras install them)
        importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        pytest.skip("example-robot-data is not installed")
    run_page(DOCS / "your_robot.md", tmp_path, monkeypatch)
    assert capsys.readouterr().out.startswith("completed")
    assert (tmp_path / "panda.npz").exists() and (tmp_path / "panda_mounted.urdf").exists()


def test_the_renamed_page_lists_every_moved_module_and_name():
    from flexctrl import _compat

    text = (DOCS / "renamed.md").read_text()
    rows = set(re.findall(r"^\| `([\w.]+)` \| \{py:\w+\}`([\w.]+)` \|$", text, flags=re.M))
    expected = set(_compat.MOVED_MODULES.items())
    for module, names in _compat.MOVED_NAMES.items():
        for old, where in names.items():
            target, _, new = where.partition(":")
            expected.add((f"{module}.{old}", f"{target}.{new or old}"))
    assert rows == expected, "run: python docs/make_renamed.py"
