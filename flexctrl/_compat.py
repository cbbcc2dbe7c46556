"""Old spellings of renamed modules and names, kept working for one release behind a
:class:`DeprecationWarning` (the list is :data:`MOVED_MODULES` and :data:`MOVED_NAMES`;
the README's "Renamed" table is generated from them)."""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import sys
import warnings
from types import ModuleType

#: old module -> its new home (the whole module moved)
MOVED_MODULES = {
    "flexctrl.robot": "flexctrl.model.robot",
    "flexctrl.state": "flexctrl.model.state",
    "flexctrl.loaders": "flexctrl.model.loaders",
    "flexctrl.urdf_export": "flexctrl.model.urdf_export",
    "flexctrl.directions": "flexctrl.model.directions",
    "flexctrl.profiles": "flexctrl.sim.profiles",
    "flexctrl.signals": "flexctrl.sim.signals",
    "flexctrl.plots": "flexctrl.views.figures",
    "flexctrl.viz": "flexctrl.views.meshcat",
    "flexctrl.scenarios": "flexctrl.paper.scenarios",
    "flexctrl.reproduction": "flexctrl.paper.reproduction",
    "flexctrl.robot_scenario": "flexctrl.studies.runfile",
    "flexctrl.planning": "flexctrl.paper",
    "flexctrl.planning.rlm": "flexctrl.paper.rlm",
    "flexctrl.planning.moment": "flexctrl.paper.moment",
    "flexctrl.planning.singularity": "flexctrl.analysis.singularity",
    "flexctrl.controllers.nullspace_vs": "flexctrl.paper.baselines.nullspace_vs",
    "flexctrl.controllers.vs_switch_off": "flexctrl.paper.baselines.vs_switch_off",
    "flexctrl.controllers.vs_momentum_switch": "flexctrl.paper.baselines.vs_momentum_switch",
    "flexctrl.controllers.switching": "flexctrl.paper.baselines.switching",
    "flexctrl.controllers.rlm_tracking": "flexctrl.paper.baselines.rlm_tracking",
    "flexctrl.studies.scenario": "flexctrl.paper.sweeps",
    "flexctrl.studies.compare": "flexctrl.paper.compare",
    "flexctrl.studies.plot": "flexctrl.paper.maps",
}

