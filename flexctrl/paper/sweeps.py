"""The study scenario: the paper's Sec. 5.1 set-up (:class:`~flexctrl.scenarios.VSStudy`)
with every parameter a sweep may vary, and the run that turns one parameter set into
one row of results.

A run: the controller (built on the controller's model, possibly perturbed, by
:func:`build_controller`) holds the end-tip at its initial position from the paper's
singular q0 while a push acts on the base; :func:`flexctrl.simulate` integrates the
nominal plant. Its outcome columns are :data:`OUTCOME_COLUMNS`.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import warnings

import numpy as np

from ..analysis import vs_metrics
from ..errors import InputError
from ..model.robot import FlexibleBaseRobot
from ..sim import StateBounds, Trajectory, simulate
from ..sim.signals import VS_ACTIVE
from ..studies.kinds import ScenarioKind
from ..studies.parameters import Parameter, coerce_in
from ..studies.perturb import Perturbed, perturbed_robot
from .baselines.nullspace_vs import NullSpaceVS
from .baselines.rlm_tracking import RLMTracking
from .baselines.vs_momentum_switch import VSMomentumSwitch
from .baselines.vs_switch_off import VSSwitchOff
from .laws import PAPER_BETA_MAX, PAPER_G_B, PAPER_K_P, PAPER_K_V
from .scenarios import (
    STUDY_BOUNDS,
    VS_CONTROLLERS,
    VSStudy,
    paper_initial_configuration,
    study_push,
)

#: The baselines of Refs. [5]-[8], by sweep name.
BASELINES = {"RLM": RLMTracking, "NSVS": NullSpaceVS, "VSOFF": VSSwitchOff,
             "VSMC": VSMomentumSwitch}
#: Every controller a sweep can run: the paper's three and the four baselines.
CONTROLLERS = (*VS_CONTROLLERS, *BASELINES)
#: Names used in figures and tables.
CONTROLLER_LABELS = {"PIVS": "PIVS (14)", "RLVS": "RLVS (13)", "PFVS": "PFVS (15)",
                     "RLM": "RLM [5]", "NSVS": "null-space VS [6]",
                     "VSOFF": "VS off [7]", "VSMC": "VS/momentum [8]"}

_P = Parameter
PARAMETERS: dict[str, Parameter] = {p.name: p for p in (
    _P("controller", str, "PFVS", "", "PIVS, RLVS, PFVS (the paper); RLM [5], NSVS [6], "
       "VSOFF [7], VSMC [8] (the predecessors)", CONTROLLERS),
    _P("K_p", float, PAPER_K_P, "1/s^2", "end-tip position gain (PFVS: normal to the path)"),
    _P("K_v", float, PAPER_K_V, "1/s", "end-tip velocity gain"),
    _P("g_b", float, PAPER_G_B, "N s/m", "inertial damping (not used by RLM)"),
    _P("beta_max", float, PAPER_BETA_MAX, "1/(kg m^3)",
       "Singularity-Consistent clamp (PIVS, RLVS, RLM, VSOFF, VSMC)"),
    _P("threshold", float, 1e-5, "kg m^3",
       "|det A| below which VSOFF switches VS off and VSMC switches to momentum conservation"),
    _P("hysteresis", float, 1.0, "",
       "threshold_on / threshold (>= 1; 1: no hysteresis) of VSOFF and VSMC"),
    _P("min_singular_value", float, 0.0, "kg m",
       "NSVS: singular values of h_bm N at or below this are dropped"),
    _P("push", float, 3.0, "N", "base disturbance, signed (negative: toward -x)"),
    _P("push_duration", float, 0.05, "s", "length of the push, from push_start"),
    _P("push_start", float, 1.0, "s", "time the push begins"),
    _P("duration", float, 6.0, "s", "simulated time"),
    _P("control_period", float, 1e-3, "s", "time between controller calls"),
    _P("mass_scale", float, 1.0, "", "controller model's arm masses / the plant's"),
    _P("inertia_scale", float, 1.0, "", "extra factor on the model's arm inertias"),
    _P("stiffness_scale", float, 1.0, "", "controller model's K_b / the plant's"),
    _P("damping_scale", float, 1.0, "", "controller model's D_b / the plant's"),
    _P("joint_damping_scale", float, 1.0, "", "controller model's D_m / the plant's"),
    _P("accel_noise", float, 0.0, "m/s^2", "std of the noise on the measured base acceleration"),
    _P("accel_bias", float, 0.0, "m/s^2", "bias on the measured base acceleration"),
    _P("velocity_noise", float, 0.0, "rad/s", "std of the noise on each joint velocity"),
    _P("velocity_bias", float, 0.0, "rad/s", "bias on each joint velocity"),
    _P("delay", int, 0, "periods", "control delay, whole control periods"),
    _P("torque_limit", float, math.inf, "N m", "joint torque saturation (inf: none)"),
    _P("seed", int, 0, "", "seed of the measurement noise"),
    _P("max_speed", float, STUDY_BOUNDS.max_speed, "rad/s",
       "a run counts as diverged beyond this joint speed"),
    _P("max_base_deflection", float, STUDY_BOUNDS.max_base_deflection, "m",
       "... or beyond this base deflection"),
)}

#: What a run reports, in CSV order (units in :data:`OUTCOME_UNITS`).
OUTCOME_COLUMNS = ("status", "bounded", "stop_time", "peak_deflection", "settling_time",
                   "rms_error_x", "rms_error_y", "peak_torque", "switches",
                   "vs_off_fraction", "message")
OUTCOME_UNITS = {"stop_time": "s", "peak_deflection": "m", "settling_time": "s",
                 "rms_error_x": "m", "rms_error_y": "m", "peak_torque": "N m"}


def coerce(name: str, value) -> float | int | str:
    """``value`` as the type of parameter ``name``, or an :class:`InputError` naming
    the parameter and the problem."""
    return coerce_in(PARAMETERS, name, value)


def complete(params: dict) -> dict:
    """Every parameter, in :data:`PARAMETERS` order: the given ones (checked) and the
    defaults."""
    for name in params:
        coerce(name, params[name])
    return {name: coerce(name, params[name]) if name in params else p.default
            for name, p in PARAMETERS.items()}


def row_key(params: dict) -> str:
    """A stable key of a complete parameter set: 16 hex digits of the SHA-1 of its
    JSON (sorted keys, floats as Python's shortest round-trip repr)."""
    text = json.dumps(complete(params), sort_keys=True, allow_nan=True)
    return hashlib.sha1(text.encode()).hexdigest()[:16]


@functools.lru_cache(maxsize=1)
def _plant() -> FlexibleBaseRobot:
    from .robot import paper_robot

    return paper_robot()


def build_controller(params: dict, robot: FlexibleBaseRobot):
    """The controller of a parameter set on ``robot`` (the controller's model),
    holding the end-tip at its initial position; the paper's three through
    :meth:`VSStudy.build_controller`, with every gain passed explicitly."""
    p = complete(params)
    name = p["controller"]
    if name in VS_CONTROLLERS:
        return _study(p).build_controller(robot)
    x0 = robot.state(paper_initial_configuration(robot)).end_tip_position
    gains = {"K_p": p["K_p"], "K_v": p["K_v"]}
    if name == "RLM":
        return RLMTracking(robot, x0, beta_max=p["beta_max"], **gains)
    if name == "NSVS":
        return NullSpaceVS(robot, x0, g_b=p["g_b"], min_singular_value=p["min_singular_value"],
                           **gains)
    if p["hysteresis"] < 1.0:
        raise InputError(f"hysteresis must be >= 1 (threshold_on / threshold), got "
                         f"{p['hysteresis']!r}")
    cls = BASELINES[name]
    return cls(robot, x0, threshold=p["threshold"],
               threshold_on=p["threshold"] * p["hysteresis"], g_b=p["g_b"],
               beta_max=p["beta_max"], **gains)


def _study(p: dict) -> VSStudy:
    return VSStudy(controller=p["controller"], beta_max=p["beta_max"], push=p["push"],
                   g_b=p["g_b"], K_p=p["K_p"], K_v=p["K_v"], duration=p["duration"],
                   control_period=p["control_period"], max_speed=p["max_speed"],
                   max_base_deflection=p["max_base_deflection"])


def _push(p: dict):
    push = study_push(p["push"])
    if p["push_duration"] == push.duration and p["push_start"] == push.start:
        return push
    return type(push)(magnitude=push.magnitude, start=p["push_start"],
                      duration=p["push_duration"], direction=push.direction)


def simulate_run(params: dict, plant: FlexibleBaseRobot | None = None) -> Trajectory:
    """The trajectory of one parameter set (the paper robot as the plant)."""
    p = complete(params)
    plant = _plant() if plant is None else plant
    model = perturbed_robot(plant, mass_scale=p["mass_scale"], inertia_scale=p["inertia_scale"],
                            stiffness_scale=p["stiffness_scale"],
                            damping_scale=p["damping_scale"],
                            joint_damping_scale=p["joint_damping_scale"])
    controller = build_controller(p, model)
    wrapped = Perturbed(controller, accel_noise=p["accel_noise"], accel_bias=p["accel_bias"],
                        velocity_noise=p["velocity_noise"], velocity_bias=p["velocity_bias"],
                        delay=p["delay"], torque_limit=p["torque_limit"], seed=p["seed"],
                        k=plant.k)
    return simulate(plant, wrapped if wrapped.active else controller, duration=p["duration"],
                    q0=paper_initial_configuration(plant), external_force=_push(p),
                    control_period=p["control_period"],
                    bounds=StateBounds(max_base_deflection=p["max_base_deflection"],
                                       max_speed=p["max_speed"]),
                    metadata={"sweep_parameters": p})


def outcome(traj: Trajectory, push_start: float = 1.0) -> dict:
    """The outcome columns of a run (see :data:`OUTCOME_COLUMNS`)."""
    with warnings.catch_warnings():  # a run stopped before the push has no RMS: NaN
        warnings.simplefilter("ignore", RuntimeWarning)
        m = vs_metrics(traj, "run", push_start=push_start)
    active = traj.signals.get(VS_ACTIVE)
    switches = int(np.count_nonzero(np.diff(np.concatenate(([1.0], active))))) \
        if active is not None else 0
    return {"status": traj.status, "bounded": int(m.bounded), "stop_time": m.stop_time,
            "peak_deflection": m.peak_deflection, "settling_time": m.settling_time,
            "rms_error_x": m.rms_error[0], "rms_error_y": m.rms_error[1],
            "peak_torque": m.peak_torque, "switches": switches,
            "vs_off_fraction": (float(np.mean(active == 0.0)) if active is not None
                                else 0.0),
            "message": traj.message}


def run_row(params: dict) -> dict:
    """One row of a sweep: ``key``, every parameter, and the outcome. A top-level
    function of plain data, so that process pools and Dask workers can run it."""
    p = complete(params)
    traj = simulate_run(p)
    return {"key": row_key(p), **p, **outcome(traj, p["push_start"])}


#: The paper's scenario kind for the sweep engine (``[sweep] scenario = "paper"``, the
#: default of a spec that sets no robot-only parameter), declared in pyproject.toml as
#: the ``paper`` entry point of the ``flexctrl.scenarios`` group.
PAPER = ScenarioKind("paper", PARAMETERS, OUTCOME_COLUMNS, coerce, complete, row_key, run_row,
                     frozenset({"bounded", "switches"}), frozenset({"status", "message"}))
#: The CSV header of a paper-robot sweep (a robot study's: ``kinds.ROBOT.columns``).
COLUMNS = PAPER.columns
