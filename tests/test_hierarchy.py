"""The hierarchical solver as a specification: any number of levels, each exact,
Singularity-Consistent (scale-free) or damped, never disturbing the exact levels above.
Properties are checked with hypothesis on random stacks."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg
from hypothesis import given, settings
from hypothesis import strategies as st

from flexctrl import native as _native
from flexctrl.errors import InputError
from flexctrl.solvers import (
    DampedLevel,
    ExactLevel,
    HierarchicalSolver,
    SingularityConsistentLevel,
    SingularityConsistentSolver,
    singularity_index,
    stack_level,
)
from flexctrl.solvers.hierarchy import _metric
from flexctrl.tasks import TaskRows

seeds = st.integers(min_value=0, max_value=2**31 - 1)


def level(rng, m, n, name="t", metric=None):
    return TaskRows(name, rng.normal(size=(m, n)), rng.normal(size=m), rng.normal(size=m),
                    None, metric)


def classical(levels, n):
    """Textbook recursive task priority (Siciliano-Slotine) with explicit projectors."""
    qdd = np.zeros(n)
    N = np.eye(n)
    for t in levels:
        M = t.rows @ N
        qdd = qdd + np.linalg.pinv(M, rcond=1e-10) @ (t.rhs - t.rows @ qdd)
        N = N - np.linalg.pinv(M, rcond=1e-10) @ M
    return qdd


def fitting_levels(seed: int, n: int, data) -> list:
    """One to four random levels of 1-3 rows each, n columns, at most n rows in all."""
    rng = np.random.default_rng(seed)
    sizes = data.draw(st.lists(st.integers(1, 3), min_size=1, max_size=4).filter(
        lambda s: sum(s) <= n))
    return [level(rng, m, n, f"l{i}") for i, m in enumerate(sizes)]


@settings(max_examples=60, deadline=None)
@given(seed=seeds, n=st.integers(4, 9), data=st.data())
def test_exact_levels_are_classical_task_priority(seed, n, data):
    # stacks that fit (rows <= n in all): the textbook reference is well defined there
    levels = fitting_levels(seed, n, data)
    result = HierarchicalSolver(tuple(ExactLevel() for _ in levels)).solve(levels)
    np.testing.assert_allclose(result.qdd, classical(levels, n), atol=1e-8)


@settings(max_examples=60, deadline=None)
@given(seed=seeds, n=st.integers(5, 9), lam=st.floats(0.0, 3.0), mu_min=st.floats(0.01, 1.0))
def test_lower_levels_never_disturb_an_exact_level_above(seed, n, lam, mu_min):
    # Level 1 exact, then a damped or Singularity-Consistent level, then a posture on
    # every joint: level 1 holds to round-off whatever the levels below ask.
    rng = np.random.default_rng(seed)
    top = level(rng, 2, n, "top")
    mid = level(rng, 2, n, "mid")
    posture = TaskRows("posture", np.eye(n), np.zeros(n), rng.normal(size=n))
    for method in (DampedLevel(lam), SingularityConsistentLevel(mu_min)):
        res = HierarchicalSolver((ExactLevel(), method, ExactLevel())).solve([top, mid, posture])
        np.testing.assert_allclose(top.rows @ res.qdd, top.rhs, atol=1e-9)
        assert np.all(np.isfinite(res.qdd))


@settings(max_examples=40, deadline=None)
@given(seed=seeds, n=st.integers(4, 8))
def test_a_damped_level_without_damping_is_exact(seed, n):
    rng = np.random.default_rng(seed)
    levels = [level(rng, 2, n), level(rng, 1, n)]
    exact = HierarchicalSolver((ExactLevel(), ExactLevel())).solve(levels)
    damped = HierarchicalSolver((ExactLevel(), DampedLevel(0.0))).solve(levels)
    np.testing.assert_allclose(damped.qdd, exact.qdd, atol=1e-9)


@settings(max_examples=40, deadline=None)
@given(seed=seeds, n=st.integers(4, 8), mu_min=st.floats(1e-3, 1.0))
def test_singularity_consistent_level_scales_by_the_index(seed, n, mu_min):
    # Outside the vicinity (mu >= mu_min) the SC level is the classical one; inside
    # it the level's correction is scaled by (mu / mu_min)^2.
    rng = np.random.default_rng(seed)
    top, mid = level(rng, 2, n), level(rng, 1, n)
    exact = HierarchicalSolver((ExactLevel(), ExactLevel())).solve([top, mid])
    sc = HierarchicalSolver((ExactLevel(), SingularityConsistentLevel(mu_min))).solve([top, mid])
    mu = sc.measures[1]
    first = HierarchicalSolver((ExactLevel(),)).solve([top]).qdd
    scale = min(1.0, (mu / mu_min) ** 2)
    np.testing.assert_allclose(sc.qdd, first + scale * (exact.qdd - first), atol=1e-9)
    assert sc.scales[1] == pytest.approx(scale)
    assert sc.clamped == (scale < 1.0)


@settings(max_examples=60, deadline=None)
@given(seed=seeds, n=st.integers(3, 8), data=st.data())
def test_measures_are_the_levels_indices_and_nothing_else(seed, n, data):
    # measures[i] = sqrt(det(M_i M_i^T) / det(A_i A_i^T)), M_i = A_i Z_{i-1} and Z_{i-1}
    # an orthonormal basis of the kernel of the rows above, computed here with numpy;
    # the square-stack measures of the other solvers are not computed (NaN); the
    # deprecated determinant is their product from level 2 on, as it was.
    levels = fitting_levels(seed, n, data)
    methods = tuple(data.draw(st.sampled_from([ExactLevel(), SingularityConsistentLevel(0.05)]))
                    for _ in levels)
    res = HierarchicalSolver(methods).solve(levels)
    expected = [1.0]
    for i in range(1, len(levels)):
        above = np.vstack([t.rows for t in levels[:i]])
        Z = np.linalg.svd(above)[2][above.shape[0]:].T
        A = levels[i].rows
        M = A @ Z
        expected.append(np.sqrt(np.linalg.det(M @ M.T) / np.linalg.det(A @ A.T)))
    np.testing.assert_allclose(res.measures, expected, rtol=1e-9, atol=1e-12)
    assert np.isnan(res.det_A) and np.isnan(res.gram_root) and np.isnan(res.beta_denominator)
    with pytest.warns(DeprecationWarning, match="deprecated"):
        legacy = res.determinant
    assert legacy == (math.prod(res.measures[1:]) if len(levels) > 1 else 1.0)


def test_the_index_is_scale_free_and_zero_at_a_singularity(rng):
    P, S = rng.normal(size=(2, 3)), rng.normal(size=(1, 3))
    Z = np.linalg.svd(P)[2][2:].T
    mu = singularity_index(S @ Z, S)
    # rows scaled (kg -> g, m -> mm) leave it unchanged
    assert singularity_index(1e3 * S @ Z, 1e3 * S) == pytest.approx(mu, rel=1e-12)
    # the paper's square case: mu = |det A| / (sqrt(det P P^T) |S|)
    A = np.vstack([P, S])
    expected = abs(np.linalg.det(A)) / (np.sqrt(np.linalg.det(P @ P.T)) * np.linalg.norm(S))
    assert mu == pytest.approx(expected, rel=1e-10)
    # a secondary row in the primary's row space: a singularity
    S_sing = P[:1] + 2 * P[1:]
    assert singularity_index(S_sing @ Z, S_sing) < 1e-12


def test_singular_stacks_stay_finite(rng):
    n = 5
    top = level(rng, 2, n)
    dependent = TaskRows("dep", top.rows[:1] * 3.0, np.zeros(1), np.ones(1))
    posture = TaskRows("posture", np.eye(n), np.zeros(n), rng.normal(size=n))
    for method in (DampedLevel(0.1), SingularityConsistentLevel(0.05)):
        res = HierarchicalSolver((ExactLevel(), method, ExactLevel())).solve(
            [top, dependent, posture])
        assert np.all(np.isfinite(res.qdd)) and res.measures[1] < 1e-12
        np.testing.assert_allclose(top.rows @ res.qdd, top.rhs, atol=1e-9)


def test_what_a_damped_level_gives_up_goes_to_the_posture(rng):
    # A VS-like level with more rows than the joints left (least squares): with a
    # large damping the posture below it still acts; with none it has no say.
    n = 5
    top, vs = level(rng, 2, n), level(rng, 4, n)
    want = rng.normal(size=n)
    posture = TaskRows("posture", np.eye(n), np.zeros(n), want)
    free = HierarchicalSolver((ExactLevel(), DampedLevel(0.0), ExactLevel()))
    heavy = HierarchicalSolver((ExactLevel(), DampedLevel(100.0), ExactLevel()))
    alone = HierarchicalSolver((ExactLevel(), ExactLevel())).solve([top, posture]).qdd
    q_free = free.solve([top, vs, posture]).qdd
    q_heavy = heavy.solve([top, vs, posture]).qdd
    assert np.linalg.norm(q_heavy - alone) < 1e-3 * np.linalg.norm(alone)
    assert np.linalg.norm(q_free - alone) > 0.1 * np.linalg.norm(alone)


def realized_damping(M, g, lam, metric):
    """Pi G: the damping a least-squares VS level realizes, column by column, with the
    solver's own weight for ``metric`` (G^-1/2, or None for unit rows)."""
    m = M.shape[0]
    W = _metric(TaskRows("vs", M, np.zeros(m), np.zeros(m), None, metric))
    U, s, Vt = np.linalg.svd(W @ M, full_matrices=True)
    Pi = np.zeros((m, m))
    for j in range(m):
        e = np.zeros(m)
        e[j] = 1.0
        dy, _ = DampedLevel(lam).correction(U, s, Vt, W @ e, 0.0)
        Pi[:, j] = M @ dy
    return Pi @ np.diag(g)


