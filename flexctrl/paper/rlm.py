"""The reactionless-motion (RLM) area, Sec. 3 and 5.2.

Reactionless motion imposes no force on the base, :math:`F_m = \\ddot X = 0`, where
:math:`X` is the arm's moment relative to the base (``RobotState.arm_moment``).
From rest it keeps X constant, so the end-tip positions reachable by reactionless
motion from a configuration q are those of the configurations with the same X
(the paper's "solutions of the CoM forward kinematics"), within the joint limits
and connected to q.

Numerical method (any arm with k = 1 translational base coordinate, any n >= 2):
sweep the first n - 1 arm joints on a grid within their limits and solve for the
last joint. For a revolute last joint its subtree's centre of mass moves on a
circle, so along that joint X(q_n) = A + B cos q_n + C sin q_n exactly: X at three
values of q_n fixes A, B, C and the (at most two) solutions follow in closed form; for
a prismatic last joint X is affine in q_n. Solutions in neighbouring grid cells whose
last-joint angles differ by less than ``max_jump`` are linked, and the area is the
connected component of the solution nearest to q. X at the samples of every cell
comes from one batch (one CRBA pass per configuration, no RobotState), the end-tip
positions of the solutions from one batch of forward kinematics. The cost grows as grid^(n-1):
fine for planar and small arms, not for a 7-DOF arm.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike
from scipy.spatial import cKDTree

from .. import _checks
from ..analysis.singularity import full_configurations, scratch_data
from ..errors import InputError, ModelError
from ..model.directions import world_directions
from ..model.robot import FlexibleBaseRobot

_WORLD = pin.Convention.WORLD


def _check_translational_k1(robot: FlexibleBaseRobot) -> None:
    if robot.base_axes is None or robot.k != 1:
        raise ModelError("the RLM area is computed for a one-DOF translational base (k = 1); "
                         f"this robot has k = {robot.k}"
                         + ("" if robot.base_axes is not None else " and a rotational base"))
    if robot.nq != robot.nv:
        raise ModelError("the RLM area needs arm joints with nq == nv (no continuous joints)")


def joint_limits(robot: FlexibleBaseRobot) -> tuple[np.ndarray, np.ndarray]:
    """Arm joint limits (n,), clipped to [-pi, pi] for unbounded revolute joints."""
    k = robot.k
    lo = np.maximum(robot.model.lowerPositionLimit[k:], -np.pi)
    hi = np.minimum(robot.model.upperPositionLimit[k:], np.pi)
    return lo, hi


def arm_moment(robot: FlexibleBaseRobot, arm_q: ArrayLike) -> float:
    """X (kg m) of the arm at joint positions ``arm_q``; the base at rest."""
    q = _checks.vector(arm_q, robot.nq - robot.k, "arm configuration")
    return float(_arm_moments(robot, q.reshape(1, -1))[0, 0])


def _arm_moments(robot: FlexibleBaseRobot, arm_qs: np.ndarray) -> np.ndarray:
    """X (N, k), kg m, at checked arm configurations ``arm_qs`` (N, nq - k), the base at
    rest: ``RobotState.arm_moment`` of each, by the same arithmetic.

    Per configuration only Pinocchio's CRBA in the world convention runs: its backward
    pass sums the bodies' world-frame inertias exactly as ``computeAllTerms`` (which a
    RobotState runs) does, so the total centre of mass ``oYcrb[0].lever`` is the one a
    RobotState reads, bit for bit (``pin.centerOfMass`` sums in another order and
    differs in the last bits). The base bodies' share is one constant: with the base
    at rest their placements are the same for every configuration.
    """
    r = robot
    if r.base_axes is None:
        raise ModelError("the arm's moment needs a translational (prismatic) base")
    model, data = r.model, scratch_data(r)
    Q = full_configurations(r, arm_qs)
    if not len(Q):
        return np.zeros((0, r.k))
    com = np.empty((Q.shape[0], 3))
    crba = pin.crba
    for q, c in zip(Q, com, strict=True):
        crba(model, data, q, _WORLD)
        c[...] = data.oYcrb[0].lever
    moment = r.total_mass * com
    for j in r.base_joint_ids:  # the base's placements: the same at every row
        body = model.inertias[j]
        moment -= body.mass * data.oMi[j].act(body.lever)
    arm_com = moment / r.arm_mass
    return r.arm_mass * (arm_com @ r.base_axes.T - Q[:, : r.k] - r.base_frame_offset)


def _end_tip_positions(robot: FlexibleBaseRobot, arm_qs: np.ndarray) -> np.ndarray:
    """End-tip positions (N, 3), m, at checked arm configurations (N, nq - k), the base
    at rest: forward kinematics and the end-tip frame's placement only (the same
    products as a RobotState's, so the same numbers)."""
    model, data, fid = robot.model, scratch_data(robot), robot.end_tip_frame_id
    Q = full_configurations(robot, arm_qs)
    out = np.empty((Q.shape[0], 3))
    fk, placement = pin.forwardKinematics, pin.updateFramePlacement
    for q, x in zip(Q, out, strict=True):
        fk(model, data, q)
        x[...] = placement(model, data, fid).translation
    return out


