"""What a URDF holds and which joint groups it suggests (``mobman robot inspect`` and ``init``).

:func:`inspect_urdf` reads a URDF (:func:`mobman.description.urdf.read_urdf`) into a
:class:`UrdfReport`: every joint with its limits, every link's mass, the total mass and the root
link, a :class:`Proposal` of groups and the warnings a robot file author should read.
:func:`proposal_yaml` writes the proposal as a robot file (:mod:`mobman.description.robot_file`).

The proposal is a guess from the URDF's structure, to be checked by a person:

* A **differential-drive base** (``base``): two ``continuous`` joints (or ``revolute`` ones
  without position limits) whose parent is the root link or a link welded to it (through fixed
  joints only), whose child carries a collision, with coaxial axes: parallel in the root frame,
  their origins on a common line along that axis, on opposite sides of the root's origin. Frames
  are composed from the joints' origins at zero position (URDF rpy: R = Rz(yaw) Ry(pitch) Rx(roll)).
  The right wheel is the one at negative y in the root frame (the names decide when the axle is
  not along y). Several such pairs: the pair named ``wheel``, then the axle nearest the root's
  origin, then the widest, then the first in file order.
* Its **casters**: links below the base (through fixed or continuous joints, never through a
  revolute or prismatic one) that carry a collision and are named like ``caster``/``castor``, or
  that hang from a continuous non-wheel joint of the base no higher than the drive axle; of a
  caster assembly only the lowest such links (a swivel's wheel, not the swivel). Its **passive**
  joints: the movable joints between the base and those links.
* **Arms** (``arm``, ``arm_2``, … or ``arm_left``/``arm_right`` when the joint names say so):
  maximal serial chains of at least three ``revolute`` or limited ``prismatic`` joints (welded
  links in between are allowed), followed from a joint while it has exactly one movable
  successor; a chain ends where it branches (a hand with several fingers) or meets a joint
  named like a hand's (:data:`HAND_WORDS`, :data:`HAND_TOKENS`), and a chain reaching less
  than :data:`MIN_ARM_REACH_M` is a finger. The tool frame is the chain's last link, or the
  nearest link welded below it named like a tool frame (``tcp``, ``tool``, ``flange``, ``ee``,
  in that order of preference at equal depth). Continuous joints are never arm joints.
* Every other movable joint is **held** at 0 clipped into its limits (``hold:``); a grouped
  joint whose 0 is outside its limits gets that clipped value in ``initial_positions:``.

The warnings (:attr:`UrdfReport.warnings`) say what will go wrong in mobman and how to fix it:
movable joints without position limits (wheels and casters aside), actuated joints without an
effort limit (:func:`proposal_yaml` then writes a placeholder :data:`EFFORT_PLACEHOLDER`, marked
so), links other than the root without an ``<inertial>`` (PyBullet gives them 1 kg and a unit
inertia; a free base's massless root is given a small mass by
:mod:`mobman.description.urdf_prepare`), massless links on a moving joint that carry others,
placeholder inertias, caster links welded to the chassis (the
simulator makes them frictionless), a drive axle not along the root's y axis or a wheel axis
along -y, several candidate wheel pairs, and meshes whose ``package://`` package is not on the
package path or whose file does not exist.

Pure Python (standard library, numpy, yaml): no simulator, no Pinocchio.
"""

from __future__ import annotations

import math
import os
import re
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from mobman.description.package_path import PACKAGE_PREFIX, package_path, resolve_package_uri
from mobman.description.urdf import UrdfInfo, UrdfJoint, read_urdf
from mobman.description.urdf_prepare import rotation_of_rpy
from mobman.errors import ModelError

__all__ = [
    "ArmProposal",
    "BaseProposal",
    "JointReport",
    "LinkReport",
    "Proposal",
    "UrdfReport",
    "inspect_urdf",
    "inspect_urdf_info",
    "proposal_yaml",
]

#: Effort limit [N·m or N] :func:`proposal_yaml` writes for an actuated joint whose URDF gives none.
EFFORT_PLACEHOLDER = 1.0
#: A link lighter than this [kg] counts as massless.
MASSLESS_KG = 1e-6
#: Diagonal inertias [kg·m²] that look typed in rather than computed (all three equal).
PLACEHOLDER_INERTIAS = (1.0, 0.1, 0.01, 1e-3)
#: Tool-frame name tokens, most preferred first.
TOOL_TOKENS = ("tcp", "tool", "flange", "ee", "eef", "effector")

_ANGLE_TOL = 1e-3  # |a × b| below this: parallel axes
_COS_10_DEG = math.cos(math.radians(10.0))  # an axle within 10° of y is along y
#: A hand's joints and links are named with these (anywhere in the name): a chain stops before them.
HAND_WORDS = ("finger", "gripper", "thumb", "knuckle", "palm", "pinky")
#: ... or with these as words of the name (``hand_index_joint``, not ``steering``).
HAND_TOKENS = frozenset({"hand", "index", "middle", "ring", "little", "claw", "jaw"})
#: An arm reaches at least this far [m] (sum of the joint offsets along it): shorter chains are fingers.
MIN_ARM_REACH_M = 0.1
_CASTER = re.compile(r"caster|castor", re.IGNORECASE)
_PLAIN = re.compile(r"[A-Za-z0-9_./][A-Za-z0-9_./+:-]*")


