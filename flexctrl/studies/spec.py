"""Sweep specifications: a TOML file that names the parameters to vary and their
values, expanded into the list of parameter sets to run.

Format (every table but ``[sweep]`` optional)::

    [sweep]
    name = "push"                      # output file names; letters, digits, - and _
    scenario = "paper"                 # or "robot" (any arm on a mount; implied by arm)
    title = "Outcome against the push" # figure title
    description = "..."

    [fixed]                            # held for every run (others: their defaults)
    duration = 6.0

    [grid]                             # full factorial, first key varies slowest
    controller = ["PIVS", "RLVS", "PFVS"]
    push = [-3.0, 3.0]
    beta_max = { logspace = [1, 5, 17] }   # numpy.logspace(1, 5, 17)
    K_v = { linspace = [100, 500, 5] }     # numpy.linspace(100, 500, 5)

    [[cases]]                          # alternatives, each crossed with the grid
    controller = "PIVS"
    beta_max = 100.0

    [random]                           # seeded random samples, crossed with the rest
    samples = 20
    seed = 1
    [random.ranges]                    # uniform in [low, high], or log-uniform
    mass_scale = [0.8, 1.2]
    accel_noise = { low = 1e-3, high = 1.0, log = true }

    [plot]                             # the map PNG
    x = "push"                         # a parameter
    y = "controller"                   # a parameter, or a list of them (combined)
    x_log = false

Runs are the product cases x grid x samples, in that order, each completed with the
defaults of the scenario's parameters: :data:`flexctrl.paper.sweeps.PARAMETERS`
(the paper robot) or :data:`~flexctrl.studies.arms.PARAMETERS` (any arm on a mount:
``scenario = "robot"``, or a spec that sets ``arm``, ``mount``, ...;
:mod:`~flexctrl.studies.kinds`).
A random sample's noise ``seed`` is its index unless ``seed`` is fixed or swept.
Unknown tables, keys or parameters, and values of the wrong type, raise
:class:`~flexctrl.errors.InputError` naming the file and the problem.
"""

from __future__ import annotations

import itertools
import math
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import InputError
from .kinds import DEFAULT_KIND, ScenarioKind, kind_of
from .spec_values import (
    RANGES,  # noqa: F401 - documented as flexctrl.studies.spec.RANGES
    _check_count,
    _coerce,
    _count,
    _params,
    _random_samples,
    _values,
    _where,
)

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    try:
        import tomli as tomllib
    except ImportError:
        raise ImportError("sweep specs on Python 3.10 need tomli: "
                          "pip install 'flexctrl[studies]'") from None

#: Where the shipped specs live (``flexctrl sweep NAME`` finds them here).
SPEC_DIR = Path(__file__).resolve().parent / "specs"

_TABLES = {"sweep", "fixed", "grid", "cases", "random", "plot"}
_SWEEP_KEYS = {"name", "title", "description", "scenario", "max_runs"}
_PLOT_KEYS = {"x", "y", "x_log", "y_log"}

#: Most runs a spec may have unless it (``[sweep] max_runs``) or the caller
#: (``max_runs=``, ``flexctrl sweep --max-runs``) allows more; counted before any run.
MAX_RUNS = 10_000

#: Largest spec file read, bytes.
MAX_SPEC_BYTES = 1024**2
#: Most control periods one run may have (duration / control_period).
MAX_STEPS = 10_000_000


@dataclass(frozen=True)
class SweepSpec:
    """A parsed sweep specification.

    Attributes:
        name: output name.
        title: figure title.
        description: free text.
        fixed: parameters held for every run.
        grid: parameter -> list of values (full factorial).
        cases: alternative parameter sets, crossed with the grid.
        samples: random samples, each a dict of parameters.
        plot: the map's axes: ``x`` (name), ``y`` (names), ``x_log``, ``y_log``.
        source: the file it came from.
        scenario: the scenario kind, ``"paper"`` or ``"robot"``
            (:mod:`~flexctrl.studies.kinds`).
    """

    name: str
    title: str = ""
    description: str = ""
    fixed: dict = field(default_factory=dict)
    grid: dict = field(default_factory=dict)
    cases: tuple = ()
    samples: tuple = ()
    plot: dict = field(default_factory=dict)
    source: str = ""
    scenario: str = "paper"

    @property
    def kind(self) -> ScenarioKind:
        """The scenario kind's parameters, checks and run."""
        return kind_of(self.scenario)

    def runs(self) -> list[dict]:
        """Every run's complete parameter set, in spec order."""
        names = list(self.grid)
        grid = [dict(zip(names, values, strict=True))
                for values in itertools.product(*self.grid.values())] if names else [{}]
        out = []
        for case in self.cases or ({},):
            for point in grid:
                for sample in self.samples or ({},):
                    out.append(self.kind.complete({**self.fixed, **case, **point,
                                                   **sample}))
        return out

    @property
    def count(self) -> int:
        """How many runs: cases x grid points x samples, counted without making them."""
        return (max(len(self.cases), 1) * math.prod(len(v) for v in self.grid.values())
                * max(len(self.samples), 1))

    @property
    def varied(self) -> list[str]:
        """Parameters that take more than one value over the runs."""
        runs = self.runs()
        return [n for n in self.kind.parameters if len({repr(r[n]) for r in runs}) > 1]


