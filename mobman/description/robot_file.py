"""A robot file: a URDF and the joint groups mobman controls on it.

A robot is data. A small YAML file names the URDF (``urdf:``, relative to the YAML file, absolute,
or ``package://NAME/...`` through :mod:`mobman.description.package_path`) and its joint groups.
Each group is one robot on the bus (``<group>/joint_states``, ``<group>/effort_command/<ctrl>``)
and gets its own controller host::

    name: tiago
    urdf: package://example-robot-data/robots/tiago_description/robots/tiago_no_hand.urdf
    groups:
      base:
        kind: diff_drive
        wheels: [wheel_right_joint, wheel_left_joint]     # right, then left
        casters: [caster_front_right_2_link, ...]         # links that touch the floor
      arm:
        kind: arm
        joints: [arm_1_joint, ..., arm_7_joint]
        tool_frame: arm_tool_link
    hold: {torso_lift_joint: 0.15}                        # welded at this position
    initial_positions: {arm_4_joint: 1.5}

Keys (all but ``urdf`` and ``groups`` optional):

* ``name``: the robot's name (default the file's stem).
* ``fixed_base``: the URDF's root is welded to the world (default: true without a ``diff_drive``
  group, false with one; a free base stands on the floor).
* ``groups.<name>``: ``kind: arm`` (``joints``, ``tool_frame``, optional ``model_urdf``: the URDF
  its models are built from, default the robot's; ``initial``: a joint-space pose used by the
  scenarios) or ``kind: diff_drive`` (``wheels``: the right and left drive wheel joints;
  ``casters``: caster links; ``passive``: unactuated joints published with the group, such as a
  jointed caster's swivel and wheel).
* ``hold``: joint → position [rad or m]. Every movable joint in no group is held (welded) at its
  ``hold`` position, 0 clipped into its limits by default: a torso, a head, fingers.
* ``initial_positions``: joint → initial position of a grouped joint.
* ``effort_limits``: joint → effort limit [N·m] replacing the URDF's (a grouped joint needs one).
* ``joint_damping``, ``joint_friction``: simulate the URDF's ``<dynamics damping>`` and
  ``friction`` (default true). Descriptions written for Gazebo give light distal links damping
  that PyBullet's explicit integration cannot take: set false to simulate the joints without them.

A group's name is a bus key segment: lower case letters, digits and ``_``.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from mobman.description.package_path import PACKAGE_PREFIX, resolve_package_uri
from mobman.description.urdf import UrdfInfo, read_urdf
from mobman.errors import ConfigError

__all__ = [
    "ArmGroup",
    "DiffDriveGroup",
    "Group",
    "RobotFile",
    "ROBOT_FILE_SUFFIXES",
    "load_robot_file",
    "packaged_robot_names",
    "packaged_robot_with_group",
    "robot_file_from_mapping",
    "simulated_urdf",
]

ROBOT_FILE_SUFFIXES = (".yaml", ".yml")
_GROUP_NAME = re.compile(r"^[a-z][a-z0-9_]*$")


@dataclass(frozen=True)
class ArmGroup:
    """A serial arm: joints commanded by effort, a tool frame.

    Attributes:
        name: Group (bus robot) name.
        joints: Its joints, base to tip.
        tool_frame: The frame its Cartesian controllers place (a link or joint of the URDF).
        model_urdf: URDF its models are built from (absolute path; the robot's when empty).
        initial: A joint-space pose [rad] the scenarios start from (empty: the initial positions).
    """

    name: str
    joints: tuple[str, ...]
    tool_frame: str
    model_urdf: str = ""
    initial: tuple[float, ...] = ()
    kind: str = "arm"

    @property
    def actuated(self) -> tuple[str, ...]:
        """The joints with an effort command interface."""
        return self.joints

    @property
    def state_joints(self) -> tuple[str, ...]:
        """The joints its JointState carries."""
        return self.joints


@dataclass(frozen=True)
class DiffDriveGroup:
    """A differential-drive base: two coaxial drive wheels and casters.

    Attributes:
        name: Group (bus robot) name.
        wheels: (right, left) drive wheel joints.
        casters: Links that touch the floor besides the wheels.
        passive: Unactuated joints published with the group (a jointed caster).
    """

    name: str
    wheels: tuple[str, str]
    casters: tuple[str, ...] = ()
    passive: tuple[str, ...] = ()
    kind: str = "diff_drive"

    @property
    def actuated(self) -> tuple[str, ...]:
        """The joints with an effort command interface: the wheels."""
        return self.wheels

    @property
    def state_joints(self) -> tuple[str, ...]:
        """The joints its JointState carries: the wheels and the passive joints."""
        return self.wheels + self.passive


Group = ArmGroup | DiffDriveGroup


@dataclass(frozen=True)
class RobotFile:
    """A loaded, checked robot file (module docstring).

    Attributes:
        name: Robot name.
        urdf_path: The URDF (absolute).
        groups: Group name → group, in file order.
        fixed_base: Whether the URDF's root is welded to the world.
        hold: Every held joint → its position.
        initial_positions: Grouped joint → initial position.
        effort_limits: Joint → effort limit [N·m] (grouped joints; URDF's unless overridden).
        path: The YAML file (None: built in memory).
        joint_damping: Whether the simulator applies the URDF's joint damping.
        joint_friction: Whether the simulator applies the URDF's joint friction.
    """

    name: str
    urdf_path: Path
    groups: dict[str, Group]
    fixed_base: bool
    hold: dict[str, float] = field(default_factory=dict)
    initial_positions: dict[str, float] = field(default_factory=dict)
    effort_limits: dict[str, float] = field(default_factory=dict)
    path: Path | None = None
    joint_damping: bool = True
    joint_friction: bool = True

    @property
    def urdf(self) -> UrdfInfo:
        """The URDF's contents."""
        return read_urdf(self.urdf_path)

    @property
    def group_of_joint(self) -> dict[str, str]:
        """Joint → the group whose JointState carries it."""
        return {j: g.name for g in self.groups.values() for j in g.state_joints}

    @property
    def actuated_joints(self) -> frozenset[str]:
        """Joints with an effort command interface."""
        return frozenset(j for g in self.groups.values() for j in g.actuated)

    def group(self, name: str) -> Group:
        """The group ``name``.

        Raises:
            ConfigError: No such group.
        """
        if name not in self.groups:
            raise ConfigError("group", "one of " + ", ".join(self.groups), name)
        return self.groups[name]

    @property
    def bases(self) -> tuple[DiffDriveGroup, ...]:
        """The differential-drive groups."""
        return tuple(g for g in self.groups.values() if isinstance(g, DiffDriveGroup))

    @property
    def arms(self) -> tuple[ArmGroup, ...]:
        """The arm groups."""
        return tuple(g for g in self.groups.values() if isinstance(g, ArmGroup))

    def group_of_robot(self, robot: str) -> str | None:
        """The group a bus robot is a copy of: ``base`` for ``base`` and ``base_2`` (None: none)."""
        if robot in self.groups:
            return robot
        head, _, copy = robot.rpartition("_")
        return head if head in self.groups and copy.isdigit() and int(copy) >= 2 else None

    def model_urdf(self, group: str) -> Path:
        """The URDF a group's models are built from."""
        g = self.group(group)
        if isinstance(g, ArmGroup) and g.model_urdf:
            return Path(g.model_urdf)
        return self.urdf_path

    def initial_pose(self, group: str) -> tuple[float, ...]:
        """A group's starting joint positions.

        Its ``initial``, else ``initial_positions``, else 0 clipped into each joint's limits.
        """
        g = self.group(group)
        if isinstance(g, ArmGroup) and g.initial:
            return g.initial
        urdf = self.urdf
        return tuple(
            self.initial_positions.get(j, min(max(0.0, urdf.joint[j].lower), urdf.joint[j].upper))
            for j in g.state_joints
        )

    def rest_positions(self) -> dict[str, float]:
        """Every movable joint → where the robot starts.

        Groups at :meth:`initial_pose`, the other joints at :meth:`locked_positions`.
        """
        out = self.locked_positions()
        for g in self.groups.values():
            out.update(zip(g.state_joints, self.initial_pose(g.name)))
        return out

    def locked_positions(self) -> dict[str, float]:
        """Every movable joint in no arm group → the position a model of an arm locks it at.

        Held joints at their hold positions, the others at their initial positions (0 default).
        """
        arm = {j for g in self.arms for j in g.joints}
        out: dict[str, float] = {}
        for j in self.urdf.movable_joints:
            if j.name in arm:
                continue
            out[j.name] = self.hold.get(j.name, self.initial_positions.get(j.name, 0.0))
        return out


def _strings(value: Any, key: str) -> tuple[str, ...]:
    if not isinstance(value, (list, tuple)) or not all(isinstance(v, str) for v in value):
        raise ConfigError(key, "a list of names", value)
    return tuple(value)


def _numbers(value: Any, key: str) -> dict[str, float]:
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise ConfigError(key, "a mapping joint -> number", value)
    out: dict[str, float] = {}
    for k, v in value.items():
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
            raise ConfigError(f"{key}.{k}", "a finite number", v)
        out[str(k)] = float(v)
    return out


def _resolve(where: str, base: Path | None) -> Path:
    if where.startswith(PACKAGE_PREFIX):
        return resolve_package_uri(where)
    p = Path(where).expanduser()
    if not p.is_absolute() and base is not None:
        p = base / p
    return p.resolve()


def _group(name: str, spec: Any, urdf: UrdfInfo, base: Path | None) -> Group:
    key = f"groups.{name}"
    if not _GROUP_NAME.match(name):
        raise ConfigError(
            key, "a name of lower-case letters, digits and _ (a bus key segment)", name
        )
    if not isinstance(spec, Mapping):
        raise ConfigError(key, "a mapping with a kind", spec)
    kind = spec.get("kind")
    known = {
        "arm": {"kind", "joints", "tool_frame", "model_urdf", "initial"},
        "diff_drive": {"kind", "wheels", "casters", "passive"},
    }
    if kind not in known:
        raise ConfigError(f"{key}.kind", "arm or diff_drive", kind)
    extra = sorted(set(spec) - known[kind])
    if extra:
        raise ConfigError(
            f"{key}.{extra[0]}", "one of " + ", ".join(sorted(known[kind])), spec[extra[0]]
        )

    def joints_of(field_name: str, value: Any) -> tuple[str, ...]:
        names = _strings(value, f"{key}.{field_name}")
        for n in names:
            j = urdf.joint.get(n)
            if j is None or not j.movable:
                movable = ", ".join(m.name for m in urdf.movable_joints)
                raise ConfigError(
                    f"{key}.{field_name}", f"movable joints of the URDF ({movable})", n
                )
        return names

    if kind == "arm":
        joints = joints_of("joints", spec.get("joints"))
        if not joints:
            raise ConfigError(f"{key}.joints", "at least one joint", joints)
        tool = spec.get("tool_frame")
        if not isinstance(tool, str) or not urdf.has_frame(tool):
            raise ConfigError(f"{key}.tool_frame", "a link or joint of the URDF", tool)
        model_urdf = ""
        if spec.get("model_urdf"):
            model_path = _resolve(str(spec["model_urdf"]), base)
            if not model_path.is_file():
                raise ConfigError(f"{key}.model_urdf", "an existing URDF file", str(model_path))
            model_urdf = str(model_path)
        initial = tuple(float(v) for v in spec.get("initial") or ())
        if initial and len(initial) != len(joints):
            raise ConfigError(f"{key}.initial", f"{len(joints)} positions, one per joint", initial)
        return ArmGroup(name, joints, tool, model_urdf, initial)
    wheels = joints_of("wheels", spec.get("wheels"))
    if len(wheels) != 2:
        raise ConfigError(f"{key}.wheels", "two joints: the right wheel, then the left", wheels)
    casters = _strings(spec.get("casters") or [], f"{key}.casters")
    for c in casters:
        if c not in urdf.link:
            raise ConfigError(f"{key}.casters", "links of the URDF", c)
    passive = joints_of("passive", spec.get("passive") or [])
    return DiffDriveGroup(name, (wheels[0], wheels[1]), casters, passive)


def robot_file_from_mapping(data: Mapping[str, Any], path: Path | None = None) -> RobotFile:
    """Check a parsed robot file and build the :class:`RobotFile` (module docstring).

    Args:
        data: The YAML's top-level mapping.
        path: The YAML file (``urdf:`` and ``model_urdf:`` are relative to its folder).

    Raises:
        ConfigError: A missing or bad key, naming it and what it expects.
    """
    allowed = {
        "name",
        "urdf",
        "fixed_base",
        "groups",
        "hold",
        "initial_positions",
        "effort_limits",
        "joint_damping",
        "joint_friction",
    }
    if not isinstance(data, Mapping):
        raise ConfigError("robot file", "a mapping with urdf and groups", data)
    extra = sorted(set(data) - allowed)
    if extra:
        raise ConfigError(extra[0], "one of " + ", ".join(sorted(allowed)), data[extra[0]])
    base = path.parent if path is not None else None
    if not isinstance(data.get("urdf"), str):
        raise ConfigError(
            "urdf",
            "the URDF's path (relative to the robot file) or package:// URI",
            data.get("urdf"),
        )
    urdf_path = _resolve(data["urdf"], base)
    if not urdf_path.is_file():
        raise ConfigError("urdf", "an existing URDF file", str(urdf_path))
    urdf = read_urdf(urdf_path)
    groups_spec = data.get("groups")
    if not isinstance(groups_spec, Mapping) or not groups_spec:
        raise ConfigError("groups", "a mapping of at least one group name -> group", groups_spec)
    groups: dict[str, Group] = {}
    owner: dict[str, str] = {}
    for name, spec in groups_spec.items():
        g = _group(str(name), spec, urdf, base)
        for j in g.state_joints:
            if j in owner:
                raise ConfigError(
                    f"groups.{name}", f"joints in no other group ({j} is in {owner[j]})", j
                )
            owner[j] = g.name
        groups[g.name] = g
    hold = _numbers(data.get("hold"), "hold")
    initial = _numbers(data.get("initial_positions"), "initial_positions")
    limits_override = _numbers(data.get("effort_limits"), "effort_limits")
    for j, value in hold.items():
        uj = urdf.joint.get(j)
        if uj is None or not uj.movable or j in owner:
            raise ConfigError(f"hold.{j}", "a movable joint in no group", value)
    for j, value in initial.items():
        if j not in owner:
            raise ConfigError(
                f"initial_positions.{j}", "a joint of a group (held joints take hold:)", value
            )
    for uj in urdf.movable_joints:
        if uj.name not in owner and uj.name not in hold:
            hold[uj.name] = min(max(0.0, uj.lower), uj.upper)
    limits: dict[str, float] = {}
    for g in groups.values():
        for j in g.actuated:
            limit = limits_override.get(j, urdf.joint[j].effort)
            if not (math.isfinite(limit) and limit > 0.0):
                raise ConfigError(
                    f"effort_limits.{j}",
                    "a positive effort limit (the URDF gives none; set effort_limits in the robot file)",
                    limit,
                )
            limits[j] = limit
    for j, value in limits_override.items():
        if j not in limits:
            raise ConfigError(f"effort_limits.{j}", "an actuated joint of a group", value)
    has_base = any(isinstance(g, DiffDriveGroup) for g in groups.values())
    fixed = data.get("fixed_base", not has_base)
    if not isinstance(fixed, bool):
        raise ConfigError("fixed_base", "true or false", fixed)
    if fixed and has_base:
        raise ConfigError("fixed_base", "false with a diff_drive group (a base drives)", fixed)
    dynamics = {}
    for key in ("joint_damping", "joint_friction"):
        value = data.get(key, True)
        if not isinstance(value, bool):
            raise ConfigError(key, "true or false", value)
        dynamics[key] = value
    name = data.get("name") or (path.stem if path is not None else urdf.name)
    return RobotFile(
        name=str(name),
        urdf_path=urdf_path,
        groups=groups,
        fixed_base=fixed,
        hold=hold,
        initial_positions=initial,
        effort_limits=limits,
        path=path,
        **dynamics,
    )


def packaged_robot_with_group(robot: str) -> str | None:
    """The first packaged robot file (by name) with a group that bus robot ``robot`` is (a copy of)."""
    for name in packaged_robot_names():
        if load_robot_file(name).group_of_robot(robot) is not None:
            return name
    return None


def packaged_robot_names() -> tuple[str, ...]:
    """The robot files shipped in the package (``robots/<name>.yaml``)."""
    from mobman.resources import robots_dir

    return tuple(sorted(p.stem for p in robots_dir().glob("*.yaml")))


_CACHE: dict[tuple[str, int], RobotFile] = {}


def load_robot_file(spec: str | Path, *, key: str = "robot") -> RobotFile:
    """Load a robot file: a packaged robot's name (``twil_wam``) or a YAML file's path.

    Args:
        spec: The name or path.
        key: The configuration key that gave it (named by the error when there is no such file).

    Raises:
        ConfigError: No such robot, not YAML, or what :func:`robot_file_from_mapping` refuses.
    """
    from mobman.resources import robots_dir

    text = str(spec)
    path = Path(text).expanduser()
    if not path.suffix and not path.exists():
        path = robots_dir() / f"{text}.yaml"
    if path.suffix not in ROBOT_FILE_SUFFIXES or not path.is_file():
        raise ConfigError(
            key,
            "a robot file (.yaml; write one with `mobman robot init FILE.urdf -o robot.yaml`) or one of "
            + ", ".join(packaged_robot_names()),
            text,
        )
    path = path.resolve()
    cache_key = (str(path), path.stat().st_mtime_ns)
    if cache_key not in _CACHE:
        try:
            data = yaml.safe_load(path.read_text())
        except yaml.YAMLError as exc:
            raise ConfigError(key, f"a YAML file ({exc})", str(path)) from None
        _CACHE[cache_key] = robot_file_from_mapping(data, path)
    return _CACHE[cache_key]


def simulated_urdf(robot: RobotFile) -> Path:
    """The URDF a simulator loads for ``robot`` (:func:`mobman.description.urdf_prepare.prepared_urdf`)."""
    from mobman.description.urdf_prepare import prepared_urdf

    urdf = robot.urdf
    wheels = [urdf.joint[w].child for b in robot.bases for w in b.wheels]
    return prepared_urdf(
        robot.urdf_path, robot.hold, free_root=not robot.fixed_base, wheel_links=wheels
    )
