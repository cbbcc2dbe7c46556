"""The scenario kinds a sweep spec can describe, one engine for all:

* ``robot`` - any arm on a compliant mount beside its references
  (:mod:`~flexctrl.studies.arms`);
* ``paper`` - the paper's robot and Sec. 5.1 set-up (:mod:`flexctrl.paper.sweeps`),
  registered by ``import flexctrl.paper`` (:func:`register_kind`: any scenario can be).

A spec is a robot study when its ``[sweep]`` says ``scenario = "robot"`` or when it
sets a parameter only robot studies have (``arm``, ``mount``, ``posture``, ...)
anywhere; otherwise a paper study.
"""

from __future__ import annotations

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
        parameters: name -> :class:`~flexctrl.studies.scenario.Parameter`, CSV order.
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
#: The scenario kinds, by the name ``[sweep] scenario`` takes: ``robot`` here, others
#: by :func:`register_kind` (``import flexctrl.paper`` registers ``paper``).
KINDS: dict[str, ScenarioKind] = {"robot": ROBOT}
#: The kind of a spec that names none and sets no robot-only parameter.
DEFAULT_KIND = "paper"


def register_kind(kind: ScenarioKind) -> None:
    """Make ``kind`` known to specs (``[sweep] scenario = kind.name``) and to the engine."""
    KINDS[kind.name] = kind


def kind_of(name: str) -> ScenarioKind:
    """The kind called ``name``, or an :class:`InputError` listing the kinds."""
    if name not in KINDS:
        hint = (" (the paper's scenario is registered by `import flexctrl.paper`)"
                if name == DEFAULT_KIND else "")
        raise InputError(f"unknown scenario {name!r}; the scenarios are {', '.join(KINDS)}"
                         f"{hint}")
    return KINDS[name]
