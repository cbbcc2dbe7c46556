"""The closed loop's own modes: the sampled loop (plant + controller over one control
period) linearized at an equilibrium (a run's decay is fitted by
:mod:`flexctrl.analysis.decay_fit`, to check them against).

The simulator's loop (:mod:`flexctrl.sim.plant`) is a discrete map over one control
period :math:`T`: at :math:`t_k` the controller turns :math:`(q_k, v_k)` and the
measured base acceleration (the left limit under the torque held over the period
that ends there) into :math:`\\tau_k`, which the plant holds over
:math:`[t_k, t_k + T]`. With the state :math:`z_k = (\\delta q_k, v_k, \\tau_{k-1})`
(:math:`\\delta q` in the tangent space, ``pin.difference``) the map
:math:`z_{k+1} = \\Phi(z_k)` is linearized by central finite differences,
:math:`\\Phi(z) \\approx z^* + A (z - z^*)`. Each eigenvalue :math:`\\lambda` of A is a
mode of the sampled closed loop, with the continuous-time equivalent
:math:`s = \\ln(\\lambda)/T`: natural frequency :math:`\\omega = |s|` (rad/s), damping
ratio :math:`\\zeta = -\\mathrm{Re}(s)/|s|` and decay rate :math:`\\sigma = -\\mathrm{Re}(s)`
(1/s). A controller that reads the predicted base acceleration ignores
:math:`\\tau_{k-1}`, whose n eigenvalues are then 0 (no dynamics; dropped).

This is exact to first order for the loop the simulator runs: the same plant (its RK4
step), the same control period, the same sampled-acceleration rule - so a mode's
damping ratio is what a run realizes, not what a gain was meant to give.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from .. import _checks, _impulse
from ..errors import InputError
from ..model.robot import FlexibleBaseRobot
from ..sim.plant import PinocchioPlant, Plant


class _NoForce:
    """The zero external force, as the plant's integrate() reads a profile."""

    breakpoints = ()

    def __init__(self, k: int) -> None:
        self._zero = np.zeros(k)
        self._zero.flags.writeable = False

    def __call__(self, t: float, side: int = 1) -> np.ndarray:
        return self._zero


@dataclass(frozen=True)
class Mode:
    """One mode of the sampled closed loop.

    Attributes:
        eigenvalue: :math:`\\lambda` of the one-period map (complex, dimensionless).
        s: its continuous-time equivalent :math:`\\ln(\\lambda)/T`, 1/s.
        frequency: natural frequency :math:`|s|`, rad/s.
        damped_frequency: :math:`|\\mathrm{Im}(s)|`, rad/s (0 for a real mode).
        damping_ratio: :math:`\\zeta = -\\mathrm{Re}(s)/|s|` (negative: unstable).
        decay_rate: :math:`\\sigma = -\\mathrm{Re}(s)`, 1/s (an envelope
            :math:`e^{-\\sigma t}`; negative: growing).
        base_participation: how the mode's base spring energy
            :math:`\\frac12 K_{b,jj} |\\phi_j|^2` splits over the base axes (k,), summing to
            1 (zeros for a mode that does not move the base).
        base_share: the share of the mode's kinetic energy (:math:`\\frac12 \\phi_v^H H
            \\phi_v`) carried by the base velocity rows, :math:`\\phi_{v,b}^H H_b
            \\phi_{v,b} / \\phi_v^H H \\phi_v` in [0, 1]: 1 for the base ringing on a
            held arm, near 0 for the arm's own modes.
        vector: the eigenvector over the linearized state (tangent of q, v,
            held torque), unit norm.
    """

    eigenvalue: complex
    s: complex
    frequency: float
    damped_frequency: float
    damping_ratio: float
    decay_rate: float
    base_participation: tuple[float, ...]
    base_share: float
    vector: np.ndarray = field(repr=False, compare=False)

    @property
    def stable(self) -> bool:
        """Whether the mode decays (:math:`|\\lambda| < 1`)."""
        return abs(self.eigenvalue) < 1.0

    @property
    def dominant_axis(self) -> int:
        """Index of the base axis with the largest participation."""
        return int(np.argmax(self.base_participation))


