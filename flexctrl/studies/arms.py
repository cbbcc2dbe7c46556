"""The robot study scenario: any arm on a compliant mount, pushed, held by a VS
controller, beside its two references on the same robot, start and push.

One parameter set (:data:`PARAMETERS`) names the arm (:data:`ARMS`, or a URDF), the
mount (:data:`MOUNTS`), the posture (:data:`ARMS`' documented one, optionally
perturbed), the push and the controller. :func:`run_row` builds the robot through
:func:`flexctrl.robot_scenario.scenario_robot` (the code behind ``flexctrl run``),
starts it at its static equilibrium under gravity and runs three controllers on it
with the same push:

* the VS controller (``PIVS``: ``fc.PIVS(robot, directions="xyz")``, ``PFVS``:
  ``fc.PFVS(robot)``, ``RLVS``: ``fc.RLVS(robot)``, their defaults);
* ``reference``: :func:`flexctrl.reference_for` of it (its hand + posture stack
  without VS);
* ``rigid``: :class:`flexctrl.RigidArm` (the arm held rigid at its first posture).

Its outcome columns are :data:`OUTCOME_COLUMNS`: per base axis the late RMS of the
three runs (:func:`flexctrl.analysis.compare_runs`), the settling times, energy shares
and late spring energies, the hand error, and the spring-energy fraction left 1.5 s
after the push. :func:`arms_table` summarizes a finished sweep in one Markdown table.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import statistics
import warnings
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..errors import FlexctrlError, InputError
from ..model.robot import FlexibleBaseRobot
from .parameters import Parameter, coerce_in

# ------------------------------------------------------------------ arms and mounts


@dataclass(frozen=True)
class Arm:
    """An arm the robot study knows by name.

    Attributes:
        source: example-robot-data short name, or a URDF path relative to
            example-robot-data's ``robots/`` folder.
        end_tip_frame: the frame the hand tasks control.
        posture: the documented posture, one angle per arm joint, rad (continuous
            joints as angles too: :func:`arm_configuration` converts them).
        locked_joints: joints welded at Pinocchio's neutral (the Panda's fingers).
        label: name in tables.
    """

    source: str
    end_tip_frame: str
    posture: tuple[float, ...]
    locked_joints: tuple[str, ...] = ()
    label: str = ""


#: The arms of the robot study, by the name a spec gives as ``arm``. Each documented
#: posture is a non-singular working posture with the hand in front of the base
#: (smallest singular value of the 6 x n hand Jacobian at least 0.14 m or rad/rad).
ARMS: dict[str, Arm] = {
    # Franka's "ready" posture (the README's and tests/test_your_robot.py's).
    "panda": Arm("panda", "panda_hand_tcp", (0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785),
                 ("panda_finger_joint1", "panda_finger_joint2"), "Panda"),
    # Shoulder lifted 1.2 rad, elbow bent 1.6 rad, wrist 2 at -pi/2 (away from the
    # wrist singularity at 0): the hand 0.87 m out, 0.35 m up.
    "ur10": Arm("ur10", "tool0", (0.0, -1.2, 1.6, -1.97, -1.571, 0.0), (), "UR10"),
    # Kinova Jaco2 (j2s6s200): near Kinova's home posture; joints 1, 4, 6 are
    # continuous. The hand 0.53 m up, 0.27 m out.
    "kinova": Arm("kinova", "j2s6s200_end_effector", (0.0, 2.9, 1.3, 4.2, 1.4, 0.0), (),
                  "Kinova Jaco2"),
    # xArm7: shoulder forward 0.3 rad, elbow 1.0 rad, wrist 1.3 rad: the hand 0.39 m
    # out, 0.43 m up, pointing down.
    "xarm7": Arm("xarm_description/urdf/xarm7.urdf", "link_eef",
                 (0.0, -0.3, 0.0, 1.0, 0.0, 1.3, 0.0), (), "xArm7"),
}


@dataclass(frozen=True)
class Mount:
    """A compliant mount preset.

    Attributes:
        axes: base coordinates, root first.
        base_mass: kg.
        stiffness: per translation N/m, per rotation N m/rad.
        rotational_stiffness: N m/rad.
        damping: per translation N s/m.
        rotational_damping: N m s/rad.
        inertia: base inertia, kg m^2 times the 3 x 3 identity.
        joint_damping: arm joint damping, N m s/rad.
    """

    axes: tuple[str, ...]
    base_mass: float
    stiffness: float
    rotational_stiffness: float
    damping: float
    rotational_damping: float
    inertia: float
    joint_damping: float = 0.1

    def robot_table(self) -> dict:
        """The mount as :func:`~flexctrl.mount_on_compliant_base`'s keyword arguments."""
        rot = [a.startswith("r") for a in self.axes]
        return {"axes": list(self.axes), "base_mass": self.base_mass,
                "base_stiffness": [self.rotational_stiffness if r else self.stiffness
                                   for r in rot],
                "base_damping": [self.rotational_damping if r else self.damping for r in rot],
                "base_inertia": [self.inertia] * 3, "joint_damping": self.joint_damping}