@settings(max_examples=60, deadline=None)
@given(seed=seeds, lam=st.floats(0.0, 2.0))
def test_the_vs_metric_makes_the_realized_damping_dissipative(seed, lam):
    # A level of 4 VS rows in 2 free coordinates realizes F = Pi F_ref. With the metric
    # G^-1/2 the realized damping Pi G is symmetric positive semi-definite (it only
    # removes energy from the base).
    rng = np.random.default_rng(seed)
    M = rng.normal(size=(4, 2))
    g = rng.uniform(0.5, 20.0, 4)
    D = realized_damping(M, g, lam, np.diag(1 / np.sqrt(g)))
    np.testing.assert_allclose(D, D.T, atol=1e-9 * np.abs(D).max())
    assert np.linalg.eigvalsh(0.5 * (D + D.T)).min() > -1e-9 * np.abs(D).max()


def test_with_unit_rows_the_realized_damping_has_a_skew_part(rng):
    # The converse: weighting by unit rows instead, Pi G is not symmetric for unequal
    # gains - the skew part that can pump energy into a base mode.
    M = rng.normal(size=(4, 2))
    g = np.array([1.0, 5.0, 20.0, 50.0])
    D = realized_damping(M, g, 0.1, None)
    assert np.abs(D - D.T).max() > 1e-2 * np.abs(D).max()


