"""A simulated run: sampled arrays plus the parameters that produced them."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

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
        """Arm joint positions (N, nq - k)."""
        return self.q[:, self.k:]

    def save(self, path: str | Path) -> Path:
        """Write a compressed ``.npz``: the core arrays, each signal under its own
        name, and the metadata (with status) as JSON under ``metadata``."""
        path = Path(path)
        clash = set(self.signals) & (set(CORE_KEYS) | {"metadata"})
        if clash:
            raise InputError(f"signal names {sorted(clash)} clash with trajectory arrays")
        meta = dict(self.metadata)
        meta.update(status=self.status, message=self.message, stop_time=self.stop_time,
                    signal_keys=sorted(self.signals))
        arrays = {key: getattr(self, key) for key in CORE_KEYS}
        arrays.update(self.signals)
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(path, metadata=np.array(json.dumps(meta)), **arrays)
        return path

    @classmethod
    def load(cls, path: str | Path) -> Trajectory:
        """Read a ``.npz`` written by :meth:`save`."""
        path = Path(path)
        if not path.is_file():
            raise InputError(f"trajectory file {str(path)!r} does not exist")
        with np.load(path, allow_pickle=False) as f:
            meta = json.loads(str(f["metadata"]))
            core = {key: f[key] for key in CORE_KEYS}
            signals = {key: f[key] for key in meta.pop("signal_keys", [])}
        status = meta.pop("status", "completed")
        message = meta.pop("message", "")
        stop_time = meta.pop("stop_time", None)
        return cls(**core, signals=signals, metadata=meta, status=status, message=message,
                   stop_time=stop_time)
