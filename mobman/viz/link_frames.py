"""Per-link ``foxglove.FrameTransform`` messages from the stack's joint states and ground truth.

At a viewer's rate, so Foxglove's 3D panel moves the URDF's links (recordings and the live server).

For a URDF (:meth:`LinkFrameStream.for_world`: the one the simulator loads for a robot file,
:func:`mobman.description.robot_file.simulated_urdf`, held joints welded where they are held) a
:class:`LinkFrameStream` turns

- a ``JointState`` into one transform per URDF joint it moves: the parent link → child link of
  each joint it names, at the state's position, and of each fixed joint that goes with one of
  them (below);
- a ground-truth ``BasePose`` (frame ``world``) of the base group (the robot file's
  ``diff_drive`` group) into ``world`` → root link (planar x, y, θ,
  z = :meth:`~mobman.models.urdf_kinematics.UrdfKinematics.base_height_m`);
- for a fixed-base robot (``fixed_base``: its root welded at the world origin) also ``world`` →
  root link (identity) with each state that names the root's joint (none when the root link is
  itself called ``world``).

Each fixed joint goes with one moving joint, computed once from the URDF's tree:

- below a moving joint, with the nearest moving joint above it (a tool frame with the arm's last
  joint);
- on the root's rigid body, into a link that only moving joints leave (an arm's base link), with
  the first of them;
- any other on the root's rigid body, with the root's joint: the moving joint nearest the root
  (fewest joints from it, the first in the URDF on a tie: a base's wheel, a fixed arm's first
  joint).

So each robot's states carry the links that move with it, the base's the chassis with what is
bolted on it. Which joints a state gives is computed once per robot and tuple of names.

Each source (a robot's states, a robot's ground truth) is thinned to at most ``rate_hz``
[Hz] of *simulation time*: the first message at or after each multiple of the period is turned
into transforms, all stamped with that message's ``stamp_ns``; the others give nothing. Robots
that are no group of the robot file give nothing: copies ≥ 2 (``twil_2`` …) publish the same URDF
joint names as the first.

The maths is :mod:`mobman.models.urdf_kinematics`; the JSON is :func:`mobman.viz.foxglove.link_transform`.

In Foxglove, the 3D panel picks the transforms up by itself (display frame ``world``); the robot's
geometry comes from the URDF: recordings carry it on ``/robot_description`` (``std_msgs/String``,
once per file part; the packaged robots' URDFs are also attachments ``robots/<name>.urdf``), the
live server (``mobman view --foxglove``) on the same topic, as the ``/robot_description``
parameter and as the asset ``package://mobman/robots/<file>.urdf``. Add it with the 3D panel's
*Custom layers → URDF*, source *Topic* ``/robot_description`` (or *URL*
``package://mobman/robots/twil_wam.urdf`` live, or the file ``robots/twil_wam.urdf``).
"""

from __future__ import annotations

import math
from collections.abc import Collection, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mobman.description.robot_file import load_robot_file, simulated_urdf
from mobman.errors import ConfigError
from mobman.models.urdf_kinematics import UrdfJoint, UrdfKinematics, quaternion_xyzw
from mobman.msgs import BasePose, JointState
from mobman.viz import foxglove

#: Default transform rate [Hz]: enough for a smooth 3D view, ~1/33 of the 1 kHz states.
DEFAULT_RATE_HZ = 30.0
#: Frame the ground truth is expressed in.
WORLD_FRAME = "world"
#: (robot, names) pairs whose joints are kept; beyond, the cache starts again (states whose names
#: keep changing cannot grow it without bound).
MAX_CACHED_PLANS = 1024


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


def world_urdf(world: str | Path) -> tuple[Path, bool]:
    """(URDF path, fixed base) of a simulator world: a robot file's name or path.

    The URDF the simulator loads (:func:`~mobman.description.robot_file.simulated_urdf`).

    Raises:
        ConfigError: ``world`` is no robot file that loads (the error names the key ``world``).
        ModelError: A mesh of the URDF is on no package path.
    """
    robot = load_robot_file(world, key="world")
    return simulated_urdf(robot), robot.fixed_base


def fixed_joint_anchors(kinematics: UrdfKinematics) -> tuple[str | None, dict[str, str]]:
    """(the root's joint, fixed joint → the moving joint it goes with) (module docstring).

    The root's joint is None, and so no fixed joint goes anywhere, without a moving joint.
    """
    joints = kinematics.joints
    by_child = {j.child_link: j for j in joints}
    leaving: dict[str, list[UrdfJoint]] = {}
    for j in joints:
        leaving.setdefault(j.parent_link, []).append(j)

    def depth(joint: UrdfJoint) -> int:
        n = 1
        parent = by_child.get(joint.parent_link)
        while parent is not None:
            n += 1
            parent = by_child.get(parent.parent_link)
        return n

    moving = [(depth(j), i, j.name) for i, j in enumerate(joints) if j.movable]
    if not moving:
        return None, {}
    root_joint = min(moving)[2]
    anchors: dict[str, str] = {}
    for j in joints:
        if j.movable:
            continue
        above = by_child.get(j.parent_link)
        while above is not None and not above.movable:
            above = by_child.get(above.parent_link)
        if above is not None:
            anchors[j.name] = above.name
            continue
        below = leaving.get(j.child_link, [])
        mount = bool(below) and all(k.movable for k in below)
        anchors[j.name] = below[0].name if mount else root_joint
    return root_joint, anchors


