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
defaults of the scenario's parameters: :data:`~flexctrl.studies.scenario.PARAMETERS`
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

import numpy as np

from ..errors import InputError
from .kinds import DEFAULT_KIND, ScenarioKind, kind_of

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


@dataclass(frozen=True)
class Range:
    """The values a numeric parameter may take: ``low`` (excluded if ``strict``) up to
    ``high``, finite unless ``inf_ok`` (+inf allowed: "no limit")."""

    low: float = -math.inf
    strict: bool = False
    high: float = math.inf
    inf_ok: bool = False

    def describe(self) -> str:
        low = ("" if self.low == -math.inf
               else f"{'>' if self.strict else '>='} {self.low:.15g}")
        high = "" if self.high == math.inf else f"<= {self.high:.15g}"
        parts = [p for p in (low, high) if p]
        return (" and ".join(["finite", *parts]) if not self.inf_ok
                else " and ".join(parts) + " (inf: none)")

    def admits(self, value: float) -> bool:
        if math.isnan(value) or (math.isinf(value) and not (self.inf_ok and value > 0)):
            return False
        return (value > self.low if self.strict else value >= self.low) and value <= self.high


_POSITIVE, _NONNEGATIVE, _FINITE = Range(0.0, True), Range(0.0), Range()
#: The range of every numeric parameter of
#: :data:`~flexctrl.studies.scenario.PARAMETERS` (a new one is at least finite).
RANGES: dict[str, Range] = {
    "K_p": _NONNEGATIVE, "K_v": _NONNEGATIVE, "g_b": _NONNEGATIVE, "beta_max": _POSITIVE,
    "threshold": _NONNEGATIVE, "hysteresis": Range(1.0), "min_singular_value": _NONNEGATIVE,
    "push": _FINITE, "push_duration": _POSITIVE, "push_start": _NONNEGATIVE,
    "duration": Range(0.0, True, 1e5), "control_period": Range(0.0, True, 1.0),
    "mass_scale": _POSITIVE, "inertia_scale": _POSITIVE, "stiffness_scale": _POSITIVE,
    "damping_scale": _NONNEGATIVE, "joint_damping_scale": _NONNEGATIVE,
    "accel_noise": _NONNEGATIVE, "accel_bias": _FINITE, "velocity_noise": _NONNEGATIVE,
    "velocity_bias": _FINITE, "delay": Range(0.0, False, 1e6), "torque_limit": Range(
        0.0, True, inf_ok=True), "seed": Range(0.0, False, 2.0**32 - 1),
    "max_speed": Range(0.0, True, inf_ok=True), "max_base_deflection": Range(0.0, True,
                                                                             inf_ok=True),
}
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


def _where(source: str) -> str:
    return f" in {source}" if source else ""


def _values(name: str, raw, source: str, scenario: ScenarioKind) -> list:
    if isinstance(raw, dict):
        if set(raw) == {"logspace"} or set(raw) == {"linspace"}:
            kind = next(iter(raw))
            args = raw[kind]
            if not (isinstance(args, list) and len(args) == 3
                    and all(isinstance(a, (int, float)) and not isinstance(a, bool)
                            for a in args) and int(args[2]) == args[2] and args[2] >= 1):
                raise InputError(f"grid.{name}: {kind} takes [start, stop, count] with a "
                                 f"whole count >= 1, got {args!r}{_where(source)}")
            fn = np.logspace if kind == "logspace" else np.linspace
            with np.errstate(over="ignore"):
                values = fn(args[0], args[1], int(args[2]))
            return [_coerce(name, float(v), source, f"grid.{name} ({kind})", scenario)
                    for v in values]
        raise InputError(f"grid.{name}: expected a list of values or "
                         f"{{ logspace = [a, b, n] }} / {{ linspace = [a, b, n] }}, got "
                         f"{raw!r}{_where(source)}")
    if not isinstance(raw, list) or not raw:
        raise InputError(f"grid.{name}: expected a non-empty list of values, got "
                         f"{raw!r}{_where(source)}")
    return [_coerce(name, v, source, f"grid.{name}", scenario) for v in raw]


def _coerce(name: str, value, source: str, where: str, kind: ScenarioKind):
    """``value`` as parameter ``name``'s type (of the scenario ``kind``) and in its
    :data:`RANGES`."""
    try:
        value = kind.coerce(name, value)
    except InputError as exc:
        raise InputError(f"{where}: {exc}{_where(source)}") from None
    r = RANGES.get(name, _FINITE) if kind.parameters[name].kind is not str else None
    if r is not None and not r.admits(float(value)):
        raise InputError(f"{where}: parameter {name!r} must be {r.describe()}, got "
                         f"{value!r}{_where(source)}")
    return value


