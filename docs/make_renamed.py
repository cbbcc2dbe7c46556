"""Writes docs/renamed.md from flexctrl._compat (MOVED_MODULES, MOVED_NAMES); run from the
repository root after a rename: ``python docs/make_renamed.py`` (tests/test_docs.py checks
that the page and the tables agree)."""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from flexctrl import _compat  # noqa: E402

HEAD = """# Renamed modules and names

The package was laid out anew (issue 16: model, views, cli and paper packages). The old module
paths and names still work for one release, each with a `DeprecationWarning` that names the new
one (`flexctrl._compat`: `MOVED_MODULES`, `MOVED_NAMES`; `python docs/make_renamed.py` writes
this page from them and `tests/test_docs.py` keeps the two equal). The paper's laws are now
constructors: `PIVS(robot, beta_max=..., **PAPER_LAW)` is `PIVS.paper(robot, **PAPER_GAINS)`
(`from flexctrl.paper import PAPER_GAINS`; the old spelling still works, with a warning), and
`PFVS(robot, posture=None)` (which selected Eq. (15)'s `B^+`) is `PFVS.paper(robot, ...)`.
One name per argument: PFVS's end-tip directions are `directions`, as for PIVS and RLVS
(`plane=` still works, with a warning).
"""


def page() -> str:
    modules = [f"| `{old}` | {{py:mod}}`{new}` |" for old, new in _compat.MOVED_MODULES.items()]
    names = []
    for module, moved in _compat.MOVED_NAMES.items():
        for old, where in moved.items():
            target, _, new = where.partition(":")
            names.append(f"| `{module}.{old}` | {{py:obj}}`{target}.{new or old}` |")
    return "\n".join([HEAD, "## Modules", "", "| old module | now |", "|---|---|", *modules, "",
                      "## Names", "", "| old name | now |", "|---|---|", *names, ""])


if __name__ == "__main__":
    (ROOT / "docs" / "renamed.md").write_text(page())
