"""Studies at scale: sweeps over the paper's scenario and what a real robot adds.

* :mod:`~flexctrl.studies.scenario` - the paper robot's parameters a sweep may vary
  and the run that turns one parameter set into one row;
* :mod:`~flexctrl.studies.arms` - the same for any arm on a compliant mount (the VS
  run beside its no-VS reference and the rigid arm), and its summary table;
* :mod:`~flexctrl.studies.kinds` - the two scenario kinds a spec can describe;
* :mod:`~flexctrl.studies.perturb` - model error, sensor noise and bias, control
  delay, torque limits;
* :mod:`~flexctrl.studies.spec` - the TOML spec format, and the shipped specs in
  ``specs/``;
* :mod:`~flexctrl.studies.engine` - the sweep: CSV rows, restart, progress bar,
  process pool or Dask;
* :mod:`~flexctrl.studies.plot` - the map PNG of a sweep;
* :mod:`~flexctrl.studies.compare` - the comparison of all controllers.
"""

from .engine import SweepResult, dask_client, read_rows, run_sweep
from .perturb import Perturbed, perturbed_robot
from .scenario import CONTROLLERS, PARAMETERS, build_controller, row_key, run_row, simulate_run
from .spec import SweepSpec, load_spec, parse_spec, shipped_specs

__all__ = ["CONTROLLERS", "PARAMETERS", "Perturbed", "SweepResult", "SweepSpec",
           "build_controller", "dask_client", "load_spec", "parse_spec", "perturbed_robot",
           "read_rows", "row_key", "run_row", "run_sweep", "shipped_specs", "simulate_run"]