def _count(raw) -> int:
    """How many values a grid entry gives, without making them (0: not a valid entry,
    left to :func:`_values` to explain)."""
    if isinstance(raw, list):
        return len(raw)
    if isinstance(raw, dict) and len(raw) == 1 and next(iter(raw)) in ("linspace", "logspace"):
        args = next(iter(raw.values()))
        if isinstance(args, list) and len(args) == 3 and isinstance(args[2], int) \
                and not isinstance(args[2], bool):
            return max(args[2], 0)
    return 0


def _check_count(count: int, max_runs: int, source: str, what: str) -> None:
    if count > max_runs:
        raise InputError(f"{what} gives {count} runs, more than the limit of {max_runs}: "
                         f"raise it explicitly with [sweep] max_runs = {count} or "
                         f"--max-runs {count}{_where(source)}")


def _params(table, source: str, where: str, kind: ScenarioKind) -> dict:
    if not isinstance(table, dict):
        raise InputError(f"{where} must be a table of parameters, got {table!r}"
                         f"{_where(source)}")
    return {k: _coerce(k, v, source, f"{where}.{k}", kind) for k, v in table.items()}


def _random_samples(table, source: str, max_runs: int, kind: ScenarioKind) -> tuple:
    if not isinstance(table, dict):
        raise InputError(f"[random] must be a table, got {table!r}{_where(source)}")
    unknown = set(table) - {"samples", "seed", "ranges"}
    if unknown:
        raise InputError(f"[random]: unknown key(s) {sorted(unknown)}; expected samples, "
                         f"seed, ranges{_where(source)}")
    n, seed = table.get("samples"), table.get("seed", 0)
    if not isinstance(n, int) or isinstance(n, bool) or n < 1:
        raise InputError(f"random.samples must be a whole number >= 1, got {n!r}"
                         f"{_where(source)}")
    _check_count(n, max_runs, source, f"random.samples = {n}")
    if not isinstance(seed, int) or isinstance(seed, bool) or not 0 <= seed < 2**63:
        raise InputError(f"random.seed must be a whole number >= 0, got {seed!r}"
                         f"{_where(source)}")
    ranges = table.get("ranges", {})
    if not isinstance(ranges, dict):
        raise InputError(f"random.ranges must be a table of parameter = [low, high], got "
                         f"{ranges!r}{_where(source)}")
    bounds = {}
    for name, r in sorted(ranges.items()):
        if name not in kind.parameters or kind.parameters[name].kind is not float:
            raise InputError(f"random.ranges.{name}: only float parameters can be sampled"
                             f"{' (unknown parameter)' if name not in kind.parameters else ''}"
                             f"{_where(source)}")
        if isinstance(r, list) and len(r) == 2:
            low, high, log = r[0], r[1], False
        elif isinstance(r, dict) and set(r) <= {"low", "high", "log"} and {"low", "high"} <= set(r):
            low, high, log = r["low"], r["high"], r.get("log", False)
            if not isinstance(log, bool):
                raise InputError(f"random.ranges.{name}.log must be true or false, got "
                                 f"{log!r}{_where(source)}")
        else:
            raise InputError(f"random.ranges.{name}: expected [low, high] or "
                             f"{{ low = ..., high = ..., log = true }}, got {r!r}"
                             f"{_where(source)}")
        low = _coerce(name, low, source, f"random.ranges.{name}", kind)
        high = _coerce(name, high, source, f"random.ranges.{name}", kind)
        if not low <= high or (log and low <= 0) or not math.isfinite(high - low):
            raise InputError(f"random.ranges.{name}: need finite low <= high (and low > 0 for "
                             f"log), got [{low}, {high}]{_where(source)}")
        bounds[name] = (low, high, log)
    samples = []
    for i in range(n):
        rng = np.random.default_rng([seed, i])
        s = {}
        for name, (low, high, log) in bounds.items():
            u = float(rng.random())
            s[name] = (float(np.exp(np.log(low) + u * (np.log(high) - np.log(low)))) if log
                       else low + u * (high - low))
        if "seed" in kind.parameters:
            s["seed"] = i
        samples.append(s)
    return tuple(samples)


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
