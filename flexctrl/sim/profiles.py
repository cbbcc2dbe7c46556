"""Functions of time that are smooth between known breakpoints.

They describe the external force on the base (``Impulse``, the paper's 3 N for
50 ms) and time-varying references such as the desired imposed force of Sec. 5.2.
The simulator integrates with steps that land on every breakpoint, and evaluates a
profile at a step's end with ``side=-1`` (the value just before the breakpoint)
and at its start with ``side=+1`` (just after), so a jump is never smeared.
"""

from __future__ import annotations

import itertools
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import ArrayLike

from .. import _checks
from ..errors import InputError


class TimeProfile(ABC):
    """A vector function of time, smooth between its ``breakpoints``.

    Attributes:
        size: length of the value vector.
        breakpoints: sorted times (s) at which the profile may jump.
    """

    size: int
    breakpoints: tuple[float, ...] = ()

    @abstractmethod
    def __call__(self, t: float, side: int = 1) -> np.ndarray:
        """Value at time ``t`` (s); at a breakpoint, ``side=+1`` gives the value
        just after it and ``side=-1`` the value just before it. The returned array
        must not be modified."""

    def sample(self, times: ArrayLike, side: int = 1) -> np.ndarray:
        """Values at many times, shape ``(len(times), size)``: row ``i`` equal, bit for
        bit, to ``self(times[i], side)`` (profiles that can, such as the piecewise
        constant ones, compute them without a Python call per time)."""
        t = np.asarray(times, dtype=float).reshape(-1)
        return np.array([self(float(x), side) for x in t]).reshape(t.size, self.size)

    def samples_exactly(self) -> bool:
        """Whether the values are a pure function of time that :meth:`sample` gives bit for
        bit, so that a caller may sample ahead of the times it reaches: the simulator's C++
        loop (:mod:`flexctrl.sim.compiled_loop`) does, and otherwise calls the profile as
        the Python loop does, time by time. False by default (a function of the user's may
        keep state, draw noise or fail late); the piecewise-constant profiles of this
        module, unchanged by a subclass, say True. A subclass may say True when its
        values depend on ``(t, side)`` alone."""
        return False

    def describe(self) -> dict:
        """A JSON-serializable description, stored with simulation results."""
        return {"type": type(self).__name__}

    def __add__(self, other: TimeProfile) -> TimeProfile:
        return Sum((self, other))


def _finite_times(times: Sequence[float], name: str) -> tuple[float, ...]:
    """``times`` (s) as a tuple of finite floats, or an :class:`InputError` naming ``name``
    and the bad entry (a NaN breakpoint would never be crossed: the force would never act)."""
    try:
        out = tuple(float(t) for t in times)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be numbers (s), got {times!r}") from None
    bad = [t for t in out if not np.isfinite(t)]
    if bad:
        raise InputError(f"{name} must be finite times (s), got {bad[0]} in {list(out)}")
    return out


def _readonly(x: np.ndarray) -> np.ndarray:
    x.flags.writeable = False
    return x


def _own(profile: TimeProfile, cls: type[TimeProfile]) -> bool:
    """Whether ``profile`` evaluates as ``cls`` does: a subclass that changes ``__call__``
    (or ``sample``) gets the per-time ``sample`` of :class:`TimeProfile`, which calls it."""
    kind = type(profile)
    return kind.__call__ is cls.__call__ and kind.sample is cls.sample


class Zero(TimeProfile):
    """Identically zero, of length ``size``."""

    def __init__(self, size: int = 1) -> None:
        self.size = int(size)
        self._zero = _readonly(np.zeros(self.size))

    def __call__(self, t: float, side: int = 1) -> np.ndarray:
        return self._zero

    def sample(self, times: ArrayLike, side: int = 1) -> np.ndarray:
        if not _own(self, Zero):
            return TimeProfile.sample(self, times, side)
        return np.zeros((np.asarray(times, dtype=float).size, self.size))

    def samples_exactly(self) -> bool:
        return _own(self, Zero)

    def describe(self) -> dict:
        return {"type": "Zero", "size": self.size}


class Constant(TimeProfile):
    """A constant vector value."""

    def __init__(self, value: ArrayLike) -> None:
        v = np.atleast_1d(np.array(value, dtype=float)).reshape(-1)
        self.size = v.size
        self._value = _readonly(_checks.vector(v, v.size, "constant profile value"))

    def __call__(self, t: float, side: int = 1) -> np.ndarray:
        return self._value

    def sample(self, times: ArrayLike, side: int = 1) -> np.ndarray:
        if not _own(self, Constant):
            return TimeProfile.sample(self, times, side)
        return np.tile(self._value, (np.asarray(times, dtype=float).size, 1))

    def samples_exactly(self) -> bool:
        return _own(self, Constant)

    def describe(self) -> dict:
        return {"type": "Constant", "value": self._value.tolist()}