def _text(table: dict, key: str, source: str, where: str) -> str:
    value = table.get(key, "")
    if not isinstance(value, str):
        raise InputError(f"{where}.{key} must be a string, got {value!r}{_where(source)}")
    return value


def _plot(table, source: str, kind: ScenarioKind) -> dict:
    """``[plot]`` checked: ``x`` a parameter, ``y`` one or a list of them, the ``*_log``
    keys true or false."""
    if not isinstance(table, dict):
        raise InputError(f"[plot] must be a table, got {table!r}{_where(source)}")
    plot = dict(table)
    bad = set(plot) - _PLOT_KEYS
    if bad:
        raise InputError(f"[plot]: unknown key(s) {sorted(bad)}; expected "
                         f"{', '.join(sorted(_PLOT_KEYS))}{_where(source)}")
    if isinstance(plot.get("y"), str):
        plot["y"] = [plot["y"]]
    for axis in ("x", "y"):
        if axis not in plot:
            continue
        names = [plot[axis]] if axis == "x" else plot[axis]
        if not isinstance(names, list) or not all(isinstance(p, str) for p in names):
            raise InputError(f"plot.{axis} must be a parameter's name"
                             f"{' or a list of names' if axis == 'y' else ''}, got "
                             f"{plot[axis]!r}{_where(source)}")
        for p in names:
            if p not in kind.parameters:
                raise InputError(f"plot.{axis}: unknown parameter {p!r}{_where(source)}")
    for key in ("x_log", "y_log"):
        if key in plot and not isinstance(plot[key], bool):
            raise InputError(f"plot.{key} must be true or false, got {plot[key]!r}"
                             f"{_where(source)}")
    return plot


def _max_runs(value, where: str, source: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise InputError(f"{where} must be a whole number >= 1, got {value!r}"
                         f"{_where(source)}")
    return value


def parse_spec(data: dict, source: str = "", *, max_runs: int | None = None) -> SweepSpec:
    """A :class:`SweepSpec` from the parsed TOML ``data``, checked whole before any run:
    every table and key and the type of every value, every parameter value in its
    :data:`RANGES`, and the number of runs (counted, not made) at most ``max_runs``
    (default: the spec's ``[sweep] max_runs``, else :data:`MAX_RUNS`)."""
    if not isinstance(data, dict):
        raise InputError(f"a spec is a TOML table, got {type(data).__name__}{_where(source)}")
    unknown = set(data) - _TABLES
    if unknown:
        raise InputError(f"unknown table(s) {sorted(unknown)}; a spec has "
                         f"{', '.join(sorted(_TABLES))}{_where(source)}")
    sweep = data.get("sweep")
    if not isinstance(sweep, dict) or "name" not in sweep:
        raise InputError(f"a spec needs [sweep] with a name{_where(source)}")
    bad = set(sweep) - _SWEEP_KEYS
    if bad:
        raise InputError(f"[sweep]: unknown key(s) {sorted(bad)}; expected "
                         f"{', '.join(sorted(_SWEEP_KEYS))}{_where(source)}")
    name = sweep["name"]
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z0-9_-]+", name):
        raise InputError(f"sweep.name must be letters, digits, '-' or '_', got {name!r}"
                         f"{_where(source)}")
    kind = _scenario_kind(data, sweep, source)
    title = _text(sweep, "title", source, "sweep")
    description = _text(sweep, "description", source, "sweep")
    if max_runs is None:
        max_runs = _max_runs(sweep.get("max_runs", MAX_RUNS), "sweep.max_runs", source)
    else:
        max_runs = _max_runs(max_runs, "max_runs", source)
    fixed = _params(data.get("fixed", {}), source, "fixed", kind)
    grid_table = data.get("grid", {})
    if not isinstance(grid_table, dict):
        raise InputError(f"[grid] must be a table, got {grid_table!r}{_where(source)}")
    cases = data.get("cases", [])
    if not isinstance(cases, list):
        raise InputError(f"cases must be an array of tables ([[cases]]){_where(source)}")
    # the number of runs, counted from the sizes before any value is made
    count = max(len(cases), 1)
    for key, raw in grid_table.items():
        count *= max(_count(raw), 1)
        _check_count(count, max_runs, source, f"[grid] (up to grid.{key})")
    if isinstance(data.get("random"), dict):
        samples_n = data["random"].get("samples")
        if isinstance(samples_n, int) and not isinstance(samples_n, bool) and samples_n > 0:
            _check_count(count * samples_n, max_runs, source,
                         f"[grid] x [[cases]] x random.samples = {samples_n}")
    grid = {}
    for key, raw in grid_table.items():
        if key not in kind.parameters:
            _coerce(key, None, source, f"grid.{key}", kind)  # raises: unknown parameter
        grid[key] = _values(key, raw, source, kind)
    cases = tuple(_params(c, source, f"cases[{i}]", kind) for i, c in enumerate(cases))
    samples = (_random_samples(data["random"], source, max_runs, kind) if "random" in data
               else ())
    if samples and ("seed" in fixed or "seed" in grid):
        samples = tuple({k: v for k, v in s.items() if k != "seed"} for s in samples)
    plot = _plot(data.get("plot", {}), source, kind)
    spec = SweepSpec(name=name, title=title, description=description, fixed=fixed, grid=grid,
                     cases=cases, samples=samples, plot=plot, source=source,
                     scenario=kind.name)
    _check_count(spec.count, max_runs, source, f"spec {name!r}")
    try:
        runs = spec.runs()  # checks every combination (e.g. types after merging)
    except InputError as exc:
        if source and source in str(exc):
            raise
        raise InputError(f"{exc}{_where(source)}") from None
    for i, run in enumerate(runs):
        steps = run["duration"] / run["control_period"]
        if steps > MAX_STEPS:
            raise InputError(f"run {i} of spec {name!r}: duration {run['duration']:g} s at "
                             f"control_period {run['control_period']:g} s is {steps:.3g} "
                             f"control periods, more than {MAX_STEPS}{_where(source)}")
    return spec