# --- the report ----------------------------------------------------------------------------


@dataclass(frozen=True)
class JointReport:
    """One joint of the URDF.

    Attributes:
        name: Joint name.
        type: URDF joint type.
        parent: Parent link.
        child: Child link.
        lower: Lower position limit [rad or m] (-inf: none).
        upper: Upper position limit [rad or m] (+inf: none).
        effort: Effort limit [N·m or N] (0: none).
        velocity: Velocity limit [rad/s or m/s] (0: none).
        group: The proposed group that carries it, ``hold`` for a held movable joint, empty for a
            fixed one.
    """

    name: str
    type: str
    parent: str
    child: str
    lower: float
    upper: float
    effort: float
    velocity: float
    group: str = ""

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready form (infinite limits become None)."""
        return {
            "name": self.name,
            "type": self.type,
            "parent": self.parent,
            "child": self.child,
            "lower": _finite_or_none(self.lower),
            "upper": _finite_or_none(self.upper),
            "effort": self.effort,
            "velocity": self.velocity,
            "group": self.group,
        }


@dataclass(frozen=True)
class LinkReport:
    """One link of the URDF.

    Attributes:
        name: Link name.
        mass_kg: Its ``<inertial>`` mass [kg] (0 without one).
        inertia_kgm2: (ixx, iyy, izz) [kg·m²].
        has_collision: Whether it has a ``<collision>``.
    """

    name: str
    mass_kg: float
    inertia_kgm2: tuple[float, float, float]
    has_collision: bool

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return {
            "name": self.name,
            "mass_kg": self.mass_kg,
            "inertia_kgm2": list(self.inertia_kgm2),
            "has_collision": self.has_collision,
        }


@dataclass(frozen=True)
class ArmProposal:
    """A proposed ``kind: arm`` group.

    Attributes:
        name: Group name.
        joints: Its joints, base to tip.
        tool_frame: The link its Cartesian controllers would place.
    """

    name: str
    joints: tuple[str, ...]
    tool_frame: str
    kind: str = "arm"

    def as_dict(self) -> dict[str, Any]:
        """The group as a robot file writes it."""
        return {"kind": self.kind, "joints": list(self.joints), "tool_frame": self.tool_frame}


@dataclass(frozen=True)
class BaseProposal:
    """A proposed ``kind: diff_drive`` group.

    Attributes:
        name: Group name.
        wheels: (right, left) drive wheel joints.
        casters: Links that touch the floor besides the wheels.
        passive: Unactuated joints of the casters.
        track_m: Distance between the two wheel joints' origins [m].
        axle: The right wheel's axis in the root frame (unit; (0, 1, 0) for mobman's convention).
    """

    name: str
    wheels: tuple[str, str]
    casters: tuple[str, ...] = ()
    passive: tuple[str, ...] = ()
    track_m: float = 0.0
    axle: tuple[float, float, float] = (0.0, 1.0, 0.0)
    kind: str = "diff_drive"

    def as_dict(self) -> dict[str, Any]:
        """The group as a robot file writes it."""
        return {
            "kind": self.kind,
            "wheels": list(self.wheels),
            "casters": list(self.casters),
            "passive": list(self.passive),
        }


@dataclass(frozen=True)
class Proposal:
    """The groups proposed for a URDF and what goes with them.

    Attributes:
        groups: Proposed groups, the base first.
        hold: (joint, position) for every movable joint in no group (0 clipped into its limits).
        initial_positions: (joint, position) for grouped joints whose 0 lies outside their limits
            (0 clipped into them).
        effort_placeholders: Actuated joints whose URDF gives no effort limit
            (:func:`proposal_yaml` writes :data:`EFFORT_PLACEHOLDER` for them).
        stiff_damping: Grouped joints whose URDF damping stops their own inertia within one
            simulator step (:func:`stiff_damping`): the proposal sets ``joint_damping: false``.
        stiff_friction: Grouped joints whose URDF friction is over :data:`FRICTION_RATIO` times
            the torque that gives their own inertia the acceleration limit (:func:`stiff_friction`):
            the proposal sets ``joint_friction: false``.
    """

    groups: tuple[ArmProposal | BaseProposal, ...]
    hold: tuple[tuple[str, float], ...] = ()
    initial_positions: tuple[tuple[str, float], ...] = ()
    effort_placeholders: tuple[str, ...] = ()
    stiff_damping: tuple[str, ...] = ()
    stiff_friction: tuple[str, ...] = ()

    @property
    def base(self) -> BaseProposal | None:
        """The proposed base (None: no diff-drive base found)."""
        return next((g for g in self.groups if isinstance(g, BaseProposal)), None)

    @property
    def arms(self) -> tuple[ArmProposal, ...]:
        """The proposed arms."""
        return tuple(g for g in self.groups if isinstance(g, ArmProposal))

    def group_of_joint(self) -> dict[str, str]:
        """Joint → the proposed group that carries it (``hold`` for held joints)."""
        out = {j: "hold" for j, _ in self.hold}
        for g in self.groups:
            names = g.joints if isinstance(g, ArmProposal) else g.wheels + g.passive
            out.update({j: g.name for j in names})
        return out

    def as_dict(self) -> dict[str, Any]:
        """The robot file's keys besides ``name`` and ``urdf`` (JSON-ready)."""
        return {
            "groups": {g.name: g.as_dict() for g in self.groups},
            "hold": dict(self.hold),
            "initial_positions": dict(self.initial_positions),
            "effort_limits": {j: EFFORT_PLACEHOLDER for j in self.effort_placeholders},
            **({"joint_damping": False} if self.stiff_damping else {}),
            **({"joint_friction": False} if self.stiff_friction else {}),
        }


