"""How a linear response splits over its modes over a window (flexctrl._impulse), checked
against the response itself: each mode's part sampled from the matrix exponential of its
own block, its RMS over the window computed from the samples."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg

from flexctrl import _impulse


def _rms(block: np.ndarray, z0: np.ndarray, after: float, until: float) -> float:
    """RMS over [after, until] s of the first coordinate of expm(block t) z0, sampled
    finely (20001 points: the trapezoid rule's error is far below the 1 % asked)."""
    t = np.linspace(after, until, 20001)
    y = np.array([(scipy.linalg.expm(block * ti) @ z0)[0] for ti in t])
    mean = np.sum(0.5 * (y[1:] ** 2 + y[:-1] ** 2) * np.diff(t)) / (until - after)
    return math.sqrt(mean)


def test_shares_are_the_rms_of_each_modes_part_of_the_response():
    # one coordinate moved by a real mode (decay 1.5 1/s) and an oscillation (25 rad/s,
    # decay 0.8 1/s): A block-diagonal, so each part is its block's response, and the
    # shares must be their RMS over [1, 2.5] s relative to the sum. The formula takes an
    # oscillation's mean square as half its envelope's (cos^2 averaged over many periods);
    # over the window's 6 periods the sampled one differs by its ripple, under 1 %
    real = np.array([[-1.5]])
    osc = np.array([[-0.8, 25.0], [-25.0, -0.8]])
    A = scipy.linalg.block_diag(real, osc)
    z0 = np.array([1.0, 0.7, 0.0])
    # the watched coordinate is the sum of the real mode's and the oscillator's first
    C = np.array([1.0, 1.0, 0.0])
    values, vectors = np.linalg.eig(A)
    # mode_shares watches one coordinate: change basis so that it is coordinate 0
    T = np.vstack((C, np.eye(3)[1:]))
    shares = _impulse.mode_shares(values, T @ vectors, T @ z0, 0, 1.0, 2.5)
    parts = np.array([_rms(real, z0[:1], 1.0, 2.5), _rms(osc, z0[1:], 1.0, 2.5)])
    expected = parts / parts.sum()
    real_share = shares[np.abs(values.imag) < 1e-12].sum()
    assert real_share == pytest.approx(expected[0], rel=0.01)
    assert shares.sum() == pytest.approx(1.0)


def test_a_real_negative_eigenvalue_of_a_map_is_not_half_a_pair():
    # a sampled map's eigenvalues +0.999 and -0.999 ring with the same envelope; with
    # equal amplitudes their shares are equal. Their s = ln(lambda)/T: the negative one
    # has Im s = pi/T, and only the map's own test (lambda real) says it has no twin
    T = 1e-3
    lam = np.array([0.999, -0.999])
    s = np.log(lam.astype(complex)) / T
    vectors = np.array([[1.0, 1.0], [1.0, -1.0]])
    z0 = np.array([1.0, 0.0])  # c = (0.5, 0.5)
    shares = _impulse.mode_shares(s, vectors, z0, 0, 0.0, 0.5, pairs=np.abs(lam.imag) > 0)
    np.testing.assert_allclose(shares, [0.5, 0.5], rtol=1e-12)
    unmasked = _impulse.mode_shares(s, vectors, z0, 0, 0.0, 0.5)
    assert unmasked[1] < 0.45  # what the default test gets wrong here


def test_envelope_rms_closed_form():
    # RMS of e^{-sigma t} over [a, b]: sqrt((e^{-2 sigma a} - e^{-2 sigma b}) / (2 sigma (b - a)))
    assert _impulse.envelope_rms(2.0, 0.5, 1.5) == pytest.approx(
        math.sqrt((math.exp(-2.0) - math.exp(-6.0)) / 4.0), rel=1e-14)
    assert _impulse.envelope_rms(0.0, 0.5, 1.5) == 1.0
    assert _impulse.envelope_rms(math.inf, 0.0, 1.0) == 0.0
    assert _impulse.envelope_rms(-1.0, 0.0, 1.0) > 1.0  # a growing mode
