"""The paper's simulation set-ups (Sec. 5), as data and one-call runs."""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace

import numpy as np

from ..controllers import PFVS, PIVS, RLVS, VSController
from ..controllers.phases import Phase, PhaseSequence
from ..errors import InputError
from ..model.robot import FlexibleBaseRobot
from ..sim import StateBounds, Trajectory, simulate
from ..sim.profiles import Impulse, PiecewiseConstant
from ..sim.signals import (
    ARM_COM,
    ARM_MOMENT,
    ARM_MOMENT_RATE,
    DET_B,
    END_TIP,
    F_M_DES,
    FINAL_RATE,
    REST_MOMENT,
)
from ..tasks import QuinticSegment
from .laws import PAPER_BETA_MAX, PAPER_G_B, PAPER_K_P, PAPER_K_V
from .moment import MomentShiftPlan, plan_moment_shift, predict_rest
from .rlm import GoalMomentRange, goal_moment_range
from .robot import paper_robot

#: Initial arm configuration of every simulation of Sec. 5, deg: a dynamic singularity.
PAPER_Q0_DEG = (45.0, 45.0, 45.0)

#: The figures of Sec. 5.1 and the controller each shows.
SEC51_FIGURES = {"fig4": "PIVS", "fig5": "RLVS", "fig6": "PFVS"}
VS_CONTROLLERS = {"PIVS": PIVS, "RLVS": RLVS, "PFVS": PFVS}


def paper_initial_configuration(robot: FlexibleBaseRobot) -> np.ndarray:
    """Full configuration of Sec. 5: base at rest, arm at q = [45 45 45] deg."""
    return robot.configuration(np.deg2rad(PAPER_Q0_DEG))


def paper_impulse(magnitude: float = 3.0, direction: float = 1.0) -> Impulse:
    """The base disturbance of Sec. 5: 3 N for 50 ms from t = 1 s (0.15 N s), along
    ``direction`` (+1: +x)."""
    return Impulse(magnitude=magnitude, start=1.0, duration=0.05, direction=(direction,))


def study_push(push: float) -> Impulse:
    """The Sec. 5 disturbance with a signed magnitude, N (negative: toward -x)."""
    return paper_impulse(abs(push), 1.0 if push >= 0 else -1.0)


#: When a study run counts as diverged: 5x the URDF's 20 rad/s velocity limit, or the
#: base beyond the URDF's +/-0.2 m joint limit.
STUDY_BOUNDS = StateBounds(max_base_deflection=0.2, max_speed=100.0)


