"""A run of your own robot from a small TOML file: the robot (a URDF or an
example-robot-data arm on a compliant mount), the start, the push, the controller and
the run. ``flexctrl run FILE.toml`` (or a shipped name: ``panda-6dof``, ``panda-xyz``)
reads one; ``flexctrl/robots/*.toml`` are the examples.

The tables and their keys:

* ``[robot]``: either ``urdf`` (a URDF with its compliant joints in a ``<flexctrl>``
  block, :func:`~flexctrl.load_robot`'s keyword arguments beside it) or ``arm`` (a
  fixed-base arm's URDF or an example-robot-data name) with
  :func:`~flexctrl.mount_on_compliant_base`'s keyword arguments (``axes``,
  ``base_mass`` kg, ``base_stiffness``, ``base_damping``, ``base_inertia`` - a
  3-vector is a diagonal -, ``joint_damping``, ``end_tip_frame``, ``locked_joints``,
  ``package_dirs``, ``gravity``).
  A relative ``arm``, ``urdf`` or ``package_dirs`` path is relative to the TOML file's
  folder (read as an absolute path, so a saved run reloads from anywhere); a bare
  ``urdf`` file name that is not there but is one of flexctrl's ``urdf/`` files is that
  file. ``axes = ["free"]`` with ``base_stiffness = 0`` is a free-floating base.
* ``[start]``: ``arm_q`` (rad or m, one value per joint - a continuous joint's angle -
  or Pinocchio's coordinates; the arm's neutral if omitted, see
  :meth:`~flexctrl.FlexibleBaseRobot.arm_configuration`) and ``equilibrium`` (true: the
  base at its static equilibrium under gravity; false: at the springs' rest).
* ``[push]`` (optional): ``magnitude`` N, ``start`` s, ``duration`` s and
  ``direction`` (k values, along the base coordinates).
* ``[controller]``: ``type`` (``PIVS``, ``RLVS``, ``PFVS``; for a free-floating robot
  also ``Reactionless``, ``GeneralizedJacobian``, ``FixedBaseJacobian``,
  ``SingularityConsistentPath``: :mod:`flexctrl.controllers.free_floating`) and that
  controller's keyword arguments (``directions``, ``g_b``, ``orientation``, ``vs_axes``,
  ``base_acceleration``, ...; ``displacement``, ``duration``, ``joints``, ...).
* ``[run]``: ``duration`` s, ``control_period`` s, ``torque_limits`` (``"urdf"`` or N m),
  ``integration_step`` s (the RK4 step; the control period if omitted: a robot with a
  light wrist may need less, see :meth:`~flexctrl.FlexibleBaseRobot.fastest_mode`).
"""

from __future__ import annotations

import inspect
import sys
from collections.abc import Mapping
from importlib import resources
from pathlib import Path

import numpy as np

from ..controllers import PFVS, PIVS, RLVS, RigidArm, reference_for
from ..controllers import free_floating as ffc
from ..errors import InputError
from ..model.loaders import EXAMPLE_ROBOTS, load_robot, urdf_directory
from ..model.mounting import mount_on_compliant_base
from ..model.robot import FlexibleBaseRobot
from ..sim import Trajectory, simulate
from ..sim.profiles import Impulse

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

CONTROLLERS = {"PIVS": PIVS, "RLVS": RLVS, "PFVS": PFVS}
#: The free-floating robots' controllers (flexctrl.controllers.free_floating), by the
#: name a scenario's [controller] type gives; ``flexctrl run`` runs them beside the
#: fixed-base baseline (see flexctrl.studies.free_floating.run_free_floating_scenario).
FREE_FLOATING_CONTROLLERS = {
    "Reactionless": ffc.ReactionlessControl,
    "GeneralizedJacobian": ffc.GeneralizedJacobianControl,
    "FixedBaseJacobian": ffc.FixedBaseJacobianControl,
    "SingularityConsistentPath": ffc.SingularityConsistentPathControl,
}
CONTROLLERS.update(FREE_FLOATING_CONTROLLERS)
TABLES = {"robot", "start", "push", "controller", "run"}
_MOUNT_KEYS = {"arm", "axes", "base_mass", "base_stiffness", "base_damping", "joint_damping",
               "base_inertia", "end_tip_frame", "locked_joints", "package_dirs", "gravity",
               "inertia_tolerance"}
_URDF_KEYS = {"urdf", "base_joints", "base_stiffness", "base_damping", "joint_damping",
              "base_rest", "end_tip_frame", "package_dirs", "gravity", "inertia_tolerance"}