def _last_joint_solutions(robot, prefixes: np.ndarray, target: float,
                          revolute: bool) -> list[list[tuple[int, float]]]:
    """For each row of ``prefixes`` (C, n - 1): the (branch, value) of the last arm
    joint that give X = target with the others at that row. For a revolute joint the
    branches are phi + acos(.) (+1) and phi - acos(.) (-1), each continuous in the
    prefix between folds. X at the samples of all rows comes from one batch."""
    samples = (0.0, 0.5 * np.pi, np.pi) if revolute else (0.0, 1.0)
    C, n = prefixes.shape[0], prefixes.shape[1] + 1
    arm = np.empty((C, len(samples), n))
    arm[:, :, :-1] = prefixes[:, None, :]
    arm[:, :, -1] = samples
    X = _arm_moments(robot, arm.reshape(-1, n))[:, 0].reshape(C, len(samples)).tolist()
    out: list[list[tuple[int, float]]] = []
    if not revolute:
        for x0, x1 in X:
            out.append([] if x1 == x0 else [(0, (target - x0) / (x1 - x0))])
        return out
    hypot, atan2, acos, pi = math.hypot, math.atan2, math.acos, math.pi
    for x0, x1, x2 in X:
        A, B = 0.5 * (x0 + x2), 0.5 * (x0 - x2)
        C_ = x1 - A
        R = hypot(B, C_)
        if R == 0.0:
            out.append([])
            continue
        c = (target - A) / R
        if abs(c) > 1.0:
            out.append([])
            continue
        phi, d = atan2(C_, B), acos(c)
        out.append([(1, (phi + d + pi) % (2 * pi) - pi), (-1, (phi - d + pi) % (2 * pi) - pi)])
    return out


@dataclass(frozen=True)
class RLMArea:
    """End-tip positions reachable by reactionless motion at a fixed moment X.

    Attributes:
        moment: the arm's moment X relative to the base, kg m.
        configurations: arm joint positions of the area's points (N, n), rad.
        end_tip: their end-tip positions (N, 3), world frame with the base at rest, m.
        other_configurations, other_end_tip: solutions with the same X that are not
            connected to the reference configuration (elsewhere in joint space).
        grid: points per swept joint.
    """

    moment: float
    configurations: np.ndarray
    end_tip: np.ndarray
    other_configurations: np.ndarray = field(repr=False)
    other_end_tip: np.ndarray = field(repr=False)
    grid: int = 0

    @cached_property
    def _tree(self) -> cKDTree:
        return cKDTree(self.end_tip)

    @cached_property
    def spacing(self) -> float:
        """Median distance between a point of the dot map and its nearest neighbour, m."""
        if len(self.end_tip) < 2:
            return 0.0
        d, _ = self._tree.query(self.end_tip, k=2)
        return float(np.median(d[:, 1]))

    def distance(self, point: ArrayLike) -> float:
        """Distance from ``point`` (3,) to the nearest point of the area, m."""
        p = _checks.vector(point, 3, "point")
        return float(self._tree.query(p)[0]) if len(self.end_tip) else math.inf

    def contains(self, point: ArrayLike, tolerance: float | None = None) -> bool:
        """Whether ``point`` lies in the dot map, within ``tolerance`` (m; default
        twice the map's median spacing) of one of its points."""
        tol = 2.0 * self.spacing if tolerance is None else _checks.nonnegative(
            tolerance, "tolerance")
        return self.distance(point) <= tol


