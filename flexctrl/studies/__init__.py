"""Studies at scale: one sweep engine over any scenario kind, and what a real robot adds.

* :mod:`~flexctrl.studies.arms` - any arm on a compliant mount (the VS run beside its
  no-VS reference and the rigid arm): its parameters and columns;
  :mod:`~flexctrl.studies.arms_run` - one row (the three runs and their outcome);
  :mod:`~flexctrl.studies.arms_table` - the summary table;
* :mod:`~flexctrl.studies.runfile` - one run of your robot from a TOML file
  (``flexctrl run``);
* :mod:`~flexctrl.studies.kinds` - the scenario kinds a spec can describe (``robot``,
  and ``paper`` through the ``flexctrl.scenarios`` entry points);
* :mod:`~flexctrl.studies.parameters` - a parameter a sweep may vary;
* :mod:`~flexctrl.studies.perturb` - model error, sensor noise and bias, control
  delay, torque limits;
* :mod:`~flexctrl.studies.spec` - the TOML spec format, and the shipped specs in
  ``specs/``; :mod:`~flexctrl.studies.spec_values` - its values (ranges, grids,
  random samples);
* :mod:`~flexctrl.studies.engine` - the sweep: CSV rows, restart, progress bar;
* :mod:`~flexctrl.studies.executors` - where its runs execute: this process, a
  process pool or Dask.
"""

from .engine import SweepResult, read_rows, run_sweep
from .executors import dask_client
from .kinds import ScenarioKind, register_kind
from .perturb import Perturbed, perturbed_robot
from .spec import SweepSpec, load_spec, parse_spec, shipped_specs

__all__ = ["Perturbed", "ScenarioKind", "SweepResult", "SweepSpec", "dask_client", "load_spec",
           "parse_spec", "perturbed_robot", "read_rows", "register_kind", "run_sweep",
           "shipped_specs"]


def __getattr__(name: str):
    from .._compat import moved_name

    return moved_name(__name__, name)
