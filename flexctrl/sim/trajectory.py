"""A simulated run: sampled arrays plus the parameters that produced them."""

from __future__ import annotations

import json
import re
import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

import numpy as np

from .._atomic import write_atomically
from ..errors import InputError

#: Arrays every trajectory has, with their shapes (N samples, k base, n arm coordinates).
CORE_KEYS = {
    "t": "(N,) sample times, s: the control instants",
    "q": "(N, nq) configuration, base first (m, rad)",
    "v": "(N, nv) generalized velocity (m/s, rad/s)",
    "tau": "(N, n) joint torque applied from this sample to the next, N m",
    "f_ext": "(N, k) external force on the base at the sample (just after it), N",
    "base_acceleration": "(N, k) base acceleration the controller saw (measured), m/s^2",
    "base_deflection": "(N, k) base deflection from the spring's rest, m",
}


#: What a signal name may be: it becomes a zip member name, so a plain identifier
#: (letters, digits, underscores; not starting with a digit), at most 128 characters.
SIGNAL_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]{0,127}")

#: Largest total uncompressed size :meth:`Trajectory.load` accepts by default, bytes.
MAX_LOAD_BYTES = 2 * 1024**3

_RESERVED = frozenset(CORE_KEYS) | {"metadata"}


def check_signal_name(name: object) -> str:
    """``name`` if it may name a logged signal in a saved file, else an
    :class:`InputError` naming it: it must match :data:`SIGNAL_NAME` (no ``/``,
    ``..``, NUL, spaces) and not be a core key or ``metadata``."""
    if not isinstance(name, str) or SIGNAL_NAME.fullmatch(name) is None:
        raise InputError(f"signal name {name!r} cannot be saved: a name must be a plain "
                         f"identifier (letters, digits, '_'; at most 128 characters)")
    if name in _RESERVED:
        raise InputError(f"signal name {name!r} clashes with a trajectory array or "
                         f"'metadata'")
    return name


def _npz_path(path: str | Path) -> Path:
    """The path :func:`numpy.savez` would write: ``.npz`` appended if missing."""
    path = Path(path)
    return path if path.name.endswith(".npz") else path.with_name(path.name + ".npz")


