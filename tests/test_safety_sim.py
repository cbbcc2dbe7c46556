"""Simulation inputs refused at the boundary, controllers that fail, and the plant's
state protected from the controller."""

from __future__ import annotations

import numpy as np
import pytest

import flexctrl as fc
from flexctrl import _checks
from flexctrl.errors import InputError
from flexctrl.paper.scenarios import paper_initial_configuration
from flexctrl.sim.profiles import FromFunction, PiecewiseConstant, as_profile


class _Zero(fc.Controller):
    def compute(self, t, state):
        return fc.ControlOutput(np.zeros(3), {"det_A": 1.0})


# ------------------------------------------------------------ arguments

BAD_ARGS = {
    "period_longer_than_duration": ({"duration": 1.0, "control_period": 10.0},
                                    r"control_period \(10 s\).*duration \(1 s\)"),
    "t0_frozen": ({"duration": 0.01, "t0": 1e17}, r"t0 = 1e\+17"),
    "t0_coarse": ({"duration": 0.01, "t0": 1e12}, r"t0 = 1e\+12"),
    "t0_nan": ({"duration": 0.01, "t0": float("nan")}, "t0"),
    "bounds_str": ({"duration": 0.01, "bounds": "x"}, "bounds must be a flexctrl.StateBounds"),
    "bounds_dict": ({"duration": 0.01, "bounds": {"max_speed": 1.0}}, "bounds"),
    "q0_complex": ({"duration": 0.01, "q0": np.array([0, 0.7, 0.7, 0.7]) + 1e-3j},
                   r"q \(configuration: 1 base \+ 3 arm coordinates\) must be real"),
    "v0_complex": ({"duration": 0.01, "v0": [0j, 0, 0, 1j]},
                   r"v0 \(initial velocity\) must be real"),
    "q0_short": ({"duration": 0.01, "q0": [0.0, 1.0]},
                 r"q \(configuration: 1 base \+ 3 arm coordinates\) must have shape \(4,\)"),
    "duration_huge": ({"duration": 1e8}, "max_samples"),
    "max_samples_exceeded": ({"duration": 1.0, "max_samples": 100}, "max_samples = 100"),
    "max_samples_bad": ({"duration": 0.01, "max_samples": 1.5}, "max_samples"),
    "force_complex": ({"duration": 0.01, "external_force": 1j}, "external_force must be real"),
    "force_str": ({"duration": 0.01, "external_force": "push"}, "external_force"),
    "force_nan_constant": ({"duration": 0.01, "external_force": float("nan")},
                           "external_force must be finite"),
    "controller_not_callable": ({"duration": 0.01, "controller": 3}, "controller must be callable"),
    "duration_zero": ({"duration": 0.0}, "duration"),
    "period_nan": ({"duration": 0.01, "control_period": float("nan")}, "control_period"),
}


@pytest.mark.parametrize("case", sorted(BAD_ARGS))
def test_bad_simulation_arguments_are_refused_before_any_work(robot, case):
    kwargs, match = BAD_ARGS[case]
    kwargs = dict(kwargs)
    controller = kwargs.pop("controller", None)
    calls = []
    with pytest.raises(InputError, match=match):
        fc.simulate(robot, controller if controller is not None else
                    (lambda *a: calls.append(a) or np.zeros(3)), **kwargs)
    assert calls == []


def test_a_long_run_within_max_samples_and_a_period_equal_to_duration_run(robot):
    traj = fc.simulate(robot, None, duration=0.01, control_period=0.01)
    assert len(traj) == 2 and traj.t[-1] == pytest.approx(0.01)
    traj = fc.simulate(robot, None, duration=0.01, t0=1e3)
    assert len(traj) == 11 and traj.metadata["nq"] == 4


# ------------------------------------------------------------ force profiles

