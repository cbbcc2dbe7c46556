"""Checks of a Pinocchio model that flexctrl makes before using it: frames found by name
(a link and a joint may share one), positive definite body and joint-space inertias."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..errors import ModelError


def _links_of(model: pin.Model, joint_id: int) -> list[str]:
    """The URDF links that Pinocchio merged into the body of joint ``joint_id``."""
    return [f.name for f in model.frames
            if f.type == pin.FrameType.BODY and f.parentJoint == joint_id]


def _body_name(model: pin.Model, joint_id: int) -> str:
    links = _links_of(model, joint_id)
    return (f"joint {model.names[joint_id]!r}"
            + (f" (link{'s' if len(links) > 1 else ''} {', '.join(links)})" if links else ""))


#: Frame types in the order :func:`frame_id` prefers them when several frames share a
#: name (a link and a joint of the same name: the link's body frame).
_FRAME_PREFERENCE = (pin.FrameType.BODY, pin.FrameType.OP_FRAME, pin.FrameType.FIXED_JOINT,
                     pin.FrameType.JOINT, pin.FrameType.SENSOR)



def frame_id(model: pin.Model, name: str) -> int:
    """The id of the frame ``name``; where several frames share it (URDF keeps links and
    joints apart, so a link and a joint may have one name), the link's body frame.

    Raises:
        ModelError: no frame has that name (listing the frames).
    """
    for kind in _FRAME_PREFERENCE:
        if model.existFrame(name, kind):
            return model.getFrameId(name, kind)
    raise ModelError(f"frame {name!r} is not in the model; its frames are "
                     f"{[f.name for f in model.frames]}")


def check_body_inertias(model: pin.Model) -> None:
    """Refuse a body (the links a joint carries) whose mass is negative or not finite, or
    whose rotational inertia about its centre of mass is not positive semi-definite.

    Raises:
        ModelError: naming the joint and its links.
    """
    for j in range(1, model.njoints):
        body = model.inertias[j]
        mass, inertia = float(body.mass), np.asarray(body.inertia)
        if not (np.isfinite(mass) and np.all(np.isfinite(inertia))
                and np.all(np.isfinite(body.lever))):
            raise ModelError(f"{_body_name(model, j)} has a non-finite mass, centre of mass "
                             "or inertia")
        if mass < 0.0:
            raise ModelError(f"{_body_name(model, j)} has a negative mass ({mass:g} kg)")
        smallest = float(np.linalg.eigvalsh(0.5 * (inertia + inertia.T))[0])
        if smallest < -1e-12 * max(1.0, float(np.abs(inertia).max())):
            raise ModelError(f"{_body_name(model, j)} has a rotational inertia that is not "
                             f"positive semi-definite (smallest eigenvalue {smallest:g} kg m^2)")


def check_joint_space_inertia(model: pin.Model, M: np.ndarray, where: str) -> None:
    """Refuse a joint-space inertia H (Pinocchio's upper triangle ``M``) that is not
    positive definite: some joint motion moves no mass (a moving leaf body of zero mass
    and zero inertia, say), so the forward dynamics is singular and gives NaN.

    Raises:
        ModelError: naming the joints of the motion that moves no mass.
    """
    H = np.triu(M) + np.triu(M, 1).T
    eig, vectors = np.linalg.eigh(H)
    if eig[0] > 1e-12 * max(float(eig[-1]), 0.0):
        return
    mode = np.abs(vectors[:, 0])
    joints = [j for j in range(1, model.njoints)
              if model.joints[j].nv
              and mode[model.joints[j].idx_v:model.joints[j].idx_v + model.joints[j].nv].max()
              >= 0.3 * mode.max()]
    raise ModelError(
        f"the joint-space inertia H is not positive definite at {where} (smallest eigenvalue "
        f"{eig[0]:.3g}): moving {', '.join(_body_name(model, j) for j in joints)} moves no "
        "mass, so the dynamics is singular; give the bodies that joint moves a mass and an "
        "inertia (or make it a fixed joint)")
