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
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError
from .kinds import PAPER, ScenarioKind, kind_of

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
_SWEEP_KEYS = {"name", "title", "description", "scenario"}
_PLOT_KEYS = {"x", "y", "x_log", "y_log"}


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
    def varied(self) -> list[str]:
        """Parameters that take more than one value over the runs."""
        runs = self.runs()
        return [n for n in self.kind.parameters if len({repr(r[n]) for r in runs}) > 1]


def _where(source: str) -> str:
    return f" in {source}" if source else ""


def _values(name: str, raw, source: str, scenario: ScenarioKind = PAPER) -> list:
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
            return [scenario.coerce(name, float(v))
                    for v in fn(args[0], args[1], int(args[2]))]
        raise InputError(f"grid.{name}: expected a list of values or "
                         f"{{ logspace = [a, b, n] }} / {{ linspace = [a, b, n] }}, got "
                         f"{raw!r}{_where(source)}")
    if not isinstance(raw, list) or not raw:
        raise InputError(f"grid.{name}: expected a non-empty list of values, got "
                         f"{raw!r}{_where(source)}")
    return [_coerce(name, v, source, f"grid.{name}", scenario) for v in raw]


def _coerce(name: str, value, source: str, where: str, kind: ScenarioKind = PAPER):
    try:
        return kind.coerce(name, value)
    except InputError as exc:
        raise InputError(f"{where}: {exc}{_where(source)}") from None


def _params(table, source: str, where: str, kind: ScenarioKind = PAPER) -> dict:
    if not isinstance(table, dict):
        raise InputError(f"{where} must be a table of parameters, got {table!r}"
                         f"{_where(source)}")
    return {k: _coerce(k, v, source, f"{where}.{k}", kind) for k, v in table.items()}


def _random_samples(table, source: str, kind: ScenarioKind = PAPER) -> tuple:
    if not isinstance(table, dict):
        raise InputError(f"[random] must be a table{_where(source)}")
    unknown = set(table) - {"samples", "seed", "ranges"}
    if unknown:
        raise InputError(f"[random]: unknown key(s) {sorted(unknown)}; expected samples, "
                         f"seed, ranges{_where(source)}")
    n, seed = table.get("samples"), table.get("seed", 0)
    if not isinstance(n, int) or isinstance(n, bool) or n < 1:
        raise InputError(f"random.samples must be a whole number >= 1, got {n!r}"
                         f"{_where(source)}")
    if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
        raise InputError(f"random.seed must be a whole number >= 0, got {seed!r}"
                         f"{_where(source)}")
    ranges = table.get("ranges", {})
    bounds = {}
    for name, r in sorted(ranges.items()):
        if name not in kind.parameters or kind.parameters[name].kind is not float:
            raise InputError(f"random.ranges.{name}: only float parameters can be sampled"
                             f"{' (unknown parameter)' if name not in kind.parameters else ''}"
                             f"{_where(source)}")
        if isinstance(r, list) and len(r) == 2:
            low, high, log = r[0], r[1], False
        elif isinstance(r, dict) and set(r) <= {"low", "high", "log"} and {"low", "high"} <= set(r):
            low, high, log = r["low"], r["high"], bool(r.get("log", False))
        else:
            raise InputError(f"random.ranges.{name}: expected [low, high] or "
                             f"{{ low = ..., high = ..., log = true }}, got {r!r}"
                             f"{_where(source)}")
        low = _coerce(name, low, source, f"random.ranges.{name}", kind)
        high = _coerce(name, high, source, f"random.ranges.{name}", kind)
        if not low <= high or (log and low <= 0):
            raise InputError(f"random.ranges.{name}: need low <= high (and low > 0 for "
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


def parse_spec(data: dict, source: str = "") -> SweepSpec:
    """A :class:`SweepSpec` from the parsed TOML ``data``."""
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
    fixed = _params(data.get("fixed", {}), source, "fixed", kind)
    grid_table = data.get("grid", {})
    if not isinstance(grid_table, dict):
        raise InputError(f"[grid] must be a table{_where(source)}")
    grid = {}
    for key, raw in grid_table.items():
        if key not in kind.parameters:
            _coerce(key, None, source, f"grid.{key}", kind)  # raises: unknown parameter
        grid[key] = _values(key, raw, source, kind)
    cases = data.get("cases", [])
    if not isinstance(cases, list):
        raise InputError(f"cases must be an array of tables ([[cases]]){_where(source)}")
    cases = tuple(_params(c, source, f"cases[{i}]", kind) for i, c in enumerate(cases))
    samples = _random_samples(data["random"], source, kind) if "random" in data else ()
    if samples and ("seed" in fixed or "seed" in grid):
        samples = tuple({k: v for k, v in s.items() if k != "seed"} for s in samples)
    plot = dict(data.get("plot", {}))
    bad = set(plot) - _PLOT_KEYS
    if bad:
        raise InputError(f"[plot]: unknown key(s) {sorted(bad)}; expected "
                         f"{', '.join(sorted(_PLOT_KEYS))}{_where(source)}")
    if isinstance(plot.get("y"), str):
        plot["y"] = [plot["y"]]
    for axis in ("x", "y"):
        for p in ([plot[axis]] if axis == "x" and axis in plot else plot.get(axis, [])):
            if p not in kind.parameters:
                raise InputError(f"plot.{axis}: unknown parameter {p!r}{_where(source)}")
    spec = SweepSpec(name=name, title=str(sweep.get("title", "")),
                     description=str(sweep.get("description", "")), fixed=fixed, grid=grid,
                     cases=cases, samples=samples, plot=plot, source=source,
                     scenario=kind.name)
    try:
        spec.runs()  # checks every combination (e.g. types after merging)
    except InputError as exc:
        if source and source in str(exc):
            raise
        raise InputError(f"{exc}{_where(source)}") from None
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
    robot_only = set(kind_of("robot").parameters) - set(PAPER.parameters)
    return kind_of("robot" if any(isinstance(t, dict) and robot_only & set(t) for t in tables)
                   else "paper")


def load_spec(path_or_name: str | Path) -> SweepSpec:
    """A spec from a TOML file, or a shipped one by name (``"push"``, ``"beta-max"``,
    see :func:`shipped_specs`)."""
    path = Path(path_or_name)
    if not path.suffix and not path.exists():
        shipped = SPEC_DIR / f"{path_or_name}.toml"
        if not shipped.exists():
            raise InputError(f"no spec file {str(path_or_name)!r} and no shipped spec of that "
                             f"name; shipped: {_shipped_by_scenario()}")
        path = shipped
    if not path.is_file():
        raise InputError(f"spec file {str(path)!r} does not exist")
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: not valid TOML: {exc}") from None
    return parse_spec(data, str(path))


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
