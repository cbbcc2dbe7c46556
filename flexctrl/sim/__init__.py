"""Simulation: the plant's integration under a sampled controller, and its results."""

from .simulate import StateBounds, simulate
from .trajectory import CORE_KEYS, Trajectory

__all__ = ["CORE_KEYS", "StateBounds", "Trajectory", "simulate"]
