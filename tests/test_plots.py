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