_LAWS = "flexctrl.paper.laws"
_DEFAULTS = "flexctrl.controllers.defaults"
_BASELINES = "flexctrl.paper.baselines"
#: (module, old name) -> where the name lives now (a module, or "module:new name")
MOVED_NAMES: dict[str, dict[str, str]] = {
    "flexctrl": {
        "paper_robot": "flexctrl.paper.robot", "rlm_area": "flexctrl.paper.rlm",
        "RLMArea": "flexctrl.paper.rlm", "goal_moment_range": "flexctrl.paper.rlm",
        "MomentShiftPlan": "flexctrl.paper.moment", "plan_moment_shift": "flexctrl.paper.moment",
        "NullSpaceVS": _BASELINES, "RLMTracking": _BASELINES, "VSMomentumSwitch": _BASELINES,
        "VSSwitchOff": _BASELINES, "signals": "flexctrl.sim:signals",
    },
    "flexctrl.controllers": {
        "PAPER_LAW": _LAWS, "NullSpaceVS": _BASELINES, "RLMTracking": _BASELINES,
        "VSMomentumSwitch": _BASELINES, "VSSwitchOff": _BASELINES, "Hysteresis": _BASELINES,
        "ClassicalPrioritySolver": _BASELINES,
    },
    "flexctrl.controllers.vs": {
        "PAPER_K_P": _LAWS, "PAPER_K_V": _LAWS, "PAPER_G_B": _LAWS, "PAPER_BETA_MAX": _LAWS,
        "PAPER_LAW": _LAWS, "PIVS": "flexctrl.controllers.prioritized",
        "RLVS": "flexctrl.controllers.prioritized", "PFVS": "flexctrl.controllers.pfvs",
        "DEFAULT_K_P": _DEFAULTS, "DEFAULT_K_V": _DEFAULTS, "DEFAULT_POSTURE_GAINS": _DEFAULTS,
        "DEFAULT_VS_DAMPING": _DEFAULTS, "DEFAULT_VS_DAMPING_LEAST_SQUARES": _DEFAULTS,
        "DEFAULT_VS_DAMPING_RATIO": _DEFAULTS, "DEFAULT_REACH_THRESHOLD": _DEFAULTS,
        "default_vs_method": _DEFAULTS, "base_axis_indices": _DEFAULTS,
    },
    "flexctrl.model.loaders": {
        "paper_robot": "flexctrl.paper.robot",
        **{name: "flexctrl.model.mounting" for name in (
            "mount_on_compliant_base", "robot_from_spec", "default_end_tip_frame",
            "MOUNT_JOINT_NAMES", "MOUNT_BODY_NAME")},
        **{name: "flexctrl.model.urdf" for name in (
            "read_flexctrl_block", "check_urdf_bodies", "check_mimic_joints",
            "CompliantJointSpec", "FlexctrlBlock")}},
    "flexctrl.views.figures": {
        name: "flexctrl.paper.figures" for name in (
            "beta_max_map_figure", "push_map_figure", "outcome_grid", "gross_motion_figure",
            "draw_arm")},
    "flexctrl.sim.mujoco_plant": {
        **{name: "flexctrl.sim.mujoco_model" for name in (
            "BASE_AXES", "ARM_PREFIX", "INTEGRATORS", "strip_geometry", "exact_compiler",
            "no_extras", "arm_urdf_path", "urdf_spec", "check_buildable",
            "mounted_robot_model")},
        "joint_names": "flexctrl.sim.mujoco_coordinates"},
    "flexctrl.studies.engine": {"COLUMNS": "flexctrl.paper.sweeps",
                                "probe_scheduler": "flexctrl.studies.executors",
                                "SCHEDULER_TIMEOUT": "flexctrl.studies.executors"},
    "flexctrl.studies.spec": {"Range": "flexctrl.studies.spec_values"},
    "flexctrl.studies.arms": {
        "arms_table": "flexctrl.studies.arms_table",
        **{name: "flexctrl.studies.arms_run" for name in (
            "robot_table", "build_robot", "arm_configuration", "posture_angles",
            "vs_controller", "push_profile", "simulate_runs", "spring_energy",
            "energy_fraction", "outcome", "run_row")}},
    "flexctrl.studies": {name: "flexctrl.paper.sweeps" for name in (
        "CONTROLLERS", "PARAMETERS", "build_controller", "row_key", "run_row", "simulate_run")},
}


def _warn(old: str, new: str) -> None:
    warnings.warn(f"{old} is now {new}; the old name goes in the next release",
                  DeprecationWarning, stacklevel=3)


def moved_name(module: str, name: str):
    """The object ``module.name`` was, from where it lives now, with a warning; an
    :class:`AttributeError` for a name that never was (a module's ``__getattr__``)."""
    if f"{module}.{name}" in MOVED_MODULES:  # an old submodule, as an attribute
        return importlib.import_module(f"{module}.{name}")
    where = MOVED_NAMES.get(module, {}).get(name)
    if where is None:
        raise AttributeError(f"module {module!r} has no attribute {name!r}")
    target, _, new_name = where.partition(":")
    new_name = new_name or name
    _warn(f"{module}.{name}", f"{target}.{new_name}")
    return getattr(importlib.import_module(target), new_name)


class _Alias(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Imports an old module path as the module that replaced it."""

    def find_spec(self, fullname, path=None, target=None):
        if fullname in MOVED_MODULES:
            return importlib.machinery.ModuleSpec(fullname, self)
        return None

    def create_module(self, spec) -> ModuleType:
        new = MOVED_MODULES[spec.name]
        _warn(spec.name, new)
        return importlib.import_module(new)

    def exec_module(self, module: ModuleType) -> None:
        pass


def install() -> None:
    """Make the old module paths importable (once per process)."""
    if not any(isinstance(f, _Alias) for f in sys.meta_path):
        sys.meta_path.insert(0, _Alias())  # before the path finder: no second copy
