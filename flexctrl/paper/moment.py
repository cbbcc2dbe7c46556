"""Planning the desired imposed force that shifts the RLM area (Sec. 5.2, and the
open problem of Sec. 6: how much energy to inject).

The arm's moment relative to the base obeys :math:`\\ddot X = F_m` (Eq. (3): the
imposed force is the rate of the arm's momentum relative to the base). Under VS
control :math:`F_m = f_m^{des} + g_b v_b`, and the base follows Eq. (5),
:math:`h_b \\dot v_b + (d_b + g_b) v_b + k_b x_b = f_{ext} - f_m^{des}`. Integrating
both from rest to rest gives the shift of X

.. math::

    \\Delta X = \\int\\!\\!\\int f_m^{des} + \\frac{g_b}{k_b}\\Big(\\int f_{ext} -
    \\int f_m^{des}\\Big):

the double integral of the desired force, plus the VS term's share, which
vanishes for a profile of zero mean and otherwise moves X by g_b/k_b times the net
impulse on the base. A push-then-pull profile (or one sine period) has zero mean:
it shifts X by exactly its double integral and ends with the arm at rest relative
to the base, which reactionless motion (Phase II) needs - it cannot change
:math:`\\dot X`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import _checks
from ..errors import InputError
from ..model.state import RobotState
from ..sim.profiles import FromFunction, PiecewiseConstant, TimeProfile
from .rlm import GoalMomentRange


@dataclass(frozen=True)
class MomentShiftPlan:
    """A zero-mean desired imposed force :math:`f_m^{des}(t)` that shifts X by ``shift``.

    ``"push_pull"``: :math:`a` on :math:`[t_0, t_0 + T)`, :math:`-a` on
    :math:`[t_0 + T, t_0 + 2T)`, with :math:`a T^2 = \\Delta X`.
    ``"sine"``: :math:`A \\sin(\\pi (t - t_0)/T)` on :math:`[t_0, t_0 + 2T)`, with
    :math:`2 A T^2/\\pi = \\Delta X` (no jumps in the reference).

    Attributes:
        shift: :math:`\\Delta X`, kg m (negative: toward -x).
        start: :math:`t_0`, s.
        duration: :math:`2T`, s.
        shape: ``"push_pull"`` or ``"sine"``.
    """

    shift: float
    start: float
    duration: float
    shape: str = "push_pull"

    def __post_init__(self) -> None:
        _checks.positive(self.duration, "plan duration")
        if self.shape not in ("push_pull", "sine"):
            raise InputError(f"plan shape must be 'push_pull' or 'sine', got {self.shape!r}")
        if not (math.isfinite(self.shift) and math.isfinite(self.start)):
            raise InputError("plan shift and start must be finite")

    @property
    def half(self) -> float:
        """:math:`T`, half the plan's duration, s."""
        return 0.5 * self.duration

    @property
    def end(self) -> float:
        """When the plan ends, s."""
        return self.start + self.duration

    @property
    def amplitude(self) -> float:
        """Peak desired imposed force, N (signed: the first half's sign)."""
        T = self.half
        return self.shift / T**2 if self.shape == "push_pull" else math.pi * self.shift / (2 * T**2)

    @property
    def peak_rate(self) -> float:
        """Largest :math:`|\\dot X|` the plan reaches (at mid-plan), kg m/s."""
        return abs(self.cumulative_force(self.start + self.half))

    def profile(self) -> TimeProfile:
        """:math:`f_m^{des}(t)` (size 1), N."""
        a, t0, T = self.amplitude, self.start, self.half
        if self.shape == "push_pull":
            return PiecewiseConstant([t0, t0 + T, t0 + 2 * T], [a, -a, 0.0])

        def sine(t: float) -> np.ndarray:
            return np.array([a * math.sin(math.pi * (t - t0) / T) if t0 <= t < t0 + 2 * T
                             else 0.0])

        return FromFunction(sine, 1, breakpoints=(t0, t0 + 2 * T), name="moment_shift_sine")

    def cumulative_force(self, t: float) -> float:
        """:math:`\\int_{t_0}^{t} f_m^{des}`, N s."""
        a, t0, T = self.amplitude, self.start, self.half
        tau = min(max(t - t0, 0.0), 2 * T)
        if self.shape == "push_pull":
            return a * tau if tau <= T else a * (2 * T - tau)
        return a * T / math.pi * (1.0 - math.cos(math.pi * tau / T))

    def cumulative_moment(self, t: float) -> float:
        """:math:`\\int_{t_0}^{t} (u - t_0) f_m^{des}(u)\\,du`, N s^2."""
        a, t0, T = self.amplitude, self.start, self.half
        tau = min(max(t - t0, 0.0), 2 * T)
        if self.shape == "push_pull":
            if tau <= T:
                return 0.5 * a * tau**2
            return 0.5 * a * T**2 - 0.5 * a * (tau**2 - T**2)
        w = math.pi / T
        return a * (-tau * math.cos(w * tau) / w + math.sin(w * tau) / w**2)

    def remaining(self, t: float) -> tuple[float, float]:
        """:math:`\\int_t^{end} f` (N s) and :math:`\\int_t^{end} (u - t) f(u)\\,du`
        (N s^2): what the plan has yet to give."""
        F_rest = self.cumulative_force(self.end) - self.cumulative_force(t)
        tc = max(t, self.start)
        # int_tc^end (u - t) f = int (u - t0) f - (t - t0) int f, over [tc, end]
        G_rest = self.cumulative_moment(self.end) - self.cumulative_moment(tc)
        F_from_tc = self.cumulative_force(self.end) - self.cumulative_force(tc)
        return F_rest, G_rest - (t - self.start) * F_from_tc

    def describe(self) -> dict:
        """A JSON-serializable description."""
        return {"type": "MomentShiftPlan", "shift": self.shift, "start": self.start,
                "duration": self.duration, "shape": self.shape, "amplitude": self.amplitude}