@dataclass(frozen=True)
class ClosedLoopModes:
    """The modes of a sampled closed loop (:func:`closed_loop_modes`).

    Attributes:
        modes: every mode, one per complex-conjugate pair (the one with
            :math:`\\mathrm{Im}\\, s \\ge 0`) or real eigenvalue, slowest decay first;
            eigenvalues at 0 (no dynamics) are dropped.
        matrix: the one-period map's Jacobian A over (tangent of q, v, held torque).
        control_period: T, s.
        base_axes: names of the base coordinates.
        inertia: the joint-space inertia H at the equilibrium (nv x nv; kg, kg m,
            kg m^2), which turns an impulse on the base into a velocity.
    """

    modes: tuple[Mode, ...]
    matrix: np.ndarray = field(repr=False)
    control_period: float
    base_axes: tuple[str, ...]
    inertia: np.ndarray = field(repr=False)

    @property
    def stable(self) -> bool:
        """Whether every mode decays (spectral radius below 1)."""
        return all(m.stable for m in self.modes)

    @property
    def spectral_radius(self) -> float:
        """:math:`\\max |\\lambda|` of the one-period map."""
        return float(max(abs(m.eigenvalue) for m in self.modes)) if self.modes else 0.0

    def base_modes(self, min_share: float = 0.2, oscillating: bool = True) -> tuple[Mode, ...]:
        """The modes whose base share of kinetic energy is at least ``min_share``
        (dimensionless, default 0.2), slowest decay first; only oscillating ones
        (complex eigenvalues) unless ``oscillating=False``."""
        return tuple(m for m in self.modes if m.base_share >= min_share
                     and (m.damped_frequency > 0.0 or not oscillating))

    def slowest_base_mode(self, axis: int | str | None = None,
                          min_share: float = 0.2, oscillating: bool = True) -> Mode:
        """The least-decaying base mode (oscillating unless ``oscillating=False``; on
        ``axis``: the one whose largest participation is that axis), among
        :meth:`base_modes`."""
        candidates = self.base_modes(min_share, oscillating)
        if axis is not None:
            j = self._axis(axis)
            candidates = tuple(m for m in candidates if m.dominant_axis == j)
        if not candidates:
            raise InputError(f"no {'oscillating ' if oscillating else ''}base mode with a "
                             f"base share >= {min_share}"
                             + ("" if axis is None else f" on axis {axis!r}"))
        return candidates[0]

    def impulse_shares(self, axis: int | str, after: float = 1.5,
                       until: float | None = None,
                       impulse_axis: int | str | None = None) -> np.ndarray:
        """How the base's motion along ``axis`` splits over the modes, from ``after`` to
        ``until`` seconds after an impulse on the base along ``impulse_axis`` (``axis``
        if omitted): each mode's RMS contribution over that window, relative to their
        sum (one entry per mode of :attr:`modes`, summing to 1).

        The linearized loop's response to the impulse p (the base velocity jumps by
        :math:`H^{-1} e_i p`) is :math:`z_k = \\sum_l c_l \\lambda_l^k v_l`; mode l moves
        the base coordinate j by :math:`c_l v_{l,j} \\lambda_l^k`, whose RMS over the
        window is :math:`|c_l v_{l,j}|` times the RMS of :math:`|\\lambda_l|^{t/T}`
        (times :math:`\\sqrt2` for a complex pair, whose two members ring together).
        Where a push is short against the modes' periods (the arms study's 50 ms) this
        is the push's response; a push that saturates a yield's stroke changes the
        amplitudes (not the poles) until the motion fits in the stroke again.

        Args:
            axis: the base coordinate watched (index or name, e.g. ``"x"``).
            after: the window's start after the impulse, s (>= 0; default 1.5: the
                late motion, once the well-damped modes are gone).
            until: the window's end, s (default ``after`` + 1.5).
            impulse_axis: the base coordinate pushed (default ``axis``).
        """
        j = self._axis(axis)
        i = j if impulse_axis is None else self._axis(impulse_axis)
        t1 = _checks.nonnegative(after, "after")
        t2 = t1 + 1.5 if until is None else _checks.positive(until, "until")
        if not t2 > t1:
            raise InputError(f"until ({t2:g} s) must be later than after ({t1:g} s)")
        nv, T = self.inertia.shape[0], self.control_period
        z0 = np.zeros(self.matrix.shape[0])
        z0[nv:2 * nv] = np.linalg.solve(self.inertia, np.eye(nv)[:, i])
        values, vectors = np.linalg.eig(self.matrix)
        s = np.array([np.log(complex(lam)) / T if abs(lam) >= 1e-9 else complex(-math.inf)
                      for lam in values])
        each = _impulse.mode_shares(s, vectors, z0, j, t1, t2,
                                    pairs=np.abs(values.imag) > 1e-12)
        return self._per_mode(values, each)

    def _per_mode(self, values: np.ndarray, each: np.ndarray) -> np.ndarray:
        """Per-eigenvalue numbers of ``np.linalg.eig(self.matrix)`` summed per mode: each
        eigenvalue of Im >= 0 to the nearest mode not yet taken (so that repeated
        eigenvalues go to their own modes), each of Im < 0 to its conjugate's."""
        out = np.zeros(len(self.modes))
        eig = np.array([m.eigenvalue for m in self.modes])
        taken = np.zeros(eig.size, dtype=bool)
        owner: dict[int, int] = {}
        for i, lam in enumerate(values):
            if lam.imag < -1e-12 or abs(lam) < 1e-9 or not eig.size:
                continue
            gap = np.where(taken, np.inf, np.abs(eig - lam))
            owner[i] = int(np.argmin(gap))
            taken[owner[i]] = True
        for i, lam in enumerate(values):
            if lam.imag < -1e-12 and owner:
                twin = min(owner, key=lambda r: abs(values[r] - np.conj(lam)))
                out[owner[twin]] += each[i]
            elif i in owner:
                out[owner[i]] += each[i]
        return out

    def settling_mode(self, axis: int | str, after: float = 1.5, until: float | None = None,
                      impulse_axis: int | str | None = None) -> Mode:
        """The mode that carries most of the base's late motion along ``axis`` after
        an impulse (:meth:`impulse_shares`, same arguments): the mode the base settles
        with. Where VS damps the base modes (:meth:`base_modes`) so well that they die
        within a fraction of a second, this is a slower mode of the arm that still
        moves the base - the one a fit to a run's late base motion reads."""
        shares = self.impulse_shares(axis, after, until, impulse_axis)
        if not shares.any():
            raise InputError(f"no mode moves base axis {axis!r} after an impulse")
        return self.modes[int(np.argmax(shares))]

    def _axis(self, axis: int | str) -> int:
        if isinstance(axis, str):
            if axis not in self.base_axes:
                raise InputError(f"base axis {axis!r} is not one of {list(self.base_axes)}")
            return self.base_axes.index(axis)
        if isinstance(axis, bool) or not isinstance(axis, int | np.integer):
            raise InputError(f"a base axis is a name of {list(self.base_axes)} or an index, "
                             f"got {axis!r}")
        j = int(axis)
        if not 0 <= j < len(self.base_axes):
            raise InputError(f"base axis index {axis} is outside 0..{len(self.base_axes) - 1}")
        return j

    def table(self, min_share: float = 0.0) -> str:
        """A Markdown table of the modes (frequency rad/s, damping ratio, decay 1/s,
        base share and participation per axis)."""
        head = ("| mode | frequency [rad/s] | damping ratio | decay [1/s] | base share | "
                + " | ".join(self.base_axes) + " |")
        rule = "|" + "---|" * (5 + len(self.base_axes))
        lines = [head, rule]
        for i, m in enumerate(self.modes):
            if m.base_share < min_share:
                continue
            parts = " | ".join(f"{p:.2f}" for p in m.base_participation)
            lines.append(f"| {i} | {m.frequency:.4g} | {m.damping_ratio:.3g} | "
                         f"{m.decay_rate:.3g} | {m.base_share:.2f} | {parts} |")
        return "\n".join(lines)


