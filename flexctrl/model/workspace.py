"""Where a robot's states are computed: one Pinocchio ``data`` per model, and the C++
state kernel that fills it in one call when the compiled core is installed."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from .. import native as _native
from ..errors import ModelError

if TYPE_CHECKING:
    from .robot import FlexibleBaseRobot
    from .state import RobotState


class Workspace:
    """The Pinocchio ``data`` that the states of one model are computed in, and which
    state's terms it holds now (the one owner of that data: a state claims it when it
    is computed and releases it when a later query overwrites it).

    Where flexctrl's C++ core is available (:mod:`flexctrl.native`), a state's
    Pinocchio quantities come from one call of its ``StateKernel`` instead (the same
    algorithms on its own data, packed into one vector), and ``data`` serves only the
    occasional queries (:attr:`RobotState.joint_positions`). The kernel copies the model
    and the joint damping ``D_m`` when the first state is computed: after changing
    ``robot.model`` or ``robot.D_m`` in place, call :meth:`reset` (or build a new robot).
    A pickled or copied workspace leaves its kernel behind (a new one is made on use).

    Attributes:
        model: the Pinocchio model.
        data: its ``pin.Data``.
        holder: the :class:`RobotState` whose terms ``data`` holds, or None.
    """

    __slots__ = ("_eager", "_kernel", "_layout", "data", "holder", "model")

    def __init__(self, model: pin.Model) -> None:
        self.model = model
        self.data = model.createData()
        self.holder: RobotState | None = None
        self._kernel: Any = False  # False: not looked for yet; None: none (Python path)

    def reset(self) -> None:
        """Forget the kernel and the data's holder (after the model was changed)."""
        self.data = self.model.createData()
        self.holder = None
        self._kernel = False

    def __getstate__(self) -> dict:
        return {"model": self.model}

    def __setstate__(self, state: dict) -> None:
        Workspace.__init__(self, state["model"])

    def kernel(self, robot: FlexibleBaseRobot):
        """The C++ state kernel of ``robot`` and its output's layout, or None."""
        if self._kernel is False:
            module = _native.load()
            kernel = None if module is None else module.StateKernel(
                self.model, robot.end_tip_frame_id, list(robot.base_joint_ids), robot.k,
                robot.total_mass, robot.arm_mass, robot.D_m, robot.K_b, robot.D_b, robot.base_rest)
            nv = self.model.nv
            k, n = robot.k, robot.n  # compute_predicted appends a0 .. H_gen to compute's
            sizes = {"H": nv * nv, "c": nv, "J6": 6 * nv, "x": 3, "R": 9, "velocity": 3,
                     "drift": 3, "angular_drift": 3, "com": 3, "Jcom": 3 * nv, "arm_com": 3,
                     "tip_bias": 3, "arm_bias": n, "a0": k, "G": k * n, "J_gen": 3 * n,
                     "H_gen": n * n}
            layout, o = {}, 0
            for name, size in sizes.items():
                layout[name] = slice(o, o + size)
                o += size
            if kernel is not None:  # the C++ layout must be this one
                size = kernel.compute(robot.q_rest, np.zeros(nv), np.zeros(k)).size
                if size != layout["arm_bias"].stop:
                    raise ModelError(f"flexctrl's C++ state kernel packs {size} numbers, its "
                                     f"Python reader expects {layout['arm_bias'].stop}: rebuild")
            self._layout = layout
            J6 = layout["J6"]
            self._eager = (layout["H"], layout["c"], slice(J6.start, J6.start + 3 * nv),
                           layout["x"], layout["velocity"], layout["drift"],
                           layout["tip_bias"], layout["arm_bias"])
            self._kernel = kernel
        return self._kernel
