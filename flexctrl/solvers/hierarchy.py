"""Any number of priority levels: each level solved in what the levels above it
leave free, by the method chosen for it (exact, Singularity-Consistent or damped).

With levels :math:`A_1, \\dots, A_L` (right-hand sides :math:`r_i`), the solution is
built level by level (the recursive null-space formulation of task priority):

.. math::

    \\ddot q_i = \\ddot q_{i-1} + Z_{i-1} y_i, \\qquad
    y_i = \\mathrm{solve}_i(M_i, e_i),\\quad M_i = A_i Z_{i-1},\\quad
    e_i = r_i - A_i \\ddot q_{i-1},

with :math:`Z_0 = I` and :math:`Z_i = Z_{i-1} \\ker M_i` an orthonormal basis of what
is left after level i. A level never disturbs the levels above it
(:math:`A_j Z_{i-1} = 0`). What a damped or clamped level gives up near a singularity
reaches the levels below differently: its correction is taken about what they would
do without it, :math:`y_i = y_{low} + G_i (e_i - M_i y_{low})` (:math:`G_i` the level's
damped or scaled inverse), so along a direction the level hardly uses, the lower levels
keep control even where :math:`\\ker M_i` is empty. (This solves the levels below once
more per such level.)

**A scale-free singularity index.** For level i the index

.. math::

    \\mu_i = \\sqrt{\\det(M_i M_i^T) / \\det(A_i A_i^T)} \\in [0, 1]

is the product of the sines of the principal angles between the level's rows and
the rows above it: 1 when the level is independent of the higher ones, 0 at a
singularity of the stack (for the paper's A = [J_e; h_bm], :math:`\\mu_2 = 0`
exactly where :math:`\\det A = 0`, a dynamic singularity). It does not change
when a row is scaled (kg or g, m or mm), so its thresholds fit any robot, where a
clamp on :math:`1/\\det A` (units of 1/(kg m^3) for the paper's stack) does not.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.linalg import lapack

from .. import _checks
from .. import native as _native
from ..errors import InputError
from ..tasks.task import TaskRows, identity_rows
from .levels import DampedLevel, ExactLevel, LevelMethod, SingularityConsistentLevel, _rank
from .linalg import gram_determinant
from .result import SolverResult


def _svd(M: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Full SVD; LAPACK's dgesdd called directly (a third of numpy's cost on the
    small matrices of a control step), numpy's where it does not converge."""
    if M.size == 0:
        return (np.zeros((M.shape[0], 0)), np.zeros(0), np.eye(M.shape[1]))
    u, s, vt, info = lapack.dgesdd(M)
    if info != 0:
        return np.linalg.svd(M, full_matrices=True)
    return u, s, vt


def _metric(task: TaskRows) -> np.ndarray | None:
    """The level's residual weight, scaled so that its longest weighted row has unit
    length (see :class:`DampedLevel`); None for unit rows (no weight needed)."""
    A = task.rows
    L = task.metric
    if L is None:
        norms = np.sqrt(np.einsum("ij,ij->i", A, A))
        norms[norms == 0.0] = 1.0
        return np.diag(1.0 / norms)
    LA = L @ A
    longest = math.sqrt(float(np.einsum("ij,ij->i", LA, LA).max()))
    return L * (1.0 / longest) if longest > 0.0 else L


def singularity_index(M: np.ndarray, A: np.ndarray) -> float:
    """:math:`\\mu = \\sqrt{\\det(M M^T)/\\det(A A^T)}` of a level (rows A, projected
    rows M = A Z); 0 when the level has more rows than the coordinates left to it,
    or when A itself has dependent rows."""
    m = A.shape[0]
    if M.shape[1] < m:
        return 0.0
    return _index(np.linalg.svd(M, compute_uv=False), A)


def _index(s_M: np.ndarray, A: np.ndarray) -> float:
    m = A.shape[0]
    if s_M.size < m:
        return 0.0
    # sqrt(det(A A^T)) from a Cholesky factor (LAPACK's dpotrf, called directly)
    chol, info = lapack.dpotrf(A @ A.T)
    if info != 0:
        gram = gram_determinant(A)
        if gram <= 0.0:
            return 0.0
        root = math.sqrt(gram)
    else:
        root = float(np.prod(chol.diagonal()))
    if root <= 0.0:
        return 0.0
    return float(min(1.0, np.prod(s_M[:m]) / root))