def rlm_area(robot: FlexibleBaseRobot, arm_q: ArrayLike, *, grid: int = 91,
             fold_gap: float = 0.3, wrap_gap: float = 1.5,
             moment: float | None = None) -> RLMArea:
    """The RLM area of the arm configuration ``arm_q``.

    Args:
        robot: a robot with one translational base coordinate.
        arm_q: reference arm configuration (n,), rad: the area is the component of
            the X = X(arm_q) manifold that contains it.
        grid: grid points per swept joint (the first n - 1 arm joints).
        fold_gap: the two branches of one grid cell are joined (a fold of the
            manifold) when their last-joint values differ by less than this, rad.
        wrap_gap: neighbouring cells of one branch are joined unless their
            last-joint values differ by more than this (a wrap through +/- pi), rad.
        moment: use this X (kg m) instead of X(arm_q) (arm_q then only picks the
            component).
    """
    _check_translational_k1(robot)
    arm_q = _checks.vector(arm_q, robot.n, "arm configuration")
    if grid < 3:
        raise InputError("grid must have at least 3 points per joint")
    target = arm_moment(robot, arm_q) if moment is None else float(moment)
    lo, hi = joint_limits(robot)
    last_joint = robot.arm_joint_ids[-1]
    revolute = "JointModelR" in robot.model.joints[last_joint].shortname()
    axes = [np.linspace(lo[i], hi[i], grid) for i in range(robot.n - 1)]
    cells = list(np.ndindex(*(grid,) * (robot.n - 1)))
    # the prefixes of all cells, in the order of ``cells`` (row-major)
    prefixes = (np.stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")], axis=1)
                if axes else np.zeros((1, 0)))
    lo_n, hi_n = float(lo[-1]), float(hi[-1])
    nodes: list[tuple[int, float]] = []  # (cell's row in prefixes, q_n)
    branch: list[int] = []
    by_cell: dict[tuple[int, ...], list[int]] = {}
    solutions = _last_joint_solutions(robot, prefixes, target, revolute)
    for row, (cell, found) in enumerate(zip(cells, solutions, strict=True)):
        for b, qn in found:
            if lo_n <= qn <= hi_n:
                by_cell.setdefault(cell, []).append(len(nodes))
                nodes.append((row, qn))
                branch.append(b)
    if not nodes:
        empty = np.zeros((0, robot.n)), np.zeros((0, 3))
        return RLMArea(target, *empty, *empty, grid=grid)
    node_rows, last = zip(*nodes, strict=True)
    configs = np.column_stack([prefixes[list(node_rows)], last])
    # connected components: one branch across neighbouring cells, two branches at folds
    neighbours = []
    for cell, idx in by_cell.items():
        for dim in range(len(cell)):
            nxt = (*cell[:dim], cell[dim] + 1, *cell[dim + 1:])
            for a in idx:
                for b in by_cell.get(nxt, ()):
                    if branch[a] == branch[b] and abs(configs[a, -1] - configs[b, -1]) < wrap_gap:
                        neighbours.append((a, b))
        for i, a in enumerate(idx):
            for b in idx[i + 1:]:
                if abs(configs[a, -1] - configs[b, -1]) < fold_gap:
                    neighbours.append((a, b))
    adjacency: list[list[int]] = [[] for _ in nodes]
    for a, b in neighbours:
        adjacency[a].append(b)
        adjacency[b].append(a)
    start = int(np.argmin(np.linalg.norm(configs - arm_q, axis=1)))
    seen = np.zeros(len(nodes), dtype=bool)
    seen[start] = True
    queue = deque([start])
    while queue:
        a = queue.popleft()
        for b in adjacency[a]:
            if not seen[b]:
                seen[b] = True
                queue.append(b)
    tips = _end_tip_positions(robot, configs)
    return RLMArea(target, configs[seen], tips[seen], configs[~seen], tips[~seen], grid=grid)