def closed_loop_modes(robot: FlexibleBaseRobot, controller, q0: ArrayLike, *,
                      control_period: float = 1e-3, integration_step: float | None = None,
                      plant: Plant | None = None, perturbation: float = 1e-6) -> ClosedLoopModes:
    """Linearize the sampled closed loop of ``robot`` under ``controller`` at the
    equilibrium ``q0`` (zero velocity) and return its modes.

    The controller is reset and called once at ``(q0, 0)`` first, so that whatever it
    latches at its first state (targets, posture, static load, a gain chosen from the
    state) is latched at the equilibrium, as in a run that starts there. A controller
    with other memory (switching, hysteresis) is linearized on its state at that call.

    Args:
        robot: the plant's robot (and, for the default plant, the model integrated).
        controller: a controller of the simulator's form ``controller(t, q, v, a)``.
        q0: the equilibrium (nq,); :meth:`FlexibleBaseRobot.equilibrium` gives one
            under gravity. The loop must hold it (no drift at zero velocity): a point
            that is no equilibrium is refused, naming the drift.
        control_period: T, s (the simulator's default 1 ms).
        integration_step: the plant's RK4 step, s (the control period if omitted).
        plant: a :class:`~flexctrl.sim.plant.Plant` to linearize instead of the
            default :class:`~flexctrl.sim.plant.PinocchioPlant`.
        perturbation: the central finite difference's step, relative to each state
            component's scale (1 for q and v, the torque's magnitude at q0 for the held
            torque); 1e-6 balances truncation (~1e-12) and round-off (~1e-10).

    Returns:
        The :class:`ClosedLoopModes`.
    """
    T = _checks.positive(control_period, "control_period")
    eps = _checks.positive(perturbation, "perturbation")
    q0 = robot.check_configuration(q0)
    if plant is None:
        plant = PinocchioPlant(robot, integration_step=integration_step or T)
    elif not isinstance(plant, Plant):
        raise InputError(f"plant must be a flexctrl Plant, got {type(plant).__name__}")
    elif integration_step is not None:
        raise InputError("integration_step applies to the default plant; give it to the "
                         "plant's constructor when passing a plant")
    elif plant.robot is not robot:
        raise InputError(f"the plant integrates {plant.robot.name!r}, not {robot.name!r}")
    model, nv, k, n = robot.model, robot.nv, robot.k, robot.n
    force = _NoForce(k)

    def control(q: np.ndarray, v: np.ndarray, tau_prev: np.ndarray) -> np.ndarray:
        plant.reset(q, v)
        a = np.array(plant.acceleration(tau_prev, force(0.0, -1))[:k])
        out = controller(0.0, q, v, a)
        return np.asarray(getattr(out, "tau", out), dtype=float)

    # latch the controller's first-state quantities at the equilibrium
    if hasattr(controller, "reset"):
        controller.reset()
    try:
        A = _linearize(control, plant, model, q0, nv, n, T, eps, force)
    finally:  # the controller holds nothing of the perturbed states afterwards
        if hasattr(controller, "reset"):
            controller.reset()
    return _modes(robot, A, T, q0)


