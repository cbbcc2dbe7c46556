"""One row of a robot sweep (:mod:`~flexctrl.studies.arms`): the mounted robot of a
parameter set, its start at the static equilibrium, the push, the three runs (the VS
controller, its no-VS reference, the arm held rigid) and their outcome columns
(:data:`~flexctrl.studies.arms.OUTCOME_COLUMNS`); :func:`run_row` is the scenario
kind's ``run_row``."""

from __future__ import annotations

import functools
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..errors import InputError
from ..model.robot import FlexibleBaseRobot
from .arms import _RUNS, ARMS, MOUNTS, OUTCOME_COLUMNS, complete, row_key


def robot_table(p: dict) -> dict:
    """The ``[robot]`` table of ``flexctrl run`` for a parameter set."""
    arm = ARMS.get(p["arm"])
    source = arm.source if arm is not None else p["arm"]
    table = {"arm": source, **MOUNTS[p["mount"]].robot_table(),
             "end_tip_frame": p["end_tip_frame"] or (arm.end_tip_frame if arm else None),
             "gravity": [0.0, 0.0, -p["gravity"]]}
    if arm is not None and arm.locked_joints:
        table["locked_joints"] = list(arm.locked_joints)
    if not Path(source).is_file() and source.endswith(".urdf"):
        # a path under example-robot-data's robots/ folder (mount_on_compliant_base
        # resolves short names only)
        from ..model.loaders import example_robot_urdf

        path, package = example_robot_urdf(source)
        table["arm"], table["package_dirs"] = str(path), [str(package)]
    return table


@functools.lru_cache(maxsize=4)
def _robot(arm: str, end_tip_frame: str, mount: str, gravity: float) -> FlexibleBaseRobot:
    from .runfile import scenario_robot

    p = {"arm": arm, "end_tip_frame": end_tip_frame, "mount": mount, "gravity": gravity}
    return scenario_robot({"robot": robot_table(p)})


def build_robot(p: dict) -> FlexibleBaseRobot:
    """The mounted robot of a parameter set (cached per process)."""
    return _robot(p["arm"], p["end_tip_frame"], p["mount"], p["gravity"])


def arm_configuration(robot: FlexibleBaseRobot, angles) -> np.ndarray:
    """The arm coordinates (nq - k,) of one angle (or displacement) per arm joint:
    Pinocchio's neutral moved by ``angles`` (a continuous joint becomes its (cos, sin)
    pair)."""
    v = np.zeros(robot.nv)
    v[robot.k:] = angles
    return pin.integrate(robot.model, pin.neutral(robot.model), v)[robot.k:]


def posture_angles(robot: FlexibleBaseRobot, p: dict) -> np.ndarray:
    """The arm's posture as one angle per joint, rad: the named posture, and for
    ``posture_seed`` >= 1 a seeded uniform perturbation of +-``posture_spread``, kept
    0.01 rad inside the limits of every bounded one-coordinate joint."""
    if p["posture"] == "documented":
        angles = np.array(ARMS[p["arm"]].posture, dtype=float)
        if angles.size != robot.n:
            raise InputError(f"ARMS[{p['arm']!r}] has {angles.size} posture angles; the "
                             f"mounted arm has n = {robot.n} joints")
    else:
        angles = np.zeros(robot.n)
    if p["posture_seed"] >= 1 and p["posture_spread"] > 0:
        rng = np.random.default_rng([int(p["posture_seed"])])
        angles = angles + rng.uniform(-p["posture_spread"], p["posture_spread"], robot.n)
        model = robot.model
        for i, j in enumerate(robot.arm_joint_ids):
            jm = model.joints[j]
            if jm.nq == 1:
                low = model.lowerPositionLimit[jm.idx_q] + 0.01
                high = model.upperPositionLimit[jm.idx_q] - 0.01
                if low < high:
                    angles[i] = float(np.clip(angles[i], low, high))
    return angles


def vs_controller(robot: FlexibleBaseRobot, name: str, vs_damping: str = "default",
                  q0: np.ndarray | None = None):
    """The VS controller ``name`` with its defaults; with ``vs_damping="modes"`` its VS
    level's damping chosen at the equilibrium ``q0`` by
    :func:`flexctrl.analysis.tune_vs_damping`."""
    from ..controllers import PFVS, PIVS, RLVS

    def make(vs_method=None):
        if name == "PIVS":
            return PIVS(robot, directions="xyz", vs_method=vs_method)
        return {"PFVS": PFVS, "RLVS": RLVS}[name](robot, vs_method=vs_method)

    if vs_damping == "default":
        return make()
    if q0 is None:
        raise InputError("vs_damping = 'modes' needs the start's equilibrium q0")
    from ..analysis import tune_vs_damping

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the reach warning: the run's own controller says it
        choice = tune_vs_damping(robot, make, q0)
    return make(choice.vs_method)


