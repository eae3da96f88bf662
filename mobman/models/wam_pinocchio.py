"""The WAM's rigid-body dynamics and kinematics from ``robots/wam.urdf`` with Pinocchio.

This is what the controllers evaluate at 1 kHz. The URDF root is ``wam_mount``; Pinocchio's world
frame is therefore the mount frame, and ``wam_link_base`` (= DH frame 0, the shoulder) sits at
:data:`mobman.models.wam.T_SHOULDER_IN_MOUNT` with the same orientation, so gravity
(0, 0, −9.81) m/s² is the same vector in both. Same conventions as :mod:`mobman.models.wam`:
τ = M(q) q̈ + h(q, q̇) + g(q), with M = D, h the Coriolis/centrifugal torques and g = c (eq. 186).

Each method runs one Pinocchio algorithm on this object's pre-allocated ``pin.Data``; the arrays
returned are fresh (Pinocchio's bindings copy out of ``Data``), so callers may keep them.
"""

from __future__ import annotations

from pathlib import Path
from typing import cast

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from mobman import ROBOTS_DIR
from mobman.errors import ModelError
from mobman.models.dh import invert_transform
from mobman.models.wam import GRAVITY_IN_SHOULDER_M_S2, JOINT_NAMES, N_JOINTS, T_SHOULDER_IN_MOUNT

__all__ = ["WAM_URDF_PATH", "WamPinocchioModel"]

WAM_URDF_PATH: Path = ROBOTS_DIR / "wam.urdf"
_T_MOUNT_IN_SHOULDER = invert_transform(T_SHOULDER_IN_MOUNT)