class Impulse(TimeProfile):
    """A rectangular pulse: ``magnitude * direction`` for ``start <= t < start + duration``.

    The defaults are the paper's base disturbance (Sec. 5.1): 3 N along +x for 50 ms
    from t = 1 s, an impulse of 0.15 N s.

    Args:
        magnitude: pulse height, N (or N m for a rotational base coordinate).
        start: time the pulse begins, s.
        duration: pulse length, s (> 0).
        direction: direction in base coordinates (k-vector); ``[1.0]`` for the paper.
    """

    def __init__(self, magnitude: float = 3.0, start: float = 1.0, duration: float = 0.05,
                 direction: ArrayLike = (1.0,)) -> None:
        if isinstance(magnitude, (bool, np.bool_)) or isinstance(start, (bool, np.bool_)):
            raise InputError(f"impulse magnitude and start must be numbers, not booleans: got "
                             f"{magnitude!r}, {start!r}")
        try:
            self.magnitude = float(magnitude)
            self.start = float(start)
        except (TypeError, ValueError):
            raise InputError("impulse magnitude and start must be numbers") from None
        if not (np.isfinite(self.magnitude) and np.isfinite(self.start)):
            raise InputError("impulse magnitude and start must be finite")
        self.duration = _checks.positive(duration, "impulse duration")
        _checks._refuse_bool(direction, "impulse direction")
        try:
            d = np.array(direction, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            raise InputError(f"impulse direction must be numbers, got {direction!r}") from None
        self.direction = _checks.vector(d, d.size, "impulse direction")
        if not self.direction.any():
            raise InputError(f"impulse direction {direction!r} is zero: the push would push "
                             f"nothing (give a non-zero direction, or no push)")
        self.size = d.size
        self.end = self.start + self.duration
        if not np.isfinite(self.end):
            raise InputError(f"impulse end (start + duration) must be finite, got {self.end}")
        self.breakpoints = (self.start, self.end)
        self._on = _readonly(self.magnitude * self.direction)
        self._off = _readonly(np.zeros(self.size))

    @property
    def impulse(self) -> np.ndarray:
        """Time integral of the force, N s: ``magnitude * duration * direction``."""
        return self.magnitude * self.duration * self.direction

    def __call__(self, t: float, side: int = 1) -> np.ndarray:
        if side >= 0:
            on = self.start <= t < self.end
        else:
            on = self.start < t <= self.end
        return self._on if on else self._off

    def sample(self, times: ArrayLike, side: int = 1) -> np.ndarray:
        if not _own(self, Impulse):
            return TimeProfile.sample(self, times, side)
        t = np.asarray(times, dtype=float).reshape(-1)
        if side >= 0:
            on = (self.start <= t) & (t < self.end)
        else:
            on = (self.start < t) & (t <= self.end)
        return np.where(on[:, None], self._on, self._off)

    def samples_exactly(self) -> bool:
        return _own(self, Impulse)

    def describe(self) -> dict:
        return {"type": "Impulse", "magnitude": self.magnitude, "start": self.start,
                "duration": self.duration, "direction": self.direction.tolist()}


class PiecewiseConstant(TimeProfile):
    """Constant between switching times: ``values[i]`` from ``times[i]`` on.

    Before ``times[0]`` the value is zero.

    Args:
        times: increasing switching times, s.
        values: one value (scalar or vector) per switching time.
    """

    def __init__(self, times: Sequence[float], values: Sequence[ArrayLike]) -> None:
        times = list(_finite_times(times, "PiecewiseConstant switching times"))
        if len(times) != len(values) or not times:
            raise InputError("PiecewiseConstant needs one value per switching time")
        if any(b <= a for a, b in itertools.pairwise(times)):
            raise InputError(f"PiecewiseConstant switching times must increase: {times}")
        vals = [np.atleast_1d(np.array(v, dtype=float)) for v in values]
        self.size = vals[0].size
        self._values = [_readonly(_checks.vector(v, self.size, "PiecewiseConstant value"))
                        for v in vals]
        self._zero = _readonly(np.zeros(self.size))
        self.times = tuple(times)
        self.breakpoints = self.times

    def __call__(self, t: float, side: int = 1) -> np.ndarray:
        out = self._zero
        for ti, vi in zip(self.times, self._values, strict=True):
            if t > ti or (t == ti and side >= 0):
                out = vi
            else:
                break
        return out

    def sample(self, times: ArrayLike, side: int = 1) -> np.ndarray:
        if not _own(self, PiecewiseConstant):
            return TimeProfile.sample(self, times, side)
        t = np.asarray(times, dtype=float).reshape(-1)
        # the number of switching times passed (at one: from the right only), as __call__
        # reads them; 0 before the first, whose value is zero
        passed = np.searchsorted(np.asarray(self.times), t, side="right" if side >= 0
                                 else "left")
        return np.vstack([self._zero, *self._values])[passed]

    def samples_exactly(self) -> bool:
        return _own(self, PiecewiseConstant)

    def describe(self) -> dict:
        return {"type": "PiecewiseConstant", "times": list(self.times),
                "values": [v.tolist() for v in self._values]}


class FromFunction(TimeProfile):
    """Wrap a plain function ``f(t) -> array`` (smooth between ``breakpoints``).

    Every value is checked when it is computed: ``None``, a value of the wrong shape, a
    complex or a non-finite value raises an :class:`InputError` naming the function
    (``name``, e.g. ``external_force``) and the time.

    Args:
        function: ``f(t)`` with ``t`` in s, returning ``size`` numbers (or a scalar when
            ``size == 1``).
        size: length of the value vector.
        breakpoints: finite times (s) at which ``f`` may jump.
        name: what the messages call the function (its ``__name__`` if omitted).
    """

    def __init__(self, function: Callable[[float], ArrayLike], size: int,
                 breakpoints: Sequence[float] = (), name: str | None = None) -> None:
        if not callable(function):
            raise InputError(f"FromFunction needs a callable, got {function!r}")
        self.function = function
        self.size = int(size)
        self.name = name or getattr(function, "__name__", "function")
        self.breakpoints = tuple(sorted(_finite_times(breakpoints, f"{self.name} breakpoints")))

    def __call__(self, t: float, side: int = 1) -> np.ndarray:
        raw = self.function(t)
        if raw is None:
            raise InputError(f"{self.name} returned None at t = {t:.6g} s; expected "
                             f"{self.size} numbers")
        if np.iscomplexobj(raw):
            raise InputError(f"{self.name} returned a complex value {raw!r} at t = {t:.6g} s")
        try:
            value = np.asarray(raw, dtype=float)
        except (TypeError, ValueError):
            raise InputError(f"{self.name} returned {raw!r} at t = {t:.6g} s; expected "
                             f"{self.size} numbers") from None
        if value.size != self.size:
            raise InputError(f"{self.name} returned shape {value.shape} at t = {t:.6g} s; "
                             f"expected ({self.size},)")
        value = value.reshape(self.size)
        if not np.isfinite(value).all():
            raise InputError(f"{self.name} returned a non-finite value {value} at "
                             f"t = {t:.6g} s")
        return value

    def describe(self) -> dict:
        return {"type": "FromFunction", "name": self.name, "breakpoints": list(self.breakpoints)}


class Sum(TimeProfile):
    """The sum of several profiles of the same size."""

    def __init__(self, terms: Sequence[TimeProfile]) -> None:
        self.terms = tuple(terms)
        sizes = {p.size for p in self.terms}
        if len(sizes) != 1:
            raise InputError(f"cannot add profiles of sizes {sorted(sizes)}")
        self.size = sizes.pop()
        self.breakpoints = tuple(sorted({b for p in self.terms for b in p.breakpoints}))

    def __call__(self, t: float, side: int = 1) -> np.ndarray:
        return sum((p(t, side) for p in self.terms), np.zeros(self.size))

    def sample(self, times: ArrayLike, side: int = 1) -> np.ndarray:
        if not _own(self, Sum):
            return TimeProfile.sample(self, times, side)
        n = np.asarray(times, dtype=float).size
        return sum((p.sample(times, side) for p in self.terms), np.zeros((n, self.size)))

    def samples_exactly(self) -> bool:
        return _own(self, Sum) and all(p.samples_exactly() for p in self.terms)

    def describe(self) -> dict:
        return {"type": "Sum", "terms": [p.describe() for p in self.terms]}


def as_profile(value: TimeProfile | Callable[[float], ArrayLike] | ArrayLike | None,
               size: int, name: str) -> TimeProfile:
    """A :class:`TimeProfile` from a profile, a function of time, a constant or ``None``."""
    if value is None:
        return Zero(size)
    if isinstance(value, TimeProfile):
        if value.size != size:
            raise InputError(f"{name} has size {value.size}, expected {size}")
        _finite_times(value.breakpoints, f"{name} breakpoints")
        return value
    if callable(value):
        return FromFunction(value, size, name=name)
    if np.iscomplexobj(value):
        raise InputError(f"{name} must be real, got a complex value {value!r}")
    try:
        arr = np.atleast_1d(np.array(value, dtype=float))
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a profile, a function of t or {size} numbers (N), "
                         f"got {value!r}") from None
    return Constant(_checks.vector(arr, size, name))