def test_stack_level_concatenates_rows_and_metrics(rng):
    a = TaskRows("a", rng.normal(size=(2, 4)), np.zeros(2), np.ones(2), np.ones(2), np.eye(2))
    b = TaskRows("b", rng.normal(size=(1, 4)), np.zeros(1), np.ones(1), np.ones(1), 2 * np.eye(1))
    s = stack_level([a, b])
    assert s.name == "a+b" and s.rows.shape == (3, 4)
    np.testing.assert_array_equal(s.metric, np.diag([1.0, 1.0, 2.0]))


def test_sizes_are_checked_before_any_run():
    solver = HierarchicalSolver((ExactLevel(), SingularityConsistentLevel(0.05)))
    with pytest.raises(InputError, match=r"level 2 \(vs\) has 4 rows .* leave 3 of the arm.s 7"):
        solver.check_sizes([4, 4], 7, ["hand", "vs"])
    with pytest.raises(InputError, match=r"level 1 .* 8 rows for 7 joints"):
        HierarchicalSolver((ExactLevel(),)).check_sizes([8], 7, ["hand"])
    HierarchicalSolver((ExactLevel(), DampedLevel(1.0))).check_sizes([4, 6], 7, ["a", "b"])
    # least squares takes any number of rows (six VS axes on a five-joint arm)
    HierarchicalSolver((ExactLevel(), DampedLevel(1.0))).check_sizes([3, 6], 5, ["a", "b"])
    # ... but not as the first level: it would take every joint from the levels below
    with pytest.raises(InputError, match=r"level 1 \(vs\) has 6 rows for 5 joints: a first"):
        HierarchicalSolver((DampedLevel(1.0), ExactLevel())).check_sizes([6, 3], 5,
                                                                         ["vs", "hand"])


@settings(max_examples=40, deadline=None)
@given(seed=seeds, n=st.integers(3, 6), lam=st.floats(0.0, 2.0))
def test_a_damped_level_with_more_rows_than_joints_is_damped_least_squares(seed, n, lam):
    # A level of n + 2 rows on n joints, below a level of one row: the joints it is left,
    # Z (orthonormal, n - 1), take y = argmin |W (A Z y - e)|^2 + lam^2 |y|^2 (its
    # normal equations, solved here directly), with W the solver's row weight.
    rng = np.random.default_rng(seed)
    top, wide = level(rng, 1, n), level(rng, n + 2, n, metric=np.diag(rng.uniform(0.5, 2, n + 2)))
    solver = HierarchicalSolver((ExactLevel(), DampedLevel(lam)))
    qdd = solver.solve([top, wide], native=False).qdd
    q1 = np.linalg.pinv(top.rows) @ top.rhs
    Z = scipy.linalg.null_space(top.rows)
    W = _metric(wide)
    M, e = W @ wide.rows @ Z, W @ (wide.rhs - wide.rows @ q1)
    y = np.linalg.solve(M.T @ M + lam**2 * np.eye(n - 1), M.T @ e)
    np.testing.assert_allclose(qdd, q1 + Z @ y, atol=1e-8 * max(1.0, np.abs(qdd).max()))
    if _native.load() is not None:  # the C++ solver: the same arithmetic
        np.testing.assert_allclose(solver.solve([top, wide]).qdd, qdd,
                                   atol=1e-11 * max(1.0, np.abs(qdd).max()))


def test_two_exact_levels_on_the_paper_stack_equal_the_paper_solver(rng):
    # On a square stack away from singularities the paper's SC solver (beta = 1/det A)
    # and two exact levels both give A^-1 r.
    top, vs = level(rng, 2, 3), level(rng, 1, 3)
    paper = SingularityConsistentSolver(beta_max=1e12).solve([top, vs]).qdd
    ours = HierarchicalSolver((ExactLevel(), ExactLevel())).solve([top, vs]).qdd
    np.testing.assert_allclose(ours, paper, atol=1e-9)
