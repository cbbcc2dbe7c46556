"""The package's shape, as the README's picture states it: every module with its line
count (none over 450), and every import that runs back up the layering (none).

Run ``pytest tests/test_layout.py -s`` to print the module table and the import graph.
The layers, lowest first; a module may import its own layer and those below it,
never one above (imports inside functions count too: a late import is still a
dependency). ``flexctrl/__init__.py`` is the curated API over all of them (except the
paper, which it loads lazily); ``flexctrl.paper`` is a worked example on the public
API, and only the CLI (and the API's lazy attribute) may import it.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "flexctrl"
MAX_LINES = 450

#: (layer name, module prefixes), lowest first
LAYERS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("infrastructure", ("flexctrl.errors", "flexctrl._atomic", "flexctrl._checks",
                        "flexctrl._compat", "flexctrl._impulse", "flexctrl._warn",
                        "flexctrl.native")),
    ("model", ("flexctrl.model",)),
    ("vocabulary", ("flexctrl.sim.profiles", "flexctrl.sim.signals")),
    ("tasks", ("flexctrl.tasks",)),
    ("solvers", ("flexctrl.solvers",)),
    ("controllers", ("flexctrl.controllers",)),
    ("simulation", ("flexctrl.sim",)),
    ("analysis", ("flexctrl.analysis",)),
    ("studies and views", ("flexctrl.studies", "flexctrl.views")),
    ("paper", ("flexctrl.paper",)),
    ("cli", ("flexctrl.cli",)),
)


def module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def modules() -> dict[str, Path]:
    return {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def layer_of(module: str) -> int | None:
    """The layer index of ``module`` (the longest matching prefix wins, so that
    ``flexctrl.sim.signals`` is vocabulary and ``flexctrl.sim.plant`` simulation)."""
    best, index = -1, None
    for i, (_, prefixes) in enumerate(LAYERS):
        for prefix in prefixes:
            if (module == prefix or module.startswith(prefix + ".")) and len(prefix) > best:
                best, index = len(prefix), i
    return index


def imports(module: str, path: Path, known: set[str]) -> set[str]:
    """The flexctrl modules ``module`` imports (``from .. import x`` of a submodule
    counts as importing that submodule)."""
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                target = ".".join([*base, *([node.module] if node.module else [])])
            else:
                target = node.module or ""
            if not target.startswith("flexctrl"):
                continue
            subs = {f"{target}.{a.name}" for a in node.names} & known
            out |= subs or {target}
        elif isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.startswith("flexctrl")}
    return out


def import_graph() -> dict[str, set[str]]:
    found = modules()
    return {m: imports(m, p, set(found)) for m, p in found.items()}


def upward_edges() -> list[str]:
    edges = []
    for module, targets in import_graph().items():
        if module == "flexctrl":
            continue
        mine = layer_of(module)
        for target in sorted(targets):
            theirs = layer_of(target)
            if target == "flexctrl" and mine != len(LAYERS) - 1:  # the CLI may read it
                edges.append(f"{module} -> flexctrl (the API facade imports everything)")
            elif theirs is not None and mine is not None and theirs > mine:
                edges.append(f"{module} ({LAYERS[mine][0]}) -> {target} ({LAYERS[theirs][0]})")
    return edges


def test_every_module_has_a_layer():
    unplaced = [m for m in modules() if m != "flexctrl" and layer_of(m) is None]
    assert not unplaced, f"modules in no layer of LAYERS: {unplaced}"


def test_no_module_is_over_450_lines(capsys):
    counts = {m: len(p.read_text().splitlines()) for m, p in modules().items()}
    with capsys.disabled():
        print("\n" + "\n".join(f"{n:5d}  {m}" for m, n in sorted(counts.items())))
    over = {m: n for m, n in counts.items() if n > MAX_LINES}
    assert not over, f"modules over {MAX_LINES} lines: {over}"


def test_no_import_runs_back_up_the_layering(capsys):
    with capsys.disabled():
        for module, targets in sorted(import_graph().items()):
            print(f"{module} -> {', '.join(sorted(targets)) or '-'}")
    edges = upward_edges()
    assert not edges, "imports that run back up the layering:\n" + "\n".join(edges)


def test_the_layering_check_sees_an_upward_import(tmp_path):
    # the check itself can fail: a model module importing a controller is an upward edge
    path = tmp_path / "robot.py"
    path.write_text("from ..controllers import PIVS\n")
    found = imports("flexctrl.model.robot", path, {"flexctrl.controllers"})
    assert found == {"flexctrl.controllers"}
    assert layer_of("flexctrl.controllers") > layer_of("flexctrl.model.robot")


@pytest.mark.parametrize("module", ["flexctrl.model", "flexctrl.tasks", "flexctrl.solvers",
                                    "flexctrl.controllers", "flexctrl.sim", "flexctrl.analysis",
                                    "flexctrl.studies", "flexctrl.views"])
def test_the_library_never_imports_the_paper(module):
    graph = import_graph()
    users = sorted(m for m, targets in graph.items()
                   if (m == module or m.startswith(module + "."))
                   and any(t == "flexctrl.paper" or t.startswith("flexctrl.paper.")
                           for t in targets))
    assert not users, f"library modules importing flexctrl.paper: {users}"
