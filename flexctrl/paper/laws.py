"""The paper's numbers (Sec. 5.1) for its laws, :meth:`flexctrl.PIVS.paper` and its
kin: ``PIVS.paper(robot, **PAPER_GAINS)`` is the paper's PIVS on its robot."""

from __future__ import annotations

#: end-tip velocity gain K_v = diag(3, 3) x 1e2, 1/s
PAPER_K_V = 3.0e2
#: end-tip position gain K_p = diag(4, 4) x 1e4, 1/s^2
PAPER_K_P = 4.0e4
#: inertial damping g_b, N s/m (a damping ratio of 0.69 on the paper's base)
PAPER_G_B = 20.0
#: the Singularity-Consistent clamp |beta| <= beta_max, 1/(kg m^3) on the paper's robot
PAPER_BETA_MAX = 1.0e4
#: the Sec. 5.1 gains of PIVS and RLVS, as keyword arguments of ``.paper(...)``
PAPER_GAINS = {"K_p": PAPER_K_P, "K_v": PAPER_K_V, "g_b": PAPER_G_B, "beta_max": PAPER_BETA_MAX}
#: ... and of PFVS (no beta: Eq. (15) is a plain pseudoinverse)
PAPER_PFVS_GAINS = {"K_p": PAPER_K_P, "K_v": PAPER_K_V, "g_b": PAPER_G_B}
#: the paper's choices beyond the gains (the old spelling ``PIVS(robot, beta_max=...,
#: **PAPER_LAW)``; ``.paper(...)`` makes them): the measured base acceleration, no
#: gravity load (the robot moves in a horizontal plane) and no posture level
PAPER_LAW = {"base_acceleration": "measured", "static_load": None, "posture": None}