@dataclass(frozen=True)
class VSStudy:
    """One run of the Sec. 5.1 comparison; the defaults are the paper's.

    Attributes:
        controller: ``"PIVS"``, ``"RLVS"`` or ``"PFVS"``.
        beta_max: Singularity-Consistent clamp (PIVS, RLVS), 1/(kg m^3).
        push: base disturbance, N, for 50 ms from t = 1 s (negative: toward -x).
        g_b: inertial damping, N s/m (with the sign of Eq. (5)).
        K_p: end-tip position gain, 1/s^2 (x and y; PFVS uses it along y).
        K_v: end-tip velocity gain, 1/s.
        duration: simulated time, s.
        control_period: s.
        max_speed: a run stops as diverged when a joint speed exceeds this, rad/s
            (5x the URDF's 20 rad/s velocity limit).
        max_base_deflection: ... or when the base leaves +/- this, m (the URDF's
            base joint limit).
    """

    controller: str = "PFVS"
    beta_max: float = PAPER_BETA_MAX
    push: float = 3.0
    g_b: float = PAPER_G_B
    K_p: float = PAPER_K_P
    K_v: float = PAPER_K_V
    duration: float = 6.0
    control_period: float = 1e-3
    max_speed: float = STUDY_BOUNDS.max_speed
    max_base_deflection: float = STUDY_BOUNDS.max_base_deflection

    def __post_init__(self) -> None:
        if self.controller not in VS_CONTROLLERS:
            raise InputError(f"unknown controller {self.controller!r}; choose among "
                             f"{sorted(VS_CONTROLLERS)}")

    def build_controller(self, robot: FlexibleBaseRobot) -> VSController:
        """The controller, holding the end-tip at its initial position (Sec. 5.1)."""
        x0 = robot.state(paper_initial_configuration(robot)).end_tip_position
        if self.controller == "PFVS":
            return PFVS.paper(robot, x0, (1.0, 0.0, 0.0), K_p=self.K_p, K_v=self.K_v,
                              g_b=self.g_b)
        cls = RLVS if self.controller == "RLVS" else PIVS
        return cls.paper(robot, x0, K_p=self.K_p, K_v=self.K_v, g_b=self.g_b,
                         beta_max=self.beta_max)

    def run(self, robot: FlexibleBaseRobot | None = None) -> Trajectory:
        """Simulate the study on ``robot`` (the paper robot by default)."""
        robot = paper_robot() if robot is None else robot
        return simulate(robot, self.build_controller(robot), duration=self.duration,
                        q0=paper_initial_configuration(robot),
                        external_force=study_push(self.push),
                        control_period=self.control_period,
                        bounds=StateBounds(max_base_deflection=self.max_base_deflection,
                                           max_speed=self.max_speed),
                        metadata={"study": asdict(self)})

    def with_(self, **changes) -> VSStudy:
        """A copy with some parameters changed."""
        return replace(self, **changes)


# ------------------------------------------------------------------ Sec. 5.2


@dataclass(frozen=True)
class GoalInReach:
    r"""The automatic switch to Phase II (reactionless VS, no desired imposed force):
    the first control step at which

    * the arm will come to rest by itself: the momentum it would keep,
      :math:`\dot X_\infty = \dot X - g_b x_b`, is at most ``rate_tolerance``
      (kg m/s) - reactionless motion cannot remove it; and
    * the goal lies in the RLM area of the moment it will then have,
      :math:`X_{rest} = X + (g_b/k_b)(h_b v_b + (d_b + g_b) x_b)` (the base still
      settling under Eq. (5) moves X a little more), i.e. :math:`X_{rest}` is in the
      goal's X-range shrunk by ``margin`` (kg m).

    See :func:`flexctrl.planning.moment.predict_rest`.
    """

    goal_range: GoalMomentRange
    g_b: float
    margin: float
    rate_tolerance: float
    injection_end: float = 0.0

    def __call__(self, t: float, state) -> bool:
        if t < self.injection_end - 1e-12:
            return False
        rest = predict_rest(None, t, state, self.g_b)
        return (abs(rest.final_rate) <= self.rate_tolerance
                and self.goal_range.contains(rest.moment, self.margin))


def moment_monitor(g_b: float, f_m_des):
    """Signals for Fig. 7: X, its rate, the rest moment and final rate if Phase II began
    now (what :class:`GoalInReach` tests), f_m_des, the end-tip and arm centre of mass."""

    def monitor(t: float, state) -> dict:
        rest = predict_rest(None, t, state, g_b)
        return {ARM_MOMENT: float(state.arm_moment[0]),
                ARM_MOMENT_RATE: float(state.arm_moment_rate[0]),
                REST_MOMENT: rest.moment, FINAL_RATE: rest.final_rate,
                F_M_DES: float(f_m_des(t)[0]),
                END_TIP: state.end_tip_position[:2].copy(),
                ARM_COM: state.arm_com[:2].copy()}

    return monitor


