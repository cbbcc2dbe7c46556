"""Solvers, as properties that must hold for every stack (hypothesis), and at
exact singularities.

Tolerances: entries are O(1) and the matrices are kept away from near-singularity
where the property needs it (condition number <= 1e3), so 1e-9 leaves many orders
of magnitude for round-off while any formula error shows up at O(1).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import flexctrl as fc
from flexctrl.paper.scenarios import paper_initial_configuration
from flexctrl.solvers import SignedClamp, SingularityConsistentSolver, StackedPseudoinverse
from flexctrl.solvers.linalg import det_adjugate, det_adjugate_svd, determinant
from flexctrl.tasks import EndTipTask, ImposedForceTask, TaskRows

# O(1) entries, or exact zeros (no subnormals: their Gram products underflow to 0)
entries = st.one_of(st.just(0.0), st.floats(1e-6, 1.0), st.floats(-1.0, -1e-6))


def matrix(m, n):
    return arrays(np.float64, (m, n), elements=entries)


def rows_of(A, r, split):
    """Two TaskRows (split after row ``split``) with drift 0 and reference r."""
    return [TaskRows("primary", A[:split], np.zeros(split), r[:split]),
            TaskRows("secondary", A[split:], np.zeros(A.shape[0] - split), r[split:])]


def well_conditioned(A, bound=1e3):
    s = np.linalg.svd(A, compute_uv=False)
    return s[-1] > 0 and s[0] / s[-1] < bound


@settings(max_examples=200, deadline=None)
@given(st.integers(1, 3), st.integers(3, 6), st.data())
def test_stacked_solution_satisfies_the_stack(m, n, data):
    A = data.draw(matrix(m, n))
    r = data.draw(arrays(np.float64, m, elements=entries))
    assume(well_conditioned(A))
    res = StackedPseudoinverse().solve([TaskRows("all", A, np.zeros(m), r)])
    np.testing.assert_allclose(A @ res.qdd, r, atol=1e-9)
    np.testing.assert_allclose(res.qdd, np.linalg.pinv(A) @ r, atol=1e-9)  # minimum norm
    assert res.rank == m and not res.degenerate
    np.testing.assert_allclose(res.residual, 0.0, atol=1e-9)


@settings(max_examples=200, deadline=None)
@given(st.integers(1, 2), st.data())
def test_closed_forms_equal_the_general_path(p, data):
    A = data.draw(matrix(3, 3))
    r = data.draw(arrays(np.float64, 3, elements=entries))
    assume(well_conditioned(A[:p], 1e4))
    tasks = rows_of(A, r, p)
    sc = SingularityConsistentSolver(beta_max=data.draw(st.floats(1.0, 1e6)))
    fast, general = sc.solve(tasks), sc.solve_general(tasks)
    scale = 1.0 + np.abs(general.qdd).max()
    np.testing.assert_allclose(fast.qdd, general.qdd, atol=1e-9 * scale)
    for name in ("det_A", "gram_root", "beta_denominator"):
        assert getattr(fast, name) == pytest.approx(getattr(general, name), abs=1e-12), name
    assert fast.clamped == general.clamped
    stacked = StackedPseudoinverse()
    sub = [TaskRows("a", A[:p], np.zeros(p), r[:p])]
    np.testing.assert_allclose(stacked.solve(sub).qdd, stacked.solve_general(sub).qdd,
                               atol=1e-9)


def prioritized_stack(p: int, data) -> tuple[np.ndarray, np.ndarray]:
    """A random stack A (m x n, square or wide, m > p) and r, whose p primary rows are
    well conditioned."""
    n = data.draw(st.integers(p + 1, 5))
    m = n if data.draw(st.booleans()) else data.draw(st.integers(p + 1, n))
    A = data.draw(matrix(m, n))
    r = data.draw(arrays(np.float64, m, elements=entries))
    assume(well_conditioned(A[:p]))
    return A, r


@settings(max_examples=200, deadline=None)
@given(st.integers(1, 3), st.data())
def test_prioritized_meets_its_primary_task_exactly_for_any_beta(p, data):
    A, r = prioritized_stack(p, data)
    res = SingularityConsistentSolver(beta_max=data.draw(st.floats(1e-3, 1e8))).solve(
        rows_of(A, r, p))
    tol = 1e-9 * (1.0 + np.abs(res.qdd).max())
    np.testing.assert_allclose(A[:p] @ res.qdd, r[:p], atol=tol)
    # the null-space vector lies in ker P
    np.testing.assert_allclose(A[:p] @ res.null_vector, 0.0,
                               atol=1e-9 * (1.0 + np.abs(res.null_vector).max()))


@settings(max_examples=200, deadline=None)
@given(st.integers(1, 3), st.data())
def test_prioritized_with_beta_one_over_det_is_the_inverse(p, data):
    n = data.draw(st.integers(p + 1, 5))
    A = data.draw(matrix(n, n))
    r = data.draw(arrays(np.float64, n, elements=entries))
    assume(well_conditioned(A))
    # beta_max so large that beta = 1/det A everywhere
    res = SingularityConsistentSolver(beta_max=1e300).solve(rows_of(A, r, p))
    assert not res.clamped
    assert res.beta == pytest.approx(1.0 / np.linalg.det(A), rel=1e-9)
    np.testing.assert_allclose(res.qdd, np.linalg.solve(A, r), atol=1e-9)


@settings(max_examples=200, deadline=None)
@given(st.integers(1, 2), st.data())
def test_non_square_stack_gives_the_classical_task_priority_solution(p, data):
    # p + s < n: qdd = P^+ r_P + (S N)^+ (r_S - S P^+ r_P), N = I - P^+ P.
    n = data.draw(st.integers(p + 2, 5))
    s = data.draw(st.integers(1, n - p - 1))
    A = data.draw(matrix(p + s, n))
    r = data.draw(arrays(np.float64, p + s, elements=entries))
    assume(well_conditioned(A))
    res = SingularityConsistentSolver(beta_max=1e300).solve(rows_of(A, r, p))
    P, S = A[:p], A[p:]
    Pp = np.linalg.pinv(P)
    N = np.eye(n) - Pp @ P
    classical = Pp @ r[:p] + np.linalg.pinv(S @ N) @ (r[p:] - S @ Pp @ r[:p])
    np.testing.assert_allclose(res.qdd, classical, atol=1e-8)
    assert res.beta_denominator == pytest.approx(np.linalg.det(A @ A.T), rel=1e-9, abs=1e-14)


@settings(max_examples=100, deadline=None)
@given(st.integers(1, 3), st.integers(3, 5), st.data())
def test_null_vector_stays_in_the_kernel_and_finite_at_exact_singularity(p, n, data):
    # An exactly singular square stack with small integer entries: its determinant
    # is exactly 0.0 in the closed forms (n = 3) and round-off (the SVD) above.
    assume(p < n)
    P = data.draw(arrays(np.float64, (p, n), elements=st.integers(-3, 3).map(float)))
    assume(np.linalg.matrix_rank(P) == p)
    coeff = data.draw(arrays(np.float64, (n - p, p), elements=st.integers(-2, 2).map(float)))
    S = coeff @ P  # secondary rows depend on the primary rows: det A = 0
    A = np.vstack([P, S])
    r = data.draw(arrays(np.float64, n, elements=entries))
    res = SingularityConsistentSolver(beta_max=1e4).solve(rows_of(A, r, p))
    assert abs(res.det_A) < 1e-12 and res.clamped and abs(res.beta) == 1e4
    assert res.beta_denominator == res.det_A and res.gram_root == abs(res.det_A)
    if n == 3:
        assert res.det_A == 0.0 and res.beta == 1e4
    assert np.all(np.isfinite(res.qdd)) and np.all(np.isfinite(res.null_vector))
    np.testing.assert_allclose(P @ res.null_vector, 0.0,
                               atol=1e-9 * (1.0 + np.abs(res.null_vector).max()))
    np.testing.assert_allclose(P @ res.qdd, r[:p], atol=1e-8 * (1.0 + np.abs(res.qdd).max()))
    assert res.rank < n


def test_every_solver_is_finite_at_the_paper_singularity(robot):
    # q0 = [45 45 45] deg at rest, with a pushed base: det A = 2e-19 (round-off zero).
    state = robot.state(paper_initial_configuration(robot), [0.13, 0.0, 0.0, 0.0],
                        base_acceleration=[-20.0])
    tip = EndTipTask(state.end_tip_position + np.array([0.001, 0.0, 0.0]), K_p=4e4, K_v=300.0)
    force = ImposedForceTask(G_b=20.0)
    e, f = tip.evaluate(state, 1.0), force.evaluate(state, 1.0)
    for res in (SingularityConsistentSolver(beta_max=1e4).solve([e, f]),
                SingularityConsistentSolver(beta_max=1e4).solve([f, e]),
                StackedPseudoinverse().solve([e, f]),
                StackedPseudoinverse().solve([e, f][::-1])):
        assert np.all(np.isfinite(res.qdd))
        assert abs(res.det_A) < 1e-12 and res.gram_root == abs(res.det_A)
        assert res.rank == 2
    sc = SingularityConsistentSolver(beta_max=1e4).solve([e, f])
    assert sc.clamped and abs(sc.beta) == 1e4
    np.testing.assert_allclose(e.rows @ sc.qdd, e.rhs, atol=1e-9)  # primary still exact


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5])
def test_adjugate_closed_forms_and_svd(n, rng):
    for singular in (False, True):
        A = rng.normal(size=(n, n))
        if singular and n > 1:
            A[-1] = A[0] - 2.0 * A[1 % n]
        det, adj = det_adjugate(A)
        np.testing.assert_allclose(A @ adj, det * np.eye(n), atol=1e-12)
        np.testing.assert_allclose(adj @ A, det * np.eye(n), atol=1e-12)
        det2, adj2 = det_adjugate_svd(A)
        np.testing.assert_allclose(adj2, adj, atol=1e-12)
        assert det2 == pytest.approx(det, abs=1e-12)
        assert determinant(A) == pytest.approx(np.linalg.det(A), abs=1e-12)


def test_one_3x3_adjugate_serves_all_three_closed_forms(rng):
    # determinant, det_adjugate and the solver's det_adj_apply3 share small.adjugate3:
    # the same products and sums, so the same bits
    from flexctrl.solvers import small

    for _ in range(50):
        A, r = rng.normal(size=(3, 3)), rng.normal(size=3)
        det, adj = det_adjugate(A)
        det_r, adj_r = small.det_adj_apply3(A.tolist(), r.tolist())
        assert determinant(A) == det == det_r
        r0, r1, r2 = r.tolist()
        assert adj_r == [r0 * x + r1 * y + r2 * z for x, y, z in adj.tolist()]
        (a0, a1, a2), (b0, b1, b2), (c0, c1, c2) = A.tolist()  # the formula written out
        assert det == a0 * (b1 * c2 - b2 * c1) + a1 * (b2 * c0 - b0 * c2) + a2 * (b0 * c1 - b1 * c0)


def test_signed_clamp():
    clamp = SignedClamp(beta_max=1e4)
    assert clamp(1e-3) == (pytest.approx(1e3), False)
    assert clamp(-1e-3) == (pytest.approx(-1e3), False)
    assert clamp(1e-5) == (1e4, True)
    assert clamp(-1e-5) == (-1e4, True)
    assert clamp(0.0) == (1e4, True)
    assert SignedClamp(1e4, sign_at_zero=-1.0)(0.0) == (-1e4, True)
    for bad in (0.0, -1.0, np.nan):
        with pytest.raises(fc.InputError, match="beta_max"):
            SignedClamp(beta_max=bad)
    with pytest.raises(fc.InputError, match="beta_max"):
        SingularityConsistentSolver(beta_max=0.0)


def test_bad_stacks_are_clear_errors():
    A = np.eye(3)
    with pytest.raises(fc.InputError, match="at least one task"):
        StackedPseudoinverse().solve([])
    with pytest.raises(fc.InputError, match="primary and a secondary"):
        SingularityConsistentSolver().solve([TaskRows("a", A, np.zeros(3), np.zeros(3))])
    with pytest.raises(fc.InputError, match="4 rows for 3 joints"):
        SingularityConsistentSolver().solve(rows_of(np.ones((4, 3)), np.zeros(4), 2))
    with pytest.raises(fc.InputError, match="do not stack"):
        StackedPseudoinverse().solve([TaskRows("a", np.eye(3), np.zeros(3), np.zeros(3)),
                                      TaskRows("b", np.eye(2), np.zeros(2), np.zeros(2))])
    with pytest.raises(fc.InputError, match="damping"):
        StackedPseudoinverse(damping=-1.0)


def test_tall_stack_gets_least_squares():
    A = np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])
    r = np.array([1.0, 1.0, 0.0])
    res = StackedPseudoinverse().solve([TaskRows("a", A, np.zeros(3), r)])
    np.testing.assert_allclose(res.qdd, np.linalg.lstsq(A, r, rcond=None)[0])
    assert res.degenerate


# ------------------------------------------------ the result's singularity measures


def assert_measure(value, expected):
    assert value == pytest.approx(expected, rel=1e-9, abs=1e-12)


def assert_gram_root(value, A):
    """value = sqrt(det(A A^T)) (sqrt(det(A^T A)) for a tall A; |det A| when square),
    against numpy: compared squared, since the root of a round-off det(A A^T) ~ 1e-17
    at a rank-deficient A is 1e-9."""
    assert value >= 0.0
    if A.shape[0] == A.shape[1]:
        assert_measure(value, abs(np.linalg.det(A)))
    G = A @ A.T if A.shape[0] <= A.shape[1] else A.T @ A
    assert_measure(value**2, np.linalg.det(G))


@settings(max_examples=200, deadline=None)
@given(st.integers(1, 4), st.integers(1, 5), st.data())
def test_stacked_measures_are_what_their_names_say(m, n, data):
    A = data.draw(matrix(m, n))
    r = data.draw(arrays(np.float64, m, elements=entries))
    tasks = [TaskRows("all", A, np.zeros(m), r)]
    for res in (StackedPseudoinverse().solve(tasks), StackedPseudoinverse().solve_general(tasks)):
        if m == n:
            assert_measure(res.det_A, np.linalg.det(A))
        else:
            assert np.isnan(res.det_A)
        assert_gram_root(res.gram_root, A)
        assert np.isnan(res.beta_denominator) and np.isnan(res.beta)
        assert res.measures == ()


def test_a_square_stacks_gram_root_is_its_determinant_at_ill_conditioning():
    # hypothesis found it: det(A A^T) = 1e-12 carries round-off of 1e-16, so its root
    # was 4e-5 off |det A| = 1e-6; both paths give |det A| to round-off now
    A = np.array([[0.0, 1.0], [1e-6, 1.0]])
    tasks = [TaskRows("all", A, np.zeros(2), np.zeros(2))]
    for res in (StackedPseudoinverse().solve(tasks), StackedPseudoinverse().solve_general(tasks)):
        assert res.gram_root == pytest.approx(abs(np.linalg.det(A)), rel=1e-12)


@settings(max_examples=200, deadline=None)
@given(st.integers(1, 3), st.data())
def test_prioritized_measures_are_what_their_names_say(p, data):
    A, r = prioritized_stack(p, data)
    tasks = rows_of(A, r, p)
    solver = SingularityConsistentSolver(beta_max=data.draw(st.floats(1e-3, 1e8)))
    m, n = A.shape
    for res in (solver.solve(tasks), solver.solve_general(tasks)):
        if m == n:
            assert_measure(res.det_A, np.linalg.det(A))
            assert res.beta_denominator == res.det_A
        else:
            assert np.isnan(res.det_A)
            # a squared determinant for a wide stack: beta_max is on that scale
            assert_measure(res.beta_denominator, np.linalg.det(A @ A.T))
        assert_gram_root(res.gram_root, A)
        if not res.clamped:
            assert res.beta == 1.0 / res.beta_denominator
        else:
            assert abs(res.beta) == solver.beta_max


@pytest.mark.parametrize("m, n", [(3, 3), (2, 3), (4, 6), (2, 5)])
def test_classical_priority_measures(m, n, rng):
    from flexctrl.paper.baselines import ClassicalPrioritySolver

    for _ in range(10):
        A, r = rng.normal(size=(m, n)), rng.normal(size=m)
        res = ClassicalPrioritySolver().solve(rows_of(A, r, 1))
        if m == n:
            assert_measure(res.det_A, np.linalg.det(A))
        else:
            assert np.isnan(res.det_A)
        assert_gram_root(res.gram_root, A)
        assert np.isnan(res.beta_denominator)


def test_determinant_is_a_deprecated_alias_for_what_it_meant(rng):
    A, r = rng.normal(size=(3, 3)), rng.normal(size=3)
    square = rows_of(A, r, 2)
    wide = rows_of(np.vstack([A[:1], rng.normal(size=(1, 3))]), r[:2], 1)
    cases = [
        (SingularityConsistentSolver().solve(square), "beta_denominator"),
        (SingularityConsistentSolver().solve(wide), "beta_denominator"),
        (StackedPseudoinverse().solve(square), "det_A"),
        (StackedPseudoinverse().solve(wide), "gram_root"),
        (StackedPseudoinverse().solve_general(wide), "gram_root"),
    ]
    for res, field in cases:
        with pytest.warns(DeprecationWarning, match="det_A, gram_root, beta_denominator"):
            value = res.determinant
        assert value == getattr(res, field)
    # the old values: det A (square), det(A A^T) (wide, prioritized), sqrt(det(B B^T))
    with pytest.warns(DeprecationWarning):
        assert cases[0][0].determinant == pytest.approx(np.linalg.det(A), rel=1e-12)
    with pytest.raises(TypeError):
        fc.SolverResult(np.zeros(3), 1.0)  # no positional measure: its meaning changed
