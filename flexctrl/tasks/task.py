"""What every task gives a solver: rows over the arm's joint accelerations, a
drift and a reference, such that the task reads

.. math::

    \\text{rows}\\, \\ddot q = \\text{reference} - \\text{drift}.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import NamedTuple

import numpy as np

from ..model.state import RobotState

_IDENTITIES: dict[int, np.ndarray] = {}


def identity_rows(n: int) -> np.ndarray:
    """The n x n identity, one read-only instance per size: a task whose rows are the
    identity (a posture) returns it, and solvers recognize it by identity (``is``)."""
    eye = _IDENTITIES.get(n)
    if eye is None:
        eye = np.eye(n)
        eye.flags.writeable = False
        _IDENTITIES[n] = eye
    return eye


def same_arithmetic(task: object, base: type, methods: tuple[str, ...]) -> bool:
    """Whether ``task``'s class takes every one of ``methods`` from ``base`` unchanged: a
    subclass that overrides one of them has its own arithmetic, which a compiled step
    written for ``base`` (:meth:`Task.compiled_spec`) does not reproduce."""
    cls = type(task)
    return all(getattr(cls, name) is getattr(base, name) for name in methods)


class TaskRows(NamedTuple):
    """One task evaluated at one state and time.

    Attributes:
        name: the task's name (for logs and errors).
        rows: matrix over the arm joint accelerations (m x n).
        drift: the part of the task quantity that does not depend on
            :math:`\\ddot q` (m,).
        reference: the desired value of the task quantity (m,).
        error: the task's tracking error where it has one (e.g. the end-tip
            position error, m), else None; for logs, never used by solvers.
        metric: where a solver cannot meet the task exactly (least squares, damping),
            the weight L of its residual, :math:`\\lVert L(\\text{rows}\\,\\ddot q -
            \\text{rhs})\\rVert` (m x m), or None for rows of unit length. The
            imposed-force task gives :math:`G_b^{-1/2}`, which keeps what is realized of
            its damping a dissipative force.
    """

    name: str
    rows: np.ndarray
    drift: np.ndarray
    reference: np.ndarray
    error: np.ndarray | None = None
    metric: np.ndarray | None = None

    @property
    def rhs(self) -> np.ndarray:
        """``reference - drift``: what ``rows @ qdd`` must equal."""
        return self.reference - self.drift

    @property
    def dimension(self) -> int:
        """Number of rows m."""
        return self.rows.shape[0]


class Task(ABC):
    """A task on the arm's joint accelerations.

    Subclasses define :meth:`rows`, :meth:`drift` and :meth:`reference`, each reading
    a :class:`RobotState` (never calling Pinocchio), and ``dimension``.
    """

    name: str = "task"
    dimension: int

    @abstractmethod
    def rows(self, state: RobotState) -> np.ndarray:
        """Task matrix (dimension x n)."""

    @abstractmethod
    def drift(self, state: RobotState) -> np.ndarray:
        """Terms independent of the joint accelerations (dimension,)."""

    @abstractmethod
    def reference(self, state: RobotState, t: float) -> np.ndarray:
        """Desired task quantity at time ``t`` (dimension,)."""

    def reset(self, state0: RobotState | None = None) -> None:  # noqa: B027 - optional hook
        """Forget what was latched from an earlier run (called by the controller's
        ``reset``); with ``state0``, latch what the task takes from the start of a run
        (a target held, a static load) from it now. A task that latches nothing (most)
        ignores it. Without a ``state0`` a task latches at the first state it reads."""

    def evaluate(self, state: RobotState, t: float) -> TaskRows:
        """Rows, drift and reference at ``state`` and ``t``."""
        return TaskRows(self.name, self.rows(state), self.drift(state), self.reference(state, t))

    def compiled_spec(self) -> dict | None:
        """What the compiled VS step (:mod:`flexctrl.controllers.fused`) needs to evaluate
        this task in C++: its kind and its parameters as latched now (after the run's
        first state), or None where its per-step arithmetic needs Python (the default:
        a task of a user's own runs on the Python path)."""
        return None

    def describe(self) -> dict:
        """A JSON-serializable description for result metadata."""
        return {"type": type(self).__name__, "name": self.name}
