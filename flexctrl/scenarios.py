"""The paper's simulation set-ups (Sec. 5), as data and one-call runs."""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace

import numpy as np

from .controllers.vs import (
    PAPER_BETA_MAX,
    PAPER_G_B,
    PAPER_K_P,
    PAPER_K_V,
    PFVS,
    PIVS,
    RLVS,
    VSController,
)
from .errors import InputError
from .profiles import Impulse
from .robot import FlexibleBaseRobot, paper_robot
from .sim import StateBounds, Trajectory, simulate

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
    max_speed: float = 100.0
    max_base_deflection: float = 0.2

    def __post_init__(self) -> None:
        if self.controller not in VS_CONTROLLERS:
            raise InputError(f"unknown controller {self.controller!r}; choose among "
                             f"{sorted(VS_CONTROLLERS)}")

    def build_controller(self, robot: FlexibleBaseRobot) -> VSController:
        """The controller, holding the end-tip at its initial position (Sec. 5.1)."""
        x0 = robot.state(paper_initial_configuration(robot)).end_tip_position
        if self.controller == "PFVS":
            return PFVS(robot, x0, (1.0, 0.0, 0.0), K_p=self.K_p, K_v=self.K_v, g_b=self.g_b)
        cls = VS_CONTROLLERS[self.controller]
        return cls(robot, x0, K_p=self.K_p, K_v=self.K_v, g_b=self.g_b,
                   beta_max=self.beta_max)

    def run(self, robot: FlexibleBaseRobot | None = None) -> Trajectory:
        """Simulate the study on ``robot`` (the paper robot by default)."""
        robot = paper_robot() if robot is None else robot
        return simulate(robot, self.build_controller(robot), duration=self.duration,
                        q0=paper_initial_configuration(robot),
                        external_force=paper_impulse(abs(self.push),
                                                     1.0 if self.push >= 0 else -1.0),
                        control_period=self.control_period,
                        bounds=StateBounds(max_base_deflection=self.max_base_deflection,
                                           max_speed=self.max_speed),
                        metadata={"study": asdict(self)})

    def with_(self, **changes) -> VSStudy:
        """A copy with some parameters changed."""
        return replace(self, **changes)