BAD_PROFILES = {
    "piecewise_nan_time": (lambda: PiecewiseConstant([0.0, float("nan")], [1.0, 2.0]),
                           "switching times must be finite"),
    "piecewise_inf_time": (lambda: PiecewiseConstant([float("inf")], [1.0]), "finite"),
    "piecewise_str_time": (lambda: PiecewiseConstant(["a"], [1.0]), "switching times"),
    "piecewise_nan_value": (lambda: PiecewiseConstant([0.0], [float("nan")]),
                            "PiecewiseConstant value must be finite"),
    "function_nan_breakpoint": (lambda: FromFunction(lambda t: 1.0, 1, [float("nan")],
                                                     name="push"), "push breakpoints"),
    "impulse_nan_start": (lambda: fc.Impulse(start=float("nan")), "impulse magnitude and start"),
    "impulse_inf_magnitude": (lambda: fc.Impulse(magnitude=float("inf")), "impulse magnitude"),
    "impulse_end_overflow": (lambda: fc.Impulse(start=1.7e308, duration=1.7e308),
                             "impulse end"),
    "impulse_nan_direction": (lambda: fc.Impulse(direction=[float("nan")]), "impulse direction"),
}


@pytest.mark.parametrize("case", sorted(BAD_PROFILES))
def test_non_finite_profiles_are_refused_when_built(case):
    build, match = BAD_PROFILES[case]
    with pytest.raises(InputError, match=match):
        build()


def test_a_custom_profile_with_a_nan_breakpoint_is_refused_by_simulate(robot):
    class Bad(fc.sim.profiles.TimeProfile):
        size = 1
        breakpoints = (0.5, float("nan"))

        def __call__(self, t, side=1):
            return np.zeros(1)

    with pytest.raises(InputError, match="external_force breakpoints"):
        as_profile(Bad(), 1, "external_force")
    with pytest.raises(InputError, match="external_force breakpoints"):
        fc.simulate(robot, None, duration=0.01, external_force=Bad())


BAD_FORCE_FUNCTIONS = {
    "none": (lambda t: None, "returned None"),
    "wrong_shape": (lambda t: [1.0, 2.0], r"returned shape \(2,\)"),
    "nan": (lambda t: float("nan") if t > 0.004 else 0.0, "non-finite"),
    "inf": (lambda t: np.array([np.inf]), "non-finite"),
    "string": (lambda t: "x", "returned 'x'"),
    "complex": (lambda t: 1j, "complex"),
}


@pytest.mark.parametrize("case", sorted(BAD_FORCE_FUNCTIONS))
def test_an_external_force_function_returning_a_bad_value_is_named(robot, case):
    function, match = BAD_FORCE_FUNCTIONS[case]
    with pytest.raises(InputError, match=match) as err:
        fc.simulate(robot, None, duration=0.01, external_force=function)
    assert "external_force" in str(err.value) and " s" in str(err.value)
    assert "at t = " in str(err.value)


# ------------------------------------------------------------ controllers that fail


class _Raises(fc.Controller):
    def compute(self, t, state):
        if t >= 0.005 - 1e-12:
            raise ZeroDivisionError("boom")
        return fc.ControlOutput(np.zeros(3), {"det_A": 1.0})


def test_a_controller_that_raises_keeps_the_run_and_names_the_time(robot):
    q0 = paper_initial_configuration(robot)
    traj = fc.simulate(robot, _Raises(robot), duration=0.02, q0=q0)
    assert traj.status == "failed" and not traj.completed
    assert "ZeroDivisionError: boom" in traj.message and "t = 0.005 s" in traj.message
    assert traj.stop_time == pytest.approx(0.005)
    assert len(traj) == 5 and traj.t[-1] < traj.stop_time
    assert traj.signals["det_A"].shape == (5,)
    assert np.isfinite(traj.q).all() and np.isfinite(traj.tau).all()
    with pytest.raises(ZeroDivisionError, match="boom"):
        fc.simulate(robot, _Raises(robot), duration=0.02, q0=q0, on_divergence="raise")


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf, 1e200])
def test_a_non_finite_torque_stops_at_that_step_without_a_nan_row(robot, bad):
    def controller(t, q, v, a):
        return np.array([0.0, bad * bad if t >= 0.003 - 1e-12 else 0.0, 0.0])

    traj = fc.simulate(robot, controller, duration=0.01,
                       q0=paper_initial_configuration(robot))
    assert traj.status == "diverged"
    assert "non-finite torque" in traj.message and "t = 0.003 s" in traj.message
    assert traj.stop_time == pytest.approx(0.003)
    assert len(traj) == 3
    for key in ("q", "v", "tau", "f_ext", "base_acceleration", "base_deflection"):
        assert np.isfinite(getattr(traj, key)).all(), key
    with pytest.raises(fc.DivergedError, match=r"t = 0\.003 s"):
        fc.simulate(robot, controller, duration=0.01, on_divergence="raise")