_XYZ = ("x", "y", "z")
_SIX = ("x", "y", "z", "rx", "ry", "rz")
#: The mount presets, by the name a spec gives as ``mount``: the prototype's mount of
#: issue 11 ("heavy": for arms above 10 kg) and a quarter of every number ("light").
MOUNTS: dict[str, Mount] = {
    "xyz-heavy": Mount(_XYZ, 20.0, 5e4, 5e3, 50.0, 5.0, 0.5),
    "6dof-heavy": Mount(_SIX, 20.0, 5e4, 5e3, 50.0, 5.0, 0.5),
    "xyz-light": Mount(_XYZ, 5.0, 1.25e4, 1.25e3, 12.5, 1.25, 0.125),
    "6dof-light": Mount(_SIX, 5.0, 1.25e4, 1.25e3, 12.5, 1.25, 0.125),
}
#: Every base axis a mount may have, in CSV order.
AXES = _SIX
VS_CONTROLLERS = ("PIVS", "PFVS", "RLVS")
POSTURES = ("documented", "neutral")


@functools.lru_cache(maxsize=64)
def _urdf_problem(arm: str) -> str | None:
    """Why ``arm`` (not a name of :data:`ARMS`) is no URDF, or None."""
    if Path(arm).is_file():
        return None
    from ..model.loaders import example_robot_urdf

    try:
        example_robot_urdf(arm)
    except FlexctrlError as exc:
        return str(exc)
    return None


def _check_value(name: str, value) -> None:
    if name == "arm" and value not in ARMS:
        problem = _urdf_problem(value) if value.endswith(".urdf") else "not a URDF"
        if problem is not None:
            raise InputError(f"parameter 'arm': unknown arm {value!r}; the arms are "
                             f"{', '.join(ARMS)}, or a URDF file (a path, or one under "
                             f"example-robot-data's robots/ folder) with end_tip_frame "
                             f"({problem})")
    if name == "mount" and value not in MOUNTS:
        raise InputError(f"parameter 'mount': unknown mount {value!r}; the mounts are "
                         f"{', '.join(MOUNTS)}")
    nonnegative = ("posture_spread", "posture_seed", "push_duration", "push_start",
                   "late_start", "energy_after")
    if name in nonnegative and not value >= 0:
        raise InputError(f"parameter {name!r} must be >= 0, got {value!r}")
    positive = ("duration", "control_period")
    if name in positive and not value > 0:
        raise InputError(f"parameter {name!r} must be > 0, got {value!r}")


_P = Parameter
#: The parameters of the robot study, in CSV order.
PARAMETERS: dict[str, Parameter] = {p.name: p for p in (
    _P("arm", str, "panda", "", f"an arm of ARMS ({', '.join(ARMS)}) or a URDF (a path, or "
       "one under example-robot-data's robots/) with end_tip_frame"),
    _P("end_tip_frame", str, "", "", "the hand's frame ('': the arm's of ARMS)"),
    _P("mount", str, "xyz-heavy", "", f"a mount preset of MOUNTS ({', '.join(MOUNTS)})"),
    _P("posture", str, "documented", "", "the arm's documented posture (ARMS) or "
       "Pinocchio's neutral", POSTURES),
    _P("posture_seed", int, 0, "", "0: the named posture; s >= 1: every joint moved by a "
       "uniform draw in [-posture_spread, posture_spread] seeded by s (within its limits)"),
    _P("posture_spread", float, 0.3, "rad", "the perturbations' half-width (>= 0)"),
    _P("push_axis", str, "x", "", "base axis pushed: a force along x, y, z or a torque "
       "about rx, ry, rz (an axis of the mount)", AXES),
    _P("push", float, 50.0, "N", "the force of a push along x, y or z, signed"),
    _P("push_torque", float, 5.0, "N m", "the torque of a push about rx, ry or rz, signed"),
    _P("push_start", float, 0.5, "s", "time the push begins"),
    _P("push_duration", float, 0.05, "s", "length of the push"),
    _P("controller", str, "PIVS", "", "PIVS (directions xyz), PFVS, RLVS: their defaults",
       VS_CONTROLLERS),
    _P("vs_damping", str, "default", "", "the VS level's damping: the controller's default, "
       "or 'modes': chosen at the start's equilibrium by "
       "flexctrl.analysis.tune_vs_damping (the closed loop's slowest mode)",
       ("default", "modes")),
    _P("gravity", float, 9.81, "m/s^2", "gravity along -z (0: none)"),
    _P("duration", float, 4.0, "s", "simulated time"),
    _P("control_period", float, 1e-3, "s", "time between controller calls"),
    _P("late_start", float, 1.95, "s", "the late window's start after the push ends"),
    _P("late_end", float, 3.45, "s", "the late window's end after the push ends (clipped "
       "to the run)"),
    _P("energy_after", float, 1.5, "s", "the energy fraction is over t >= push end + this"),
)}

