"""A sweep spec's values: the range of every numeric parameter (:data:`RANGES`), and
the parsing of ``[fixed]``, ``[[cases]]``, ``[grid]`` (lists, ``logspace``,
``linspace``) and ``[random]`` (seeded samples) into checked parameter values, with
the count of runs made before any value is (:func:`_count`, :func:`_check_count`).
Every problem is an :class:`~flexctrl.errors.InputError` naming the key and the file.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from .kinds import ScenarioKind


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
#: :data:`flexctrl.paper.sweeps.PARAMETERS` or :data:`flexctrl.studies.arms.PARAMETERS` (a new
#: one is at least finite).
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
