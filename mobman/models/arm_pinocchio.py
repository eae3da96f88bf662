"""The rigid-body dynamics and kinematics of any arm group of a URDF, with Pinocchio.

τ = M(q) q̈ + h(q, q̇) + g(q) + B q̇ (the thesis's eq. 186 for the WAM: M = D, h the Coriolis and
centrifugal torques, g = c; B the joints' viscous damping, diagonal, the URDF's
``<dynamics damping>`` when the simulator applies it, 0 for the WAM), for the joints of one arm
group. Without B a distal joint whose damping is hundreds of times its inertia (pybullet_data's
kuka_iiwa: 0.5 N·m·s/rad on 1e-3 kg·m²) creeps to its target at τ/B instead of being tracked. Pinocchio builds the whole URDF on
a fixed root (the URDF's root link is the world frame, gravity (0, 0, −9.81) m/s² in it), and every
movable joint outside the arm is locked where it stands (``pin.buildReducedModel``): a torso at
its height, a head, fingers, the wheels of the base the arm is on. The arm's joints keep the order
the robot file gives; continuous joints are handled (Pinocchio's cos/sin configuration).

Each method runs one Pinocchio algorithm on this object's pre-allocated ``pin.Data``; the arrays
returned are fresh (Pinocchio's bindings copy out of ``Data``), so callers may keep them.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import cast

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from mobman.errors import ModelError

__all__ = [
    "ArmPinocchioModel",
    "GRAVITY_M_S2",
    "configuration",
    "reduced_model",
    "set_joint_position",
]

GRAVITY_M_S2 = 9.81


class ArmPinocchioModel:
    """Pinocchio model of an arm group (module docstring).

    Args:
        urdf_path: The URDF.
        joints: The arm's joints, base to tip (the order of q everywhere here).
        tool_frame: The tool frame (a link or joint name of the URDF).
        locked_positions: Positions [rad or m] of the other movable joints (0 when not given).
        urdf_xml: URDF text to build from instead of the file (a payload written into it).
        damping: Viscous damping B of each joint [N·m·s/rad] (None: none).

    Raises:
        ModelError: The URDF cannot be parsed, lacks a joint or the tool frame.
    """

    def __init__(
        self,
        urdf_path: str | Path,
        joints: Sequence[str],
        tool_frame: str,
        locked_positions: Mapping[str, float] | None = None,
        *,
        urdf_xml: str | None = None,
        damping: Sequence[float] | None = None,
    ) -> None:
        try:
            full = (
                pin.buildModelFromXML(urdf_xml)
                if urdf_xml is not None
                else pin.buildModelFromUrdf(str(urdf_path))
            )
        except (RuntimeError, ValueError) as exc:
            raise ModelError(
                f"cannot build a Pinocchio model of {urdf_path}: {exc}",
                hint="check the URDF (mobman robot inspect FILE.urdf)",
                urdf_path=str(urdf_path),
            ) from exc
        names = list(full.names)
        missing = [j for j in joints if j not in names]
        if missing:
            raise ModelError(
                f"URDF {urdf_path} has no movable joints {missing}",
                hint="name the arm's joints as the URDF does",
                joints=tuple(joints),
            )
        model = reduced_model(full, joints, locked_positions or {})
        if not model.existFrame(tool_frame):
            raise ModelError(
                f"URDF {urdf_path} has no frame '{tool_frame}'",
                hint="give the arm group's tool_frame as a link or joint name of the URDF",
                tool_frame=tool_frame,
            )
        model.gravity = pin.Motion(np.array([0.0, 0.0, -GRAVITY_M_S2, 0.0, 0.0, 0.0]))
        self.model: pin.Model = model
        self.data: pin.Data = model.createData()
        self.joints: tuple[str, ...] = tuple(joints)
        self.tool_frame_id: int = model.getFrameId(tool_frame)
        self.n = len(joints)
        model_names = list(model.names)[1:]
        order = [model_names.index(j) for j in joints]
        #: q of this object (robot-file order) → Pinocchio's velocity order: v_pin = v[perm_inv]
        self._identity = order == list(range(self.n))
        self._to_pin = np.argsort(np.array(order))  # pin slot i ← our index _to_pin[i]
        self._from_pin = np.array(order)  # our index k ← pin slot order[k]
        self._unbounded = model.nq != model.nv
        self._lower = np.tril_indices(self.n, -1)
        b = np.zeros(self.n) if damping is None else np.asarray(damping, dtype=np.float64)
        if b.shape != (self.n,) or not np.all(np.isfinite(b)) or np.any(b < 0.0):
            raise ModelError(
                f"damping {damping} is not {self.n} finite values >= 0",
                hint="give one viscous damping [N·m·s/rad] per arm joint",
            )
        #: B [N·m·s/rad] per joint (None when every joint has none: nothing is added)
        self.damping: NDArray[np.float64] | None = b if np.any(b > 0.0) else None

    # ------------------------------------------------------------------ conversions
    def _v(self, x: ArrayLike) -> NDArray[np.float64]:
        a = np.asarray(x, dtype=float)
        return a if self._identity else a[self._to_pin]

    def _q(self, q: ArrayLike) -> NDArray[np.float64]:
        v = self._v(q)
        if not self._unbounded:
            return v
        out = np.empty(self.model.nq)
        for jid in range(1, self.model.njoints):
            j = self.model.joints[jid]
            if j.nq == 2:
                out[j.idx_q], out[j.idx_q + 1] = math.cos(v[j.idx_v]), math.sin(v[j.idx_v])
            else:
                out[j.idx_q] = v[j.idx_v]
        return out

    def _out(self, tau: NDArray[np.float64]) -> NDArray[np.float64]:
        return tau if self._identity else tau[self._from_pin]

    # ------------------------------------------------------------------ dynamics
    def mass_matrix(self, q: ArrayLike) -> NDArray[np.float64]:
        """M(q) [kg·m²] (CRBA, both triangles filled), (n, n)."""
        mass = pin.crba(self.model, self.data, self._q(q))
        mass[self._lower] = mass.T[self._lower]
        if not self._identity:
            mass = mass[np.ix_(self._from_pin, self._from_pin)]
        return cast("NDArray[np.float64]", mass)

    def nonlinear_effects(self, q: ArrayLike, qd: ArrayLike) -> NDArray[np.float64]:
        """h(q, q̇) + g(q) + B q̇ [N·m], (n,)."""
        out = self._out(pin.nonLinearEffects(self.model, self.data, self._q(q), self._v(qd)))
        return out if self.damping is None else out + self.damping * np.asarray(qd, dtype=float)

    def coriolis_centrifugal(self, q: ArrayLike, qd: ArrayLike) -> NDArray[np.float64]:
        """h(q, q̇) = C(q, q̇) q̇ [N·m] without gravity, (n,)."""
        qp = self._q(q)
        return self._out(
            pin.nonLinearEffects(self.model, self.data, qp, self._v(qd))
            - pin.computeGeneralizedGravity(self.model, self.data, qp)
        )

    def gravity(self, q: ArrayLike) -> NDArray[np.float64]:
        """g(q) [N·m]: the torques that hold the arm still, (n,)."""
        return self._out(pin.computeGeneralizedGravity(self.model, self.data, self._q(q)))

    def rnea(self, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike) -> NDArray[np.float64]:
        """Inverse dynamics τ = M q̈ + h + g + B q̇ [N·m] (recursive Newton–Euler), (n,)."""
        out = self._out(pin.rnea(self.model, self.data, self._q(q), self._v(qd), self._v(qdd)))
        return out if self.damping is None else out + self.damping * np.asarray(qd, dtype=float)

    # ------------------------------------------------------------------ kinematics
    def tool_pose_in_root(self, q: ArrayLike) -> NDArray[np.float64]:
        """Tool pose in the URDF's root frame, 4×4."""
        pin.framesForwardKinematics(self.model, self.data, self._q(q))
        return cast("NDArray[np.float64]", self.data.oMf[self.tool_frame_id].homogeneous)

    def frame_pose_in_root(self, frame: str, q: ArrayLike) -> NDArray[np.float64]:
        """Pose of any URDF frame (link or joint name) in the root frame, 4×4.

        Raises:
            ModelError: No such frame.
        """
        if not self.model.existFrame(frame):
            raise ModelError(
                f"no frame '{frame}' in the arm model", hint="use a link name of the URDF"
            )
        pin.framesForwardKinematics(self.model, self.data, self._q(q))
        return cast("NDArray[np.float64]", self.data.oMf[self.model.getFrameId(frame)].homogeneous)

    def tool_jacobian(
        self, q: ArrayLike, reference: pin.ReferenceFrame = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    ) -> NDArray[np.float64]:
        """Tool frame Jacobian, rows (v, ω), columns the arm's joints, (6, n)."""
        jac = pin.computeFrameJacobian(
            self.model, self.data, self._q(q), self.tool_frame_id, reference
        )
        return cast("NDArray[np.float64]", jac if self._identity else jac[:, self._from_pin])