class WamPinocchioModel:
    """Pinocchio model of the fixed-base WAM (7 revolute joints, world = mount frame).

    Args:
        urdf_path: URDF file to load (default ``robots/wam.urdf``); ignored if ``urdf_xml`` is given.
        urdf_xml: URDF text to build from instead of a file (``pin.buildModelFromXML``).
        tool_frame: Name of the tool link (DH frame 7).

    Raises:
        ModelError: The URDF cannot be parsed or lacks the WAM joints or the tool frame.
    """

    def __init__(
        self,
        urdf_path: str | Path = WAM_URDF_PATH,
        *,
        urdf_xml: str | None = None,
        tool_frame: str = "wam_tool",
    ) -> None:
        try:
            if urdf_xml is not None:
                model = pin.buildModelFromXML(urdf_xml)
            else:
                model = pin.buildModelFromUrdf(str(urdf_path))
        except (RuntimeError, ValueError) as exc:
            raise ModelError(
                f"cannot build the WAM Pinocchio model: {exc}",
                hint="regenerate it with python mobman/data/robots/make_wam_urdf.py",
                urdf_path=str(urdf_path),
            ) from exc
        names = tuple(model.names[1:])
        if names != JOINT_NAMES or model.nq != N_JOINTS or model.nv != N_JOINTS:
            raise ModelError(
                f"URDF joints {names} are not the WAM's {JOINT_NAMES}",
                hint="load robots/wam.urdf (a fixed-base arm with wam_joint_1..7 in order)",
                joints=names,
            )
        if not model.existFrame(tool_frame):
            raise ModelError(
                f"URDF has no frame '{tool_frame}'",
                hint="pass tool_frame= the name of the tool link",
                tool_frame=tool_frame,
            )
        model.gravity = pin.Motion(np.concatenate([GRAVITY_IN_SHOULDER_M_S2, np.zeros(3)]))
        self.model: pin.Model = model
        self.data: pin.Data = model.createData()
        self.tool_frame_id: int = model.getFrameId(tool_frame)
        self.shoulder_frame_id: int = model.getFrameId("wam_link_base")
        self._lower = np.tril_indices(N_JOINTS, -1)

    # ------------------------------------------------------------------ dynamics
    def mass_matrix(self, q: ArrayLike) -> NDArray[np.float64]:
        """Joint-space inertia matrix M(q) [kg·m²] (CRBA, both triangles filled), shape (7, 7)."""
        mass = pin.crba(self.model, self.data, np.asarray(q, dtype=float))
        mass[self._lower] = mass.T[self._lower]
        return cast("NDArray[np.float64]", mass)

    def nonlinear_effects(self, q: ArrayLike, qd: ArrayLike) -> NDArray[np.float64]:
        """h(q, q̇) + g(q) [N·m]: Coriolis, centrifugal and gravity torques, shape (7,)."""
        return cast(
            "NDArray[np.float64]",
            pin.nonLinearEffects(
                self.model, self.data, np.asarray(q, dtype=float), np.asarray(qd, dtype=float)
            ),
        )

    def coriolis_centrifugal(self, q: ArrayLike, qd: ArrayLike) -> NDArray[np.float64]:
        """h(q, q̇) = C(q, q̇) q̇ [N·m] without gravity (eq. 188's h), shape (7,)."""
        q = np.asarray(q, dtype=float)
        qd = np.asarray(qd, dtype=float)
        return cast(
            "NDArray[np.float64]",
            pin.nonLinearEffects(self.model, self.data, q, qd)
            - pin.computeGeneralizedGravity(self.model, self.data, q),
        )

    def gravity(self, q: ArrayLike) -> NDArray[np.float64]:
        """Gravity torques g(q) [N·m] (eq. 189's c): the torques that hold the arm still, shape (7,)."""
        return cast(
            "NDArray[np.float64]",
            pin.computeGeneralizedGravity(self.model, self.data, np.asarray(q, dtype=float)),
        )

    def rnea(self, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike) -> NDArray[np.float64]:
        """Inverse dynamics τ = M q̈ + h + g [N·m] (recursive Newton–Euler), shape (7,)."""
        return cast(
            "NDArray[np.float64]",
            pin.rnea(
                self.model,
                self.data,
                np.asarray(q, dtype=float),
                np.asarray(qd, dtype=float),
                np.asarray(qdd, dtype=float),
            ),
        )

    def coriolis_matrix(self, q: ArrayLike, qd: ArrayLike) -> NDArray[np.float64]:
        """Coriolis matrix C(q, q̇) with h = C q̇ and Ṁ − 2C skew-symmetric, shape (7, 7)."""
        return cast(
            "NDArray[np.float64]",
            pin.computeCoriolisMatrix(
                self.model, self.data, np.asarray(q, dtype=float), np.asarray(qd, dtype=float)
            ),
        )

    # ------------------------------------------------------------------ kinematics
    def tool_pose_in_mount(self, q: ArrayLike) -> NDArray[np.float64]:
        """Tool (DH frame 7) pose in the mount frame, 4×4 homogeneous transform."""
        pin.framesForwardKinematics(self.model, self.data, np.asarray(q, dtype=float))
        return cast("NDArray[np.float64]", self.data.oMf[self.tool_frame_id].homogeneous)

    def tool_pose_in_shoulder(self, q: ArrayLike) -> NDArray[np.float64]:
        """Tool pose in the shoulder frame 0 (comparable with :func:`mobman.models.wam.forward_kinematics`)."""
        return _T_MOUNT_IN_SHOULDER @ self.tool_pose_in_mount(q)

    def frame_pose_in_mount(self, frame: str, q: ArrayLike) -> NDArray[np.float64]:
        """Pose of any URDF frame (link or joint name) in the mount frame, 4×4."""
        if not self.model.existFrame(frame):
            raise ModelError(
                f"no frame '{frame}' in the WAM model", hint="use a link name of robots/wam.urdf"
            )
        pin.framesForwardKinematics(self.model, self.data, np.asarray(q, dtype=float))
        return cast("NDArray[np.float64]", self.data.oMf[self.model.getFrameId(frame)].homogeneous)

    def tool_jacobian(
        self, q: ArrayLike, reference: pin.ReferenceFrame = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    ) -> NDArray[np.float64]:
        """Tool frame Jacobian, rows (v, ω), shape (6, 7).

        Args:
            q: Joint angles (7,) [rad].
            reference: ``LOCAL_WORLD_ALIGNED`` (default: velocity of the tool origin, mount/shoulder
                axes), ``LOCAL`` (tool axes) or ``WORLD`` (spatial, at the mount origin).
        """
        return cast(
            "NDArray[np.float64]",
            pin.computeFrameJacobian(
                self.model, self.data, np.asarray(q, dtype=float), self.tool_frame_id, reference
            ),
        )
