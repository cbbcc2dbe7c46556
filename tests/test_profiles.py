"""Time profiles: values on both sides of their breakpoints, sums, bad input."""

from __future__ import annotations

import numpy as np
import pytest

import flexctrl as fc
from flexctrl.sim.profiles import as_profile


def test_impulse_is_right_continuous_with_a_left_limit():
    p = fc.Impulse(magnitude=2.0, start=0.5, duration=0.25, direction=(1.0, -1.0))
    assert p.size == 2 and p.breakpoints == (0.5, 0.75)
    np.testing.assert_array_equal(p(0.49), [0.0, 0.0])
    np.testing.assert_array_equal(p(0.5), [2.0, -2.0])
    np.testing.assert_array_equal(p(0.5, side=-1), [0.0, 0.0])
    np.testing.assert_array_equal(p(0.75), [0.0, 0.0])
    np.testing.assert_array_equal(p(0.75, side=-1), [2.0, -2.0])
    np.testing.assert_allclose(p.impulse, [0.5, -0.5])
    with pytest.raises(ValueError):
        p(0.6)[0] = 1.0  # values are shared and read-only


def test_piecewise_constant_switches_at_its_times():
    p = fc.PiecewiseConstant([0.0, 2.0], [-0.25, 0.0])
    assert p(-0.1)[0] == 0.0
    assert p(0.0)[0] == -0.25 and p(0.0, side=-1)[0] == 0.0
    assert p(1.99)[0] == -0.25
    assert p(2.0)[0] == 0.0 and p(2.0, side=-1)[0] == -0.25
    np.testing.assert_array_equal(p.sample([0.5, 2.5])[:, 0], [-0.25, 0.0])
    with pytest.raises(fc.InputError, match="must increase"):
        fc.PiecewiseConstant([1.0, 1.0], [0.0, 1.0])
    with pytest.raises(fc.InputError, match="one value per switching time"):
        fc.PiecewiseConstant([1.0], [0.0, 1.0])


def test_sum_and_conversions():
    s = fc.Impulse(1.0, 0.0, 1.0) + fc.PiecewiseConstant([0.5], [2.0])
    assert s.breakpoints == (0.0, 0.5, 1.0)
    assert s(0.75)[0] == 3.0 and s(1.0)[0] == 2.0
    assert as_profile(None, 2, "f")(3.0).tolist() == [0.0, 0.0]
    assert as_profile(1.5, 1, "f")(3.0).tolist() == [1.5]
    assert as_profile(lambda t: [t], 1, "f")(3.0).tolist() == [3.0]
    with pytest.raises(fc.InputError, match="sizes"):
        fc.Zero(1) + fc.Zero(2)
    with pytest.raises(fc.InputError, match="impulse duration"):
        fc.Impulse(duration=0.0)


def _profiles():
    """One of each profile kind whose ``sample`` is its own (not the per-time loop)."""
    imp = fc.Impulse(2.0, 0.5, 0.25, direction=(1.0, -1.0))
    pwc = fc.PiecewiseConstant([0.0, 0.3, 1.0], [[1.0, 2.0], [-0.5, 0.0], [0.0, 3.0]])
    return {"impulse": imp, "piecewise": pwc, "zero": fc.Zero(2),
            "constant": fc.Constant([0.1, -0.2]), "sum": imp + pwc + fc.Constant([1e-3, 0.0])}


@pytest.mark.parametrize("kind", list(_profiles()))
@pytest.mark.parametrize("side", [1, -1])
def test_sample_is_the_calls_bit_for_bit(kind, side):
    """``sample(times, side)`` is row for row ``p(t, side)``, exactly: the compiled loop
    (flexctrl/sim/compiled_loop.py) feeds the samples to the plant instead of the calls,
    and its trajectory must be the Python loop's bit for bit. The times include every
    breakpoint (where the side matters), times just beside them and seeded random ones."""
    p = _profiles()[kind]
    rng = np.random.default_rng(7)
    edges = np.array(p.breakpoints or (0.5,))
    times = np.concatenate((edges, np.nextafter(edges, -np.inf), np.nextafter(edges, np.inf),
                            rng.uniform(-0.5, 1.5, 50), [-1.0, 0.0, 2.0]))
    expected = np.array([p(float(t), side) for t in times])
    got = p.sample(times, side)
    assert got.shape == (times.size, p.size)
    np.testing.assert_array_equal(got, expected)
    assert p.sample([], side).shape == (0, p.size)


def test_sample_of_any_profile_is_its_calls():
    """The default ``sample`` (a function of time) calls the profile once per time."""
    p = fc.FromFunction(lambda t: [np.sin(t), t], 2)
    times = np.linspace(0.0, 1.0, 7)
    np.testing.assert_array_equal(p.sample(times), [[np.sin(t), t] for t in times])


def test_a_subclass_that_changes_the_values_samples_through_its_calls():
    """A subclass of a built-in profile that overrides ``__call__`` only: ``sample`` must
    follow its calls (not the parent's vectorized values), and it no longer says its
    samples may be taken ahead; a plain built-in (and a sum of them) does, a function of
    the user's does not."""
    class Ramped(fc.Impulse):
        def __call__(self, t, side=1):
            return super().__call__(t, side) * (1.0 + t)

    p = Ramped(2.0, 0.5, 0.25)
    times = np.linspace(0.0, 1.0, 41)
    np.testing.assert_array_equal(p.sample(times), [p(float(t)) for t in times])
    assert p.sample(times).max() > 2.0  # the ramp, not the parent's 2.0
    assert not p.samples_exactly() and not (p + fc.Zero(1)).samples_exactly()
    assert all(q.samples_exactly() for q in _profiles().values())
    assert not fc.FromFunction(lambda t: [t], 1).samples_exactly()