BAD_TORQUES = {
    "none": (None, "torque None"),
    "short": (np.zeros(2), r"shape \(2,\)"),
    "complex": (np.zeros(3) + 1j, "real numbers"),
    "string": ("abc", "torque 'abc'"),
}


@pytest.mark.parametrize("case", sorted(BAD_TORQUES))
def test_a_torque_of_the_wrong_kind_is_named(robot, case):
    value, match = BAD_TORQUES[case]
    with pytest.raises(InputError, match=match) as err:
        fc.simulate(robot, lambda *a: value, duration=0.01)
    assert "controller" in str(err.value) and "t = 0 s" in str(err.value)


def test_the_controller_cannot_write_into_the_plant_state(robot):
    q0 = paper_initial_configuration(robot)
    seen = []

    def writer(t, q, v, a):
        for arr in (q, v, a):
            with pytest.raises(ValueError, match="read-only"):
                arr[0] = 1.0
        seen.append(q)
        return np.zeros(3)

    traj = fc.simulate(robot, writer, duration=0.005, q0=q0)
    reference = fc.simulate(robot, None, duration=0.005, q0=q0)
    np.testing.assert_array_equal(traj.q, reference.q)
    assert len(seen) == 6 and seen[0] is not seen[1]
    np.testing.assert_array_equal(seen[0], q0)  # a copy: later steps did not move it


def test_a_controller_that_tries_to_write_fails_the_run_clearly(robot):
    def writer(t, q, v, a):
        q[1] += 1.0
        return np.zeros(3)

    traj = fc.simulate(robot, writer, duration=0.005)
    assert traj.status == "failed" and "read-only" in traj.message and len(traj) == 0


def test_a_logged_signal_that_changes_shape_is_named(robot):
    def controller(t, q, v, a):
        return fc.ControlOutput(np.zeros(3), {"wobbly": np.zeros(1 if t < 0.002 else 2)})

    with pytest.raises(InputError, match="'wobbly' with changing shapes"):
        fc.simulate(robot, controller, duration=0.01)


def test_signals_logged_at_some_steps_are_nan_elsewhere(robot):
    def controller(t, q, v, a):
        log = {"late": np.array([t, 2 * t])} if 0.002 < t < 0.006 else {}
        return fc.ControlOutput(np.zeros(3), log)

    traj = fc.simulate(robot, controller, duration=0.01)
    late = traj.signals["late"]
    assert late.shape == (11, 2)
    assert np.isnan(late[:3]).all() and np.isnan(late[6:]).all()
    np.testing.assert_allclose(late[3:6, 1], 2 * traj.t[3:6])


# ------------------------------------------------------------ Controller.__call__

