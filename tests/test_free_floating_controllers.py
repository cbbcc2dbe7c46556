"""Controllers of free-floating robots on the Panda satellite (issue 17): reactionless
manipulation against the fixed-base baseline, the generalized-Jacobian controller, and
Singularity-Consistent path following through a dynamic singularity of J*. Every run is
also checked against momentum conservation (no external force acts)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import flexctrl as fc
from flexctrl.controllers import free_floating as ffc
from flexctrl.errors import InputError, ModelError
from flexctrl.model import free_floating as ff
from flexctrl.studies import free_floating as demo


@pytest.fixture(scope="module")
def satellite():
    return ff.satellite_panda()


@pytest.fixture(scope="module")
def reactionless(satellite):
    return demo.reactionless_study(satellite)


@pytest.fixture(scope="module")
def singularity(satellite):
    return demo.singularity_study(satellite)


def test_reactionless_keeps_the_attitude(reactionless):
    """The hand moves 0.3 m up a straight line (final error < 1e-6 m) while the base
    attitude changes by less than 1e-6 rad (measured 2.9e-10: what the torque held
    over a 1 ms period lets through, removed by the attitude PD)."""
    s, _ = reactionless["reactionless"]
    assert s.status == "completed"
    assert s.tip_error_final < 1e-6
    assert s.attitude_change < 1e-6, s.attitude_change


def test_controllers_that_ignore_the_reaction_turn_the_base(reactionless):
    """The generalized-Jacobian controller and the fixed-base baseline move the hand
    as well, but turn the base by ~2e-3 rad (measured 2.1e-3): more than 1e-3, four
    orders of magnitude above the reactionless run."""
    for name in ("generalized_jacobian", "fixed_base"):
        s, _ = reactionless[name]
        assert s.status == "completed"
        assert s.tip_error_final < 1e-6
        assert s.attitude_change > 1e-3, (name, s.attitude_change)


def test_every_controller_run_conserves_momentum(reactionless, singularity):
    """No external force: each completed run keeps the system momentum at its initial
    value (zero) to 1e-10 of the largest momentum the arm carries."""
    runs = [*reactionless.values(), singularity["sc"]]
    for s, _ in runs:
        assert s.momentum_drift < 1e-10, (s.name, s.momentum_drift)


def test_sc_holds_the_path_through_a_dynamic_singularity(satellite, singularity):
    """SC path following (joints 1, 2, 4) crosses det J* = 0 with joint speeds below
    2 rad/s (measured 1.30) and the hand within 2 mm of the line (measured 0.85 mm),
    reaching its end; the exact inverse diverges on the same path (joint speeds past
    the simulator's bound of 1000 rad/s; measured max recorded 640 rad/s, stopped at
    2.48 s). J*'s singularity is not the fixed-base one: they are crossed at hand
    positions more than 5 mm apart (measured x = 7.3 mm and 14.2 mm)."""
    sc, traj = singularity["sc"]
    assert sc.status == "completed"
    assert sc.max_joint_speed < 2.0, sc.max_joint_speed
    assert sc.path_deviation < 2e-3, sc.path_deviation
    assert sc.tip_error_final < 1e-6
    det = traj.signals[ffc.SINGULARITY]
    assert np.nanmin(det) < 0.0 < np.nanmax(det)  # the run crossed det J* = 0
    exact, _ = singularity["exact"]
    assert exact.status == "diverged"
    assert exact.max_joint_speed > 100.0
    points = demo.singular_points(satellite, traj)
    assert len(points["generalized"]) == 1 and len(points["fixed_base"]) == 1
    assert abs(points["generalized"][0] - points["fixed_base"][0]) > 5e-3


def test_vs_controllers_run_on_a_free_flyer(satellite):
    """The compliant-base controllers (PIVS here) run on the free flyer too, and
    conserve the momentum of a drifting, tumbling satellite (no spring: nothing for
    vibration suppression to act on, which its reach warning says)."""
    q0 = satellite.configuration(demo.READY)
    v0 = np.concatenate([[0.01, 0.0, 0.0, 0.0, 0.0, 0.01], np.zeros(7)])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        traj = fc.simulate(satellite, fc.PIVS(satellite, directions="xyz",
                                              base_acceleration="predicted"),
                           duration=1.0, control_period=1e-3, q0=q0, v0=v0)
    assert traj.status == "completed"
    h = np.array([ff.momentum(satellite.state(q, v)) for q, v in zip(traj.q, traj.v,
                                                                      strict=True)])
    assert np.abs(h - h[0]).max() < 1e-10 * np.abs(h[0]).max()
    assert traj.base_deflection.shape == (len(traj), 6)
    assert traj.arm_q().shape == (len(traj), 7)


def test_controllers_refuse_bad_input(satellite):
    """A compliant base, bad joints or method: clear errors at the constructor."""
    with pytest.raises(ModelError, match="free-flyer"):
        ffc.ReactionlessControl(fc.paper.paper_robot())
    with pytest.raises(InputError, match="three distinct"):
        ffc.SingularityConsistentPathControl(satellite, (0.1, 0, 0), 1.0, joints=(0, 0, 1))
    with pytest.raises(InputError, match="method"):
        ffc.SingularityConsistentPathControl(satellite, (0.1, 0, 0), 1.0, method="x")
