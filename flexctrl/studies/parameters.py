"""A parameter a sweep may vary, and the check that turns a spec's value into its type."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError


@dataclass(frozen=True)
class Parameter:
    """One parameter a sweep may vary.

    Attributes:
        name: as written in a spec and in the CSV header.
        kind: ``float``, ``int`` or ``str``.
        default: the paper's value (or the neutral one).
        unit: for axis labels (``""``: dimensionless).
        doc: what it is.
        choices: allowed values of a ``str`` parameter.
    """

    name: str
    kind: type
    default: float | int | str
    unit: str
    doc: str
    choices: tuple[str, ...] = ()


def coerce_in(parameters: dict[str, Parameter], name: str, value) -> float | int | str:
    """``value`` as the type of parameter ``name`` of the table ``parameters`` (a
    scenario's :data:`PARAMETERS`), or an :class:`InputError` naming the parameter and
    the problem."""
    if name not in parameters:
        raise InputError(f"unknown parameter {name!r}; the parameters are "
                         f"{', '.join(parameters)}")
    p = parameters[name]
    if p.kind is str:
        if not isinstance(value, str):
            raise InputError(f"parameter {name!r} must be a string, got {value!r}")
        if p.choices and value not in p.choices:
            raise InputError(f"parameter {name!r} must be one of {', '.join(p.choices)}; "
                             f"got {value!r}")
        return value
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InputError(f"parameter {name!r} must be a number, got {value!r}")
    if p.kind is int:
        if float(value) != int(value):
            raise InputError(f"parameter {name!r} must be a whole number, got {value!r}")
        return int(value)
    value = float(value)
    if math.isnan(value):
        raise InputError(f"parameter {name!r} is NaN")
    return value
