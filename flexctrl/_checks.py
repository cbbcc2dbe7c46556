"""Shape, sign and finiteness checks used where input enters flexctrl."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from .errors import InputError


def _is_bool(value) -> bool:
    """Whether ``value`` is a bool or holds one (a bool array, a list with a bool): a
    bool where a number is expected is a mistake (``True`` would read as 1)."""
    if isinstance(value, (bool, np.bool_)):
        return True
    if isinstance(value, np.ndarray):
        return value.dtype == np.bool_
    if isinstance(value, (list, tuple)):
        return any(_is_bool(v) for v in value)
    return False


def _refuse_bool(value, name: str) -> None:
    if _is_bool(value):
        raise InputError(f"{name} must be a number, not a boolean: got {value!r}")


def vector(value: ArrayLike, size: int, name: str, copy: bool = True) -> np.ndarray:
    """Return ``value`` as a finite float vector of length ``size``.

    With ``copy=False`` a float64 array of the right shape comes back as is, for
    callers that copy it themselves (the hot path of ``robot.state``).
    """
    if type(value) is np.ndarray and value.dtype == np.float64 and value.shape == (size,):
        # One dot product finds any NaN or inf; only its overflow needs a second look.
        if math.isfinite(value @ value) or np.isfinite(value).all():
            return value.copy() if copy else value
        raise InputError(f"{name} must be finite, got {value}")
    _refuse_bool(value, name)
    if np.iscomplexobj(value):
        raise InputError(f"{name} must be real, got a complex value {value!r}")
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be a numeric vector of length {size}: {exc}") from None
    if arr.ndim == 0 and size == 1:
        arr = arr.reshape(1)
    if arr.shape != (size,):
        raise InputError(f"{name} must have shape ({size},), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name} must be finite, got {arr}")
    return arr


def square_matrix(value: ArrayLike, size: int, name: str) -> np.ndarray:
    """Return ``value`` as a finite ``size x size`` matrix.

    A scalar means that scalar times the identity and a vector a diagonal matrix,
    so ``191.0``, ``[191.0]`` and ``[[191.0]]`` all mean the same 1 x 1 stiffness.
    """
    _refuse_bool(value, name)
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be numeric: {exc}") from None
    if arr.ndim == 0:
        arr = arr * np.eye(size)
    elif arr.ndim == 1:
        if arr.shape != (size,):
            raise InputError(f"{name} as a diagonal must have {size} entries, got {arr.shape[0]}")
        arr = np.diag(arr)
    if arr.shape != (size, size):
        raise InputError(f"{name} must be a scalar, a {size}-vector or a {size}x{size} matrix, "
                         f"got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name} must be finite, got {arr}")
    return arr


def positive_semidefinite(value: ArrayLike, size: int, name: str) -> np.ndarray:
    """A symmetric positive semi-definite matrix (stiffness, damping, gains)."""
    arr = square_matrix(value, size, name)
    if not np.allclose(arr, arr.T, rtol=0.0, atol=1e-12 * max(1.0, np.abs(arr).max())):
        raise InputError(f"{name} must be symmetric, got {arr.tolist()}")
    eig = np.linalg.eigvalsh(arr) if size else np.zeros(0)
    if size and eig.min() < 0.0:
        raise InputError(f"{name} must be positive semi-definite (no negative stiffness or "
                         f"damping); its smallest eigenvalue is {eig.min():g}")
    return arr


def diagonal_or_none(matrix: np.ndarray) -> np.ndarray | None:
    """The diagonal of ``matrix`` (a copy) if the matrix is diagonal, else None: lets a
    hot path multiply element-wise instead of by the matrix."""
    d = np.diag(matrix)
    return d.copy() if np.array_equal(matrix, np.diag(d)) else None


def positive(value: float, name: str) -> float:
    """A finite, strictly positive scalar."""
    _refuse_bool(value, name)
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a number, got {value!r}") from None
    if not np.isfinite(x) or x <= 0.0:
        raise InputError(f"{name} must be finite and > 0, got {value!r}")
    return x


def nonnegative(value: float, name: str) -> float:
    """A finite scalar >= 0."""
    _refuse_bool(value, name)
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a number, got {value!r}") from None
    if not np.isfinite(x) or x < 0.0:
        raise InputError(f"{name} must be finite and >= 0, got {value!r}")
    return x


def names(value: str | Sequence[str], name: str) -> tuple[str, ...]:
    """One name or a sequence of names as a tuple of str."""
    if isinstance(value, str):
        return (value,)
    out = tuple(value)
    if not all(isinstance(v, str) for v in out):
        raise InputError(f"{name} must be a name or a sequence of names, got {value!r}")
    return out


def real_array(value, name: str, expected: str) -> np.ndarray:
    """``value`` as a float array, or an :class:`InputError`: complex values, or values
    that are not numbers (``expected`` says what was expected, e.g. "a numeric (N, 3)
    array")."""
    _refuse_bool(value, name)
    if np.iscomplexobj(value):
        raise InputError(f"{name} must be real, got a complex array")
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be {expected}: {exc}") from None