def _scenario_kind(data: dict, sweep: dict, source: str) -> ScenarioKind:
    """The spec's scenario kind: ``[sweep] scenario``, else ``robot`` where any table
    sets a parameter only robot studies have (``arm``, ``mount``, ...), else ``paper``."""
    if "scenario" in sweep:
        try:
            return kind_of(sweep["scenario"])
        except InputError as exc:
            raise InputError(f"sweep.scenario: {exc}{_where(source)}") from None
    tables = [data.get("fixed", {}), data.get("grid", {}),
              *(data.get("cases", []) if isinstance(data.get("cases"), list) else []),
              data.get("random", {}).get("ranges", {}) if isinstance(data.get("random"),
                                                                     dict) else {}]
    robot_only = set(kind_of("robot").parameters) - set(kind_of(DEFAULT_KIND).parameters)
    return kind_of("robot" if any(isinstance(t, dict) and robot_only & set(t) for t in tables)
                   else DEFAULT_KIND)


def load_spec(path_or_name: str | Path, *, max_runs: int | None = None) -> SweepSpec:
    """A spec from a TOML file, or a shipped one by name (``"push"``, ``"beta-max"``,
    see :func:`shipped_specs`), checked whole by :func:`parse_spec`."""
    path = Path(path_or_name)
    if not path.suffix and not path.exists():
        shipped = SPEC_DIR / f"{path_or_name}.toml"
        if not shipped.exists():
            raise InputError(f"no spec file {str(path_or_name)!r} and no shipped spec of that "
                             f"name; shipped: {_shipped_by_scenario()}")
        path = shipped
    if not path.is_file():
        raise InputError(f"spec file {str(path)!r} does not exist")
    if path.stat().st_size > MAX_SPEC_BYTES:
        raise InputError(f"spec file {str(path)!r} is {path.stat().st_size} bytes, more than "
                         f"a spec's {MAX_SPEC_BYTES}")
    try:
        data = tomllib.loads(path.read_bytes().decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise InputError(f"spec file {str(path)!r} is not UTF-8 text (a binary file?): "
                         f"{exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: not valid TOML: {exc}") from None
    except RecursionError:
        raise InputError(f"spec file {str(path)!r} nests arrays or tables too deeply") \
            from None
    return parse_spec(data, str(path), max_runs=max_runs)


def shipped_specs() -> list[str]:
    """Names of the specs shipped with flexctrl."""
    return sorted(p.stem for p in SPEC_DIR.glob("*.toml"))


def _shipped_by_scenario() -> str:
    """The shipped specs' names, the paper robot's first, then the robot studies'."""
    kinds: dict[str, list[str]] = {}
    for name in shipped_specs():
        data = tomllib.loads((SPEC_DIR / f"{name}.toml").read_text())
        sweep = data.get("sweep", {})
        kinds.setdefault(_scenario_kind(data, sweep, name).name, []).append(name)
    return "; ".join(f"{', '.join(names)}{'' if kind == 'paper' else f' ({kind})'}"
                     for kind, names in sorted(kinds.items(), key=lambda kv: kv[0] != "paper"))


def __getattr__(name: str):
    from .._compat import moved_name

    return moved_name(__name__, name)
