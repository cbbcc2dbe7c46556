"""The robot study scenario: any arm on a compliant mount, pushed, held by a VS
controller, beside its two references on the same robot, start and push.

One parameter set (:data:`PARAMETERS`, checked by :func:`complete`) names the arm
(:data:`ARMS`, or a URDF), the mount (:data:`MOUNTS`), the posture (:data:`ARMS`'
documented one, optionally perturbed), the push and the controller.
:func:`~flexctrl.studies.arms_run.run_row` builds the robot through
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
after the push (:func:`~flexctrl.studies.arms_run.outcome`).
:func:`~flexctrl.studies.arms_table.arms_table` summarizes a finished sweep in one
Markdown table.
"""

from __future__ import annotations

import functools
import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

from ..errors import FlexctrlError, InputError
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
#: posture is a non-singular working posture with the hand in front of the base (the
#: SO-ARM100's: beside it) (smallest singular value of the 6 x n hand Jacobian at least
#: 0.14 m or rad/rad for the four arms of arms.toml; the smaller arms of arms-more.toml
#: as stated).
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
    # The arms of arms-more.toml, outside the issue's benchmark: the smaller arms'
    # smallest singular values scale with their size.
    # UR5 and UR3: the UR10's posture. The hand 0.61 m out (UR3: 0.37 m); smallest
    # singular value 0.23 (UR3: 0.13).
    "ur5": Arm("ur5", "tool0", (0.0, -1.2, 1.6, -1.97, -1.571, 0.0), (), "UR5"),
    "ur3": Arm("ur3", "tool0", (0.0, -1.2, 1.6, -1.97, -1.571, 0.0), (), "UR3"),
    # Unitree Z1 (gripper locked): shoulder 1.2 rad, elbow -1.3 rad; the hand 0.24 m
    # out, 0.47 m up; smallest singular value 0.11.
    "z1": Arm("z1", "gripperStator", (0.0, 1.2, -1.3, 0.3, 0.4, 0.3), ("jointGripper",),
              "Z1"),
    # SO-100 (gripper locked: 5 joints, so a hand held in x, y, z leaves 2): the hand
    # 0.27 m out to the side, 0.18 m up; smallest singular value 0.067 (6 x 5).
    "so100": Arm("so100", "jaw", (0.3, 1.6, -1.4, 0.4, 0.5), ("gripper",), "SO-100"),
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


def __getattr__(name: str):
    from .._compat import moved_name

    return moved_name(__name__, name)