@dataclass(frozen=True)
class UrdfReport:
    """What :func:`inspect_urdf` found.

    Attributes:
        robot: ``<robot name>``.
        path: The URDF (None: from text).
        root_link: The link no joint carries.
        total_mass_kg: Sum of the links' masses [kg].
        joints: Every joint, in file order.
        links: Every link, in file order.
        proposal: The proposed groups.
        warnings: What will go wrong with this URDF in mobman, and how to fix it (one sentence each).
    """

    robot: str
    path: Path | None
    root_link: str
    total_mass_kg: float
    joints: tuple[JointReport, ...]
    links: tuple[LinkReport, ...]
    proposal: Proposal
    warnings: tuple[str, ...]

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready form (the object ``mobman robot inspect --json`` prints)."""
        return {
            "robot": self.robot,
            "root_link": self.root_link,
            "total_mass_kg": self.total_mass_kg,
            "joints": [j.as_dict() for j in self.joints],
            "links": [link.as_dict() for link in self.links],
            "proposal": self.proposal.as_dict(),
            "warnings": list(self.warnings),
        }


def _some(names: Sequence[str], most: int = 8) -> str:
    """``a, b, c`` (the first ``most`` names, then how many more)."""
    shown = ", ".join(names[:most])
    return shown if len(names) <= most else f"{shown} and {len(names) - most} more"


def _finite_or_none(value: float) -> float | None:
    return value if math.isfinite(value) else None


# --- geometry ------------------------------------------------------------------------------


def _rotation(rpy: Sequence[float]) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll) (URDF's fixed-axis roll, pitch, yaw)."""
    return rotation_of_rpy(rpy)


@dataclass(frozen=True)
class _Frame:
    rotation: np.ndarray
    origin: np.ndarray


def _link_frames(info: UrdfInfo, root: str) -> dict[str, _Frame]:
    """Every link reachable from ``root``: its frame in the root frame, all joints at 0."""
    frames = {root: _Frame(np.eye(3), np.zeros(3))}
    stack = [root]
    while stack:
        link = stack.pop()
        parent = frames[link]
        for j in info.children(link):
            if j.child in frames:
                continue
            frames[j.child] = _Frame(
                parent.rotation @ _rotation(j.rpy),
                parent.origin + parent.rotation @ np.asarray(j.xyz, dtype=float),
            )
            stack.append(j.child)
    return frames


def _joint_axis_in_root(j: UrdfJoint, frames: Mapping[str, _Frame]) -> np.ndarray:
    # the axis is given in the joint frame, which is the child's frame at zero position
    axis = frames[j.child].rotation @ np.asarray(j.axis, dtype=float)
    return np.asarray(axis / np.linalg.norm(axis))


# --- tree helpers --------------------------------------------------------------------------


def _welded(info: UrdfInfo, link: str) -> set[str]:
    """``link`` and every link welded to it through fixed joints (both directions below it)."""
    out, stack = {link}, [link]
    while stack:
        for j in info.children(stack.pop()):
            if j.type == "fixed" and j.child not in out:
                out.add(j.child)
                stack.append(j.child)
    return out


def _descendants(info: UrdfInfo, link: str, through: frozenset[str] | None = None) -> list[str]:
    """Links below ``link`` (depth first, ``link`` excluded), only through joints of ``through`` types."""
    out: list[str] = []
    stack = [link]
    seen = {link}
    while stack:
        for j in reversed(info.children(stack.pop())):
            if (through is None or j.type in through) and j.child not in seen:
                seen.add(j.child)
                out.append(j.child)
                stack.append(j.child)
    return out


def _movable_successors(info: UrdfInfo, j: UrdfJoint) -> list[UrdfJoint]:
    """The movable joints reached from ``j``'s child through fixed joints only."""
    out: list[UrdfJoint] = []
    stack = [j.child]
    while stack:
        for c in info.children(stack.pop()):
            if c.movable:
                out.append(c)
            elif c.type == "fixed":
                stack.append(c.child)
    return out


def _movable_predecessor(info: UrdfInfo, j: UrdfJoint) -> UrdfJoint | None:
    link = j.parent
    seen: set[str] = set()
    while link in info.parent_joint and link not in seen:
        seen.add(link)
        p = info.parent_joint[link]
        if p.movable:
            return p
        link = p.parent
    return None


def _tokens(name: str) -> list[str]:
    return [t for t in re.split(r"[^a-z]+", name.lower()) if t]


def _side(names: Iterable[str]) -> str:
    """``right``/``left`` when every name says the same one of them, else empty.

    A name says ``right`` with ``right`` in it or ``r`` as a word of it (``r_shoulder_joint``).
    """
    sides = set()
    for n in names:
        low, words = n.lower(), set(_tokens(n))
        has_r = "right" in low or "r" in words
        has_l = "left" in low or "l" in words
        if has_r == has_l:
            return ""
        sides.add("right" if has_r else "left")
    return sides.pop() if len(sides) == 1 else ""


# --- the base ------------------------------------------------------------------------------