_KEYS = {"start": {"arm_q", "equilibrium"},
         "push": {"magnitude", "start", "duration", "direction"},
         "run": {"duration", "control_period", "torque_limits", "integration_step"}}


# ------------------------------------------------------------ what each key may hold
def _number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _vector(v) -> bool:
    return isinstance(v, list) and bool(v) and all(_number(x) for x in v)


def _numeric(v) -> bool:
    """A number, a vector or a matrix (a list of equal-length vectors)."""
    return _number(v) or _vector(v) or (
        isinstance(v, list) and bool(v) and all(_vector(r) for r in v)
        and len({len(r) for r in v}) == 1)


def _text(v) -> bool:
    return isinstance(v, str)


def _names(v) -> bool:
    return isinstance(v, list) and all(isinstance(x, str) for x in v)


def _either(*checks):
    return lambda v: any(c(v) for c in checks)


_NUMBER = (_number, "a number")
_NUMERIC = (_numeric, "a number, a list of numbers or a matrix (a list of lists)")
_VECTOR = (_vector, "a list of numbers")
_TEXT = (_text, "a string")
_NAMES = (_names, "a list of names (strings)")
_BOOL = (lambda v: isinstance(v, bool), "true or false")
#: What each key of each table may hold: (check, description).
SCHEMA: dict[str, dict[str, tuple]] = {
    "robot": {
        "urdf": _TEXT, "arm": _TEXT, "axes": _NAMES, "base_mass": _NUMBER,
        "base_stiffness": _NUMERIC, "base_damping": _NUMERIC, "joint_damping": _NUMERIC,
        "base_inertia": _NUMERIC, "base_rest": _NUMERIC, "gravity": _VECTOR,
        "end_tip_frame": _TEXT, "package_dirs": _NAMES, "inertia_tolerance": _NUMBER,
        "base_joints": (_either(_text, _names), "a name or a list of names"),
        "locked_joints": (_either(_names, lambda v: isinstance(v, dict) and all(
            isinstance(k, str) and _number(x) for k, x in v.items())),
            "a list of joint names or a table name = position"),
    },
    "start": {"arm_q": _VECTOR, "equilibrium": _BOOL},
    "push": {"magnitude": _NUMBER, "start": _NUMBER, "duration": _NUMBER,
             "direction": _VECTOR},
    "run": {"duration": _NUMBER, "control_period": _NUMBER, "integration_step": _NUMBER,
            "torque_limits": (_either(lambda v: v == "urdf", _number, _vector),
                              "\"urdf\", a number or a list of numbers (N m)")},
    "controller": {
        "type": _TEXT, "target": _VECTOR, "path_point": _VECTOR, "path_tangent": _VECTOR,
        "K_p": _NUMERIC, "K_v": _NUMERIC, "g_b": _NUMERIC, "f_m_des": _VECTOR,
        "v_b_des": _VECTOR, "beta_max": _NUMBER, "damping": _NUMBER,
        "rank_threshold": _NUMBER, "vs_damping_ratio": _NUMBER,
        "directions": (_either(_text, _numeric), "a string (\"xyz\") or numbers"),
        "plane": (_either(_text, _numeric), "a string or numbers"),
        "orientation": (_either(lambda v: isinstance(v, bool), _numeric),
                        "true, false or numbers"),
        "vs_axes": (lambda v: isinstance(v, list) and all(
            isinstance(x, str) or _number(x) for x in v), "a list of axis names or indices"),
        "posture": (_either(_text, _vector), "a string (\"auto\") or a list of numbers"),
        "static_load": (_either(_text, _vector), "a string (\"initial\") or a list of numbers"),
        "posture_gains": (lambda v: isinstance(v, list) and len(v) == 2 and all(
            _numeric(x) for x in v), "two gains [K, D]"),
        "base_acceleration": _TEXT,
        # the free-floating controllers' (flexctrl.controllers.free_floating)
        "displacement": _VECTOR, "duration": _NUMBER, "method": _TEXT,
        "joints": (lambda v: isinstance(v, list) and all(isinstance(x, int) for x in v),
                   "a list of arm joint indices (0-based)"),
        "attitude_gains": (lambda v: isinstance(v, list) and len(v) == 2 and all(
            _number(x) for x in v), "two gains [K_theta, K_omega]"),
        "hold_gains": (lambda v: isinstance(v, list) and len(v) == 2 and all(
            _number(x) for x in v), "two gains [K_p, K_v]"),
    },
}


