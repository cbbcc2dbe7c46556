"""flexctrl.model.directions.world_directions: the world-direction selections that the
tasks, the planners and the analysis helpers share (one function, re-exported)."""

from __future__ import annotations

import numpy as np
import pytest

import flexctrl.tasks
import flexctrl.tasks.end_tip
import flexctrl.tasks.path_following
from flexctrl.errors import InputError
from flexctrl.model.directions import world_directions
from flexctrl.paper import rlm


def test_letters_pick_rows_of_the_identity_in_the_order_given():
    np.testing.assert_array_equal(world_directions("xy"), [[1, 0, 0], [0, 1, 0]])
    np.testing.assert_array_equal(world_directions("z"), [[0, 0, 1]])
    np.testing.assert_array_equal(world_directions("zx"), [[0, 0, 1], [1, 0, 0]])
    np.testing.assert_array_equal(world_directions("xyz"), np.eye(3))
    assert world_directions("xy").dtype == np.float64


def test_a_matrix_of_orthonormal_rows_comes_back_as_floats():
    r = np.sqrt(0.5)
    S = world_directions([[r, r, 0], [-r, r, 0]])
    np.testing.assert_array_equal(S, [[r, r, 0], [-r, r, 0]])
    # one row given as a vector is a 1 x 3 selection
    np.testing.assert_array_equal(world_directions([0, 0, 1]), [[0.0, 0.0, 1.0]])
    # the caller's array is copied, not aliased
    rows = np.array([[1.0, 0.0, 0.0]])
    world_directions(rows)[0, 0] = 5.0
    assert rows[0, 0] == 1.0


@pytest.mark.parametrize("bad, match", [
    ("", "distinct letters"), ("xw", "distinct letters"), ("xx", "distinct letters"),
    ("XY", "distinct letters"),
    (np.zeros((2, 2)), r"m x 3 matrix, got shape \(2, 2\)"),
    (np.eye(4)[:, :3], r"m x 3 matrix, got shape \(4, 3\)"),
    (np.zeros((1, 2, 3)), "m x 3 matrix"),
    ([[np.nan, 0.0, 0.0]], "finite"),
    ([[1.0, 1.0, 0.0]], "orthonormal"),
    ([[1.0, 0.0, 0.0], [1.0, 0.0, 0.0]], "orthonormal"),
])
def test_bad_directions_are_input_errors_naming_the_problem(bad, match):
    with pytest.raises(InputError, match=match):
        world_directions(bad)


def test_one_function_everywhere_it_is_imported():
    # re-exports, not copies
    assert flexctrl.tasks.world_directions is world_directions
    assert flexctrl.tasks.end_tip.world_directions is world_directions
    assert flexctrl.tasks.path_following.world_directions is world_directions
    assert rlm.world_directions is world_directions