@dataclass(frozen=True)
class _WheelPair:
    a: UrdfJoint
    b: UrdfJoint
    axis: np.ndarray
    separation: float
    offset: float  # distance from the root's origin to the axle line


def _wheel_pairs(info: UrdfInfo, frames: Mapping[str, _Frame], base: set[str]) -> list[_WheelPair]:
    candidates = [
        j
        for j in info.joints
        if j.parent in base
        and (j.type == "continuous" or (j.type == "revolute" and not j.has_limits))
        and any(info.link[n].has_collision for n in _welded(info, j.child) if n in info.link)
    ]
    pairs: list[_WheelPair] = []
    for i, a in enumerate(candidates):
        for b in candidates[i + 1 :]:
            ax, bx = _joint_axis_in_root(a, frames), _joint_axis_in_root(b, frames)
            if np.linalg.norm(np.cross(ax, bx)) > _ANGLE_TOL:
                continue
            pa, pb = frames[a.child].origin, frames[b.child].origin
            d = pb - pa
            sep = float(np.linalg.norm(d))
            if sep < 1e-6:
                continue
            perp = float(np.linalg.norm(d - (d @ ax) * ax))
            if perp > max(1e-3, 1e-2 * sep):
                continue
            if (pa @ ax) * (pb @ ax) >= 0.0:
                continue
            offset = float(np.linalg.norm(pa - (pa @ ax) * ax))
            pairs.append(_WheelPair(a, b, ax, sep, offset))
    return pairs


def _pick_pair(pairs: list[_WheelPair]) -> _WheelPair:
    def score(p: _WheelPair) -> tuple[int, float, float]:
        named = sum("wheel" in j.name.lower() for j in (p.a, p.b))
        return (-named, round(p.offset, 6), -round(p.separation, 6))

    return min(pairs, key=score)  # min keeps the first of equals: file order


def _propose_base(
    info: UrdfInfo, frames: Mapping[str, _Frame], warnings: list[str]
) -> BaseProposal | None:
    root = info.root_link
    base = _welded(info, root)
    pairs = _wheel_pairs(info, frames, base)
    if not pairs:
        return None
    pair = _pick_pair(pairs)
    a, b = pair.a, pair.b
    ya, yb = float(frames[a.child].origin[1]), float(frames[b.child].origin[1])
    named = {_side([a.name]): a, _side([b.name]): b}
    axle_along_y = abs(float(pair.axis[1])) > _COS_10_DEG
    if axle_along_y:
        right, left = (a, b) if ya < yb else (b, a)
        if "right" in named and "left" in named and named["right"] is not right:
            warnings.append(
                f"wheel joints {right.name} and {left.name}: {right.name} is at y < 0 in the root "
                f"link's frame, so it is proposed as the right wheel although the names say "
                f"otherwise (mobman's base takes the root's x forward and y to the left); swap "
                "the wheels: entries if the names are right and the root frame is not so"
            )
    else:
        if "right" in named and "left" in named:
            right, left = named["right"], named["left"]
        else:
            right, left = (a, b) if ya <= yb else (b, a)
        ax = ", ".join(f"{v:.3g}" for v in pair.axis)
        warnings.append(
            f"the drive wheels' axle ({right.name}, {left.name}) is along ({ax}) in the root "
            f"link {root}'s frame, not along y: mobman's diff-drive models take the root's x "
            "forward and the axle along y, so odometry and the base controllers will be wrong; "
            "re-root the URDF at a link whose y axis is the axle (and check the wheel order)"
        )
    for w in (right, left):
        if float(_joint_axis_in_root(w, frames) @ np.array([0.0, 1.0, 0.0])) < -0.5:
            warnings.append(
                f"wheel joint {w.name}'s axis points along -y in the root frame: a positive "
                "torque drives it backwards, and mobman's base models take a positive wheel torque "
                "as forward; flip its <axis> in the URDF"
            )

    axle_z = float((frames[a.child].origin[2] + frames[b.child].origin[2]) / 2.0)
    wheel_names = {right.name, left.name}
    rolling = frozenset({"fixed", "continuous"})
    region = set(base)
    for link in base:
        region.update(_descendants(info, link, rolling))
    for w in (right, left):  # a wheel and what it carries are no casters
        region.discard(w.child)
        region.difference_update(_descendants(info, w.child))
    candidates: set[str] = {
        n for n in region if n in info.link and info.link[n].has_collision and _CASTER.search(n)
    }
    for j in info.joints:
        if (
            j.parent in base
            and j.type == "continuous"
            and j.name not in wheel_names
            and frames[j.child].origin[2] <= axle_z + 0.01
        ):
            for n in [j.child, *_descendants(info, j.child, rolling)]:
                if n in info.link and info.link[n].has_collision:
                    candidates.add(n)
    below = {n: set(_descendants(info, n)) for n in candidates}
    casters = [
        n
        for n in (link.name for link in info.links)
        if n in candidates and not (below[n] & candidates)
    ]
    passive: list[str] = []
    for c in casters:
        for j in info.ancestors(c):
            if (
                j.movable
                and j.name not in wheel_names
                and j.child not in base
                and j.name not in passive
            ):
                passive.append(j.name)
    order = {j.name: i for i, j in enumerate(info.joints)}
    passive.sort(key=order.__getitem__)
    others = sorted(
        {j.name for p in pairs for j in (p.a, p.b)} - wheel_names, key=order.__getitem__
    )
    if others:
        rolls = [n for n in others if n in passive]
        held = [n for n in others if n not in passive]
        fate = "; ".join(
            part
            for part in (
                f"{', '.join(rolls)} roll as passive casters" if rolls else "",
                f"{', '.join(held)} are held" if held else "",
            )
            if part
        )
        warnings.append(
            f"{len(others) + 2} joints could be drive wheels: proposed {right.name} and "
            f"{left.name} as the drive wheels; {fate}; a diff_drive group drives exactly two "
            "wheels: edit wheels: if another pair drives"
        )
    axle = _joint_axis_in_root(right, frames)
    return BaseProposal(
        "base",
        (right.name, left.name),
        tuple(casters),
        tuple(passive),
        round(pair.separation, 6),
        (float(axle[0]), float(axle[1]), float(axle[2])),
    )


