"""Sphinx configuration of flexctrl's documentation (docs/).

Build: ``python -m sphinx -W --keep-going -b html docs docs/_build/html``. Nothing here uses
the network: intersphinx is off (no inventories are fetched) and the notebooks run locally.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # document this checkout's flexctrl, not an installed one
# ... and the notebooks' kernels import the same one (they inherit the environment)
os.environ["PYTHONPATH"] = os.pathsep.join(
    [str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])])

import flexctrl  # noqa: E402

project = "flexctrl"
author = "flexctrl developers"
copyright = "flexctrl developers"
release = version = flexctrl.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
    "sphinx.ext.intersphinx",
    "myst_nb",
]
# MathJax from the package's own copy where sphinx-mathjax-offline is installed (the docs
# extra installs it), so the equations render without the network; else from its CDN.
try:
    import importlib

    importlib.import_module("sphinx-mathjax-offline")
    extensions.append("sphinx-mathjax-offline")
except ImportError:
    pass

# No network: intersphinx stays on for its roles but with no inventories to fetch.
intersphinx_mapping: dict = {}

source_suffix = {".rst": "restructuredtext", ".md": "myst-nb", ".ipynb": "myst-nb"}
exclude_patterns = ["_build", "figures", "**/.ipynb_checkpoints"]
templates_path = ["_templates"]

# --- autodoc / autosummary / napoleon (Google-style docstrings with Args:) ---
autosummary_generate = True  # stubs into docs/api/generated/ (gitignored), at build time
autosummary_imported_members = False
# `python -m flexctrl.cli` runs the command line on import: never imported here
autosummary_mock_imports = ["flexctrl.cli.__main__"]
autodoc_default_options = {"members": True, "show-inheritance": True}
autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_typehints_format = "short"
# numpy's ArrayLike by its name, not the union it stands for
autodoc_type_aliases = {"ArrayLike": "numpy.typing.ArrayLike", "Target": "Target", "Force": "Force"}
autodoc_preserve_defaults = True
autodoc_warningiserror = True
napoleon_google_docstring = True
napoleon_numpy_docstring = False
napoleon_use_rtype = False
napoleon_attr_annotations = True
napoleon_use_ivar = True  # a class's Attributes: section, not a second description
add_module_names = False
# Cross-references are not checked (nitpicky off): docstrings name numpy, Pinocchio and
# typing objects that have no inventory here without the network.
nitpicky = False
# ... and a short name that two classes share (``q`` of Plant and of PinocchioPlant, which
# inherits it) is not an error: the link goes to the first. Every other warning is one.
suppress_warnings = ["ref.python"]


def _documented_at_shorter_paths() -> dict[str, list[tuple[str, str]]]:
    """Each object is documented once, at its shortest public path: ``flexctrl.PIVS``, not
    also ``flexctrl.controllers.PIVS`` and ``flexctrl.controllers.prioritized.PIVS`` (one
    target per name, so cross-references are unambiguous). For each public module, the
    names it holds that a shorter module exports (``__all__``), with that location."""
    import importlib
    import pkgutil
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        names = ["flexctrl"] + [m.name for m in pkgutil.walk_packages(flexctrl.__path__,
                                                                     "flexctrl.")
                                if not any(p.startswith("_") for p in m.name.split("."))]
        modules = {name: importlib.import_module(name) for name in names}
        exports: dict[tuple[str, int], str] = {}
        for name in sorted(names, key=lambda n: (n.count("."), n)):
            module = modules[name]
            for attr in getattr(module, "__all__", ()):
                obj = getattr(module, attr)
                exports.setdefault((attr, id(obj)), f"{name}.{attr}")
        elsewhere: dict[str, list[tuple[str, str]]] = {}
        for name, module in modules.items():
            for attr, obj in vars(module).items():
                if attr.startswith("_"):
                    continue
                canonical = exports.get((attr, id(obj)))
                if canonical is not None and canonical != f"{name}.{attr}":
                    own = getattr(obj, "__module__", None) == name or attr in getattr(
                        module, "__all__", ())
                    elsewhere.setdefault(name, []).append((attr, canonical, own))
        # a module shadowed by a name its package exports (flexctrl.cli.main is the
        # function): autosummary cannot name it, its public names are on the package's page
        shadowed = sorted(name for name in names if name in exports.values())
    return elsewhere, shadowed


def _public_bases(app, name, obj, options, bases: list) -> None:
    """Show a class's public bases: a private base (``_PrioritizedVS``) is replaced by
    its own bases, its members being shown on the class's page (inherited members)."""
    i = 0
    while i < len(bases):
        if bases[i].__name__.startswith("_"):
            bases[i:i + 1] = [b for b in bases[i].__bases__ if b not in bases]
        else:
            i += 1


def setup(app) -> None:
    app.connect("autodoc-process-bases", _public_bases)


_elsewhere, _shadowed = _documented_at_shorter_paths()
autosummary_context = {"elsewhere": _elsewhere, "shadowed": _shadowed}

# --- notebooks (myst-nb): executed at build time, cached between builds ---
# notebooks/ is outside the source folder: a copy goes to docs/notebooks/ (gitignored),
# rewritten only when a notebook changed (so Sphinx does not re-read it every build).
import shutil  # noqa: E402

_NOTEBOOKS = ROOT / "docs" / "notebooks"
_NOTEBOOKS.mkdir(exist_ok=True)
for _source in sorted((ROOT / "notebooks").glob("*.ipynb")):
    _copy = _NOTEBOOKS / _source.name
    if not _copy.exists() or _copy.read_bytes() != _source.read_bytes():
        shutil.copyfile(_source, _copy)
for _copy in _NOTEBOOKS.glob("*.ipynb"):  # a notebook removed from notebooks/
    if not (ROOT / "notebooks" / _copy.name).exists():
        _copy.unlink()

# The notebooks run at full size (their default; about 45 s for the first five on 2 cores);
# FLEXCTRL_NOTEBOOK_QUICK=1 in the environment builds them in the test suite's quick mode.
nb_execution_mode = "cache"
nb_execution_cache_path = str(ROOT / "docs" / "_build" / ".jupyter_cache")
nb_execution_timeout = 600
nb_execution_in_temp = True  # what a notebook writes stays out of docs/
nb_execution_raise_on_error = True
nb_execution_show_tb = True
nb_kernel_rgx_aliases = {".*": "python3"}
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence"]
myst_heading_anchors = 3

# Objects are not toctree entries: with them (Sphinx's default) every method of every page
# enters the navigation tree furo renders on each page, and the build takes twice as long.
toc_object_entries = False

# --- HTML ---
html_theme = "furo"
html_title = f"flexctrl {release}"
html_static_path: list[str] = []
html_show_sourcelink = False
