"""The trajectory signals: every name that flexctrl's controllers, monitors and
simulator log, listed once, with its shape, unit, the paper's symbol and who writes it.

A run (:class:`~flexctrl.sim.Trajectory`) holds core arrays (``t``, ``q``, ``v``,
``tau``, ``f_ext``, ``base_acceleration``, ``base_deflection``) and *signals*: name ->
array with one row per sample, NaN where a sample was not logged. Controllers log
signals at each control step (:class:`~flexctrl.controllers.ControlOutput.log`);
:data:`SIGNALS` says what each name holds and :func:`check_signals` checks a run
against it. Use the constants (``signals.DET_A``, ...) rather than string literals.

Shapes are per sample (the stored array has one more, leading, axis: the N samples)
and are written with these symbols (:data:`DIMENSIONS`): ``k`` base coordinates,
``n`` arm joints, ``m`` end-tip task directions (2 for the paper's x-y), ``k_vs``
VS axes (the imposed-force task's rows: ``k`` unless ``vs_axes`` names fewer) and
``levels`` the priority levels of a :class:`~flexctrl.solvers.HierarchicalSolver`.

**A trajectory from another engine.** The metrics and figures read the core arrays,
the status, a few optional metadata keys (``base_joints``, ``base_units``, ``t0``,
``duration``) and these signals (:data:`READERS`), so a run of another simulator put
into a :class:`~flexctrl.sim.Trajectory` needs, besides the core arrays:

* :func:`~flexctrl.analysis.vs_metrics`: ``end_tip_error`` (``orientation_error`` if
  there is an orientation task);
* :func:`~flexctrl.plots.vs_figure`: ``end_tip_error`` and either ``level_index`` and
  ``level_scale`` (a hierarchical stack) or ``det_A`` with ``det_B`` (PFVS) or
  ``beta`` (PIVS, RLVS); ``orientation_error`` if present;
* :func:`~flexctrl.analysis.gross_motion_metrics`: ``end_tip``, ``det_A``, ``det_B``;
* :func:`~flexctrl.plots.gross_motion_figure`: ``end_tip``, ``arm_com``, ``det_A``,
  ``det_B``, ``f_m_des`` (``phase`` shades Phase II if present).

This module is low-level: it imports nothing from flexctrl but its errors, so any
module (and any other engine's adapter) can import it.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np

from ..errors import InputError

# ------------------------------------------------------------------- the names

BETA = "beta"
CLAMPED = "clamped"
DET_A = "det_A"
DET_B = "det_B"
END_TIP_ERROR = "end_tip_error"
F_M_REF = "f_m_ref"
QDD_REF = "qdd_ref"
LEVEL_INDEX = "level_index"
LEVEL_SCALE = "level_scale"
ORIENTATION_ERROR = "orientation_error"
VS_ACTIVE = "vs_active"
SWITCH_MEASURE = "switch_measure"
PHASE = "phase"
ARM_MOMENT = "arm_moment"
ARM_MOMENT_RATE = "arm_moment_rate"
REST_MOMENT = "rest_moment"
FINAL_RATE = "final_rate"
F_M_DES = "f_m_des"
END_TIP = "end_tip"
ARM_COM = "arm_com"
TAU_COMMAND = "tau_command"
TORQUE_SATURATED = "torque_saturated"
BASE_ATTITUDE_ERROR = "base_attitude_error"
DYNAMIC_SINGULARITY_INDEX = "dynamic_singularity_index"

#: The shape symbols, and what each counts.
DIMENSIONS = {
    "k": "base coordinates (the trajectory's k)",
    "n": "arm joints (the trajectory's n)",
    "m": "end-tip task directions (2 for the paper's x-y)",
    "k_vs": "VS axes: rows of the imposed-force task (k unless vs_axes names fewer)",
    "levels": "priority levels of a HierarchicalSolver stack",
}

Shape = tuple[int | str, ...]


@dataclass(frozen=True)
class SignalSpec:
    """What one signal holds.

    Attributes:
        name: the key in :attr:`Trajectory.signals`.
        shape: per-sample shape, ints and symbols of :data:`DIMENSIONS` (``()``: a
            scalar per sample).
        unit: SI unit ("-" for a dimensionless number or a 0/1 flag); for
            ``det_A``, ``det_B``, ``beta`` and ``switch_measure``, those of the paper's
            robot (in general, of the products of the stacked rows' units).
        symbol: the paper's symbol (or the closest one).
        paper: where the paper defines or uses it.
        written_by: who logs it, and when.
        meaning: one line on what it is.
    """

    name: str
    shape: Shape
    unit: str
    symbol: str
    paper: str
    written_by: str
    meaning: str

    @property
    def shape_text(self) -> str:
        """The shape as written in tables: ``()``, ``(m,)``, ``(2,)``."""
        inner = ", ".join(str(d) for d in self.shape)
        return f"({inner},)" if len(self.shape) == 1 else f"({inner})"


_VS = "every VSController"
_VS_FORCE = "every VSController with an imposed-force task (all shipped ones)"
_MONITOR = "scenarios.moment_monitor (Fig. 7 runs)"
_SWITCH = "SwitchingMixin (VSSwitchOff, VSMomentumSwitch)"

_SPECS = (
    SignalSpec(DET_A, (), "kg m^3", "det A", "Sec. 4, below Eq. (14); Figs. 4-7 (b)/(d)",
               _VS_FORCE + " whose [J_e; H_bm] has at most n rows",
               "det [J_e; H_bm] over the end-tip directions: signed for a square stack, "
               "sqrt(det(A A^T)) for a wide one"),
    SignalSpec(BETA, (), "1/(kg m^3)", "beta", "Eqs. (13), (14); Sec. 5.1",
               _VS, "the Singularity-Consistent scalar: 1/det A or +/-beta_max (paper's "
               "solver); a SingularityConsistentLevel's scale (mu/mu_min)^2 <= 1, "
               "dimensionless (hierarchical stack); 0 while VS is off; NaN for none (PFVS)"),
    SignalSpec(CLAMPED, (), "-", "", "Sec. 5.1 (the vicinity: abs(beta) = beta_max)", _VS,
               "1 where beta was held at +/-beta_max (or a level scaled down, or "
               "NullSpaceVS dropped a singular value), else 0"),
    SignalSpec(DET_B, (), "kg m^2", "det B", "Eq. (15); Fig. 6 (b), Fig. 7 (d)", "PFVS",
               "sqrt(det(B B^T)), B = [J_ey; h_bm] (path-normal rows and imposed force)"),
    SignalSpec(END_TIP_ERROR, ("m",), "m", "x_e^des - x_e", "Eq. (14) (K_p term); "
               "Figs. 4-6 (d)", _VS, "end-tip position error along the task directions"),
    SignalSpec(F_M_REF, ("k_vs",), "N", "f_m^ref", "Eq. (5), below Eq. (14)", _VS_FORCE,
               "reference imposed force (N m for a rotational base axis)"),
    SignalSpec(QDD_REF, ("n",), "rad/s^2", "qdd^ref", "Eqs. (13)-(15)", _VS,
               "reference joint accelerations the solver returned"),
    SignalSpec(LEVEL_INDEX, ("levels",), "-", "mu_i", "(flexctrl; not in the paper)",
               "VSController with a HierarchicalSolver",
               "scale-free singularity index of each level, in [0, 1] (1 for level 1)"),
    SignalSpec(LEVEL_SCALE, ("levels",), "-", "", "(flexctrl; not in the paper)",
               "VSController with a HierarchicalSolver",
               "fraction of each level's residual its correction removed, in [0, 1]"),
    SignalSpec(ORIENTATION_ERROR, (3,), "rad", "", "(flexctrl; the paper is planar)",
               "VSController with an orientation task",
               "end-tip orientation error (rotation vector)"),
    SignalSpec(VS_ACTIVE, (), "-", "", "Sec. 1, Refs. [7], [8]", _SWITCH,
               "1 while VS is on, 0 while off (or momentum conservation)"),
    SignalSpec(SWITCH_MEASURE, (), "kg m^3", "abs(det A)", "Sec. 1, Refs. [7], [8]", _SWITCH,
               "the abs(det A) the switch decided on"),
    SignalSpec(PHASE, (), "-", "", "Sec. 3, Fig. 7 (Phase I, II)", "PhaseSequence",
               "index of the active phase (0: Phase I)"),
    SignalSpec(ARM_MOMENT, (), "kg m", "X", "Sec. 3 (RLM area)", _MONITOR,
               "arm's moment relative to the base along x"),
    SignalSpec(ARM_MOMENT_RATE, (), "kg m/s", "X_dot", "Sec. 3", _MONITOR,
               "its rate, H_bm qdot"),
    SignalSpec(REST_MOMENT, (), "kg m", "X_rest", "Sec. 3", _MONITOR,
               "X the arm would come to rest at if Phase II began now"),
    SignalSpec(FINAL_RATE, (), "kg m/s", "", "Sec. 3", _MONITOR,
               "X_dot the arm would keep after coming to rest"),
    SignalSpec(F_M_DES, (), "N", "f_m^des", "below Eq. (14); Fig. 7 (e)", _MONITOR,
               "desired imposed force"),
    SignalSpec(END_TIP, (2,), "m", "x_e", "Fig. 7 (a), (b), (e)", _MONITOR,
               "end-tip position, x and y"),
    SignalSpec(ARM_COM, (2,), "m", "", "Fig. 7 (b)", _MONITOR,
               "arm's centre of mass, x and y"),
    SignalSpec(TAU_COMMAND, ("n",), "N m", "tau", "Eq. (12)",
               "simulate (with torque_limits); studies.Perturbed (delay or saturation)",
               "the controller's torque before saturation (and delay)"),
    SignalSpec(TORQUE_SATURATED, (), "-", "", "(flexctrl)", "simulate (with torque_limits)",
               "number of joints whose torque was clipped at the step"),
    SignalSpec(BASE_ATTITUDE_ERROR, (3,), "rad", "log(R_0^T R_b)",
               "(flexctrl; free-floating robots, issue 17)",
               "the free-floating controllers (flexctrl.controllers.free_floating)",
               "a free-flyer base's rotation since the run's start (rotation vector, base "
               "frame)"),
    SignalSpec(DYNAMIC_SINGULARITY_INDEX, (), "m^3/rad^3", "det J*",
               "(flexctrl; Umetani and Yoshida's generalized Jacobian J*)",
               "GeneralizedJacobianControl, ReactionlessControl, "
               "SingularityConsistentPathControl",
               "sqrt(det(J* J*^T)) (of J* restricted to the reaction null space for "
               "ReactionlessControl), or the signed det of the 3 x 3 J* of the SC path"),
)

#: Every signal a shipped controller, monitor or the simulator logs, by name.
SIGNALS: dict[str, SignalSpec] = {spec.name: spec for spec in _SPECS}

#: What each reader needs: any one of the name sets (all of its names present).
READERS: dict[str, tuple[tuple[str, ...], ...]] = {
    "vs_metrics": ((END_TIP_ERROR,),),
    "vs_figure": ((END_TIP_ERROR, LEVEL_INDEX, LEVEL_SCALE), (END_TIP_ERROR, DET_A, DET_B),
                  (END_TIP_ERROR, DET_A, BETA)),
    "gross_motion_metrics": ((END_TIP, DET_A, DET_B),),
    "gross_motion_figure": ((END_TIP, ARM_COM, DET_A, DET_B, F_M_DES),),
}


@dataclass(frozen=True)
class SignalReport:
    """What :func:`check_signals` found.

    Attributes:
        known: names in :data:`SIGNALS`, with the declared shape.
        unknown: other names (allowed: one row per sample, real numbers).
        dimensions: the shape symbols' values (``k``, ``n`` and those the signals fixed).
    """

    known: tuple[str, ...]
    unknown: tuple[str, ...]
    dimensions: dict[str, int]


def check_signals(traj, *, require: str | Iterable[str] = (),
                  dimensions: Mapping[str, int] | None = None) -> SignalReport:
    """Check a run's signals against :data:`SIGNALS`.

    Every signal must be an array of real numbers with one row per sample; a known
    one must have its declared per-sample shape, its symbols taking one value across
    all signals (``k`` and ``n`` are the run's; ``m``, ``k_vs`` and ``levels`` are
    fixed by the first signal that uses them). Names the schema does not know are
    allowed and listed in the report.

    Args:
        traj: a :class:`~flexctrl.sim.Trajectory` or any object with a ``signals``
            mapping (and, optionally, ``t``, ``k``, ``n``), or the mapping itself.
        require: names that must be present, or the name of a reader in
            :data:`READERS` (``"vs_metrics"``, ``"vs_figure"``, ...).
        dimensions: symbol values to hold the shapes to (e.g. ``{"m": 2}``), besides
            the run's ``k`` and ``n``.

    Returns:
        A :class:`SignalReport`.

    Raises:
        InputError: listing every problem found (wrong shape, not one row per sample,
            not real numbers, a required signal missing).
    """
    signals = traj if isinstance(traj, Mapping) else traj.signals
    dims: dict[str, int] = {}
    for key in ("k", "n"):
        value = getattr(traj, key, None) if not isinstance(traj, Mapping) else None
        if value is not None:
            dims[key] = int(value)
    dims.update(dimensions or {})
    t = None if isinstance(traj, Mapping) else getattr(traj, "t", None)
    samples = None if t is None else len(t)
    problems: list[str] = []
    known, unknown = [], []
    for name in sorted(signals):
        arr = np.asarray(signals[name])
        if arr.dtype.kind not in "biuf":
            problems.append(f"{name!r} is not real numbers (dtype {arr.dtype})")
            continue
        if arr.ndim == 0:
            problems.append(f"{name!r} has no sample axis (a 0-d array)")
            continue
        if samples is None:
            samples = arr.shape[0]
        if arr.shape[0] != samples:
            problems.append(f"{name!r} has {arr.shape[0]} rows for {samples} samples")
            continue
        spec = SIGNALS.get(name)
        if spec is None:
            unknown.append(name)
            continue
        row = arr.shape[1:]
        if len(row) != len(spec.shape):
            problems.append(f"{name!r} has per-sample shape {row}, the schema says "
                            f"{spec.shape_text}")
            continue
        ok = True
        for size, dim in zip(row, spec.shape, strict=True):
            if isinstance(dim, int):
                ok = ok and size == dim
            elif dim in dims:
                ok = ok and size == dims[dim]
            else:
                dims[dim] = size
        if ok:
            known.append(name)
        else:
            fixed = ", ".join(f"{d} = {dims[d]}" for d in spec.shape if d in dims)
            problems.append(f"{name!r} has per-sample shape {row}, the schema says "
                            f"{spec.shape_text}" + (f" with {fixed}" if fixed else ""))
    if isinstance(require, str):
        if require not in READERS:
            raise InputError(f"unknown reader {require!r}; readers are {sorted(READERS)}")
        options = READERS[require]
        if not any(all(name in signals for name in option) for option in options):
            wanted = " or ".join("{" + ", ".join(option) + "}" for option in options)
            problems.append(f"{require} needs the signals {wanted}; the run has "
                            f"{sorted(signals)}")
    else:
        problems.extend(f"the signal {name!r} is required but missing"
                        for name in require if name not in signals)
    if problems:
        raise InputError("signals do not match flexctrl.signals.SIGNALS: "
                         + "; ".join(problems))
    return SignalReport(tuple(known), tuple(unknown), dims)


def markdown_table() -> str:
    """:data:`SIGNALS` as the Markdown table docs/simulation.md's "Signals" section shows."""
    lines = ["| signal | shape per sample | unit | paper | written by | meaning |",
             "|---|---|---|---|---|---|"]
    for spec in _SPECS:
        symbol = f"{spec.symbol}; {spec.paper}" if spec.symbol else spec.paper
        lines.append(f"| `{spec.name}` | {spec.shape_text} | {spec.unit} | {symbol} "
                     f"| {spec.written_by} | {spec.meaning} |")
    return "\n".join(lines)