# --- arms ----------------------------------------------------------------------------------


def _hand_like(name: str) -> bool:
    low = name.lower()
    return any(w in low for w in HAND_WORDS) or not HAND_TOKENS.isdisjoint(_tokens(name))


def _arm_joint(j: UrdfJoint, taken: set[str]) -> bool:
    if j.name in taken or _hand_like(j.name) or _hand_like(j.child):
        return False
    return j.type == "revolute" or (j.type == "prismatic" and j.has_limits)


def _tool_frame(info: UrdfInfo, link: str) -> str:
    """The nearest link welded below ``link`` named like a tool frame, else ``link``."""
    level: list[str] = [link]
    best: str | None = None
    seen = {link}
    while level and best is None:
        nxt = [
            j.child
            for n in level
            for j in info.children(n)
            if j.type == "fixed" and j.child not in seen
        ]
        seen.update(nxt)
        for token in TOOL_TOKENS:
            hit = next((n for n in nxt if token in _tokens(n)), None)
            if hit is not None:
                best = hit
                break
        level = nxt
    return best if best is not None else link


def _reach(info: UrdfInfo, chain: Sequence[UrdfJoint]) -> float:
    """Sum of the joint offsets [m] from the chain's first joint to its last link."""
    path = info.ancestors(chain[-1].child)
    start = next(i for i, j in enumerate(path) if j.name == chain[0].name)
    return float(sum(math.hypot(*j.xyz) for j in path[start + 1 :]))


def _propose_arms(info: UrdfInfo, taken: set[str]) -> list[ArmProposal]:
    succ = {j.name: _movable_successors(info, j) for j in info.movable_joints}
    chains: list[list[UrdfJoint]] = []
    for j in info.movable_joints:
        if not _arm_joint(j, taken):
            continue
        pred = _movable_predecessor(info, j)
        if pred is not None and _arm_joint(pred, taken) and len(succ[pred.name]) == 1:
            continue  # not a chain's first joint
        chain = [j]
        while len(succ[chain[-1].name]) == 1 and _arm_joint(succ[chain[-1].name][0], taken):
            chain.append(succ[chain[-1].name][0])
        if len(chain) >= 3 and _reach(info, chain) >= MIN_ARM_REACH_M:
            chains.append(chain)
    sides = [_side(j.name for j in c) for c in chains]
    by_side = len(chains) > 1 and all(sides) and len(set(sides)) == len(sides)
    arms = []
    for i, (chain, side) in enumerate(zip(chains, sides)):
        name = f"arm_{side}" if by_side else ("arm" if i == 0 else f"arm_{i + 1}")
        arms.append(
            ArmProposal(name, tuple(j.name for j in chain), _tool_frame(info, chain[-1].child))
        )
    return arms


# --- warnings ------------------------------------------------------------------------------


def _links_without_inertial(path: Path | None) -> set[str]:
    if path is None:
        return set()
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError):
        return set()
    return {el.get("name", "") for el in root.findall("link") if el.find("inertial") is None}


def _mesh_warnings(info: UrdfInfo) -> list[str]:
    missing_packages: dict[str, list[str]] = {}
    missing_files: list[str] = []
    folder = info.path.resolve().parent if info.path is not None else None
    for link in info.links:
        for mesh in link.meshes:
            if mesh.startswith(PACKAGE_PREFIX):
                try:  # as the simulator does: the package path, then the URDF's folder and parents
                    target = resolve_package_uri(mesh, urdf_folder=folder)
                except ModelError:
                    name = mesh[len(PACKAGE_PREFIX) :].partition("/")[0]
                    missing_packages.setdefault(name, []).append(mesh)
                    continue
            elif mesh.startswith("file://"):
                target = Path(mesh[len("file://") :])
            else:
                target = Path(mesh)
                if not target.is_absolute():
                    if folder is None:
                        continue
                    target = folder / target
            if not target.is_file() and mesh not in missing_files:
                missing_files.append(mesh)
    out = []
    searched = ", ".join(str(p) for p in package_path()) or "nothing"
    for name, meshes in missing_packages.items():
        out.append(
            f"{len(meshes)} mesh(es) of package '{name}' (e.g. {meshes[0]}) are on no folder of "
            f"the package path (searched: {searched}, then the URDF's folder and its parents): "
            f"the simulator cannot load the robot; add the folder holding {name} to "
            "MOBMAN_PACKAGE_PATH"
        )
    if missing_files:
        out.append(
            f"{len(missing_files)} mesh file(s) do not exist (e.g. {missing_files[0]}): the simulator "
            "cannot load them; fix the file names in the URDF"
        )
    return out