def _linearize(control, plant, model, q0, nv: int, n: int, T: float, eps: float,
               force) -> np.ndarray:
    """The one-period map's Jacobian by central differences (see the module docstring)."""
    zero_v = np.zeros(nv)
    plant.reset(q0, zero_v)
    tau_star = np.zeros(n)
    for _ in range(20):  # the measured acceleration's fixed point (one pass if predicted)
        previous, tau_star = tau_star, control(q0, zero_v, tau_star)
        if np.allclose(tau_star, previous, rtol=1e-12, atol=1e-12):
            break

    def step(z: np.ndarray) -> np.ndarray:
        q = pin.integrate(model, q0, z[:nv])
        v = z[nv:2 * nv]
        tau = control(q, v, tau_star + z[2 * nv:])
        plant.reset(q, v)
        plant.integrate(0.0, T, tau, force)
        return np.concatenate((pin.difference(model, q0, plant.q), plant.v, tau - tau_star))

    size = 2 * nv + n
    base = step(np.zeros(size))
    drift = float(np.abs(base[:2 * nv]).max())
    if drift > 1e-9:
        raise InputError(
            f"q0 is not an equilibrium of this closed loop: one control period from rest "
            f"moves the state by {drift:.3g} (m, rad or per s); start from "
            "robot.equilibrium(arm_q) with a controller that holds it")
    scale = np.ones(size)
    scale[2 * nv:] = max(1.0, float(np.abs(tau_star).max()))
    A = np.empty((size, size))
    for j in range(size):
        dz = np.zeros(size)
        dz[j] = eps * scale[j]
        A[:, j] = (step(dz) - step(-dz)) / (2.0 * dz[j])
    return A


def _modes(robot: FlexibleBaseRobot, A: np.ndarray, T: float, q0: np.ndarray) -> ClosedLoopModes:
    nv, k = robot.nv, robot.k
    H = robot.state(q0).H
    K = np.diag(robot.K_b)
    values, vectors = np.linalg.eig(A)
    modes = []
    for lam, vec in zip(values, vectors.T, strict=True):
        if abs(lam) < 1e-9 or lam.imag < -1e-12:  # no dynamics, or the conjugate's twin
            continue
        s = complex(np.log(complex(lam))) / T
        w = abs(s)
        dq, dv = vec[:nv], vec[nv:2 * nv]
        spring = K * np.abs(dq[:k]) ** 2
        total = float(spring.sum())
        part = tuple(float(p / total) for p in spring) if total > 0.0 else (0.0,) * k
        kinetic = float(np.real(np.conj(dv) @ H @ dv))
        base_kin = float(np.real(np.conj(dv[:k]) @ H[:k, :k] @ dv[:k]))
        share = base_kin / kinetic if kinetic > 0.0 else 0.0
        real = abs(lam.imag) <= 1e-12  # a real eigenvalue (negative: Im s = pi/T) rings not
        modes.append(Mode(eigenvalue=complex(lam), s=s, frequency=w,
                          damped_frequency=0.0 if real else abs(s.imag),
                          damping_ratio=-s.real / w if w else 1.0,
                          decay_rate=-s.real, base_participation=part,
                          base_share=min(1.0, max(0.0, share)), vector=vec))
    modes.sort(key=lambda m: m.decay_rate)
    axes = tuple(name.removeprefix("flex_") for name in robot.base_joint_names)
    return ClosedLoopModes(modes=tuple(modes), matrix=A, control_period=T, base_axes=axes,
                           inertia=H)
