"""The end-tip task that yields a little, so that vibration suppression can reach a base
direction (or a base mode) the held end-tip blocks; the path-following variant is in
:mod:`flexctrl.tasks.yielding_path_following`."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .. import _checks
from ..errors import InputError
from ..model.state import RobotState
from ..sim.profiles import Zero
from .end_tip import EndTipTask
from .imposed_force import ImposedForceTask
from .targets import EndTipTarget
from .task import TaskRows


@dataclass(frozen=True)
class HandYield:
    """What a :class:`YieldingEndTipTask` found at the first state of a run, for the w
    blocked base directions it yields to (w <= 3).

    Attributes:
        base_directions: the blocked base directions :math:`\\Delta` (m x w) over the VS
            axes, unit columns: the functionals of the base force that the held
            end-tip leaves (almost) out of the arm's reach.
        reach_indices: their reach indices with the whole end-tip held
            (:func:`~flexctrl.solvers.level_reach`), each in [0, 1].
        hand_directions: the world directions (3 x w, orthonormal columns) along which
            the end-tip yields, :math:`S^T U` within the task's directions S, U the span
            of :math:`(J J^T)^{-1} J H_{bm}^T \\Delta` (J = S J_e the task's rows): the
            end-tip accelerations that push the base along :math:`\\Delta`.
        coupling_mass: :math:`M_e = \\Delta^T H_{bm} J_e^+ U` (w x w), kg: the base
            force along each blocked direction per unit end-tip acceleration along each
            of U (N per m/s^2), at the first state.
        frequencies: :math:`\\omega_i` (w,), rad/s: the base mode each blocked direction
            excites (the Rayleigh quotient of its static deflection shape
            :math:`K_b^{-1}\\delta_i`); for a modal yield, the mode's own frequency.
        gains: the soft servo (K 1/s^2, D 1/s) that brings the end-tip back along U.
        taken: the positions, in the list the controller gave, of the directions taken.
        modal: True where the end-tip yields for one base mode (:meth:`yield_to_mode`:
            the VS rows outnumber the joints the end-tip leaves by two or more); then
            ``base_directions`` is the mode's shape and ``reach_indices`` the share of
            its damping the VS level realizes.
    """

    base_directions: np.ndarray
    reach_indices: np.ndarray
    hand_directions: np.ndarray
    coupling_mass: np.ndarray
    frequencies: np.ndarray
    gains: tuple[float, float]
    taken: tuple[int, ...] = ()
    modal: bool = False


class YieldingEndTipTask(EndTipTask):
    """The end-tip task of Eq. (6), holding a point, that lets the end-tip yield by at
    most ``tolerance`` along the world directions U where the held end-tip blocks the
    imposed-force task (Eq. (5)) from a base direction.

    **Why.** With the end-tip held in x, y and z, the arm's remaining motion (its
    self-motion) may hardly push the base along some direction :math:`\\delta`: its
    reach index (:func:`~flexctrl.solvers.level_reach`) is then near 0, and that base
    mode keeps about the mount's own damping whatever the VS level's damping. The
    end-tip's own acceleration along u pushes the base along :math:`\\delta` with the
    coupling mass :math:`m_e = \\delta^T H_{bm} J_e^+ u` (kg). Damping the mode at
    :math:`\\omega` with a force of amplitude F moves the end-tip by about
    :math:`F / (m_e \\omega^2)`; the task caps that at ``margin`` times each direction's
    bound (``tolerance`` / sqrt(w) for w directions).

    **At the first state** of a run the controller takes the VS rows' reach with the
    whole end-tip held (:class:`~flexctrl.controllers.VSController`'s reach check). The
    directions whose index is below its ``reach_threshold``, or that its damped VS level
    would realize less than ``realized_share`` of (:meth:`reaches_too_little`), go to
    :meth:`yield_toward`, and the task yields from the next step on
    (:attr:`hand_yield`); where there are none it is the plain :class:`EndTipTask`
    (same arithmetic, bit for bit).

    **Yielding.** With y the end-tip's displacement along u from the held point (m),
    the reference is the end-tip task's in the directions orthogonal to u, and along u

    .. math::

        \\ddot y^{ref} = -K_y y - D_y \\dot y + s\\, \\frac{\\delta^T G_b V_b}{m_e},
        \\qquad s = \\min\\left(1, \\frac{\\text{margin}\\cdot\\text{tolerance}\\;
        m_e \\omega^2}{F}\\right),

    F the amplitude of :math:`\\delta^T G_b V_b` over a cycle at :math:`\\omega`
    (:math:`\\sqrt{(\\delta^T G_b V_b)^2 + \\omega^2 (\\delta^T G_b (\\Delta X_b -
    \\Delta X_b^{eq}))^2}`): the imposed-force task's damping along :math:`\\delta`,
    scaled down where the full damping would move the end-tip more than the margin
    allows (then the damping force's amplitude is capped, and the mode's amplitude
    falls linearly instead of exponentially, the most a bounded stroke can remove).
    :math:`K_y, D_y` is a slow servo (a quarter of :math:`\\omega`, critically damped):
    slower than the mode, so that it does not undo the damping. Last, a barrier
    (a second-order control barrier function with the end-tip's stiffness K_p along u
    and the damping :math:`D_w = \\max(K_v, 2\\sqrt{K_p})`, at least critical: an
    underdamped one overshoots the bound) clips :math:`\\ddot y^{ref}` to
    :math:`[-K_p(\\text{tol} + y) - D_w \\dot y,\\; K_p(\\text{tol} - y) - D_w \\dot y]`,
    which keeps :math:`|y| \\le` ``tolerance`` (once the push is over: the controller
    does not know an external force while it acts). With w blocked directions (up to the
    task's rows) y, u and the coupling mass become vectors and a w x w matrix, and each
    direction's bound is tol / sqrt(w), so that the end-tip stays within ``tolerance``.

    The levels below (the VS level in the end-tip's null space) see the end-tip's
    motion along u in the drift and rows they already have, and take up what it does
    to the other base directions.

    Args:
        imposed_force: the stack's imposed-force task (its :math:`G_b`, axes and
            static load; evaluated by the stack, read here).
        tolerance: the largest end-tip displacement from the held point, m (> 0): in
            each of the w yield directions at most tolerance / sqrt(w).
        target: a world point (3,) to hold, m, or None to hold the first state's
            end-tip (a moving target needs :class:`EndTipTask`).
        K_p, K_v: the end-tip gains (1/s^2, 1/s), as for :class:`EndTipTask`.
        margin: the share of ``tolerance`` the damping may use (in (0, 1]); the
            barrier keeps the rest for what the estimate misses.
        independence: a blocked direction is taken only while the end-tip motions that
            reach the directions taken stay independent: the smallest singular value of
            their matrix above this share of the largest (dimensionless); the same bound
            on the coupling mass's conditioning (below 1/independence) applies at each
            step, else the end-tip is only brought back.
        realized_share: the end-tip also yields toward the directions a damped VS level
            realizes less than this share of (:meth:`reaches_too_little`; in [0, 1),
            dimensionless; 0.5: where the level's damping exceeds the direction's
            singular value), among those of reach index below ``realized_index``
            (dimensionless, 0.25: the end-tip's other directions stay held where the
            self-motion reaches the base well, whatever the VS level's damping).
        yield_gains: (K_y 1/s^2, D_y 1/s) of the servo along U, or None for a quarter of
            the slowest blocked mode's frequency, critically damped.
        candidates: where the VS rows outnumber the joints the end-tip leaves by two or more, the
            controller tries at most this many base modes (the slowest predicted first)
            and keeps the first whose linearized loop decays faster than with the
            end-tip held exactly (:class:`~flexctrl.controllers.VSController`; each try
            is one linearization, about 4 nv evaluations of the stack at the first
            step); >= 1.
        regularization: the Tikhonov weight, relative, of the end-tip motion that
            damps one mode and pushes the others least
            (:func:`~flexctrl.controllers.blocked_modes.clean_yield_direction`;
            dimensionless, 1e-3).
        min_gain: a yield for a base mode is kept only if the linearized loop's slowest
            decay rate exceeds the held-exactly loop's by at least this share
            (dimensionless, 1e-3: far above the finite differences' round-off, about
            1e-6, so that a tie - a yield that leaves the slowest mode as it is - holds
            the hand; not more: on the Kinova Jaco2's documented 6-DOF start the yield
            raises the slowest rate by 3.7 % only, yet it damps the vertical mode, and
            the case meets the 3x bar against the rigid arm only with it).
        modal_fade: where it yields for a base mode, the damping term fades linearly to 0
            over this share of each direction's stroke before its bound (in [0, 1),
            dimensionless; 0.1): met at full damping, the barrier can ring with the base
            in a limit cycle (the UR10 on a 6-DOF mount under PFVS, a 5 N m torque about
            z: the base keeps 0.8 % of its peak spring energy from 2 s on; with a fade of
            0.05 to 0.3, 1e-8 to 1e-10 by 5.5 s). A longer fade costs damping where the
            stroke is the limit (the Panda's z push on the 6-DOF mount: late energy
            26000x below the no-VS stack's without a fade, 10000x at 0.1, 20x at 0.3).
            Toward blocked directions (where the VS rows fit in the joints the end-tip
            leaves, as on the x-y-z mounts here, or exceed them by one) there is none:
            there a fade of 0.3 cost the Panda's 0.5 mm yield the energy bar (1.4 %
            instead of under 0.04 %), and no x-y-z case rings
            (benchmarks/bench_late_decay.py).
        directions: the world directions S the task holds (``"xyz"``; it yields within
            them).
        name: name used in logs.
    """

    def __init__(self, imposed_force: ImposedForceTask, tolerance: float,
                 target: EndTipTarget | ArrayLike | None = None, *,
                 K_p: ArrayLike = 4.0e4, K_v: ArrayLike = 3.0e2,
                 margin: float = 0.7, independence: float = 0.05,
                 realized_share: float = 0.5, realized_index: float = 0.25,
                 yield_gains: tuple[float, float] | None = None,
                 candidates: int = 2, regularization: float = 1e-3, modal_fade: float = 0.1,
                 min_gain: float = 1e-3, directions: str | ArrayLike = "xyz",
                 name: str = "end_tip") -> None:
        if not isinstance(imposed_force, ImposedForceTask):
            raise InputError(f"{type(self).__name__} needs the stack's ImposedForceTask, "
                             f"got {type(imposed_force).__name__}")
        EndTipTask.__init__(self, target, K_p=K_p, K_v=K_v, directions=directions, name=name)
        if self.target is not None and self._hold is None:
            raise InputError("YieldingEndTipTask holds a point: give a world point (3,) "
                             "or None, or use EndTipTask for a moving target")
        self.imposed_force = imposed_force
        self.tolerance = _checks.positive(tolerance, "tolerance")
        self.margin = _checks.positive(margin, "margin")
        if self.margin > 1.0:
            raise InputError(f"margin must be in (0, 1], got {margin!r}")
        self.independence = _checks.positive(independence, "independence")
        self.realized_share = _checks.nonnegative(realized_share, "realized_share")
        if self.realized_share >= 1.0:
            raise InputError(f"realized_share must be in [0, 1), got {realized_share!r}")
        self.realized_index = _checks.nonnegative(realized_index, "realized_index")
        if yield_gains is not None:
            yield_gains = (_checks.positive(yield_gains[0], "yield_gains[0]"),
                           _checks.positive(yield_gains[1], "yield_gains[1]"))
        self.yield_gains = yield_gains
        if isinstance(candidates, bool) or not isinstance(candidates, int | np.integer) \
                or candidates < 1:
            raise InputError(f"candidates must be an integer >= 1, got {candidates!r}")
        self.candidates = int(candidates)
        self.regularization = _checks.positive(regularization, "regularization")
        self.modal_fade = _checks.nonnegative(modal_fade, "modal_fade")
        self.min_gain = _checks.nonnegative(min_gain, "min_gain")
        if self.modal_fade >= 1.0:
            raise InputError(f"modal_fade must be in [0, 1), got {modal_fade!r}")
        #: what the first state of the run decided (None: the end-tip is held)
        self.hand_yield: HandYield | None = None
        #: whether this run's first step has decided (set by the controller's reach check)
        self.decided = False

    def reset(self, state0: RobotState | None = None) -> None:
        super().reset(state0)
        self.hand_yield = None
        #: whether this run's first step has decided (set by the controller's reach check)
        self.decided = False

    def reaches_too_little(self, singular_value: float, index: float, damping: float) -> bool:
        """Whether a damped VS level (``damping``, dimensionless) realizes less than
        ``realized_share`` of its damping along a direction of normalized singular value
        ``singular_value`` and reach ``index`` below ``realized_index`` (the level meets
        it by :math:`\\sigma^2 / (\\sigma^2 + \\lambda^2)`; above ``realized_index`` the
        self-motion reaches it, and a lower damping serves it better than the end-tip).
        Such directions are yielded to as well as those below the controller's reach
        threshold."""
        s2, l2 = singular_value**2, damping**2
        return index < self.realized_index and s2 + l2 > 0.0 and \
            s2 < self.realized_share * (s2 + l2)

    def may_yield(self, state: RobotState) -> bool:
        """Whether the end-tip may yield at all: not on a free-flying base (no mount
        modes), nor with a desired force or base velocity in the imposed-force task (its
        reference is then not the damping alone)."""
        force = self.imposed_force
        return not (state.robot.free_flyer or type(force.f_m_des) is not Zero
                    or np.any(force.v_b_des != 0.0))

    def yield_toward(self, state: RobotState, functionals: Sequence[np.ndarray],
                     indices: Sequence[float]) -> HandYield | None:
        """Start yielding for the blocked base directions the controller found at the
        first state (:class:`~flexctrl.controllers.VSController`'s reach check: the
        base-force ``functionals`` of the VS rows' reach that it counts as blocked,
        :attr:`~flexctrl.solvers.ReachDirection.functional`, weakest first, with their
        reach ``indices``), from this state on. The end-tip takes them in turn while its
        motion reaches each independently of those before (at most its rows). Returns
        what it chose, or None where it does not yield: a free-flying base (no mount
        modes), an imposed-force task with a desired force or base velocity (its
        reference is then not the damping alone), or none of them reached."""
        if not self.may_yield(state):
            return None
        force = self.imposed_force
        J = self.rows(state)
        A = force.rows(state)
        rows = J.shape[0]
        chosen: list[np.ndarray] = []
        kept: list[float] = []
        taken: list[int] = []
        G = np.zeros((rows, 0))
        for i, (functional, index) in enumerate(zip(functionals, indices, strict=True)):
            delta = np.asarray(functional, dtype=float)
            delta = delta / np.linalg.norm(delta)
            g = np.linalg.solve(J @ J.T, J @ (A.T @ delta))
            trial = np.column_stack((G, g))
            sv = np.linalg.svd(trial, compute_uv=False)
            if trial.shape[1] > rows or not sv[-1] > self.independence * sv[0]:
                continue
            G = trial
            chosen.append(delta)
            kept.append(float(index))
            taken.append(i)
        if not chosen:
            return None
        return self._start(state, np.column_stack(chosen), G, kept, taken, None)

    def stop_yielding(self) -> None:
        """Hold the end-tip exactly again (the plain task's arithmetic) until the next
        run's first step decides anew."""
        self.hand_yield = None

    def yield_to_mode(self, state: RobotState, shape: np.ndarray, frequency: float,
                      acceleration: np.ndarray, share: float) -> HandYield | None:
        """Start yielding for one base mode from this state on: the end-tip yields along
        ``acceleration`` (the task's rows, e.g.
        :func:`~flexctrl.controllers.blocked_modes.clean_yield_direction`: one that
        damps this mode and pushes little on the others), and the yield law of the class
        docstring runs on the modal force :math:`\\phi^T F` (``shape`` :math:`\\phi`
        over the VS axes, unit length) at the mode's ``frequency`` (rad/s). ``share`` is
        the part of the mode's damping the VS level realizes (kept as its reach index in
        :attr:`hand_yield`). The controller uses this where the VS rows outnumber the
        joints the end-tip leaves by two or more (:class:`~flexctrl.controllers.VSController`).
        None (and no yield) where :meth:`may_yield` says no."""
        if not self.may_yield(state):
            return None
        a = np.asarray(acceleration, dtype=float).reshape(-1, 1)
        return self._start(state, np.asarray(shape, dtype=float).reshape(-1, 1), a,
                           [float(share)], [0], np.array([float(frequency)]), modal=True)

    def _start(self, state: RobotState, Delta: np.ndarray, G: np.ndarray,
               kept: Sequence[float], taken: Sequence[int],
               omega: np.ndarray | None, modal: bool = False) -> HandYield:
        """Yield along span(G) (the task's rows) for the base functionals Delta (m x w),
        the modes at ``omega`` (rad/s; None: each functional's static-deflection
        Rayleigh quotient)."""
        force = self.imposed_force
        J = self.rows(state)
        A = force.rows(state)
        rows = J.shape[0]
        U = np.linalg.svd(G, full_matrices=False)[0]  # span(G), in the task's rows
        k = np.arange(state.robot.k)
        axes = k if force.axes is None else k[force.axes]
        if omega is None:
            K = state.robot.K_b[np.ix_(axes, axes)]
            H = state.H_b[np.ix_(axes, axes)]
            shapes = np.linalg.solve(K, Delta)
            omega = np.sqrt(np.einsum("iw,ij,jw->w", shapes, K, shapes)
                            / np.einsum("iw,ij,jw->w", shapes, H, shapes))
        slowest = float(omega.min())
        gains = self.yield_gains or ((slowest / 4.0) ** 2, 2.0 * slowest / 4.0)
        coupling = np.linalg.solve(J @ J.T, J @ (A.T @ Delta)).T @ U
        self.hand_yield = HandYield(base_directions=Delta,
                                    reach_indices=np.array(kept, dtype=float),
                                    hand_directions=self.selection.T @ U,
                                    coupling_mass=coupling,
                                    frequencies=omega, gains=gains, taken=tuple(taken),
                                    modal=modal)
        self._axes = axes
        self._base0 = state.q[axes].copy()  # the base's coordinates at the first state
        self._U = U
        self._P = np.eye(rows) - U @ U.T
        # each of the w directions by tolerance / sqrt(w): the end-tip within tolerance
        self._bound = self.tolerance / np.sqrt(U.shape[1])
        # for a base mode the damping fades to 0 over the last modal_fade of the stroke
        self._fade = (self.modal_fade if modal else 0.0) * self._bound
        # the barrier's loop: the end-tip's stiffness, at least critically damped (an
        # underdamped one overshoots the bound; tests/test_tasks_yielding.py, 500 N)
        stiffness = np.einsum("iw,ij,jw->w", U, self.K_p, U)
        self._wall = (stiffness, np.maximum(np.einsum("iw,ij,jw->w", U, self.K_v, U),
                                            2.0 * np.sqrt(stiffness)))
        return self.hand_yield

    def yield_summary(self) -> str:
        """One line on the yield: what it may do before a run, what it does after its
        first step (for ``print(controller)``)."""
        y = self.hand_yield
        if y is None and self.decided:
            return (f"held exactly: the first step found nothing to yield for within "
                    f"{1e3 * self.tolerance:g} mm (nothing blocked, or no yield passed the "
                    "checks)")
        if y is None:
            return (f"yields up to {1e3 * self.tolerance:g} mm where it blocks VS (decided "
                    "at a run's first step; none so far)")
        hand = "; ".join("[" + ", ".join(f"{c:+.2f}" for c in u) + "]"
                         for u in y.hand_directions.T)
        if y.modal:
            return (f"yields up to {1e3 * self.tolerance:g} mm along {hand} (world), for "
                    f"the base mode at {y.frequencies[0]:.3g} rad/s (VS realizes "
                    f"{y.reach_indices[0]:.2g} of its damping)")
        return (f"yields up to {1e3 * self.tolerance:g} mm along {hand} (world), for "
                f"{y.hand_directions.shape[1]} blocked base direction(s) of reach index "
                + ", ".join(f"{i:.3g}" for i in y.reach_indices))

    def reference(self, state: RobotState, t: float) -> np.ndarray:
        return self.evaluate(state, t).reference

    def evaluate(self, state: RobotState, t: float) -> TaskRows:
        rows = super().evaluate(state, t)
        y = self.hand_yield
        if y is None:
            return rows
        U, Delta, omega = self._U, y.base_directions, y.frequencies
        J = rows.rows
        disp = -(U.T @ rows.error)  # x - x_des along U, m
        speed = U.T @ self._select(state.end_tip_velocity)
        K_y, D_y = y.gains
        accel = -K_y * disp - D_y * speed
        # the coupling mass at this state (the hand directions are the first state's)
        G = np.linalg.solve(J @ J.T, J @ (self.imposed_force.rows(state).T @ Delta))
        M = G.T @ U
        if np.linalg.cond(M) < 1.0 / self.independence:
            G_b = self.imposed_force.G_b
            damping = Delta.T @ (G_b @ state.base_velocity[self._axes])
            shift = Delta.T @ (G_b @ (state.q[self._axes] - self._base0))
            amplitude = np.hypot(damping, omega * shift)  # of each damping force, N
            inverse = np.linalg.inv(M)
            stroke = np.abs(inverse) @ (amplitude / omega**2)  # the hand's, m
            largest = float(stroke.max())
            limit = self.margin * self._bound
            scale = 1.0 if largest <= limit else limit / largest
            push = scale * (inverse @ damping)
            if self._fade > 0.0:  # met softly: a wall hit at full damping can ring
                push = push * np.clip((self._bound - np.abs(disp)) / self._fade, 0.0, 1.0)
            accel = accel + push
        k0, k1 = self._wall
        high = k0 * (self._bound - disp) - k1 * speed
        low = -k0 * (self._bound + disp) - k1 * speed
        accel = np.minimum(np.maximum(accel, low), high)
        return TaskRows(self.name, J, rows.drift, self._P @ rows.reference + U @ accel,
                        rows.error)

    def compiled_spec(self) -> dict | None:
        """The plain end-tip task's spec while the task does not yield; while it does,
        ``{"kind": "yielding_end_tip", ...}`` with what it chose. A controller compiles
        after the first step, when the reach check has decided."""
        from .yielding_path_following import YieldingPathFollowingTask  # its subclass

        if type(self) not in (YieldingEndTipTask, YieldingPathFollowingTask) or \
                self._hold is None or \
                self._kp is None or self._kv is None:
            return None
        spec = {"kind": "end_tip", "S": self.selection, "point": self._hold,
                "K_p": self._kp, "K_v": self._kv}
        y = self.hand_yield
        if y is None:
            return spec
        force = self.imposed_force
        spec.update(kind="yielding_end_tip", U=self._U, Delta=y.base_directions,
                    omega=y.frequencies, wall=np.vstack(self._wall),
                    axes=[int(a) for a in self._axes], G_b=force.G_b, base0=self._base0,
                    limits=np.array([*y.gains, self._bound, self.margin, self._fade,
                                     self.independence]))
        return spec

    def describe(self) -> dict:
        out = super().describe()
        out.update(type=type(self).__name__, tolerance=self.tolerance, margin=self.margin,
                   candidates=self.candidates, regularization=self.regularization,
                   modal_fade=self.modal_fade, min_gain=self.min_gain)
        y = self.hand_yield
        if y is not None:
            out["hand_yield"] = {"modal": y.modal, "taken": list(y.taken),
                                 "base_directions": y.base_directions.tolist(),
                                 "reach_indices": y.reach_indices.tolist(),
                                 "hand_directions": y.hand_directions.tolist(),
                                 "coupling_mass": y.coupling_mass.tolist(),
                                 "frequencies": y.frequencies.tolist(),
                                 "gains": list(y.gains)}
        return out
