"""The paper's simulation set-ups (Sec. 5), as data."""

from __future__ import annotations

import numpy as np

from .profiles import Impulse
from .robot import FlexibleBaseRobot

#: Initial arm configuration of every simulation of Sec. 5, deg: a dynamic singularity.
PAPER_Q0_DEG = (45.0, 45.0, 45.0)


def paper_initial_configuration(robot: FlexibleBaseRobot) -> np.ndarray:
    """Full configuration of Sec. 5: base at rest, arm at q = [45 45 45] deg."""
    return robot.configuration(np.deg2rad(PAPER_Q0_DEG))


def paper_impulse(magnitude: float = 3.0, direction: float = 1.0) -> Impulse:
    """The base disturbance of Sec. 5: 3 N for 50 ms from t = 1 s (0.15 N s), along
    ``direction`` (+1: +x)."""
    return Impulse(magnitude=magnitude, start=1.0, duration=0.05, direction=(direction,))