def _is_placeholder_inertia(mass: float, inertia: tuple[float, float, float]) -> bool:
    if mass <= MASSLESS_KG:
        return False
    if all(v == 0.0 for v in inertia):
        return True
    return inertia[0] == inertia[1] == inertia[2] and any(
        math.isclose(inertia[0], p, rel_tol=1e-9) for p in PLACEHOLDER_INERTIAS
    )


def _warnings(info: UrdfInfo, proposal: Proposal, base_warnings: list[str]) -> list[str]:
    out: list[str] = []
    owner = proposal.group_of_joint()
    base = proposal.base
    wheels_passive = set(base.wheels + base.passive) if base is not None else set()
    for j in info.movable_joints:
        if j.type != "continuous" and not j.has_limits and j.name not in wheels_passive:
            where = "held at 0" if owner.get(j.name) == "hold" else f"in group {owner.get(j.name)}"
            out.append(
                f"joint {j.name} is {j.type} without position limits ({where}): nothing keeps it in "
                "a range and URDF readers disagree on what that means; add <limit lower=... upper=...> "
                "to the URDF, or make it continuous if it turns freely"
            )
    for name in proposal.effort_placeholders:
        out.append(
            f"joint {name} has no effort limit in the URDF (effort 0) and group {owner[name]} "
            f"actuates it: mobman clamps its commands to that limit, so set effort_limits in the "
            f"robot file ({name}: <N·m or N>; init writes a placeholder of {EFFORT_PLACEHOLDER:g})"
        )
    out.extend(base_warnings)
    out.extend(_mesh_warnings(info))
    root = info.root_link
    bare = _links_without_inertial(info.path)
    massless = [
        link.name
        for link in info.links
        if link.mass_kg <= MASSLESS_KG
        and info.children(link.name)
        and link.name in info.parent_joint
        and info.parent_joint[link.name].movable
    ]
    if massless:
        out.append(
            f"link(s) {_some(massless)} move on a joint with (almost) no mass but carry other "
            "links: a placeholder <inertial>? the simulator and the models take it as written "
            "(an intermediate massless body makes the dynamics ill-conditioned); give their real "
            "mass and inertia"
        )
    no_inertial = [link.name for link in info.links if link.name in bare and link.name != root]
    if no_inertial:
        out.append(
            f"link(s) {_some(no_inertial)} have no <inertial>: PyBullet gives each 1 kg and "
            "a unit inertia where Pinocchio's models see no mass, so the simulated robot is "
            "heavier than the controllers' model; give them an <inertial> (mass 0 for frames)"
        )
    placeholders = [
        link.name for link in info.links if _is_placeholder_inertia(link.mass_kg, link.inertia_kgm2)
    ]
    if placeholders:
        out.append(
            f"link(s) {_some(placeholders)} have a mass but a placeholder inertia (zero, or "
            f"the three moments equal to one of {', '.join(f'{v:g}' for v in PLACEHOLDER_INERTIAS)} "
            "kg·m²): the simulator and the models use it as written; give the real inertia if "
            "these links matter to the dynamics"
        )
    if base is not None:
        fixed_casters = [
            c for c in base.casters if not (c in info.parent_joint and info.parent_joint[c].movable)
        ]
        if fixed_casters:
            out.append(
                f"caster link(s) {_some(fixed_casters)} are welded to the chassis (fixed "
                "joints) and have collisions: they stand for swivel casters the URDF does not "
                "model, so mobman makes fixed caster links frictionless (they slide instead of "
                "braking the base); model the swivel and wheel joints in the URDF (list them "
                "under passive:) for a rolling caster"
            )
    if not proposal.groups:
        out.append(
            "no group found: no serial chain of 3 or more revolute/prismatic joints (an arm) and "
            "no two coaxial continuous wheel joints on the root link (a diff-drive base); write "
            "the groups: of the robot file by hand (mobman.description.robot_file)"
        )
    return out


# --- entry points --------------------------------------------------------------------------


#: The simulator's physics step [s] the damping check assumes.
PHYSICS_DT_S = 1e-3


#: Coulomb friction over this many times I · a_max (a_max: the URDF's velocity limit reached in
#: half a second, as the generated trajectories do) stalls a controller without a friction model.
FRICTION_RATIO = 10.0


def joint_inertias(info: UrdfInfo, positions: Mapping[str, float]) -> dict[str, float]:
    """Each movable joint's inertia [kg·m² or kg].

    Pinocchio's mass matrix diagonal on the fixed root at ``positions`` (0 where not given);
    empty when Pinocchio cannot build the URDF.
    """
    if info.path is None:
        return {}
    try:
        import pinocchio as pin

        model = pin.buildModelFromUrdf(str(info.path))
    except (ImportError, RuntimeError, ValueError):
        return {}
    from mobman.models.arm_pinocchio import configuration

    mass = pin.crba(model, model.createData(), configuration(model, positions))
    return {
        model.names[jid]: float(mass[model.joints[jid].idx_v, model.joints[jid].idx_v])
        for jid in range(1, model.njoints)
        if model.joints[jid].nv == 1
    }


