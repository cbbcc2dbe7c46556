"""A controller's structure is what its constructor names, never which keywords happen
to be present (issue 16): the paper's laws by name (``.paper``), the generic stacks
from explicit :class:`~flexctrl.Level` objects, an explicit ``reset(state0)`` where
targets, the static load and g_b are taken, and a ``repr`` that prints the stack."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import flexctrl as fc
from flexctrl.errors import InputError
from flexctrl.paper import PAPER_GAINS, paper_initial_configuration, paper_robot
from flexctrl.solvers import (
    DampedLevel,
    ExactLevel,
    HierarchicalSolver,
    SingularityConsistentSolver,
    StackedPseudoinverse,
)


@pytest.fixture(scope="module")
def robot():
    return paper_robot()


@pytest.fixture(scope="module")
def x0(robot):
    return robot.state(paper_initial_configuration(robot)).end_tip_position


def test_the_paper_laws_are_named_and_solved_as_printed(robot, x0):
    pivs = fc.PIVS.paper(robot, x0, **PAPER_GAINS)
    rlvs = fc.RLVS.paper(robot, x0, **PAPER_GAINS)
    pfvs = fc.PFVS.paper(robot, x0, g_b=20.0)
    assert isinstance(pivs.solver, SingularityConsistentSolver)
    assert pivs.solver.beta_max == PAPER_GAINS["beta_max"]
    assert [t.name for lv in pivs.levels for t in lv] == ["end_tip", "imposed_force"]
    assert [t.name for lv in rlvs.levels for t in lv] == ["imposed_force", "end_tip"]
    assert isinstance(pfvs.solver, StackedPseudoinverse)
    for c in (pivs, rlvs, pfvs):
        assert c.base_acceleration == "measured"
        assert c.imposed_force.static_load is None


@pytest.mark.parametrize("kwargs", [{}, {"posture": None}, {"vs_method": DampedLevel(0.5)},
                                    {"posture": None, "vs_method": DampedLevel(0.5)},
                                    {"g_b": 20.0}])
def test_the_generic_stacks_are_hierarchical_whatever_keywords_are_given(robot, x0, kwargs):
    # surprise 1 (beta_max swapped the solver) and 2 (PFVS posture=None swapped it): the
    # generic constructors always build a HierarchicalSolver of Level objects
    for make in (fc.PIVS, fc.RLVS):
        c = make(robot, x0, **kwargs)
        assert isinstance(c.solver, HierarchicalSolver), (make, kwargs)
    if "posture" not in kwargs or "vs_method" in kwargs:
        assert isinstance(fc.PFVS(robot, x0, **kwargs).solver, HierarchicalSolver), kwargs


def test_the_old_spellings_warn_and_build_exactly_the_paper_law(robot, x0):
    q0 = paper_initial_configuration(robot)
    with pytest.warns(DeprecationWarning, match=r"PIVS\.paper"):
        old = fc.PIVS(robot, x0, beta_max=1e4, g_b=20.0, base_acceleration="measured",
                      static_load=None, posture=None)
    with pytest.warns(DeprecationWarning, match=r"PFVS\.paper"):
        old_pfvs = fc.PFVS(robot, x0, g_b=20.0, base_acceleration="measured",
                           static_load=None, posture=None)
    new, new_pfvs = fc.PIVS.paper(robot, x0, beta_max=1e4, g_b=20.0), fc.PFVS.paper(
        robot, x0, g_b=20.0)
    push = fc.Impulse(3.0, 0.01, 0.05)
    for a, b in ((old, new), (old_pfvs, new_pfvs)):
        assert type(a.solver) is type(b.solver)
        ta = fc.simulate(robot, a, duration=0.1, q0=q0, external_force=push)
        tb = fc.simulate(robot, b, duration=0.1, q0=q0, external_force=push)
        np.testing.assert_array_equal(ta.q, tb.q)  # the same law, bit for bit


def test_levels_carry_their_method_and_no_index_matched_lists(robot, x0):
    # surprise 3: a level is one object, tasks and method together
    hand = fc.EndTipTask(x0, K_p=4e4, K_v=300.0, directions="xy")
    force = fc.ImposedForceTask(G_b=20.0, k=robot.k)
    posture = fc.PostureTask(robot.n, K_p=100.0, K_v=20.0)
    c = fc.VSController(robot, [fc.Level(hand), fc.Level(force, DampedLevel(0.3)),
                                fc.Level(posture)], end_tip=hand, imposed_force=force, name="mine")
    assert c.solver.methods == (ExactLevel(), DampedLevel(0.3), ExactLevel())
    with pytest.raises(InputError, match="not a mix"):
        fc.VSController(robot, [fc.Level(hand), force], end_tip=hand, imposed_force=force,
                        name="mixed")
    with pytest.raises(InputError, match="pass solver=None"):
        fc.VSController(robot, [fc.Level(hand), fc.Level(force)], HierarchicalSolver(
            (ExactLevel(), ExactLevel())), end_tip=hand, imposed_force=force, name="both")
    with pytest.raises(TypeError, match="method"):
        fc.Level(hand, "damped")


def test_reset_with_a_state_takes_targets_static_load_and_g_b_from_it(robot):
    # surprise 4: what a run takes from its start is taken in reset(state0), not hidden
    # in the first reference(); stepping elsewhere afterwards does not move it
    q0 = paper_initial_configuration(robot)
    q1 = robot.configuration(np.deg2rad([30.0, 50.0, 40.0]))
    s0, s1 = robot.state(q0), robot.state(q1)
    c = fc.PIVS(robot, static_load="initial")
    c.reset(s0)
    end_tip, force = c.end_tip, c.imposed_force
    np.testing.assert_array_equal(end_tip.target.position, s0.end_tip_position)
    np.testing.assert_array_equal(force.static_load, robot.static_base_load(q0))
    g_b0 = force.G_b.copy()
    assert g_b0.min() > 0.0  # chosen for the damping ratio at s0
    c.step(0.0, s1.q, s1.v, None)
    np.testing.assert_array_equal(end_tip.target.position, s0.end_tip_position)
    np.testing.assert_array_equal(force.G_b, g_b0)
    # without a state, the first step takes them from its own state
    c.reset()
    c.step(0.0, s1.q, s1.v, None)
    np.testing.assert_array_equal(end_tip.target.position, s1.end_tip_position)


def test_repr_prints_the_stack_with_its_methods_and_thresholds(robot, x0):
    text = repr(fc.PIVS(robot, x0))
    assert text.splitlines()[0].startswith("PIVS('flexible_base_3link'")
    assert "reach_threshold=0.05" in text.splitlines()[0]
    assert "1. end_tip (2 rows): ExactLevel" in text
    assert "2. imposed_force (1 rows): DampedLevel(damping=0.3)" in text
    assert "3. posture (3 rows)" in text
    paper = repr(fc.PIVS.paper(robot, x0, **PAPER_GAINS))
    assert "SingularityConsistentSolver(beta_max=10000.0" in paper


def test_old_module_paths_and_names_still_import_with_a_warning():
    import importlib
    import sys

    for old, new in (("flexctrl.scenarios", "flexctrl.paper.scenarios"),
                     ("flexctrl.viz", "flexctrl.views.meshcat")):
        sys.modules.pop(old, None)
        with pytest.warns(DeprecationWarning, match=new.replace(".", r"\.")):
            module = importlib.import_module(old)
        assert module is importlib.import_module(new)
    with pytest.warns(DeprecationWarning, match="flexctrl.paper.robot"):
        assert fc.paper_robot is importlib.import_module("flexctrl.paper").paper_robot
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(AttributeError, match="no attribute 'no_such_name'"):
            fc.no_such_name  # noqa: B018 - a name that never was is no deprecation


def test_one_name_for_the_end_tip_directions(robot, x0):
    # PFVS's end-tip directions are `directions`, as PIVS's; `plane` (its old name) warns
    new = fc.PFVS(robot, x0, directions="xy")
    with pytest.warns(DeprecationWarning, match=r"PFVS\(directions=\.\.\.\)"):
        old = fc.PFVS(robot, x0, plane="xy")
    assert new.end_tip.dimension == old.end_tip.dimension == 2
    with pytest.raises(InputError, match="not both"):
        fc.PFVS(robot, x0, directions="xy", plane="xy")
