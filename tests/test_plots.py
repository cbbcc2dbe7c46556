"""Figure helpers (flexctrl/plots.py) that a reader relies on."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import pytest

from flexctrl.views.figures import align_zeros


@pytest.mark.parametrize("first, second", [((-1.0, 3.0), (-0.1, 10.0)),
                                           ((0.0, 3.0), (-2.0, 5.0)),
                                           ((-4.0, 1.0), (-0.5, 0.5))])
def test_twin_axes_share_their_zero_and_keep_their_data(first, second):
    """Panel (c)'s force and deflection axes: 0 N and 0 mm at the same height, and
    neither range cut."""
    fig, ax = plt.subplots()
    ax2 = ax.twinx()
    ax.set_ylim(*first)
    ax2.set_ylim(*second)
    align_zeros(ax, ax2)
    heights = []
    for a, (lo, hi) in ((ax, first), (ax2, second)):
        new_lo, new_hi = a.get_ylim()
        assert new_lo <= lo and new_hi >= hi
        heights.append(-new_lo / (new_hi - new_lo))
    assert heights[0] == pytest.approx(heights[1], abs=1e-12)
    plt.close(fig)


def test_the_force_norm_axis_has_no_negative_ticks():
    """On a base of several axes panel (c) plots ||F_ext||, which is never negative: the
    axis reaches below 0 to share its zero with the deflection axis, but labels none of
    that part (a tick at -20 N would read as a force)."""
    import numpy as np

    from flexctrl.sim.trajectory import Trajectory
    from flexctrl.views.figures import plot_base

    t = np.linspace(0.0, 1.0, 101)
    f = np.zeros((101, 3))
    f[10:15, 0] = 50.0
    dev = np.zeros((101, 3))
    dev[15:, 0] = -2e-3 * np.exp(-3.0 * t[15:]) * np.cos(40.0 * t[15:])  # swings below 0
    traj = Trajectory(t=t, q=np.zeros((101, 4)), v=np.zeros((101, 4)), tau=np.zeros((101, 1)),
                      f_ext=f, base_acceleration=np.zeros((101, 3)), base_deflection=dev)
    fig, ax = plt.subplots()
    plot_base(ax, traj)
    lo, hi = ax.get_ylim()
    assert lo < 0.0 < hi  # the zeros are aligned, so the axis does reach below 0
    ticks = ax.get_yticks()
    assert ticks.min() >= 0.0 and 0.0 in ticks and ticks.max() <= hi
    plt.close(fig)