def push_profile(robot: FlexibleBaseRobot, p: dict):
    """The push: ``push`` N along a translation or ``push_torque`` N m about a rotation
    (``push_axis``), from ``push_start`` for ``push_duration`` s."""
    from ..sim.profiles import Impulse

    axes = MOUNTS[p["mount"]].axes
    direction = np.zeros(robot.k)
    direction[axes.index(p["push_axis"])] = 1.0
    magnitude = p["push_torque"] if p["push_axis"].startswith("r") else p["push"]
    return Impulse(magnitude, p["push_start"], p["push_duration"], direction=direction)


def simulate_runs(params: dict) -> dict:
    """The three runs of a parameter set: ``{"vs", "reference", "rigid"}`` ->
    :class:`~flexctrl.Trajectory`, the same robot, start and push."""
    from ..controllers import RigidArm, reference_for
    from ..sim import simulate

    p = complete(params)
    robot = build_robot(p)
    q0 = robot.equilibrium(arm_configuration(robot, posture_angles(robot, p)))
    controller = vs_controller(robot, p["controller"], p["vs_damping"], q0)
    controllers = {"vs": controller, "reference": reference_for(controller),
                   "rigid": RigidArm(robot)}
    push = push_profile(robot, p)
    return {name: simulate(robot, c, duration=p["duration"], q0=q0, external_force=push,
                           control_period=p["control_period"],
                           metadata={"sweep_parameters": p})
            for name, c in controllers.items()}


def spring_energy(traj, stiffness: np.ndarray) -> np.ndarray:
    """:math:`\\frac12 \\sum_j K_{jj} \\Delta x_j^2` over the run (J), the deflection
    measured from the first sample (the equilibrium)."""
    dev = traj.base_deflection - traj.base_deflection[0]
    return 0.5 * (dev**2) @ stiffness


def energy_fraction(traj, stiffness: np.ndarray, push_start: float, after: float) -> float | None:
    """The largest spring energy at ``t >= after`` over its peak at ``t >= push_start``
    (None: the run stopped before ``after``)."""
    if traj.t[-1] < after:
        return None
    e = spring_energy(traj, stiffness)
    peak = float(e[traj.t >= push_start].max())
    late = float(e[traj.t >= after].max())
    return late / peak if peak > 0 else 0.0


def _max_norm(traj, signal: str) -> float | None:
    x = traj.signals.get(signal)
    if x is None or not len(x):
        return None
    x = np.asarray(x, dtype=float).reshape(len(x), -1)
    return float(np.max(np.linalg.norm(x, axis=1)))


def outcome(runs: dict, p: dict, stiffness: np.ndarray) -> dict:
    """The outcome columns (:data:`OUTCOME_COLUMNS`) of the three runs."""
    from ..analysis import compare_runs

    push_end = p["push_start"] + p["push_duration"]
    end = min(float(r.t[-1]) for r in runs.values())
    window = (push_end + p["late_start"], min(end, push_end + p["late_end"]))
    vs, ref, rigid = runs["vs"], runs["reference"], runs["rigid"]
    out: dict = dict.fromkeys(OUTCOME_COLUMNS)
    for suffix, traj in zip(_RUNS, (vs, ref, rigid), strict=True):
        out[f"status{suffix}"] = traj.status
        out[f"energy_fraction{suffix}"] = energy_fraction(traj, stiffness, p["push_start"],
                                                          push_end + p["energy_after"])
    out["max_hand_error"] = _max_norm(vs, "end_tip_error")
    out["max_hand_error_reference"] = _max_norm(ref, "end_tip_error")
    out["message"] = "; ".join(f"{n}: {t.message}" for n, t in runs.items() if t.message)
    if window[0] < window[1]:  # a run stopped before the late window: no late columns
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            to_ref = compare_runs(vs, ref, window=window, stiffness=stiffness)
            to_rigid = compare_runs(vs, rigid, window=window, stiffness=stiffness)
            rigid_self = compare_runs(rigid, rigid, window=window, stiffness=stiffness)
        out["late_energy"] = to_ref.late_energy
        out["late_energy_reference"] = to_ref.late_energy_reference
        out["late_energy_rigid"] = to_rigid.late_energy_reference
        out["growing_reference"] = int(to_ref.reference_growing)
        out["growing_rigid"] = int(to_rigid.reference_growing)
        axes = MOUNTS[p["mount"]].axes
        for a, r, g, s in zip(axes, to_ref.axes, to_rigid.axes, rigid_self.axes, strict=True):
            out[f"late_rms_{a}"] = r.late_rms
            out[f"late_rms_reference_{a}"] = r.late_rms_reference
            out[f"late_rms_rigid_{a}"] = g.late_rms_reference
            out[f"settling_{a}"] = r.settling_time
            out[f"settling_reference_{a}"] = r.settling_time_reference
            out[f"settling_rigid_{a}"] = s.settling_time
            out[f"energy_share_{a}"] = g.energy_share
    return out


def run_row(params: dict) -> dict:
    """One row of a robot sweep: ``key``, every parameter, and the outcome. A top-level
    function of plain data, so that process pools and Dask workers can run it."""
    p = complete(params)
    runs = simulate_runs(p)
    stiffness = np.diag(build_robot(p).K_b).copy()
    return {"key": row_key(p), **p, **outcome(runs, p, stiffness)}

