"""Forward kinematics of a URDF's joint tree.

Each joint's parent→child transform at a joint position, and every link's pose in the root link, for
any URDF of ``robots/``.

A URDF joint places its child link in its parent link as ``T_child_in_parent(q) =
T_origin · M(q)``: ``T_origin`` is the ``<origin xyz rpy>`` (rpy = fixed-axis roll about x, then
pitch about y, then yaw about z, i.e. ``R = Rz(yaw) Ry(pitch) Rx(roll)``), and ``M(q)`` the
motion about or along the ``<axis>`` (expressed in the joint frame = the child frame): a rotation
by q [rad] for ``revolute``/``continuous``, a translation by q [m] for ``prismatic``, the identity
for ``fixed``. This is what the viewers need (one Foxglove ``FrameTransform`` per joint) and
what PyBullet and Pinocchio compute from the same file; ``tests/test_models_urdf_kinematics.py``
checks it against :func:`mobman.models.wam.forward_kinematics` (the thesis's DH model).

Pure numpy and the standard library's ``xml.etree``.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mobman.errors import ModelError

__all__ = [
    "UrdfJoint",
    "UrdfKinematics",
    "rotation_of_rpy",
    "rotation_about_axis",
    "quaternion_xyzw",
    "pose_from_position_quaternion",
]

#: Joint types this module moves; ``floating`` and ``planar`` joints are refused.
MOVABLE_TYPES = ("revolute", "continuous", "prismatic")
SUPPORTED_TYPES = (*MOVABLE_TYPES, "fixed")


def rotation_of_rpy(roll_rad: float, pitch_rad: float, yaw_rad: float) -> NDArray[np.float64]:
    """URDF rpy rotation ``Rz(yaw) · Ry(pitch) · Rx(roll)`` (3×3)."""
    cr, sr = math.cos(roll_rad), math.sin(roll_rad)
    cp, sp = math.cos(pitch_rad), math.sin(pitch_rad)
    cy, sy = math.cos(yaw_rad), math.sin(yaw_rad)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def rotation_about_axis(axis: ArrayLike, angle_rad: float) -> NDArray[np.float64]:
    """Rotation by ``angle_rad`` about the unit vector ``axis`` (Rodrigues), 3×3."""
    x, y, z = np.asarray(axis, dtype=float)
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    t = 1.0 - c
    return np.array(
        [
            [c + x * x * t, x * y * t - z * s, x * z * t + y * s],
            [y * x * t + z * s, c + y * y * t, y * z * t - x * s],
            [z * x * t - y * s, z * y * t + x * s, c + z * z * t],
        ]
    )


def pose_from_position_quaternion(
    position_m: Sequence[float], quaternion_xyzw: Sequence[float]
) -> NDArray[np.float64]:
    """4x4 homogeneous transform from a position [m] and a quaternion (x, y, z, w), normalised.

    The inverse of :func:`quaternion_xyzw` for the rotation.
    """
    x, y, z, w = np.asarray(quaternion_xyzw, dtype=np.float64) / np.linalg.norm(quaternion_xyzw)
    t = np.eye(4)
    t[:3, :3] = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ]
    t[:3, 3] = position_m
    return t


def quaternion_xyzw(rotation: ArrayLike) -> NDArray[np.float64]:
    """Unit quaternion (x, y, z, w), w ≥ 0, of a 3×3 rotation matrix (Shepperd's method)."""
    r = np.asarray(rotation, dtype=float)
    trace = r[0, 0] + r[1, 1] + r[2, 2]
    if trace > 0.0:
        s = 2.0 * math.sqrt(1.0 + trace)
        q = np.array(
            [(r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s, 0.25 * s]
        )
    elif r[0, 0] >= r[1, 1] and r[0, 0] >= r[2, 2]:
        s = 2.0 * math.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2])
        q = np.array(
            [0.25 * s, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s, (r[2, 1] - r[1, 2]) / s]
        )
    elif r[1, 1] >= r[2, 2]:
        s = 2.0 * math.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2])
        q = np.array(
            [(r[0, 1] + r[1, 0]) / s, 0.25 * s, (r[1, 2] + r[2, 1]) / s, (r[0, 2] - r[2, 0]) / s]
        )
    else:
        s = 2.0 * math.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1])
        q = np.array(
            [(r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, 0.25 * s, (r[1, 0] - r[0, 1]) / s]
        )
    q /= np.linalg.norm(q)
    return -q if q[3] < 0.0 else q


def _floats(text: str | None, default: str, what: str) -> list[float]:
    try:
        values = [float(v) for v in (text or default).split()]
    except ValueError:
        values = []
    if len(values) != 3:
        raise ModelError(
            f"bad URDF {what} {text!r}", hint="write three numbers separated by spaces"
        )
    return values


@dataclass(frozen=True)
class UrdfJoint:
    """One URDF joint.

    Attributes:
        name: Joint name (what a JointState carries).
        kind: ``revolute``, ``continuous``, ``prismatic`` or ``fixed``.
        parent_link: Parent link name.
        child_link: Child link name.
        transform_origin_in_parent: 4×4 pose of the joint frame (= the child link at q = 0) in
            the parent link frame [m].
        axis_in_child: Unit motion axis in the joint frame (3,).
    """

    name: str
    kind: str
    parent_link: str
    child_link: str
    transform_origin_in_parent: NDArray[np.float64]
    axis_in_child: NDArray[np.float64]

    @property
    def movable(self) -> bool:
        """Whether a position moves it (revolute, continuous, prismatic)."""
        return self.kind in MOVABLE_TYPES

    def transform_child_in_parent(self, position: float = 0.0) -> NDArray[np.float64]:
        """4×4 pose of the child link in the parent link at joint ``position`` [rad or m]."""
        if self.kind == "fixed" or position == 0.0:
            return self.transform_origin_in_parent.copy()
        motion = np.eye(4)
        if self.kind == "prismatic":
            motion[:3, 3] = self.axis_in_child * position
        else:
            motion[:3, :3] = rotation_about_axis(self.axis_in_child, position)
        return self.transform_origin_in_parent @ motion


class UrdfKinematics:
    """The joint tree of a URDF.

    Args:
        urdf_xml: URDF text.
        source: Where it came from (for error messages).

    Raises:
        ModelError: The text is not a URDF tree of supported joints (one root, no loops).
    """

    def __init__(self, urdf_xml: str, *, source: str = "<urdf text>") -> None:
        try:
            root = ET.fromstring(urdf_xml)
        except ET.ParseError as exc:
            raise ModelError(
                f"cannot parse URDF {source}: {exc}", hint="pass a valid URDF file"
            ) from exc
        self.source = source
        self.urdf_xml = urdf_xml
        self.robot_name = root.get("name", "")
        self.links: tuple[str, ...] = tuple(link.get("name", "") for link in root.findall("link"))
        joints: list[UrdfJoint] = []
        for element in root.findall("joint"):
            name = element.get("name", "")
            kind = element.get("type", "")
            if kind not in SUPPORTED_TYPES:
                raise ModelError(
                    f"URDF {source}: joint {name!r} has type {kind!r}",
                    hint=f"use one of {', '.join(SUPPORTED_TYPES)} (floating/planar bases come from ground truth)",
                )
            parent, child = element.find("parent"), element.find("child")
            if parent is None or child is None:
                raise ModelError(
                    f"URDF {source}: joint {name!r} lacks <parent> or <child>", hint="fix the URDF"
                )
            origin = element.find("origin")
            transform = np.eye(4)
            if origin is not None:
                transform[:3, :3] = rotation_of_rpy(*_floats(origin.get("rpy"), "0 0 0", "rpy"))
                transform[:3, 3] = _floats(origin.get("xyz"), "0 0 0", "xyz")
            axis_element = element.find("axis")
            axis = np.array(
                _floats(
                    axis_element.get("xyz") if axis_element is not None else None, "1 0 0", "axis"
                )
            )
            norm = float(np.linalg.norm(axis))
            if kind in MOVABLE_TYPES and norm == 0.0:
                raise ModelError(
                    f"URDF {source}: joint {name!r} has a zero axis",
                    hint="give <axis xyz> a direction",
                )
            joints.append(
                UrdfJoint(
                    name,
                    kind,
                    parent.get("link", ""),
                    child.get("link", ""),
                    transform,
                    axis / norm if norm else axis,
                )
            )
        children = [j.child_link for j in joints]
        if len(set(children)) != len(children):
            raise ModelError(
                f"URDF {source}: a link has two parent joints", hint="a URDF must be a tree"
            )
        roots = [link for link in self.links if link not in set(children)]
        if len(roots) != 1:
            raise ModelError(
                f"URDF {source}: {len(roots)} root links {roots}",
                hint="a URDF must have one root link",
            )
        self.root_link: str = roots[0]
        self.joints: tuple[UrdfJoint, ...] = tuple(joints)
        self.joint_by_name: dict[str, UrdfJoint] = {j.name: j for j in joints}
        self.joint_by_child: dict[str, UrdfJoint] = {j.child_link: j for j in joints}
        self.movable_joint_names: tuple[str, ...] = tuple(j.name for j in joints if j.movable)
        self._root_element = root

    @classmethod
    def from_file(cls, path: str | Path) -> UrdfKinematics:
        """Read a URDF file.

        Raises:
            ModelError: It cannot be read or is not a supported URDF.
        """
        try:
            text = Path(path).read_text()
        except OSError as exc:
            raise ModelError(
                f"cannot read URDF {path}: {exc}",
                hint="pass an existing .urdf file (robots/*.urdf)",
            ) from exc
        return cls(text, source=str(path))

    def transforms_child_in_parent(
        self, positions: Mapping[str, float], joint_names: Sequence[str] | None = None
    ) -> list[tuple[UrdfJoint, NDArray[np.float64]]]:
        """Each joint's child-link pose in its parent link.

        Args:
            positions: Joint positions by name [rad or m]; a movable joint missing from it is at 0.
            joint_names: Which joints (default: all, in file order).

        Returns:
            (joint, 4×4 ``T_child_in_parent``) per joint.
        """
        joints = (
            self.joints if joint_names is None else [self.joint_by_name[n] for n in joint_names]
        )
        return [(j, j.transform_child_in_parent(float(positions.get(j.name, 0.0)))) for j in joints]

    def link_poses_in_root(self, positions: Mapping[str, float]) -> dict[str, NDArray[np.float64]]:
        """Every link's 4×4 pose in the root link (the root's is the identity).

        Args:
            positions: Joint positions by name [rad or m]; missing movable joints are at 0.
        """
        local = {
            j.child_link: (j.parent_link, t) for j, t in self.transforms_child_in_parent(positions)
        }
        poses: dict[str, NDArray[np.float64]] = {self.root_link: np.eye(4)}

        def pose_of(link: str) -> NDArray[np.float64]:
            found = poses.get(link)
            if found is None:
                parent, transform = local[link]
                found = poses[link] = pose_of(parent) @ transform
            return found

        for link in self.links:
            pose_of(link)
        return poses

    def chain(self, tip_link: str, base_link: str | None = None) -> list[UrdfJoint]:
        """The joints from ``base_link`` (default the root) down to ``tip_link``, base first.

        Raises:
            ModelError: ``tip_link`` is not below ``base_link``.
        """
        base = base_link or self.root_link
        out: list[UrdfJoint] = []
        link = tip_link
        while link != base:
            joint = self.joint_by_child.get(link)
            if joint is None:
                raise ModelError(
                    f"link {tip_link!r} is not below {base!r} in {self.source}",
                    hint="name links of this URDF",
                )
            out.append(joint)
            link = joint.parent_link
        return out[::-1]

    def base_height_m(self) -> float:
        """Height of the root link above a flat floor [m] when the drive wheels touch it.

        A non-castor ``continuous`` wheel joint's child cylinder radius minus the joint's z in its
        parent (0 for a URDF without wheels, e.g. the fixed-base arm). Ground-truth base poses are
        planar (x, y, θ); this is their z.
        """
        cylinders = {}
        for link in self._root_element.findall("link"):
            cylinder = link.find("collision/geometry/cylinder")
            if cylinder is None:
                cylinder = link.find("visual/geometry/cylinder")
            if cylinder is not None:
                cylinders[link.get("name", "")] = float(cylinder.get("radius", "0"))
        for joint in self.joints:
            if joint.kind == "continuous" and "wheel" in joint.name and "castor" not in joint.name:
                radius = cylinders.get(joint.child_link)
                if radius is not None and joint.parent_link == self.root_link:
                    return radius - float(joint.transform_origin_in_parent[2, 3])
        return 0.0
