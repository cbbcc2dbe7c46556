"""flexctrl's C++ core: the hot paths of a control period without their Python glue.

* ``Rk4Core``, the RK4 step of :class:`~flexctrl.sim.plant.PinocchioPlant` (the same
  arithmetic around the same Pinocchio ABA), with the acceleration at the step's end.
* ``StateKernel``, what :class:`~flexctrl.state.RobotState` reads from Pinocchio at one
  state (``computeAllTerms``, the end-tip frame's Jacobian, placement and classical
  acceleration, the centres of mass) in one call, packed into one vector.
* ``HierarchySolver``, the per-step work of
  :class:`~flexctrl.solvers.HierarchicalSolver` (the levels' solves, metrics, indices
  and fractions met), used by it where available.
* ``VSStack``, a generic VS controller's whole control period (the state, the tasks, the
  hierarchical solve, Eq. (12) and the logs) in one call, used after a run's first step
  where every task allows (:mod:`flexctrl.controllers.fused`).

They live in ``cpp/*.cpp`` and are compiled when flexctrl is installed (``pip install``:
scikit-build-core runs ``CMakeLists.txt``, which links the extension ``flexctrl._cpp``
against Pinocchio and eigenpy through the CMake packages of the ``pin`` wheel) - never
inside a library call. Where it was not built (no C++ compiler at install time) or
cannot be loaded, the Python code runs instead and says so once (a
:class:`NativeCoreWarning`); ``FLEXCTRL_NATIVE=0`` turns it off.

The extension links Pinocchio's and eigenpy's libraries, whose ABI changes between
versions under the same file names; the versions it was built against are recorded
(``flexctrl._cpp_build``) and a core built against others than those installed is
refused with a message saying which, before it is loaded (loading it could crash).
"""

from __future__ import annotations

import importlib
import importlib.metadata
import os
import warnings
from types import ModuleType

MODULE_NAME = "flexctrl._cpp"


class NativeCoreWarning(UserWarning):
    """The C++ core is unavailable (not built, or built against other versions); the
    Python code runs instead."""


_loaded: ModuleType | None = None
_failure: str | None = None

#: how to build the core again against what is installed now
REBUILD = ('reinstall flexctrl with a C++ compiler to build it against the installed ones: '
           'pip install --no-build-isolation -e . (needs scikit-build-core, cmeel-eigen and '
           'cmeel-urdfdom-headers installed), or pip install --force-reinstall -e .')


def enabled() -> bool:
    """Whether the C++ core may be used (``FLEXCTRL_NATIVE`` is not ``0``/``false``/
    ``no``/``off``)."""
    return os.environ.get("FLEXCTRL_NATIVE", "1").strip().lower() not in ("0", "false", "no",
                                                                           "off")


def _version(distribution: str) -> str | None:
    try:
        return importlib.metadata.version(distribution)
    except importlib.metadata.PackageNotFoundError:
        return None


def installed_versions() -> dict[str, str | None]:
    """The versions of what the core links, as installed now (None: not found)."""
    import eigenpy
    import numpy
    import pinocchio

    return {"Pinocchio": pinocchio.__version__, "eigenpy": eigenpy.__version__,
            "NumPy": numpy.__version__, "Boost": _version("cmeel-boost")}


def built_versions() -> dict[str, str] | None:
    """The versions the core was built against, or None if it was not built."""
    try:
        build = importlib.import_module("flexctrl._cpp_build")
    except ImportError:
        return None
    return {"Pinocchio": build.PINOCCHIO, "eigenpy": build.EIGENPY, "NumPy": build.NUMPY,
            "Boost": build.BOOST}


def mismatch(built: dict[str, str], installed: dict[str, str | None]) -> str | None:
    """Why a core built against ``built`` must not be loaded under ``installed`` (None
    if it may): Pinocchio, eigenpy and Boost must be the same versions, NumPy the same
    major version (its C ABI is kept within one)."""
    wrong = []
    for name, version in built.items():
        now = installed.get(name)
        if now is None and name == "Boost":
            continue  # a Boost not from the cmeel wheel: its version is not recorded
        same = (str(now).split(".")[0] == version.split(".")[0]) if name == "NumPy" \
            else now == version
        if not same:
            wrong.append(f"{name} {version} (installed: {now})")
    if not wrong:
        return None
    return (f"flexctrl's C++ core was built against {', '.join(wrong)}; it is not loaded "
            f"(its libraries' ABI differs between versions): {REBUILD}")


def _fail(message: str) -> None:
    global _failure
    _failure = message
    # reported as flexctrl's, not as a line deep inside it
    warnings.warn_explicit(
        f"flexctrl's C++ core is unavailable, the Python code runs instead (same results, "
        f"slower; FLEXCTRL_NATIVE=0 chooses it without this warning): {message}",
        NativeCoreWarning, filename="flexctrl", lineno=0, module="flexctrl.native")


def load() -> ModuleType | None:
    """The core's module, or None (with one :class:`NativeCoreWarning` per process
    saying why) when it was not built, was built against other versions, cannot be
    loaded, or ``FLEXCTRL_NATIVE=0``."""
    global _loaded
    if _loaded is not None:
        return _loaded
    if not enabled() or _failure is not None:
        return None
    built = built_versions()
    if built is None:
        _fail("it was not built when flexctrl was installed (no C++ compiler then, or "
              "FLEXCTRL_NATIVE=0 at install time); " + REBUILD)
        return None
    why = mismatch(built, installed_versions())
    if why is not None:
        _fail(why)
        return None
    try:
        module = importlib.import_module(MODULE_NAME)
    except ImportError as exc:
        _fail(f"it cannot be loaded ({type(exc).__name__}: {exc}); {REBUILD}")
        return None
    _loaded = module
    return module


def failure() -> str | None:
    """Why :func:`load` returned None in this process, if it did."""
    return _failure
