"""The scenario kinds a sweep spec can describe, one engine for all:

* ``robot`` - any arm on a compliant mount beside its references
  (:mod:`~flexctrl.studies.arms`);
* ``paper`` - the paper's robot and Sec. 5.1 set-up (:mod:`flexctrl.paper.sweeps`),
  declared as an entry point of the ``flexctrl.scenarios`` group and loaded when a spec
  names it: the library does not import the paper (any package can declare a kind
  the same way, or call :func:`register_kind`).

A spec is a robot study when its ``[sweep]`` says ``scenario = "robot"`` or when it
sets a parameter only robot studies have (``arm``, ``mount``, ``posture``, ...)
anywhere; otherwise a paper study.
"""

from __future__ import annotations

import importlib.metadata
from collections.abc import Callable
from dataclasses import dataclass

from ..errors import InputError
from . import arms, arms_run
from .parameters import Parameter


@dataclass(frozen=True)
class ScenarioKind:
    """What the engine needs of a scenario.

    Attributes:
        name: ``"paper"`` or ``"robot"``.
        parameters: name -> :class:`~flexctrl.studies.parameters.Parameter`, CSV order.
        outcome_columns: the outcome columns, CSV order.
        coerce: ``(name, value)`` -> the checked value, or an :class:`InputError`.
        complete: a parameter set -> every parameter (checked).
        row_key: a parameter set -> its 16-hex-digit key.
        run_row: a parameter set -> a row (a picklable top-level function).
        int_outcomes, str_outcomes: outcome columns read back as int / str (the rest:
            float).
    """

    name: str
    parameters: dict[str, Parameter]
    outcome_columns: tuple[str, ...]
    coerce: Callable
    complete: Callable
    row_key: Callable
    run_row: Callable
    int_outcomes: frozenset
    str_outcomes: frozenset

    @property
    def columns(self) -> tuple[str, ...]:
        """The CSV header: ``key``, the parameters, the outcomes."""
        return ("key", *self.parameters, *self.outcome_columns)


ROBOT = ScenarioKind("robot", arms.PARAMETERS, arms.OUTCOME_COLUMNS, arms.coerce,
                     arms.complete, arms.row_key, arms_run.run_row, arms.INT_OUTCOMES,
                     arms.STR_OUTCOMES)
#: The scenario kinds loaded so far, by the name ``[sweep] scenario`` takes: ``robot``
#: here; others come from the ``flexctrl.scenarios`` entry points (flexctrl's own
#: ``paper``, :data:`flexctrl.paper.sweeps.PAPER`; a package of yours can add one) or
#: from :func:`register_kind`.
KINDS: dict[str, ScenarioKind] = {"robot": ROBOT}
#: The entry-point group where packages declare scenario kinds
#: (``name = "package.module:KIND"``).
ENTRY_POINT_GROUP = "flexctrl.scenarios"
#: The kind of a spec that names none and sets no robot-only parameter.
DEFAULT_KIND = "paper"


def register_kind(kind: ScenarioKind) -> None:
    """Make ``kind`` known to specs (``[sweep] scenario = kind.name``) and to the engine."""
    KINDS[kind.name] = kind


def _entry_points() -> dict[str, importlib.metadata.EntryPoint]:
    return {e.name: e for e in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP)}


def all_kinds() -> list[ScenarioKind]:
    """Every scenario kind: those loaded and those declared by entry points."""
    return [kind_of(name) for name in sorted({*KINDS, *_entry_points()})]


def kind_of(name: str) -> ScenarioKind:
    """The kind called ``name`` (loaded from its entry point on first use), or an
    :class:`InputError` listing the kinds."""
    if name not in KINDS:
        declared = _entry_points()
        if name not in declared:
            names = sorted({*KINDS, *declared})
            raise InputError(f"unknown scenario {name!r}; the scenarios are "
                             f"{', '.join(names)}")
        kind = declared[name].load()
        if not isinstance(kind, ScenarioKind) or kind.name != name:
            raise InputError(f"the entry point {declared[name].value!r} of scenario {name!r} "
                             "is not a ScenarioKind of that name")
        register_kind(kind)
    return KINDS[name]
