"""Per-link ``foxglove.FrameTransform`` messages from the stack's joint states and ground truth.

At a viewer's rate, so Foxglove's 3D panel moves the URDF's links (recordings and the live server).

For a URDF (default ``robots/twil_wam.urdf``) a :class:`LinkFrameStream` turns

- a ``JointState`` of robot R into one transform per URDF joint that belongs to R (its name
  starts with ``R_``, the simulator's rule, e.g. ``wam_joint_3`` → ``wam``): the joint's
  parent link → child link at the state's position (fixed joints too);
- a ground-truth ``BasePose`` (frame ``world``) of R into ``world`` → R's root link (planar x, y,
  θ, z = :meth:`~mobman.models.urdf_kinematics.UrdfKinematics.base_height_m`);
- for a fixed-base URDF (``fixed_base=True``, the ``wam`` world: the arm's mount at the world
  origin) also ``world`` → root link (identity) with each state of the root's robot.

Each source (a robot's states, a robot's ground truth) is thinned to at most ``rate_hz``
[Hz] of *simulation time*: the first message at or after each multiple of the period is turned
into transforms, all stamped with that message's ``stamp_ns``; the others give nothing. Robots of
copies ≥ 2 (``twil_2`` …) name no URDF joint and give nothing.

The maths is :mod:`mobman.models.urdf_kinematics`; the JSON is :func:`mobman.viz.foxglove.link_transform`.

In Foxglove, the 3D panel picks the transforms up by itself (display frame ``world``); the robot's
geometry comes from the URDF: recordings carry it on ``/robot_description`` (``std_msgs/String``,
once per file part) and as the attachment ``robots/<world>.urdf``, the live server
(``mobman view --foxglove``) on the same topic, as the ``/robot_description`` parameter and as the
asset ``package://mobman/robots/<world>.urdf``. Add it with the 3D panel's *Custom layers → URDF*,
source *Topic* ``/robot_description`` (or *URL* ``package://mobman/robots/twil_wam.urdf`` live,
or the file ``robots/twil_wam.urdf``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mobman import ROBOTS_DIR
from mobman.errors import ConfigError
from mobman.models.urdf_kinematics import UrdfJoint, UrdfKinematics, quaternion_xyzw
from mobman.msgs import BasePose, JointState
from mobman.viz import foxglove

#: Default transform rate [Hz]: enough for a smooth 3D view, ~1/33 of the 1 kHz states.
DEFAULT_RATE_HZ = 30.0
#: Frame the ground truth is expressed in.
WORLD_FRAME = "world"
#: World name → (URDF file in robots/, fixed base at the world origin), as the simulator loads them.
WORLD_URDFS: dict[str, tuple[str, bool]] = {
    "twil": ("twil.urdf", False),
    "wam": ("wam.urdf", True),
    "twil_wam": ("twil_wam.urdf", False),
}


def link_topic(key_expr: str) -> str:
    """MCAP / WebSocket topic of the link transforms derived from ``key_expr``.

    ``foxglove/links/<key>/tf``: it does not end like the key, so a match on a key's end finds only
    the key.
    """
    return f"foxglove/links/{key_expr}/tf"


@dataclass(frozen=True, slots=True)
class LinkTransform:
    """One encoded ``foxglove.FrameTransform``.

    Attributes:
        stamp_ns: Its timestamp [ns] (the source message's ``stamp_ns``).
        parent_frame: Parent frame.
        child_frame: Child frame.
        payload: JSON bytes.
    """

    stamp_ns: int
    parent_frame: str
    child_frame: str
    payload: bytes


def world_urdf(world: str) -> tuple[Path, bool]:
    """(URDF path, fixed base) of a simulator world.

    Raises:
        ConfigError: Unknown world.
    """
    try:
        name, fixed = WORLD_URDFS[world]
    except KeyError:
        raise ConfigError("world", " or ".join(WORLD_URDFS), world) from None
    return ROBOTS_DIR / name, fixed


class LinkFrameStream:
    """Turns joint states and ground truth into per-link FrameTransforms at ``rate_hz``.

    Args:
        kinematics: The URDF's joint tree.
        rate_hz: Transforms per second of simulation time, per source (> 0).
        fixed_base: The root link stands at the world origin (no ground truth moves it).

    Raises:
        ConfigError: ``rate_hz`` is not positive.
    """

    def __init__(
        self,
        kinematics: UrdfKinematics,
        *,
        rate_hz: float = DEFAULT_RATE_HZ,
        fixed_base: bool = False,
    ) -> None:
        if not rate_hz > 0.0:
            raise ConfigError("rate_hz", "a rate > 0 [Hz]", rate_hz)
        self.kinematics = kinematics
        self.rate_hz = rate_hz
        self.period_ns = max(1, round(1e9 / rate_hz))
        self.fixed_base = fixed_base
        self.base_height_m = kinematics.base_height_m()
        self._due_ns: dict[tuple[str, str], int] = {}
        self._joints_of: dict[str, tuple[UrdfJoint, ...]] = {}
        # fixed joints never move: their messages' bodies are computed once
        self._fixed: dict[str, tuple[list[float], list[float]]] = {}
        # a moving joint's origin, once: (prismatic?, origin translation, origin rotation as a
        # quaternion and as rows, unit axis in the child frame)
        self._moving: dict[str, _MovingJoint] = {}
        for joint in kinematics.joints:
            t = joint.transform_origin_in_parent
            if not joint.movable:
                self._fixed[joint.name] = (t[:3, 3].tolist(), quaternion_xyzw(t[:3, :3]).tolist())
            else:
                axis = joint.axis_in_child / np.linalg.norm(joint.axis_in_child)
                self._moving[joint.name] = (
                    joint.kind == "prismatic",
                    tuple(t[:3, 3].tolist()),
                    tuple(quaternion_xyzw(t[:3, :3]).tolist()),
                    tuple(tuple(row) for row in t[:3, :3].tolist()),
                    tuple(axis.tolist()),
                )

    @classmethod
    def for_world(
        cls,
        world: str = "twil_wam",
        *,
        urdf: str | Path | None = None,
        rate_hz: float = DEFAULT_RATE_HZ,
    ) -> LinkFrameStream:
        """The stream of a simulator world (its URDF and base), or of another ``urdf``."""
        path, fixed = world_urdf(world)
        return cls(UrdfKinematics.from_file(urdf or path), rate_hz=rate_hz, fixed_base=fixed)

    def joints_of(self, robot: str) -> tuple[UrdfJoint, ...]:
        """The URDF joints whose transforms a JointState of ``robot`` gives (name prefix ``robot_``)."""
        joints = self._joints_of.get(robot)
        if joints is None:
            prefix = robot + "_"
            joints = self._joints_of[robot] = tuple(
                j for j in self.kinematics.joints if j.name.startswith(prefix)
            )
        return joints

    def _due(self, source: tuple[str, str], stamp_ns: int) -> bool:
        due = self._due_ns.get(source)
        if due is not None and stamp_ns < due:
            return False
        self._due_ns[source] = (stamp_ns // self.period_ns + 1) * self.period_ns
        return True

    def add(self, message: object) -> list[LinkTransform]:
        """The transforms ``message`` gives now (empty when it is not due, or of another type)."""
        if isinstance(message, JointState):
            joints = self.joints_of(message.robot)
            if not joints or not self._due(("joint_states", message.robot), message.stamp_ns):
                return []
            return self._joint_transforms(message, joints)
        if isinstance(message, BasePose) and message.frame == WORLD_FRAME:
            if not self.joints_of(message.robot) or not self._due(
                ("ground_truth", message.robot), message.stamp_ns
            ):
                return []
            return [self.base_transform(message)]
        return []

    def base_transform(self, pose: BasePose) -> LinkTransform:
        """``world`` → root link from a planar ground-truth pose (z = the base height)."""
        half = 0.5 * pose.theta_rad
        rotation = (0.0, 0.0, float(np.sin(half)), float(np.cos(half)))
        root = self.kinematics.root_link
        payload = foxglove.link_transform(
            pose.stamp_ns, WORLD_FRAME, root, (pose.x_m, pose.y_m, self.base_height_m), rotation
        )
        return LinkTransform(pose.stamp_ns, WORLD_FRAME, root, payload)

    def _joint_transforms(
        self, state: JointState, joints: tuple[UrdfJoint, ...]
    ) -> list[LinkTransform]:
        stamp = state.stamp_ns
        positions = dict(zip(state.names, state.position))
        out: list[LinkTransform] = []
        if self.fixed_base and self.kinematics.root_link.startswith(state.robot + "_"):
            root = self.kinematics.root_link
            out.append(
                LinkTransform(
                    stamp,
                    WORLD_FRAME,
                    root,
                    foxglove.link_transform(
                        stamp, WORLD_FRAME, root, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0)
                    ),
                )
            )
        encode = foxglove.link_transform
        for joint in joints:
            fixed = self._fixed.get(joint.name)
            translation: Sequence[float]
            rotation: Sequence[float]
            if fixed is not None:
                translation, rotation = fixed
            else:
                translation, rotation = _child_in_parent(
                    self._moving[joint.name], float(positions.get(joint.name, 0.0))
                )
            out.append(
                LinkTransform(
                    stamp,
                    joint.parent_link,
                    joint.child_link,
                    encode(stamp, joint.parent_link, joint.child_link, translation, rotation),
                )
            )
        return out


_MovingJoint = tuple[
    bool,
    tuple[float, ...],
    tuple[float, ...],
    tuple[tuple[float, ...], ...],
    tuple[float, ...],
]


def _child_in_parent(
    joint: _MovingJoint, position: float
) -> tuple[tuple[float, ...], tuple[float, float, float, float]]:
    """Translation [m] and quaternion (x, y, z, w) of a moving joint's child in its parent.

    The origin's transform composed with the joint's motion, as
    :meth:`UrdfJoint.transform_child_in_parent`, in scalar arithmetic (no 4×4 products: the
    recorder computes this for every moving link at the transforms' rate).
    """
    prismatic, origin, (ox, oy, oz, ow), rows, (ax, ay, az) = joint
    if prismatic:
        d = (ax * position, ay * position, az * position)
        translation = tuple(
            o + r[0] * d[0] + r[1] * d[1] + r[2] * d[2] for o, r in zip(origin, rows)
        )
        return translation, (ox, oy, oz, ow)
    half = 0.5 * position
    s, c = math.sin(half), math.cos(half)
    mx, my, mz, mw = ax * s, ay * s, az * s, c
    # origin ⊗ motion (Hamilton product, xyzw)
    return origin, (
        ow * mx + ox * mw + oy * mz - oz * my,
        ow * my - ox * mz + oy * mw + oz * mx,
        ow * mz + ox * my - oy * mx + oz * mw,
        ow * mw - ox * mx - oy * my - oz * mz,
    )


__all__ = [
    "LinkFrameStream",
    "LinkTransform",
    "link_topic",
    "world_urdf",
    "WORLD_URDFS",
    "DEFAULT_RATE_HZ",
    "WORLD_FRAME",
]