@dataclass(frozen=True)
class GoalMomentRange:
    """The moments X over the self-motion that holds the end-tip at a goal.

    The goal lies in the RLM area of a configuration whose X is in
    ``[minimum, maximum]`` (by continuity along the self-motion).

    Attributes:
        goal: the end-tip goal (3,), m.
        minimum, maximum: extremes of X, kg m.
        configurations: sampled arm configurations that put the end-tip at the goal
            (N, n), rad, and ``moments`` their X (N,), kg m.
    """

    goal: np.ndarray
    minimum: float
    maximum: float
    configurations: np.ndarray = field(repr=False)
    moments: np.ndarray = field(repr=False)

    def contains(self, moment: float, margin: float = 0.0) -> bool:
        """Whether X = ``moment`` lies in the range shrunk by ``margin`` at both ends."""
        return self.minimum + margin <= moment <= self.maximum - margin

    @property
    def centre(self) -> float:
        """Middle of the range, kg m."""
        return 0.5 * (self.minimum + self.maximum)


def goal_moment_range(robot: FlexibleBaseRobot, goal: ArrayLike, *, directions: str = "xy",
                      grid: int = 361, tolerance: float = 1e-10,
                      max_iterations: int = 20) -> GoalMomentRange:
    """The X-range of a goal: sweep the first arm joint over its limits and solve the
    remaining n - 1 joints for ``S x_e = S goal`` by damped Gauss-Newton, continued
    from the previous grid point's solutions, with a fixed set of fresh starts at
    every eighth grid point (a branch that appears in between is picked up within
    eight points).

    Args:
        robot: a robot with one translational base coordinate whose arm has one
            redundant joint for the end-tip task (n = m + 1).
        goal: end-tip goal in the world frame (3,), m; the base at rest.
        directions: end-tip task directions (``"xy"``).
        grid: points along the first joint.
        tolerance: end-tip error at which Gauss-Newton stops, m.
        max_iterations: Gauss-Newton iterations per start.

    Raises:
        InputError: the goal cannot be reached within the joint limits.
    """
    _check_translational_k1(robot)
    goal = _checks.vector(goal, 3, "goal")
    S = world_directions(directions)
    if S.shape[0] != robot.n - 1:
        raise InputError(f"goal_moment_range needs n = m + 1 (one redundant joint); here n = "
                         f"{robot.n}, m = {S.shape[0]}")
    lo, hi = joint_limits(robot)
    rng = np.random.default_rng(0)
    fixed = [np.array(s) for s in rng.uniform(lo[1:], hi[1:], size=(8, robot.n - 1))]
    configs, moments = [], []
    previous: list[np.ndarray] = []
    for i, q1 in enumerate(np.linspace(lo[0], hi[0], grid)):
        found: list[np.ndarray] = []
        # continuation from the previous grid point; fresh starts now and then, to
        # pick up branches that appear
        seeds = previous + fixed if i % 8 == 0 else previous
        for seed in seeds:
            sol = _solve_tail(robot, q1, seed, S, goal, lo, hi, tolerance, max_iterations)
            if sol is not None and not any(np.abs(sol - f).max() < 1e-6 for f in found):
                found.append(sol)
        for sol in found:
            q = np.concatenate([[q1], sol])
            configs.append(q)
            moments.append(arm_moment(robot, q))
        previous = found
    if not configs:
        raise InputError(f"goal {goal.tolist()} cannot be reached: no arm configuration within "
                         "the joint limits puts the end-tip there")
    moments_arr = np.array(moments)
    return GoalMomentRange(goal, float(moments_arr.min()), float(moments_arr.max()),
                           np.array(configs), moments_arr)


def _solve_tail(robot, q1, seed, S, goal, lo, hi, tol, iterations):
    tail = seed.copy()
    for _ in range(iterations):
        q = np.concatenate([[q1], tail])
        s = robot.state(robot.configuration(q))
        err = S @ (goal - s.end_tip_position)
        if np.abs(err).max() < tol:
            if np.all(q >= lo - 1e-12) and np.all(q <= hi + 1e-12):
                return tail
            return None
        J = S @ s.end_tip_jacobian[:, 1:]
        try:
            step = np.linalg.solve(J, err)
        except np.linalg.LinAlgError:
            return None
        norm = np.abs(step).max()
        if norm > 0.5:
            step *= 0.5 / norm
        tail = (tail + step + np.pi) % (2 * np.pi) - np.pi
    return None
