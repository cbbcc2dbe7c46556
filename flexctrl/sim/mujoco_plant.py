"""MuJoCo as the plant: :class:`MujocoPlant` integrates the MuJoCo model of a flexctrl
robot (:mod:`flexctrl.sim.mujoco_model`, which says how it is built and checked).

``simulate(robot, controller, ..., plant="mujoco")`` (or ``plant=MujocoPlant(robot)``)
integrates the robot with MuJoCo instead of flexctrl's own RK4 on Pinocchio. Needs the
``[mujoco]`` extra (``pip install 'flexctrl[mujoco]'``); importing flexctrl does not
import mujoco, only this module does.
"""

from __future__ import annotations

import math

import numpy as np

try:
    import mujoco
except ImportError as exc:  # the optional extra is missing
    raise ImportError(f"flexctrl's MuJoCo plant needs the mujoco package: pip install "
                      f"'flexctrl[mujoco]' ({exc})") from exc

from .. import _checks
from ..errors import InputError
from ..model.robot import FlexibleBaseRobot
from .mujoco_coordinates import _base_rotation, _check_coefficients, coordinate_map
from .mujoco_model import _BAD_STATE, DISABLED, mujoco_model
from .plant import ForceProfile, Plant


class MujocoPlant(Plant):
    """The robot integrated by MuJoCo (``mj_step``), behind flexctrl's :class:`Plant`.

    Forces: flexctrl's right-hand side ``[F_ext; tau]`` of Eq. (1) is a generalized force
    on ``[base coordinates; arm joints]``, and MuJoCo's ``qfrc_applied`` is exactly that
    (a generalized force per dof, added to the smooth forces), so both go there: the
    external base force on the base dofs, the torque on the arm dofs. (``xfrc_applied``,
    a Cartesian wrench at a body's centre of mass, would need ``F_ext`` mapped through the
    base Jacobian, and for a rotational base chain - intrinsic Euler angles - it is not
    the generalized force on the base coordinates flexctrl applies.)

    Steps: :meth:`integrate` cuts ``[t_start, t_end]`` into ``n = ceil((t_end -
    t_start) / timestep)`` equal steps (the same rule as
    :class:`~flexctrl.sim.plant.PinocchioPlant`, exact: the piece ends on ``t_end`` and
    no step is shortened), sets ``model.opt.timestep`` to their length ``(t_end -
    t_start) / n`` for the piece, and calls ``mj_step`` ``n`` times. MuJoCo holds the
    applied forces over a step (all four RK4 stages see the same ``qfrc_applied``), so
    the force is read once per step, at its start from the right (``force(t, +1)``): a
    force constant on the piece is then exact - the paper's rectangular push, whose edges
    the loop puts on piece ends - and a smooth force is integrated to first order in the
    step (PinocchioPlant reads it at each stage, fourth order).

    :meth:`acceleration` runs ``mj_forward`` on a second ``MjData`` holding a copy of
    the state and returns its ``qacc`` (no constraint exists, so it is exact); the
    plant's state is not touched.

    The coordinates are mapped by joint name (:func:`coordinate_map`, checked at
    construction): ``q`` and ``v`` are flexctrl's, whatever MuJoCo's order.

    A state whose ``qpos``, ``qvel`` or ``qacc`` is non-finite or beyond 1e10 is not
    reset to MuJoCo's reference configuration (``mjDSBL_AUTORESET`` is set): it goes on
    to NaN or beyond the loop's bounds, and the run stops as diverged. Where MuJoCo has
    no such flag (older versions) it resets the state; the plant then reports a NaN
    state instead. MuJoCo prints its warning about
    such a state and appends it to ``MUJOCO_LOG.TXT`` in the working directory.

    Args:
        robot: the robot (see :func:`mujoco_model` for which robots).
        timestep: MuJoCo's largest step, s (> 0).
        integrator: ``"RK4"`` (default; the classical RK4 like PinocchioPlant's),
            ``"Euler"`` (MuJoCo's semi-implicit Euler, implicit in the damping),
            ``"implicit"`` or ``"implicitfast"``.

    Raises:
        InputError: a robot it cannot build (no spec, nq != nv, non-diagonal stiffness
            or damping, a robot changed after it was built), a bad timestep or
            integrator.
    """

    def __init__(self, robot: FlexibleBaseRobot, timestep: float = 1e-4,
                 integrator: str = "RK4") -> None:
        self.robot = robot
        self.timestep = _checks.positive(timestep, "timestep")
        self.integration_step = self.timestep
        self.integrator = integrator
        model = mujoco_model(robot, timestep=self.timestep, integrator=integrator)
        qpos_index, dof_index = coordinate_map(robot, model)
        _check_coefficients(robot, model, qpos_index, dof_index)
        if model.neq or model.ngeom or model.nu or model.na:
            raise InputError(f"the MuJoCo model of {robot.name!r} has equality constraints, "
                             "geoms, actuators or activations, which it should not")
        self.model = model
        self.data = mujoco.MjData(model)
        self._probe = mujoco.MjData(model)  # acceleration() computes here
        identity = np.arange(robot.nv)
        self._identity = (np.array_equal(qpos_index, identity)
                          and np.array_equal(dof_index, identity))
        self._qpos_index, self._dof_index = qpos_index, dof_index
        self._base_dofs, self._arm_dofs = dof_index[:robot.k], dof_index[robot.k:]
        self._step = self.timestep
        self._watch_resets = "autoreset" not in DISABLED
        self.reset(robot.q_rest, np.zeros(robot.nv))

    # state ------------------------------------------------------------------

    def reset(self, q: np.ndarray, v: np.ndarray) -> None:
        r = self.robot
        q = r.check_configuration(q)
        v = _checks.vector(v, r.nv, "v (velocity)")
        data = self.data
        mujoco.mj_resetData(self.model, data)
        data.qpos[self._qpos_index] = q
        if r.free_flyer:  # MuJoCo's free joint: world-frame linear velocity
            v = v.copy()
            v[:3] = _base_rotation(q) @ v[:3]
        data.qvel[self._dof_index] = v
        self._publish()

    def _publish(self) -> None:
        """New read-only copies of the state in flexctrl's order."""
        data = self.data
        if self._identity:
            q, v = data.qpos.copy(), data.qvel.copy()
        else:
            q, v = data.qpos[self._qpos_index], data.qvel[self._dof_index]
        if self.robot.free_flyer:  # MuJoCo's world-frame linear velocity to the base frame
            v[:3] = _base_rotation(q).T @ v[:3]
        q.flags.writeable = v.flags.writeable = False
        self._q, self._v = q, v

    # dynamics -----------------------------------------------------------------

    def acceleration(self, tau: np.ndarray, f_ext: np.ndarray) -> np.ndarray:
        probe, data = self._probe, self.data
        probe.qpos[:] = data.qpos
        probe.qvel[:] = data.qvel
        probe.time = data.time
        probe.qfrc_applied[self._base_dofs] = self._base_force(f_ext)
        probe.qfrc_applied[self._arm_dofs] = tau
        mujoco.mj_forward(self.model, probe)
        a = probe.qacc.copy() if self._identity else probe.qacc[self._dof_index]
        if self.robot.free_flyer:
            # v_b = R^T v_world, so dv_b/dt = R^T dv_world/dt - omega x v_b
            v = self._v
            a[:3] = _base_rotation(self._q).T @ a[:3] - np.cross(v[3:6], v[:3])
        return a

    def _base_force(self, f_ext: np.ndarray) -> np.ndarray:
        """The base's generalized force in MuJoCo's coordinates: a free joint's linear
        dofs take the force in the world frame (flexctrl's is in the base frame)."""
        if not self.robot.free_flyer:
            return f_ext
        f = np.array(f_ext, dtype=float)
        f[:3] = _base_rotation(self._q) @ f[:3]
        return f

    def integrate(self, t_start: float, t_end: float, tau: np.ndarray,
                  force: ForceProfile) -> None:
        model, data = self.model, self.data
        length = t_end - t_start
        steps = max(1, math.ceil(length / self.timestep - 1e-9))
        h = length / steps
        if h != self._step:
            model.opt.timestep = self._step = h
        qfrc = data.qfrc_applied
        qfrc[self._arm_dofs] = tau
        base = self._base_dofs
        data.time = t_start
        forces = [force(t_start + s * h, 1) for s in range(steps)]
        first = forces[0]
        if self.robot.free_flyer and any(np.any(f) for f in forces):
            for f in forces:  # the base force turns with the base: one step at a time
                self._q = data.qpos[self._qpos_index]
                qfrc[base] = self._base_force(f)
                mujoco.mj_step(model, data)
        elif all(f is first for f in forces):  # one value for every step (a constant force)
            qfrc[base] = first
            mujoco.mj_step(model, data, nstep=steps)
        else:
            for f in forces:
                qfrc[base] = f
                mujoco.mj_step(model, data)
        if self._watch_resets and any(data.warning[w].number for w in _BAD_STATE):
            # MuJoCo reset the state it found bad: report a NaN state, not the reset one
            data.qpos[:] = np.nan
            data.qvel[:] = np.nan
        self._publish()

    def describe(self) -> dict:
        return {"type": "MujocoPlant", "engine": "MuJoCo", "mujoco": mujoco.__version__,
                "integrator": self.integrator, "timestep": self.timestep,
                "force_input": "qfrc_applied, held over each step (read at its start)",
                "disabled": sorted(DISABLED)}


def __getattr__(name: str):
    from .._compat import moved_name

    return moved_name(__name__, name)