@dataclass
class Trajectory:
    """The samples of a run at every control instant, and how it ended.

    Attributes:
        t, q, v, tau, f_ext, base_acceleration, base_deflection: see ``CORE_KEYS``.
        signals: what the controller logged, name -> array with one row per sample
            (NaN at samples where it was not logged).
        metadata: the run's parameters (robot, controller, force, periods, ...).
        status: ``"completed"`` or ``"diverged"``.
        message: why the run stopped early (empty when completed).
        stop_time: time at which a diverged run was stopped, s (``None`` if completed).
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    tau: np.ndarray
    f_ext: np.ndarray
    base_acceleration: np.ndarray
    base_deflection: np.ndarray
    signals: dict[str, np.ndarray] = field(default_factory=dict)
    metadata: dict = field(default_factory=dict)
    status: str = "completed"
    message: str = ""
    stop_time: float | None = None

    @property
    def completed(self) -> bool:
        """True when the run reached its end without leaving its bounds."""
        return self.status == "completed"

    @property
    def k(self) -> int:
        """Number of base coordinates."""
        return self.f_ext.shape[1]

    @property
    def n(self) -> int:
        """Number of arm joints (torque entries)."""
        return self.tau.shape[1]

    def __len__(self) -> int:
        return self.t.shape[0]

    def __getitem__(self, key: str) -> np.ndarray:
        """A core array or a logged signal by name."""
        if key in CORE_KEYS:
            return getattr(self, key)
        if key in self.signals:
            return self.signals[key]
        raise KeyError(f"{key!r} is neither a trajectory array nor a logged signal; "
                       f"signals are {sorted(self.signals)}")

    def arm_q(self) -> np.ndarray:
        """Arm joint positions (N, nq - k; for a free-flyer base, whose pose takes 7
        coordinates, the columns after them)."""
        return self.q[:, self.metadata.get("base_nq", self.k):]

    def save(self, path: str | Path) -> Path:
        """Write a compressed ``.npz``: the core arrays, each signal under its own
        name, and the metadata (with status) as JSON under ``metadata``.

        ``.npz`` is appended to a name without it, as numpy does; the path actually
        written is returned (``save("run")`` returns ``Path("run.npz")``). The file is
        written to a temporary file in the same folder and renamed into place, so a
        save that fails (disk full, interrupt) leaves an existing file as it was.
        Signal names are checked first (:func:`check_signal_name`); arrays are stored
        as plain numbers, never pickled.
        """
        path = _npz_path(path)
        for name in self.signals:
            check_signal_name(name)
        arrays: dict[str, np.ndarray] = {}
        for key in (*CORE_KEYS, *self.signals):
            arr = np.asarray(getattr(self, key) if key in CORE_KEYS else self.signals[key])
            if arr.dtype.kind not in "biuf":
                raise InputError(f"trajectory array {key!r} must be real numbers, got dtype "
                                 f"{arr.dtype}")
            arrays[key] = arr
        meta = dict(self.metadata)
        meta.update(status=self.status, message=self.message, stop_time=self.stop_time,
                    signal_keys=sorted(self.signals))
        try:
            text = json.dumps(meta)
        except (TypeError, ValueError) as exc:
            raise InputError(f"trajectory metadata is not JSON-serializable: {exc}") from None

        def write(f: IO[bytes]) -> None:
            np.savez_compressed(f, allow_pickle=False, **{**arrays, "metadata": np.array(text)})

        return write_atomically(path, write)

    @classmethod
    def load(cls, path: str | Path, *, max_bytes: int = MAX_LOAD_BYTES) -> Trajectory:
        """Read a ``.npz`` written by :meth:`save`, validating it before decompressing.

        First the zip's directory and each member's ``.npy`` header are read (no array
        data): the member names must be the core keys, ``metadata`` and the signal
        names listed in the metadata; each header's shape and dtype must be plain
        numbers (no pickled objects); and the total uncompressed size, as claimed by
        the zip and by the headers, must not exceed ``max_bytes``. Then the arrays are
        read and checked: the core arrays finite, one row per sample, widths
        consistent with each other and with the metadata's ``k``, ``n``, ``nq``, ``nv``.

        Args:
            path: the ``.npz`` file.
            max_bytes: largest total uncompressed size accepted, bytes (default 2 GiB).

        Raises:
            InputError: naming the file and what is wrong, for a missing, empty,
                truncated or foreign file, bad JSON metadata, missing keys, bad shapes,
                NaN/inf in the core arrays or a file over ``max_bytes``.
        """
        path = Path(path)
        where = f"trajectory file {str(path)!r}"
        if isinstance(max_bytes, bool) or not isinstance(max_bytes, (int, np.integer)) \
                or max_bytes <= 0:
            raise InputError(f"max_bytes must be a positive integer (bytes), got {max_bytes!r}")
        if not path.exists():
            raise InputError(f"{where} does not exist")
        if not path.is_file():
            raise InputError(f"{where} is not a file")
        if path.stat().st_size == 0:
            raise InputError(f"{where} is empty")
        try:
            with zipfile.ZipFile(path) as zf:
                return cls._from_zip(zf, where, max_bytes)
        except zipfile.BadZipFile as exc:
            raise InputError(f"{where} is not a valid .npz (truncated or not a zip "
                             f"archive): {exc}") from None
        except (EOFError, zlib.error, OSError, NotImplementedError) as exc:
            raise InputError(f"{where} cannot be read (truncated or corrupt): "
                             f"{type(exc).__name__}: {exc}") from None

    @classmethod
    def _from_zip(cls, zf: zipfile.ZipFile, where: str, max_bytes: int) -> Trajectory:
        """The trajectory in an open zip, checked as :meth:`load` describes."""
        infos = {}
        for info in zf.infolist():
            name = info.filename
            if not name.endswith(".npy"):
                raise InputError(f"{where} holds {name!r}, which is not an array: not a "
                                 f"flexctrl trajectory")
            key = name[:-4]
            if key in infos:
                raise InputError(f"{where} holds {name!r} twice")
            if key not in _RESERVED and SIGNAL_NAME.fullmatch(key) is None:
                raise InputError(f"{where} holds a member named {name!r}, which is not a "
                                 f"trajectory key: not a flexctrl trajectory")
            infos[key] = info
        missing = [key for key in (*CORE_KEYS, "metadata") if key not in infos]
        if missing:
            raise InputError(f"{where} is not a flexctrl trajectory: missing {missing}")
        claimed = sum(info.file_size for info in infos.values())
        if claimed > max_bytes:
            raise InputError(f"{where} would decompress to {claimed} bytes, more than "
                             f"max_bytes = {max_bytes}")
        headers = {key: _npy_header(zf, info, where) for key, info in infos.items()}
        total = sum(int(np.prod(shape, dtype=np.int64)) * dtype.itemsize
                    if all(d >= 0 for d in shape) else 0
                    for shape, dtype in headers.values())
        if total > max_bytes:
            raise InputError(f"{where}: its arrays' headers claim {total} bytes, more than "
                             f"max_bytes = {max_bytes}")
        shape, dtype = headers["metadata"]
        if shape != () or dtype.kind != "U":
            raise InputError(f"{where}: metadata must be a JSON string, got an array of "
                             f"shape {shape} and dtype {dtype}")
        for key, (_shape, dtype) in headers.items():
            if key != "metadata" and dtype.kind not in "biuf":
                raise InputError(f"{where}: array {key!r} has dtype {dtype}, not numbers")

        try:
            meta = json.loads(str(_read(zf, infos["metadata"], where)))
        except json.JSONDecodeError as exc:
            raise InputError(f"{where}: metadata is not valid JSON: {exc}") from None
        if not isinstance(meta, dict):
            raise InputError(f"{where}: metadata must be a JSON object, got "
                             f"{type(meta).__name__}")
        keys = meta.pop("signal_keys", [])
        if not isinstance(keys, list) or not all(isinstance(k, str) for k in keys):
            raise InputError(f"{where}: metadata signal_keys must be a list of names, got "
                             f"{keys!r}")
        absent = [k for k in keys if k not in infos or k in _RESERVED]
        if absent:
            raise InputError(f"{where}: signals {absent} are listed but not stored")
        core = {key: _read(zf, infos[key], where) for key in CORE_KEYS}
        signals = {key: _read(zf, infos[key], where) for key in keys}
        _check_core(core, signals, meta, where)
        status = meta.pop("status", "completed")
        message = meta.pop("message", "")
        stop_time = meta.pop("stop_time", None)
        if not isinstance(status, str) or not isinstance(message, str):
            raise InputError(f"{where}: metadata status and message must be strings")
        if stop_time is not None and not isinstance(stop_time, (int, float)):
            raise InputError(f"{where}: metadata stop_time must be a number or null, got "
                             f"{stop_time!r}")
        return cls(**core, signals=signals, metadata=meta, status=status, message=message,
                   stop_time=stop_time)


def _npy_header(zf: zipfile.ZipFile, info: zipfile.ZipInfo,
                where: str) -> tuple[tuple[int, ...], np.dtype]:
    """Shape and dtype from a member's ``.npy`` header, without reading its data."""
    fmt = np.lib.format
    try:
        with zf.open(info) as fp:
            version = fmt.read_magic(fp)
            if version == (1, 0):
                shape, _, dtype = fmt.read_array_header_1_0(fp)
            elif version == (2, 0):
                shape, _, dtype = fmt.read_array_header_2_0(fp)
            else:
                raise InputError(f"{where}: member {info.filename!r} has .npy version "
                                 f"{version}, which flexctrl does not read")
    except (ValueError, EOFError) as exc:
        raise InputError(f"{where}: member {info.filename!r} is not a valid .npy array: "
                         f"{exc}") from None
    if dtype.hasobject:
        raise InputError(f"{where}: member {info.filename!r} holds Python objects (pickled "
                         f"data is never loaded)")
    return tuple(shape), dtype