def stiff_damping(
    info: UrdfInfo, joints: Sequence[str], inertia: Mapping[str, float], dt_s: float = PHYSICS_DT_S
) -> tuple[str, ...]:
    """The ``joints`` whose URDF damping c exceeds I / dt (I: their inertia).

    Such a damping stops the joint within one explicit step, which PyBullet's integrator cannot
    take (it oscillates and drifts).
    """
    return tuple(
        j
        for j in joints
        if j in inertia
        and info.joint[j].damping > 0.0
        and info.joint[j].damping * dt_s > inertia[j]
    )


def stiff_friction(
    info: UrdfInfo, joints: Sequence[str], inertia: Mapping[str, float]
) -> tuple[str, ...]:
    """The ``joints`` whose URDF friction exceeds :data:`FRICTION_RATIO` · I · a_max."""
    out = []
    for j in joints:
        uj = info.joint[j]
        if j not in inertia or uj.friction <= 0.0 or uj.velocity <= 0.0:
            continue
        if uj.friction > FRICTION_RATIO * inertia[j] * uj.velocity / 0.5:
            out.append(j)
    return tuple(out)


def inspect_urdf_info(info: UrdfInfo) -> UrdfReport:
    """:func:`inspect_urdf` of an already read URDF."""
    root = info.root_link
    frames = _link_frames(info, root)
    base_warnings: list[str] = []
    base = _propose_base(info, frames, base_warnings)
    taken = set(base.wheels + base.passive) if base is not None else set()
    arms = _propose_arms(info, taken)
    groups: tuple[ArmProposal | BaseProposal, ...] = ((base,) if base is not None else ()) + tuple(
        arms
    )
    grouped = taken | {j for a in arms for j in a.joints}
    hold = tuple(
        (j.name, min(max(0.0, j.lower), j.upper))
        for j in info.movable_joints
        if j.name not in grouped
    )
    initial = tuple(
        (j.name, min(max(0.0, j.lower), j.upper))
        for a in arms
        for j in (info.joint[n] for n in a.joints)
        if not (j.lower <= 0.0 <= j.upper)
    )
    actuated = list(base.wheels if base is not None else ()) + [j for a in arms for j in a.joints]
    placeholders = tuple(
        j
        for j in actuated
        if not (math.isfinite(info.joint[j].effort) and info.joint[j].effort > 0.0)
    )
    inertia = joint_inertias(info, {**dict(hold), **dict(initial)})
    stiff = stiff_damping(info, actuated, inertia)
    if stiff:
        base_warnings.append(
            f"the URDF damping of {_some(stiff)} stops their own inertia within one 1 ms step "
            "(damping · dt > inertia): PyBullet's explicit step would make them oscillate and "
            "drift, so the proposal sets joint_damping: false"
        )
    sticky = stiff_friction(info, actuated, inertia)
    if sticky:
        base_warnings.append(
            f"the URDF friction of {_some(sticky)} is over {FRICTION_RATIO:g} times the torque "
            "that accelerates their own inertia at their limits: the controllers, which have no "
            "friction model, would stall on them, so the proposal sets joint_friction: false"
        )
    proposal = Proposal(groups, hold, initial, placeholders, stiff, sticky)
    owner = proposal.group_of_joint()
    joints = tuple(
        JointReport(
            j.name,
            j.type,
            j.parent,
            j.child,
            j.lower,
            j.upper,
            j.effort,
            j.velocity,
            owner.get(j.name, "hold" if j.movable else ""),
        )
        for j in info.joints
    )
    links = tuple(
        LinkReport(link.name, link.mass_kg, link.inertia_kgm2, link.has_collision)
        for link in info.links
    )
    return UrdfReport(
        robot=info.name,
        path=info.path,
        root_link=root,
        total_mass_kg=float(sum(link.mass_kg for link in info.links)),
        joints=joints,
        links=links,
        proposal=proposal,
        warnings=tuple(_warnings(info, proposal, base_warnings)),
    )


def inspect_urdf(path: str | Path) -> UrdfReport:
    """Read a URDF's joints, limits and masses and propose its groups (module docstring).

    Raises:
        ModelError: The file is missing or is not a URDF.
    """
    return inspect_urdf_info(read_urdf(path))


# --- the robot file ------------------------------------------------------------------------


def _scalar(value: str) -> str:
    """``value`` as a YAML scalar, in a block or a flow list (quoted unless a plain name)."""
    if _PLAIN.fullmatch(value):
        try:  # read back as itself (not a number, a boolean or null), alone and in a list
            if yaml.safe_load(value) == value and yaml.safe_load(f"[{value}]") == [value]:
                return value
        except yaml.YAMLError:
            pass
    return _quote(value)


def _quote(value: str) -> str:
    return "'" + value.replace("'", "''") + "'"


def _flow(names: Sequence[str]) -> str:
    return "[" + ", ".join(_scalar(n) for n in names) + "]"


def _number(value: float) -> str:
    return repr(float(value))


