"""Warnings attributed to the user's code: the first frame outside the flexctrl package
(a controller's first-step warning is raised deep inside the simulator's loop)."""

from __future__ import annotations

import sys
import warnings
from pathlib import Path
from types import FrameType

_PACKAGE = str(Path(__file__).resolve().parent)


def warn_outside(message: str, category: type[Warning]) -> None:
    """``warnings.warn(message, category)`` with the stack level of the first caller
    outside flexctrl (so the warning names the user's line, and a filter on the user's
    module applies)."""
    level = 2  # warnings.warn counts warn_outside itself as 1
    frame: FrameType | None = sys._getframe(1)
    while frame is not None and str(Path(frame.f_code.co_filename).resolve()).startswith(
            _PACKAGE):
        frame = frame.f_back
        level += 1
    warnings.warn(message, category, stacklevel=level)