def _read(zf: zipfile.ZipFile, info: zipfile.ZipInfo, where: str) -> np.ndarray:
    """One member's array (its header already checked)."""
    try:
        with zf.open(info) as fp:
            return np.lib.format.read_array(fp, allow_pickle=False)
    except (ValueError, EOFError) as exc:
        raise InputError(f"{where}: member {info.filename!r} is truncated or corrupt: "
                         f"{exc}") from None


def _check_core(core: dict[str, np.ndarray], signals: dict[str, np.ndarray], meta: dict,
                where: str) -> None:
    """Shapes and finiteness of a loaded trajectory's arrays."""
    t = core["t"]
    if t.ndim != 1:
        raise InputError(f"{where}: t must be one-dimensional, got shape {t.shape}")
    rows = t.shape[0]
    for key in CORE_KEYS:
        arr = core[key]
        if key != "t" and (arr.ndim != 2 or arr.shape[0] != rows):
            raise InputError(f"{where}: {key} must have shape ({rows}, width) like t, got "
                             f"{arr.shape}")
        if not np.isfinite(arr).all():
            raise InputError(f"{where}: {key} holds NaN or inf")
    if rows > 1 and not (np.diff(t) > 0).all():
        raise InputError(f"{where}: t must increase")
    n, k = core["tau"].shape[1], core["f_ext"].shape[1]
    expected = {"n": n, "k": k, "nv": core["v"].shape[1], "nq": core["q"].shape[1]}
    for name, value in expected.items():
        if name in meta and meta[name] != value:
            raise InputError(f"{where}: arrays give {name} = {value}, the metadata says "
                             f"{meta[name]!r} (q is {core['q'].shape}, v {core['v'].shape}, "
                             f"tau {core['tau'].shape})")
    for key in ("base_acceleration", "base_deflection"):
        if core[key].shape[1] != k:
            raise InputError(f"{where}: {key} must have {k} columns like f_ext, got "
                             f"{core[key].shape[1]}")
    if core["v"].shape[1] != k + n:
        raise InputError(f"{where}: v must have k + n = {k + n} columns, got "
                         f"{core['v'].shape[1]}")
    if core["q"].shape[1] < k + n:
        raise InputError(f"{where}: q must have at least k + n = {k + n} columns, got "
                         f"{core['q'].shape[1]}")
    for key, arr in signals.items():
        if arr.ndim == 0 or arr.shape[0] != rows:
            raise InputError(f"{where}: signal {key!r} must have one row per sample "
                             f"({rows}), got shape {arr.shape}")