def _urdf_reference(urdf: Path, out_dir: Path) -> str:
    """``urdf:`` as a robot file in ``out_dir`` writes it.

    Relative to ``out_dir`` when they share a folder (other than the file system's root), else a
    ``package://`` URI when the URDF is in a package of the package path, else absolute.
    """
    urdf = urdf.resolve()
    out_dir = out_dir.resolve()
    try:
        common = Path(os.path.commonpath([urdf, out_dir]))
        if common != Path(common.anchor):
            return Path(os.path.relpath(urdf, out_dir)).as_posix()
    except ValueError:  # another drive
        pass
    for folder in package_path():
        try:
            rest = urdf.relative_to(folder.resolve())
        except (ValueError, OSError):
            continue
        if not rest.parts:
            continue
        # a folder holding packages (NAME is rest's first folder), or a package's own folder
        for candidate in (
            f"{PACKAGE_PREFIX}{rest.as_posix()}",
            f"{PACKAGE_PREFIX}{folder.name}/{rest.as_posix()}",
        ):
            try:
                if resolve_package_uri(candidate).resolve() == urdf:
                    return candidate
            except (ModelError, OSError):
                continue
    return str(urdf)


def _limits_text(lower: float, upper: float, unit: str) -> str:
    if not (math.isfinite(lower) and math.isfinite(upper)):
        return "no limits"
    return f"{lower:g} .. {upper:g} {unit}"


def proposal_yaml(report: UrdfReport, urdf_path: str | Path, out_path: str | Path) -> str:
    """The proposal as a robot file's YAML text, with comments.

    Args:
        report: What :func:`inspect_urdf` found.
        urdf_path: The URDF the file names.
        out_path: Where the file will be written (``urdf:`` is relative to its folder when they
            share a folder, else a ``package://`` URI or an absolute path).

    Raises:
        ModelError: Nothing to propose (no arm, no base): a robot file needs a group.
    """
    proposal = report.proposal
    if not proposal.groups:
        raise ModelError(
            f"no joint group found in {urdf_path}: no serial chain of 3 or more revolute/prismatic "
            "joints and no pair of coaxial wheel joints on the root link",
            hint="write the robot file's groups by hand (`mobman robot inspect FILE.urdf` lists the joints)",
            urdf=str(urdf_path),
        )
    urdf = Path(urdf_path)
    out = Path(out_path)
    joint = {j.name: j for j in report.joints}
    lines = [
        f"# Robot file proposed by `mobman robot init` for {urdf.name} (robot {report.robot!r}).",
        "# A guess from the URDF's structure: check the groups (mobman robot inspect "
        f"{urdf.name}), then run: mobman up --robot {out.name}",
        f"name: {_scalar(report.robot or out.stem)}",
        f"urdf: {_scalar(_urdf_reference(urdf, out.parent))}",
    ]
    if proposal.base is not None:
        lines.append(
            "# a diff_drive base: the robot is a free body standing on the floor (fixed_base: false)"
        )
    else:
        lines.append(
            f"# no drive wheels: the root link {report.root_link} is welded to the world (fixed_base: true)"
        )
    lines.append("groups:")
    for g in proposal.groups:
        lines.append(f"  {g.name}:")
        lines.append(f"    kind: {g.kind}")
        if isinstance(g, BaseProposal):
            side = (
                f"y < 0 in {report.root_link}'s frame"
                if abs(g.axle[1]) > _COS_10_DEG
                else "the axle is not along y: see the warnings"
            )
            lines.append(f"    # drive wheels: right ({side}), then left; {g.track_m:g} m apart")
            lines.append(f"    wheels: {_flow(g.wheels)}")
            lines.append(
                "    # links touching the floor besides the wheels (fixed ones are made frictionless)"
            )
            lines.append(f"    casters: {_flow(g.casters)}")
            if g.passive:
                lines.append("    # unactuated joints of the casters, published with the group")
                lines.append(f"    passive: {_flow(g.passive)}")
        else:
            first, last = joint[g.joints[0]], joint[g.joints[-1]]
            lines.append(f"    # base to tip: {first.parent} .. {last.child}")
            lines.append(f"    joints: {_flow(g.joints)}")
            lines.append(f"    tool_frame: {_scalar(g.tool_frame)}")
    if proposal.hold:
        lines.append(
            "# movable joints in no group, welded at these positions [rad or m] (0 clipped into the limits)"
        )
        lines.append("hold:")
        for name, value in proposal.hold:
            j = joint[name]
            unit = "m" if j.type == "prismatic" else "rad"
            lines.append(
                f"  {_scalar(name)}: {_number(value)}  # {j.type}, {_limits_text(j.lower, j.upper, unit)}"
            )
    if proposal.initial_positions:
        lines.append("# grouped joints whose 0 is outside their limits start at the nearest limit")
        lines.append("initial_positions:")
        for name, value in proposal.initial_positions:
            lines.append(f"  {_scalar(name)}: {_number(value)}")
    if proposal.effort_placeholders:
        lines.append(
            "# PLACEHOLDERS: the URDF gives these actuated joints no effort limit; set the real ones [N·m or N]"
        )
        lines.append("effort_limits:")
        for name in proposal.effort_placeholders:
            lines.append(f"  {_scalar(name)}: {_number(EFFORT_PLACEHOLDER)}  # TODO")
    if proposal.stiff_damping:
        lines.append(
            "# the URDF's joint damping is too stiff for the simulator's 1 ms step on "
            + ", ".join(proposal.stiff_damping)
        )
        lines.append("joint_damping: false")
    if proposal.stiff_friction:
        lines.append(
            "# the URDF's joint friction stalls controllers without a friction model on "
            + ", ".join(proposal.stiff_friction)
        )
        lines.append("joint_friction: false")
    if report.warnings:
        lines.append("# Warnings (mobman robot inspect):")
        for w in report.warnings:
            lines.append(f"# - {w}")
    return "\n".join(lines) + "\n"