@dataclass(frozen=True)
class RestPrediction:
    """What the arm's moment will be when it comes to rest, if the plan runs to its
    end under VS control and no further disturbance comes.

    Attributes:
        moment: :math:`X_{rest}`, kg m.
        final_rate: :math:`\\dot X` the arm keeps afterwards, kg m/s (0 when it comes
            to rest; reactionless motion cannot remove it).
    """

    moment: float
    final_rate: float


def predict_rest(plan: MomentShiftPlan | None, t: float, state: RobotState,
                 g_b: float) -> RestPrediction:
    """:math:`X_{rest}` and the final :math:`\\dot X` from the current state.

    With :math:`\\dot X = \\dot X(t) + \\int_t f + g_b (x_b - x_b(t))` and the base
    settling under Eq. (5) (:math:`k_b \\int_t^\\infty x_b = h_b v_b + (d_b + g_b) x_b
    - \\int_t f`):

    .. math::

        \\dot X_\\infty = \\dot X + \\int_t^{end} f - g_b x_b,\\qquad
        X_{rest} = X - \\int_t^{end}(u - t) f\\,du + \\frac{g_b}{k_b}
        \\Big(h_b v_b + (d_b + g_b) x_b - \\int_t^{end} f\\Big) + \\dots

    where the dots stand for :math:`\\dot X_\\infty` times the time to rest (taken as
    zero: a nonzero :math:`\\dot X_\\infty` means the arm never comes to rest).
    For a one-DOF translational base.
    """
    r = state.robot
    X = float(state.arm_moment[0])
    Xd = float(state.arm_moment_rate[0])
    xb, vb = float(state.base_deflection[0]), float(state.base_velocity[0])
    F, G = plan.remaining(t) if plan is not None else (0.0, 0.0)
    hb, kb, db = float(state.H_b[0, 0]), float(r.K_b[0, 0]), float(r.D_b[0, 0])
    vs = (g_b / kb) * (hb * vb + (db + g_b) * xb - F) if kb > 0 else 0.0
    return RestPrediction(X - G + vs, Xd + F - g_b * xb)


def plan_moment_shift(moment: float, goal_range: GoalMomentRange, *, start: float = 0.0,
                      duration: float = 3.0, shape: str = "push_pull",
                      expected_impulse: float = 0.0, g_b: float = 0.0,
                      k_b: float = 1.0) -> MomentShiftPlan:
    """The plan that brings X from ``moment`` to the centre of the goal's range.

    The centre leaves the largest margin on both sides for what the plan does not
    know. A base impulse that is expected (N s) can be compensated for: it shifts
    X by g_b/k_b times itself under VS control.

    Args:
        moment: current X, kg m.
        goal_range: the goal's X-range.
        start: plan start, s.
        duration: plan duration 2T, s.
        shape: ``"push_pull"`` or ``"sine"``.
        expected_impulse: known base impulse during the plan, N s (0: unknown).
        g_b: VS gain, N s/m (only used with ``expected_impulse``).
        k_b: base stiffness, N/m (only used with ``expected_impulse``).
    """
    target = goal_range.centre
    shift = target - moment - (g_b / k_b) * expected_impulse
    return MomentShiftPlan(shift=shift, start=start, duration=duration, shape=shape)