@dataclass
class GrossMotionResult:
    """A run of the gross path-following VS motion strategy, with its planning data.

    Attributes:
        study: the parameters.
        trajectory: the run (signals: those of PFVS / RLVS, ``phase``, and the
            monitor's ``arm_moment``, ``rest_moment``, ``f_m_des``, ``end_tip``,
            ``arm_com``).
        goal: end-tip goal (3,), m.
        goal_range: the goal's X-range.
        plan: the planned moment shift (None for the literal profile).
        switch_time: when Phase II began, s (None if it never did).
        report: a sentence on how the strategy went.
    """

    study: GrossMotionStudy
    trajectory: Trajectory
    goal: np.ndarray
    goal_range: GoalMomentRange
    plan: MomentShiftPlan | None
    switch_time: float | None
    report: str

    @property
    def switch_index(self) -> int | None:
        """Sample index of the switch to Phase II (None: never)."""
        if self.switch_time is None:
            return None
        return int(np.searchsorted(self.trajectory.t, self.switch_time - 1e-9))


@dataclass(frozen=True)
class GrossMotionStudy:
    """Sec. 5.2: Phase I path-following VS with a desired imposed force, then Phase II
    reactionless VS along a quintic to the goal.

    Attributes:
        profile: ``"planned"`` (a zero-mean push-pull that shifts X to the centre of
            the goal's range, :class:`MomentShiftPlan`) or ``"literal"`` (the paper's
            -0.25 N for 2 s).
        switch: ``"fixed"`` (Phase II at ``switch_time``, the paper) or ``"auto"``
            (:class:`GoalInReach`).
        switch_time: s (fixed switch).
        goal_offset: goal relative to the initial end-tip position, m (x, y).
        plan_duration: 2T of the planned profile, s; it starts at t = 0.
        plan_shape: ``"push_pull"`` or ``"sine"``.
        literal_force, literal_duration: the paper's f_m_des, N, for this long, s.
        spline_duration: Phase II's quintic from the end-tip at the switch to the goal,
            s; then the goal is held for ``hold`` s.
        hold: s.
        max_duration: length of the auto-switch run, s.
        g_b, K_p, K_v, beta_max: as in Sec. 5.1 (both phases).
        push: base disturbance, N, for 50 ms at t = 1 s.
        margin: of the auto switch, kg m.
        rate_tolerance: of the auto switch, kg m/s; by default the rate that moves X
            by ``margin`` over Phase II (``margin / (spline_duration + hold)``).
        control_period: s.
    """

    profile: str = "planned"
    switch: str = "fixed"
    switch_time: float = 4.0
    goal_offset: tuple[float, float] = (-0.1, 0.0)
    plan_duration: float = 3.0
    plan_shape: str = "push_pull"
    literal_force: float = -0.25
    literal_duration: float = 2.0
    spline_duration: float = 3.0
    hold: float = 1.0
    max_duration: float = 10.0
    g_b: float = PAPER_G_B
    K_p: float = PAPER_K_P
    K_v: float = PAPER_K_V
    beta_max: float = PAPER_BETA_MAX
    push: float = 3.0
    margin: float = 0.005
    rate_tolerance: float | None = None
    control_period: float = 1e-3

    def __post_init__(self) -> None:
        if self.profile not in ("planned", "literal"):
            raise InputError(f"profile must be 'planned' or 'literal', got {self.profile!r}")
        if self.switch not in ("fixed", "auto"):
            raise InputError(f"switch must be 'fixed' or 'auto', got {self.switch!r}")
        for name in ("switch_time", "plan_duration", "literal_duration", "spline_duration",
                     "max_duration", "control_period"):
            if not getattr(self, name) > 0:
                raise InputError(f"{name.replace('_', ' ')} must be > 0, got "
                                 f"{getattr(self, name)!r}")

    def goal(self, robot: FlexibleBaseRobot) -> np.ndarray:
        """The end-tip goal: the initial end-tip position plus ``goal_offset`` (3,), m."""
        x0 = robot.state(paper_initial_configuration(robot)).end_tip_position
        return x0 + np.array([*self.goal_offset, 0.0])

    def run(self, robot: FlexibleBaseRobot | None = None,
            goal_range: GoalMomentRange | None = None) -> GrossMotionResult:
        """Plan, simulate and report (``goal_range`` may be passed if already known)."""
        robot = paper_robot() if robot is None else robot
        q0 = paper_initial_configuration(robot)
        s0 = robot.state(q0)
        x0 = s0.end_tip_position
        goal = self.goal(robot)
        if goal_range is None or not np.allclose(goal_range.goal, goal):
            goal_range = goal_moment_range(robot, goal)
        if self.profile == "planned":
            plan = plan_moment_shift(float(s0.arm_moment[0]), goal_range, start=0.0,
                                     duration=self.plan_duration, shape=self.plan_shape)
            f_m_des = plan.profile()
        else:
            plan = None
            f_m_des = PiecewiseConstant([0.0, self.literal_duration],
                                        [self.literal_force, 0.0])
        phase1 = PFVS.paper(robot, x0, (1.0, 0.0, 0.0), f_m_des=f_m_des, K_p=self.K_p,
                            K_v=self.K_v, g_b=self.g_b)

        def phase2(t: float, state) -> RLVS:
            move = QuinticSegment(state.end_tip_position, goal, t_start=t,
                                  duration=self.spline_duration)
            return RLVS.paper(robot, move, beta_max=self.beta_max, K_p=self.K_p, K_v=self.K_v,
                              g_b=self.g_b)

        until: float | GoalInReach
        if self.switch == "fixed":
            until = self.switch_time
            duration = self.switch_time + self.spline_duration + self.hold
        else:
            tol = (self.rate_tolerance if self.rate_tolerance is not None
                   else self.margin / (self.spline_duration + self.hold))
            until = GoalInReach(goal_range, self.g_b, self.margin, tol,
                                injection_end=f_m_des.breakpoints[-1])
            duration = self.max_duration
        controller = PhaseSequence(robot, [Phase("I: path-following VS", phase1, until),
                                           Phase("II: reactionless VS", phase2)],
                                   monitors=[moment_monitor(self.g_b, f_m_des)])
        traj = simulate(robot, controller, duration=duration, q0=q0,
                        external_force=study_push(self.push),
                        control_period=self.control_period,
                        bounds=STUDY_BOUNDS,
                        metadata={"study": asdict(self),
                                  "goal": goal.tolist(),
                                  "goal_range": [goal_range.minimum, goal_range.maximum],
                                  "plan": plan.describe() if plan else None})
        switch_time = (controller.switch_times[1] if len(controller.switch_times) > 1
                       else None)
        traj.metadata["switch_time"] = switch_time
        return GrossMotionResult(self, traj, goal, goal_range, plan, switch_time,
                                 _gross_report(self, traj, goal, goal_range, switch_time))

    def with_(self, **changes) -> GrossMotionStudy:
        """A copy with some parameters changed."""
        return replace(self, **changes)


def _gross_report(study, traj, goal, goal_range, switch_time) -> str:
    if not traj.completed:
        det_b = traj.signals.get(DET_B)
        extra = ""
        if det_b is not None and np.isfinite(det_b).any():
            extra = (f"; det B fell from {det_b[0]:.2e} to {np.nanmin(det_b):.2e} kg m^2 and "
                     f"the end-tip reached x = {traj.signals[END_TIP][-1, 0]:+.3f} m")
        return f"the run stopped: {traj.message}{extra}"
    if switch_time is None:
        rest = traj.signals[REST_MOMENT]
        return ("the automatic switch never fired: the predicted rest moment stayed in "
                f"[{np.nanmin(rest):.4f}, {np.nanmax(rest):.4f}] kg m, the goal needs "
                f"[{goal_range.minimum + study.margin:.4f}, "
                f"{goal_range.maximum - study.margin:.4f}] kg m (with the margin), or the "
                "arm never came near rest or out of the singular vicinity")
    err = np.linalg.norm(traj.signals[END_TIP][-1] - goal[:2])
    return (f"Phase II from {switch_time:.3f} s; final end-tip error {1e3 * err:.3f} mm")