_RUNS = ("", "_reference", "_rigid")
#: What a row reports, in CSV order. Suffixes: none - the VS run; ``_reference`` - its
#: hand + posture stack without VS; ``_rigid`` - the arm held rigid. Per axis
#: (``_x`` ... ``_rz``, empty where the mount has no such axis): ``late_rms`` (m or
#: rad), ``settling`` (2 % settling time after the push, s; empty: not settled or the
#: run stopped), ``energy_share`` (the axis's share of the rigid run's late spring
#: energy). ``late_energy`` is the mean total spring energy over the late window (J),
#: ``energy_fraction`` the largest spring energy at t >= push end + energy_after over
#: its peak after the push began, ``max_hand_error`` the largest norm of the logged
#: ``end_tip_error`` (m; along the controller's hand directions; PFVS measures it from
#: its path point and lets the hand move along its path), ``growing_reference`` /
#: ``growing_rigid`` 1 where that reference's late envelope grows (RMS over the window's
#: second half above its first half's).
OUTCOME_COLUMNS = (
    *(f"status{r}" for r in _RUNS), "max_hand_error", "max_hand_error_reference",
    *(f"late_energy{r}" for r in _RUNS), *(f"energy_fraction{r}" for r in _RUNS),
    "growing_reference", "growing_rigid",
    *(f"{m}{r}_{a}" for a in AXES for m in ("late_rms", "settling") for r in _RUNS),
    *(f"energy_share_{a}" for a in AXES), "message")
OUTCOME_UNITS = {"max_hand_error": "m", "late_energy": "J", "late_rms": "m or rad",
                 "settling": "s"}
#: Outcome columns read back as int / str (the rest are floats).
INT_OUTCOMES = frozenset({"growing_reference", "growing_rigid"})
STR_OUTCOMES = frozenset({*(f"status{r}" for r in _RUNS), "message"})


def coerce(name: str, value):
    """``value`` as the type of robot-study parameter ``name``, checked on its own
    (a known arm and mount, no negative spread, ...), or an :class:`InputError`."""
    value = coerce_in(PARAMETERS, name, value)
    _check_value(name, value)
    return value


def check(p: dict) -> None:
    """The checks across parameters of a complete set: the push axis is an axis of
    the mount, the late window starts before the run ends, a URDF arm names its
    end_tip_frame and takes the neutral posture."""
    axes = MOUNTS[p["mount"]].axes
    where = f"run arm={p['arm']!r} mount={p['mount']!r}"
    if p["push_axis"] not in axes:
        raise InputError(f"{where}: parameter 'push_axis': {p['push_axis']!r} is not an "
                         f"axis of mount {p['mount']!r} ({', '.join(axes)})")
    push_end = p["push_start"] + p["push_duration"]
    late = (push_end + p["late_start"], min(p["duration"], push_end + p["late_end"]))
    if not late[0] < late[1]:
        raise InputError(f"{where}: parameters 'late_start', 'late_end', 'duration': the late "
                         f"window would start at {late[0]:g} s, not before its end "
                         f"{late[1]:g} s (push end + late_end, or the run's end)")
    if not push_end + p["energy_after"] < p["duration"]:
        raise InputError(f"{where}: parameter 'energy_after': push end + {p['energy_after']:g}"
                         f" s is after the run's end ({p['duration']:g} s)")
    if p["arm"] not in ARMS:
        if not p["end_tip_frame"]:
            raise InputError(f"{where}: parameter 'end_tip_frame': the URDF arm "
                             f"{p['arm']!r} needs one")
        if p["posture"] != "neutral":
            raise InputError(f"{where}: parameter 'posture': a URDF arm has no documented "
                             "posture; give posture = \"neutral\"")


