"""Ref. [5]: reactionless (RLM) end-tip tracking, the special case of RLVS.

Sec. 1 of the paper: "In [5], a RLM control method based on the RNS concept that
achieves end-tip tracking control without any base vibrations was proposed. However,
dynamic singularities due to the RLM constraint restrict the workspace". In the
notation of Eq. (13) this is reactionless VS with the imposed force held at zero,
:math:`f_m^{ref} = 0` (:math:`g_b = 0`, :math:`f_m^{des} = 0`): the end-tip task lives
in the Reaction Null Space of :math:`h_{bm}`,

.. math::

    \\ddot q^{ref} = h_{bm}^+ (0 - c_b) + \\beta\\, n_{h_{bm}}(\\dot v_e^{ref}),

so the arm imposes no force on the base (to round-off), whatever :math:`\\beta`.

Reading where the paper leaves details open: [5] predates the Singularity-Consistent
clamp of the present paper; we keep RLVS's solver (beta = 1/det A outside the
vicinity ``|1/det A| > beta_max``, sign(det A) beta_max inside) so that [5] differs from
RLVS in the imposed force only. The base is not damped at all: a push leaves it
ringing with d_b alone.
"""

from __future__ import annotations

from numpy.typing import ArrayLike

from ...controllers import RLVS
from ...model.robot import FlexibleBaseRobot
from ...tasks import EndTipTarget
from ..laws import PAPER_BETA_MAX, PAPER_K_P, PAPER_K_V

#: The paper's law beyond the gains (measured base acceleration, no gravity load, no
#: posture level) where vs.py names it, so that this baseline stays the paper's set-up.


class RLMTracking(RLVS):
    """Reactionless end-tip tracking [5]: :class:`RLVS` with :math:`g_b = 0` and
    :math:`f_m^{des} = 0`.

    Args:
        robot: the controller's model.
        target: desired end-tip motion, or a world point (3,) to hold, m.
        K_p: end-tip position gain, 1/s^2 (paper: 4e4).
        K_v: end-tip velocity gain, 1/s (paper: 3e2).
        beta_max: clamp of ``|beta|``, 1/(kg m^3) for the paper robot (paper: 1e4).
        directions: end-tip directions (``"xy"``).
    """

    label = "RLM [5]"

    def __init__(self, robot: FlexibleBaseRobot, target: EndTipTarget | ArrayLike, *,
                 K_p: ArrayLike = PAPER_K_P, K_v: ArrayLike = PAPER_K_V,
                 beta_max: float = PAPER_BETA_MAX, directions: str | ArrayLike = "xy") -> None:
        self._paper_law(robot, target, K_p=K_p, K_v=K_v, g_b=0.0, f_m_des=None, v_b_des=None,
                        beta_max=beta_max, directions=directions, vs_axes=None,
                        static_load=None, vs_damping_ratio=1.0, base_acceleration="measured")
