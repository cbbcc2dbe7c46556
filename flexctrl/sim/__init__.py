"""Simulation: the plant's integration under a sampled controller, and its results.

``MujocoPlant`` (the ``[mujoco]`` extra) is imported on first use,
``flexctrl.sim.MujocoPlant`` or ``from flexctrl.sim.mujoco_plant import MujocoPlant``:
importing flexctrl does not import mujoco.
"""

from .plant import PinocchioPlant, Plant
from .simulate import RK4StepWarning, StateBounds, simulate
from .trajectory import CORE_KEYS, Trajectory

__all__ = ["CORE_KEYS", "PinocchioPlant", "Plant", "RK4StepWarning", "StateBounds", "Trajectory",
           "simulate"]


def __getattr__(name: str):
    if name == "MujocoPlant":
        from .mujoco_plant import MujocoPlant

        return MujocoPlant
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