class LinkFrameStream:
    """Turns joint states and ground truth into per-link FrameTransforms at ``rate_hz``.

    Args:
        kinematics: The URDF's joint tree.
        rate_hz: Transforms per second of simulation time, per source (> 0).
        fixed_base: The root link stands at the world origin (no ground truth moves it).
        robots: The bus robots whose states give transforms (None: every robot's).
        base_robot: The robot whose ground truth places the root (None: no robot's).

    Raises:
        ConfigError: ``rate_hz`` is not positive.
    """

    def __init__(
        self,
        kinematics: UrdfKinematics,
        *,
        rate_hz: float = DEFAULT_RATE_HZ,
        fixed_base: bool = False,
        robots: Collection[str] | None = None,
        base_robot: str | None = None,
    ) -> None:
        if not rate_hz > 0.0:
            raise ConfigError("rate_hz", "a rate > 0 [Hz]", rate_hz)
        self.kinematics = kinematics
        self.rate_hz = rate_hz
        self.period_ns = max(1, round(1e9 / rate_hz))
        self.fixed_base = fixed_base
        self.robots = None if robots is None else frozenset(robots)
        self.base_robot = None if fixed_base else base_robot
        self.base_height_m = kinematics.base_height_m()
        self.root_joint, self._anchor = fixed_joint_anchors(kinematics)
        self._due_ns: dict[tuple[str, str], int] = {}
        self._plans: dict[tuple[str, tuple[str, ...]], tuple[tuple[UrdfJoint, ...], bool]] = {}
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
        world: str | Path = "twil_wam",
        *,
        urdf: str | Path | None = None,
        rate_hz: float = DEFAULT_RATE_HZ,
    ) -> LinkFrameStream:
        """The stream of a robot file (name or path): its simulated URDF (or ``urdf``), base, groups.

        Raises:
            ConfigError: ``world`` is no robot file that loads (the error names the key ``world``).
        """
        robot = load_robot_file(world, key="world")
        path = Path(urdf) if urdf else simulated_urdf(robot)
        base = None if robot.fixed_base else next((g.name for g in robot.bases), None)
        return cls(
            UrdfKinematics.from_file(path),
            rate_hz=rate_hz,
            fixed_base=robot.fixed_base,
            robots=tuple(robot.groups),
            base_robot=base,
        )

    def joints_of(self, robot: str, names: Sequence[str]) -> tuple[UrdfJoint, ...]:
        """The URDF joints whose transforms a JointState of ``robot`` naming ``names`` gives.

        The joints named and the fixed joints that go with them, in the URDF's order (module
        docstring); none for a robot not in :attr:`robots`.
        """
        return self._plan(robot, tuple(names))[0]

    def _plan(self, robot: str, names: tuple[str, ...]) -> tuple[tuple[UrdfJoint, ...], bool]:
        """(joints, whether the fixed root goes with them) of a state (cached)."""
        key = (robot, names)
        plan = self._plans.get(key)
        if plan is not None:
            return plan
        if self.robots is not None and robot not in self.robots:
            plan = ((), False)
        else:
            named = set(names)
            anchor = self._anchor
            joints = tuple(
                j
                for j in self.kinematics.joints
                if j.name in named or (not j.movable and anchor.get(j.name) in named)
            )
            root = (
                self.fixed_base
                and self.root_joint in named
                and self.kinematics.root_link != WORLD_FRAME
            )
            plan = (joints, root)
        if len(self._plans) >= MAX_CACHED_PLANS:
            self._plans.clear()
        self._plans[key] = plan
        return plan

    def _due(self, source: tuple[str, str], stamp_ns: int) -> bool:
        due = self._due_ns.get(source)
        if due is not None and stamp_ns < due:
            return False
        self._due_ns[source] = (stamp_ns // self.period_ns + 1) * self.period_ns
        return True

    def add(self, message: object) -> list[LinkTransform]:
        """The transforms ``message`` gives now (empty when it is not due, or of another type)."""
        if isinstance(message, JointState):
            robot = message.robot
            plan = self._plans.get((robot, message.names)) or self._plan(robot, message.names)
            joints = plan[0]
            if not joints or not self._due(("joint_states", robot), message.stamp_ns):
                return []
            return self._joint_transforms(message, joints, with_root=plan[1])
        if isinstance(message, BasePose) and message.frame == WORLD_FRAME:
            if message.robot != self.base_robot or not self._due(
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
        self, state: JointState, joints: tuple[UrdfJoint, ...], *, with_root: bool = False
    ) -> list[LinkTransform]:
        """The transforms of ``joints`` at ``state`` (a joint it does not name at 0).

        With ``with_root``, first ``world`` → root link (identity).
        """
        stamp = state.stamp_ns
        positions = dict(zip(state.names, state.position))
        out: list[LinkTransform] = []
        if with_root:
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
    "fixed_joint_anchors",
    "world_urdf",
    "MAX_CACHED_PLANS",
    "DEFAULT_RATE_HZ",
    "WORLD_FRAME",
]
