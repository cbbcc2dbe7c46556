"""Solvers: stack task rows into ``A qdd = r`` and solve, returning a SolverResult."""

from .beta import SignedClamp
from .linalg import det_adjugate, singularity_measure
from .prioritized import SingularityConsistentSolver
from .result import SolverResult
from .stack import stack
from .stacked import StackedPseudoinverse

__all__ = [
    "SignedClamp",
    "SingularityConsistentSolver",
    "SolverResult",
    "StackedPseudoinverse",
    "det_adjugate",
    "singularity_measure",
    "stack",
]