def complete(params: dict) -> dict:
    """Every parameter, in :data:`PARAMETERS` order: the given ones (checked, alone
    and together) and the defaults."""
    for name in params:
        coerce(name, params[name])
    p = {name: coerce(name, params[name]) if name in params else q.default
         for name, q in PARAMETERS.items()}
    check(p)
    return p


def row_key(params: dict) -> str:
    """A stable key of a complete parameter set: 16 hex digits of the SHA-1 of its
    JSON (sorted keys)."""
    text = json.dumps(complete(params), sort_keys=True, allow_nan=True)
    return hashlib.sha1(text.encode()).hexdigest()[:16]


# ------------------------------------------------------------------ the run


def robot_table(p: dict) -> dict:
    """The ``[robot]`` table of ``flexctrl run`` for a parameter set."""
    arm = ARMS.get(p["arm"])
    source = arm.source if arm is not None else p["arm"]
    table = {"arm": source, **MOUNTS[p["mount"]].robot_table(),
             "end_tip_frame": p["end_tip_frame"] or arm.end_tip_frame,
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
    from .. import PFVS, PIVS, RLVS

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
    from .. import RigidArm, reference_for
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


# ------------------------------------------------------------------ the table


def _median(values: list[float]) -> float | None:
    values = [v for v in values if v is not None and not math.isnan(v)]
    return statistics.median(values) if values else None


def _ratio(num, den) -> float | None:
    if num is None or den is None:
        return None
    return num / den if den > 0 else math.inf


def arms_table(rows: list[dict], min_share: float = 0.05) -> str:
    """One Markdown table of a robot sweep's rows: per arm, mount and controller the
    cases whose three runs completed, the worst hand error (mm), per base axis the
    median late-RMS ratios no-VS / VS and rigid / VS (> 1: VS leaves less late
    vibration) over the completed cases where that axis carries at least
    ``min_share`` of the rigid run's late spring energy (an axis the push hardly
    moves would compare noise: "-" where no case qualifies), the cases whose no-VS
    reference grows late, and the worst spring-energy fraction of the VS and rigid
    runs."""
    groups: dict[tuple, list[dict]] = defaultdict(list)
    for r in rows:
        groups[(r["arm"], r["mount"], r["controller"])].append(r)
    axes = [a for a in AXES if any(r.get(f"late_rms_{a}") is not None for r in rows)]

    def fmt(v, spec=".2g"):
        return "-" if v is None else "inf" if math.isinf(v) else format(v, spec)

    head = ["arm", "mount", "controller", "completed", "worst hand error [mm]",
            *(f"{a}: no-VS/VS, rigid/VS" for a in axes), "no-VS growing",
            "worst energy fraction VS (rigid)"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for (arm, mount, controller), rs in groups.items():
        done = [r for r in rs if all(r[f"status{s}"] == "completed" for s in _RUNS)]
        errors = [r["max_hand_error"] for r in rs if r["max_hand_error"] is not None]
        cells = [ARMS[arm].label if arm in ARMS else arm, mount, controller,
                 f"{len(done)}/{len(rs)}",
                 fmt(1e3 * max(errors) if errors else None, ".3g")]
        for a in axes:
            if all(r.get(f"late_rms_{a}") is None for r in rs):
                cells.append("-")
                continue
            moved = [r for r in done if (r[f"energy_share_{a}"] or 0.0) >= min_share]
            if not moved:
                cells.append("-")
                continue
            no_vs = _median([_ratio(r[f"late_rms_reference_{a}"], r[f"late_rms_{a}"])
                             for r in moved])
            rigid = _median([_ratio(r[f"late_rms_rigid_{a}"], r[f"late_rms_{a}"])
                             for r in moved])
            cells.append(f"{fmt(no_vs)}, {fmt(rigid)}")
        cells.append(str(sum(1 for r in rs if r["growing_reference"] == 1)))
        vs_f = [r["energy_fraction"] for r in rs if r["energy_fraction"] is not None]
        rg_f = [r["energy_fraction_rigid"] for r in rs if r["energy_fraction_rigid"] is not None]
        cells.append(f"{fmt(max(vs_f) if vs_f else None)} "
                     f"({fmt(max(rg_f) if rg_f else None)})")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)
