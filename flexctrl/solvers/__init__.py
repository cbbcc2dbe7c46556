"""Solvers: stack task rows into ``A qdd = r`` and solve, returning a SolverResult."""

from .beta import SignedClamp
from .hierarchy import (
    DampedLevel,
    ExactLevel,
    HierarchicalSolver,
    SingularityConsistentLevel,
    singularity_index,
    stack_level,
)
from .linalg import det_adjugate, singularity_measure
from .prioritized import SingularityConsistentSolver
from .reach import ReachDirection, level_reach
from .result import SolverResult
from .stack import stack
from .stacked import StackedPseudoinverse

__all__ = [
    "DampedLevel",
    "ExactLevel",
    "HierarchicalSolver",
    "ReachDirection",
    "SignedClamp",
    "SingularityConsistentLevel",
    "SingularityConsistentSolver",
    "SolverResult",
    "StackedPseudoinverse",
    "det_adjugate",
    "level_reach",
    "singularity_index",
    "singularity_measure",
    "stack",
    "stack_level",
]
