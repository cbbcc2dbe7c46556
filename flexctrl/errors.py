"""The errors flexctrl raises at its API boundary.

Every check on user input happens where the input enters flexctrl, so a mistake
surfaces as one of these, naming the problem, and never as a NaN or a traceback
from inside Pinocchio.
"""

from __future__ import annotations


class FlexctrlError(Exception):
    """Base class of every error flexctrl raises on purpose."""


class ModelError(FlexctrlError, ValueError):
    """A robot description that cannot be used: a URDF that is missing or does
    not parse, a joint or frame that is not there, a base that is not at the root."""


class InputError(FlexctrlError, ValueError):
    """An argument of the wrong shape, sign or value, or a non-finite number."""


class DivergedError(FlexctrlError, RuntimeError):
    """A simulation that left its bounds, raised only when asked for
    (``simulate(..., on_divergence="raise")``)."""