def _check_values(path: Path, table: str, values: Mapping) -> None:
    """Every value of ``[table]`` of the type its key takes (a key the schema does not
    know, e.g. an object argument such as ``vs_method``, cannot be given in a file)."""
    for key, value in values.items():
        check, what = SCHEMA[table].get(key, (None, None))
        if check is None:
            raise InputError(f"scenario {str(path)!r}: [{table}] {key} cannot be given in a "
                             f"scenario file")
        if not check(value):
            raise InputError(f"scenario {str(path)!r}: [{table}] {key} must be {what}, got "
                             f"{value!r}")


#: Largest scenario file read, bytes.
MAX_SCENARIO_BYTES = 1024**2


def shipped_scenarios() -> dict[str, Path]:
    """The scenario files shipped with flexctrl, by name (``panda-6dof``, ...)."""
    folder = resources.files("flexctrl") / "robots"
    return {Path(str(f)).stem.replace("_", "-"): Path(str(f)) for f in folder.iterdir()
            if str(f).endswith(".toml")}


def read_scenario(source: str | Path) -> dict:
    """The scenario in a TOML file (or a shipped one, by name), checked: unknown tables
    or keys, and a missing robot or controller, are refused with their names."""
    shipped = shipped_scenarios()
    path = shipped.get(str(source), Path(source))
    if not path.is_file():
        raise InputError(f"scenario {str(source)!r} is neither a file nor a shipped scenario "
                         f"({', '.join(sorted(shipped))})")
    if path.stat().st_size > MAX_SCENARIO_BYTES:
        raise InputError(f"scenario file {str(path)!r} is {path.stat().st_size} bytes, more "
                         f"than a scenario's {MAX_SCENARIO_BYTES}")
    try:
        data = tomllib.loads(path.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"scenario file {str(path)!r} is not valid TOML: {exc}") from None
    except RecursionError:
        raise InputError(f"scenario file {str(path)!r} nests arrays or tables too deeply") \
            from None
    unknown = set(data) - TABLES
    for table in TABLES & set(data):
        if not isinstance(data[table], dict):
            raise InputError(f"scenario {str(path)!r}: [{table}] must be a table (keys = "
                             f"values), got {table} = {data[table]!r}")
    if unknown:
        raise InputError(f"scenario {str(path)!r}: unknown table(s) {sorted(unknown)}; the "
                         f"tables are {sorted(TABLES)}")
    for table in ("robot", "controller", "run"):
        if table not in data:
            raise InputError(f"scenario {str(path)!r} has no [{table}] table")
    robot = data["robot"]
    allowed = _URDF_KEYS if "urdf" in robot else _MOUNT_KEYS
    if "urdf" not in robot and "arm" not in robot:
        raise InputError(f"scenario {str(path)!r}: [robot] needs 'urdf' (a flexible-base URDF) "
                         "or 'arm' (a fixed-base arm to mount)")
    _check_keys(path, "robot", robot, allowed)
    _resolve_paths(path, robot)
    for table, keys in _KEYS.items():
        _check_keys(path, table, data.get(table, {}), keys)
    kind = data["controller"].get("type")
    if not isinstance(kind, str) or kind not in CONTROLLERS:
        raise InputError(f"scenario {str(path)!r}: [controller] type must be one of "
                         f"{sorted(CONTROLLERS)}, got {kind!r}")
    arguments = set(inspect.signature(CONTROLLERS[kind]).parameters) - {"robot", "self"}
    _check_keys(path, "controller", data["controller"], arguments | {"type"})
    for table in TABLES & set(data):
        _check_values(path, table, data[table])
    push = data.get("push")
    if push is not None:
        missing = [key for key in ("magnitude", "duration") if key not in push]
        if missing:
            raise InputError(f"scenario {str(path)!r}: [push] needs {missing} (N, s)")
        if "direction" in push and not any(push["direction"]):
            raise InputError(f"scenario {str(path)!r}: [push] direction {push['direction']!r} "
                             f"is zero: the push would push nothing")
    data["source"] = str(path)
    return data