@dataclass(frozen=True)
class HierarchicalSolver:
    """Task priority over any number of levels, one method per level.

    ``solve(tasks)`` takes one :class:`TaskRows` per level, highest priority first
    (stack several tasks at one level with :func:`stack_level`).

    Args:
        methods: one :class:`ExactLevel`, :class:`SingularityConsistentLevel` or
            :class:`DampedLevel` per level.
        rcond: relative singular-value cut-off that decides what a level leaves free
            (its projected rows' numerical null space).
    """

    methods: tuple[LevelMethod, ...]
    rcond: float = 1e-10

    def __post_init__(self) -> None:
        object.__setattr__(self, "methods", tuple(self.methods))
        if not self.methods:
            raise InputError("a hierarchical solver needs at least one level")
        _checks.nonnegative(self.rcond, "rcond")

    def __getstate__(self) -> dict:  # the C++ solver is made again on use
        return {"methods": self.methods, "rcond": self.rcond}

    def _core(self):
        """The C++ solver of this stack (flexctrl's C++ core), or None: made on first use
        (None where the core is unavailable or a level's method is another class)."""
        core = self.__dict__.get("_native")
        if core is None:
            module = _native.load()
            core = False
            codes = self.native_codes()
            if module is not None and codes is not None:
                core = module.HierarchySolver(*codes, float(self.rcond))
            object.__setattr__(self, "_native", core)
        return core or None

    def native_codes(self) -> tuple[list[int], list[float]] | None:
        """The C++ core's code and parameter of each level's method, or None where a
        method is of a class the core does not know."""
        if not all(type(m) in _KINDS for m in self.methods):
            return None
        return ([_KINDS[type(m)] for m in self.methods],
                [float(getattr(m, _PARAMS[type(m)])) for m in self.methods])

    def check_sizes(self, rows: Sequence[int], n: int, names: Sequence[str]) -> None:
        """Refuse, before any run, a stack that cannot be solved as asked: an exact or
        Singularity-Consistent level with more rows than joints, or a
        Singularity-Consistent level with more rows than the levels above it leave
        (their rows counted as independent). A :class:`DampedLevel` below another level
        takes any number of rows: it is least squares in what the levels above leave
        (a VS level of six base axes on a five-joint arm under PIVS); as the first level
        it would leave no joint to the levels below (RLVS's end-tip), and is refused."""
        if len(rows) != len(self.methods):
            raise InputError(f"{len(rows)} task levels for {len(self.methods)} solver levels")
        left = n
        for i, (m, method, name) in enumerate(zip(rows, self.methods, names, strict=True)):
            if m > n and (not isinstance(method, DampedLevel) or i == 0):
                why = ("a first level with more rows than joints takes every joint from "
                       "the levels below" if isinstance(method, DampedLevel) else
                       f"{type(method).__name__} cannot have more rows than the arm has "
                       "joints; a DampedLevel (least squares) below another level can")
                raise InputError(f"level {i + 1} ({name}) has {m} rows for {n} joints: {why}")
            if isinstance(method, SingularityConsistentLevel) and m > left:
                raise InputError(
                    f"level {i + 1} ({name}) has {m} rows but the levels above it leave "
                    f"{left} of the arm's {n} joints free: a Singularity-Consistent level "
                    f"needs m <= {left}; use a DampedLevel (least squares) or fewer rows")
            left = max(0, left - m)

    def solve(self, tasks: Sequence[TaskRows], *, native: bool = True) -> SolverResult:
        """Solve the levels in order; see the module docstring.

        Where flexctrl's C++ core is available the whole solve is one call of its
        ``HierarchySolver`` (the same arithmetic; results equal to round-off); with
        ``native=False``, or ``FLEXCTRL_NATIVE=0``, it runs in Python (the reference)."""
        core = self.__dict__.get("_native")
        if core is None:
            core = self._core()
        if core and native:
            n = tasks[0].rows.shape[1]
            try:
                packed = core.solve(tasks, identity_rows(n))
            except (ValueError, TypeError):
                pass  # sizes it cannot solve: the Python path names the task
            else:
                L = len(tasks)
                out = packed.tolist()
                return SolverResult(qdd=packed[:n], beta=out[n + 2 * L],
                                    clamped=out[n + 2 * L + 1] != 0.0, tasks=tasks,
                                    rcond=self.rcond, measures=tuple(out[n:n + L]),
                                    scales=tuple(out[n + L:n + 2 * L]))
        return self._solve_python(tasks)

    def _solve_python(self, tasks: Sequence[TaskRows]) -> SolverResult:
        if len(tasks) != len(self.methods):
            raise InputError(f"{len(tasks)} task levels for {len(self.methods)} solver levels")
        n = tasks[0].rows.shape[1]
        for task in tasks:
            if task.rows.shape[1] != n:
                raise InputError(f"task {task.name!r} has {task.rows.shape[1]} columns, "
                                 f"expected {n}")
        measures: list[float] = []
        scales: list[float] = []
        qdd = self._solve_from(0, tasks, np.zeros(n), None, measures, scales)
        scales = [_fraction_met(t.rows, t.rhs, qdd) if f is None else f
                  for t, f in zip(tasks, scales, strict=True)]
        sc = [(mu / m.mu_min) ** 2 for mu, m in zip(measures, self.methods, strict=True)
              if isinstance(m, SingularityConsistentLevel)]
        # singularity measures: the levels' indices (det_A, gram_root and
        # beta_denominator are not computed: NaN)
        return SolverResult(qdd=qdd, beta=min(1.0, sc[0]) if sc else float("nan"),
                            clamped=any(s < 1.0 for s in sc), tasks=tasks, rcond=self.rcond,
                            measures=tuple(measures), scales=tuple(scales))

    def _solve_from(self, i: int, tasks, qdd: np.ndarray, B: np.ndarray | None,
                    measures: list | None, scales: list | None) -> np.ndarray:
        """Levels i.. given the solution so far and the basis B (n x r) of what the
        levels above leave free (None: everything)."""
        last = len(tasks) - 1
        for j in range(i, len(tasks)):
            task, method = tasks[j], self.methods[j]
            if B is not None and B.shape[1] == 0:
                # no joint left: met as far as the final qdd meets it
                if measures is not None and scales is not None:
                    measures.append(0.0)
                    scales.append(None)
                continue
            A = task.rows
            e = task.rhs - A @ qdd
            if j == last and B is not None and not method.gives_up and \
                    A is identity_rows(A.shape[0]):
                # the usual lowest level, a posture on every joint: M = B, M^+ = B^T
                qdd = qdd + B @ (B.T @ e)
                if measures is not None and scales is not None:
                    measures.append(1.0)
                    scales.append(1.0)
                continue
            M = A if B is None else A @ B
            W = _metric(task) if method.weighted else None
            M_w = M if W is None else W @ M
            U, s, Vt = _svd(M_w)
            e_w = e if W is None else W @ e
            mu = 1.0 if B is None else _index(s, A if W is None else W @ A)
            scale = method.scale(s, M.shape[0], M.shape[1], mu)
            if method.gives_up and scale < 1.0 and j < last:
                # What this level gives up near a singularity is not left to drift:
                # the correction is taken about what the levels below would do without
                # it, y = y_low + G (e - M y_low), so along a direction this level
                # hardly uses, the lower levels (posture) keep control.
                low = self._solve_from(j + 1, tasks, qdd, B, None, None) - qdd
                y_low = low if B is None else B.T @ low
                dy, _ = method.correction(U, s, Vt, e_w - M_w @ y_low, mu)
                dy = dy + y_low
            else:
                dy, _ = method.correction(U, s, Vt, e_w, mu)
            qdd = qdd + (dy if B is None else B @ dy)
            rank = _rank(s, self.rcond)
            if measures is not None and scales is not None:
                measures.append(mu)
                exact = not method.gives_up and rank == M.shape[0] <= M.shape[1]
                scales.append(1.0 if exact else _fraction_met(M_w, e_w, dy))
            if j < last:
                N = Vt[rank:].T  # ker M (a weight W is invertible)
                B = N if B is None else B @ N
        return qdd