BAD_CALLS = {
    "q_short": (lambda q, v, a: (q[:3], v, a), r"q \(configuration\) must have shape \(4,\)"),
    "q_nan": (lambda q, v, a: (np.where(np.arange(4) == 2, np.nan, q), v, a),
              r"q \(configuration\) must be finite"),
    "q_complex": (lambda q, v, a: (q + 0j, v, a), r"q \(configuration\) must be real"),
    "v_long": (lambda q, v, a: (q, np.zeros(5), a), r"v \(velocity\) must have shape \(4,\)"),
    "v_inf": (lambda q, v, a: (q, np.full(4, np.inf), a), r"v \(velocity\) must be finite"),
    "a_wrong": (lambda q, v, a: (q, v, np.zeros(3)), r"base_acceleration must have shape \(1,\)"),
    "a_nan": (lambda q, v, a: (q, v, np.array([np.nan])), "base_acceleration must be finite"),
    "a_none": (lambda q, v, a: (q, v, None), "base_acceleration"),
    "q_str": (lambda q, v, a: ("q", v, a), r"q \(configuration\)"),
}


@pytest.mark.parametrize("case", sorted(BAD_CALLS))
def test_controller_call_validates_its_inputs(robot, case):
    make, match = BAD_CALLS[case]
    controller = _Zero(robot)
    q, v, a = make(paper_initial_configuration(robot), np.zeros(4), np.zeros(1))
    with pytest.raises(InputError, match=match):
        controller(0.0, q, v, a)


@pytest.mark.parametrize("t", [float("nan"), float("inf"), "0", None])
def test_controller_call_validates_the_time(robot, t):
    with pytest.raises(InputError, match=r"t \(time\)"):
        _Zero(robot)(t, paper_initial_configuration(robot), np.zeros(4), np.zeros(1))


def test_controller_call_accepts_good_inputs_and_lists(robot):
    q0 = paper_initial_configuration(robot)
    out = _Zero(robot)(0.0, list(q0), [0.0] * 4, [0.0])
    assert out.tau.shape == (3,)
    out = _Zero(robot, base_acceleration="predicted")(0.0, q0, np.zeros(4), None)
    assert out.tau.shape == (3,)


def test_checks_vector_refuses_complex_and_keeps_reals():
    with pytest.raises(InputError, match="x must be real"):
        _checks.vector([1.0, 2j], 2, "x")
    with pytest.raises(InputError, match="x must be real"):
        _checks.vector(np.zeros(2, dtype=complex), 2, "x")
    arr = np.zeros(2)
    assert _checks.vector(arr, 2, "x", copy=False) is arr


def test_zero_noise_and_a_paper_run_are_unaffected(robot):
    from flexctrl.studies.perturb import Perturbed

    q0 = paper_initial_configuration(robot)
    pfvs = fc.PFVS.paper(robot, path_point=robot.state(q0).end_tip_position, path_tangent=(1, 0, 0),
                   g_b=20.0)
    plain = fc.simulate(robot, pfvs, duration=0.05, q0=q0, external_force=fc.Impulse(start=0.01))
    wrapped = fc.simulate(robot, Perturbed(pfvs), duration=0.05, q0=q0,
                          external_force=fc.Impulse(start=0.01))
    assert plain.completed and wrapped.completed
    np.testing.assert_array_equal(plain.q, wrapped.q)
    np.testing.assert_array_equal(plain.signals["det_B"], wrapped.signals["det_B"])


def test_a_long_run_costs_little_more_memory_than_its_results():
    # Logged signals are preallocated arrays, not per-step Python objects: the peak
    # traced while a 10 s PFVS run is simulated stays within 1.6x the bytes of what it
    # returns (measured: 2.6 MiB for 1.9 MiB, 1.38x; with the per-step lists of before, 4.55x).
    import tracemalloc

    from flexctrl.paper.scenarios import VSStudy

    study = VSStudy("PFVS", duration=10.0)
    robot = fc.paper.paper_robot()
    study.with_(duration=0.01).run(robot)  # imports and caches outside the measurement
    tracemalloc.start()
    try:
        traj = study.run(robot)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    result = sum(a.nbytes for a in (traj.t, traj.q, traj.v, traj.tau, traj.f_ext,
                                    traj.base_acceleration, traj.base_deflection))
    result += sum(a.nbytes for a in traj.signals.values())
    assert traj.completed
    assert peak < 1.6 * result, (peak, result)