def _resolve_paths(path: Path, robot: dict) -> None:
    """The ``[robot]`` table's relative paths (``urdf``, ``arm`` unless it is an
    example-robot-data name, ``package_dirs``) made absolute against the TOML file's
    folder, in place."""
    folder = path.resolve().parent

    def absolute(key: str, value: object) -> str:
        if not isinstance(value, str):
            raise InputError(f"scenario {str(path)!r}: [robot] {key} must be a path (a "
                             f"string), got {value!r}")
        return str(folder / Path(value).expanduser())  # an absolute value stays as it is

    if "urdf" in robot:
        value = robot["urdf"]
        shipped = urdf_directory() / value if isinstance(value, str) else None
        if (shipped is not None and Path(value).name == value and shipped.is_file()
                and not (folder / value).is_file()):
            robot["urdf"] = str(shipped)  # a bare name: a URDF shipped with flexctrl
        else:
            robot["urdf"] = absolute("urdf", value)
    elif robot["arm"] not in EXAMPLE_ROBOTS:
        robot["arm"] = absolute("arm", robot["arm"])
    if "package_dirs" in robot:
        dirs = robot["package_dirs"]
        robot["package_dirs"] = [absolute("package_dirs", d)
                                 for d in ([dirs] if isinstance(dirs, str) else dirs)]


def _check_keys(path: Path, table: str, values: Mapping, allowed: set[str]) -> None:
    unknown = set(values) - allowed
    if unknown:
        raise InputError(f"scenario {str(path)!r}: unknown key(s) {sorted(unknown)} in "
                         f"[{table}]; allowed: {sorted(allowed)}")


def scenario_robot(scenario: Mapping) -> FlexibleBaseRobot:
    """The robot of a scenario's ``[robot]`` table."""
    args = dict(scenario["robot"])
    if "urdf" in args:
        return load_robot(args.pop("urdf"), **args)
    inertia = args.get("base_inertia")
    if inertia is not None and np.ndim(inertia) == 1:
        args["base_inertia"] = np.diag(inertia)
    return mount_on_compliant_base(args.pop("arm"), **args)


def run_scenario(scenario: Mapping, robot: FlexibleBaseRobot | None = None, *,
                 controller=None) -> Trajectory:
    """Simulate a scenario (read by :func:`read_scenario`); ``controller`` replaces the
    scenario's (the references of :func:`run_with_references`)."""
    robot = scenario_robot(scenario) if robot is None else robot
    start = scenario.get("start", {})
    arm_q = start.get("arm_q", robot.q_rest[robot.base_nq:])
    q0 = robot.equilibrium(arm_q) if start.get("equilibrium", True) else \
        robot.configuration(arm_q)
    push = scenario.get("push")
    force = None
    if push:
        direction = push.get("direction", [1.0] + [0.0] * (robot.k - 1))
        if np.size(direction) != robot.k:
            raise InputError(f"scenario {scenario.get('source', '')!r}: [push] direction has "
                             f"{np.size(direction)} values; the robot has k = {robot.k} base "
                             f"coordinates {list(robot.base_joint_names)}")
        force = Impulse(float(push["magnitude"]), float(push.get("start", 0.0)),
                        float(push["duration"]), direction=direction)
    if controller is None:
        controller = scenario_controller(scenario, robot)
    run = scenario["run"]
    step = run.get("integration_step")
    return simulate(robot, controller, duration=float(run["duration"]), q0=q0,
                    external_force=force,
                    control_period=float(run.get("control_period", 1e-3)),
                    integration_step=step,
                    torque_limits=run.get("torque_limits"),
                    metadata={"scenario": {k: v for k, v in scenario.items()
                                           if k in TABLES}})


def scenario_controller(scenario: Mapping, robot: FlexibleBaseRobot):
    """The scenario's ``[controller]`` on ``robot``."""
    options = {k: v for k, v in scenario["controller"].items() if k != "type"}
    return CONTROLLERS[scenario["controller"]["type"]](robot, **options)


def run_with_references(scenario: Mapping, robot: FlexibleBaseRobot | None = None
                        ) -> dict[str, Trajectory]:
    """The scenario's run and, on the same robot, start and push, its two references
    (doing nothing about the base): ``"VS"``, ``"no VS"`` (the controller's own task
    without VS, :func:`~flexctrl.reference_for`) and ``"rigid arm"``
    (:class:`~flexctrl.RigidArm`)."""
    robot = scenario_robot(scenario) if robot is None else robot
    controller = scenario_controller(scenario, robot)
    if isinstance(controller, ffc.FreeFloatingController):  # no VS: the baselines instead
        from .free_floating import free_floating_references
        return free_floating_references(scenario, robot, controller)
    return {"VS": run_scenario(scenario, robot, controller=controller),
            "no VS": run_scenario(scenario, robot, controller=reference_for(controller)),
            "rigid arm": run_scenario(scenario, robot, controller=RigidArm(robot))}