#: the C++ solver's code for each level method, and the parameter it takes
_KINDS = {ExactLevel: 0, SingularityConsistentLevel: 1, DampedLevel: 2}
_PARAMS = {ExactLevel: "rcond", SingularityConsistentLevel: "mu_min", DampedLevel: "damping"}


def _fraction_met(M: np.ndarray, e: np.ndarray, dy: np.ndarray) -> float:
    """1 - |M dy - e| / |e|, clipped to [0, 1]: how much of a level's residual its
    correction removed (1 where there was none)."""
    size = math.sqrt(float(e @ e))
    if size == 0.0:
        return 1.0
    r = M @ dy - e
    return min(1.0, max(0.0, 1.0 - math.sqrt(float(r @ r)) / size))


def stack_level(rows: Sequence[TaskRows], name: str | None = None) -> TaskRows:
    """Several tasks at one priority level, as one :class:`TaskRows` (rows, drift and
    reference concatenated; errors concatenated where every task has one; metrics
    block-diagonal where every task has one)."""
    if len(rows) == 1:
        return rows[0]
    errors = [r.error for r in rows]
    metrics = [r.metric for r in rows]
    metric = None
    given = [m for m in metrics if m is not None]
    if len(given) == len(metrics):
        sizes = [m.shape[0] for m in given]
        metric = np.zeros((sum(sizes), sum(sizes)))
        at = 0
        for m, size in zip(given, sizes, strict=True):
            metric[at:at + size, at:at + size] = m
            at += size
    return TaskRows(name or "+".join(r.name for r in rows),
                    np.concatenate([r.rows for r in rows]),
                    np.concatenate([r.drift for r in rows]),
                    np.concatenate([r.reference for r in rows]),
                    None if any(e is None for e in errors)
                    else np.concatenate([e for e in errors if e is not None]),
                    metric)