def set_joint_position(model: pin.Model, q: NDArray[np.float64], jid: int, value: float) -> None:
    """Write joint ``jid``'s position ``value`` [rad or m] into the configuration ``q``.

    An unbounded revolute joint (nq 2) takes (cos, sin); joints with more coordinates are left.
    """
    j = model.joints[jid]
    if j.nq == 2 and j.nv == 1:
        q[j.idx_q], q[j.idx_q + 1] = math.cos(value), math.sin(value)
    elif j.nq == 1:
        q[j.idx_q] = value


def configuration(model: pin.Model, positions: Mapping[str, float]) -> NDArray[np.float64]:
    """The configuration of ``model`` with its joints at ``positions`` (neutral where not given)."""
    q = pin.neutral(model)
    for jid in range(1, model.njoints):
        set_joint_position(model, q, jid, float(positions.get(model.names[jid], 0.0)))
    return cast("NDArray[np.float64]", q)


def reduced_model(
    full: pin.Model, free: Sequence[str] | set[str], locked: Mapping[str, float], first: int = 1
) -> pin.Model:
    """``full`` with every joint from index ``first`` on that is not in ``free`` locked.

    Each locked joint stands at ``locked[name]`` (0 when not given); ``full`` itself when
    nothing is locked (``first`` 2 skips a root joint such as a planar base's).
    """
    names = list(full.names)
    lock_ids = [full.getJointId(n) for n in names[first:] if n not in free]
    if not lock_ids:
        return full
    q_ref = pin.neutral(full)
    for jid in lock_ids:
        set_joint_position(full, q_ref, jid, float(locked.get(names[jid], 0.0)))
    return pin.buildReducedModel(full, lock_ids, q_ref)
