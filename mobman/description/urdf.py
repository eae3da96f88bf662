"""What a URDF holds, read once: its links, joints, limits and masses (no simulator, no Pinocchio).

:func:`read_urdf` parses the XML with the standard library; :class:`UrdfInfo` answers the
questions robot files, ``mobman robot inspect`` and the simulator ask of a description: which
joints move, which link is the root, which joints are a link's ancestors.
"""

from __future__ import annotations

import functools
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

from mobman.errors import ModelError

__all__ = ["MOVABLE", "UrdfInfo", "UrdfJoint", "UrdfLink", "read_urdf", "read_urdf_text"]

#: URDF joint types with a degree of freedom mobman handles.
MOVABLE: frozenset[str] = frozenset({"revolute", "continuous", "prismatic"})


def _floats(text: str | None, n: int, default: float = 0.0) -> tuple[float, ...]:
    if not text:
        return (default,) * n
    values = tuple(float(v) for v in text.split())
    if len(values) != n:
        raise ValueError(f"{text!r} is not {n} numbers")
    return values


@dataclass(frozen=True)
class UrdfJoint:
    """One ``<joint>``.

    Attributes:
        name: Joint name.
        type: ``revolute``, ``continuous``, ``prismatic``, ``fixed``, ``floating`` or ``planar``.
        parent: Parent link.
        child: Child link.
        xyz: Origin translation in the parent link [m].
        rpy: Origin roll, pitch, yaw [rad] (fixed axes x, y, z).
        axis: Joint axis in the child frame (unit vector; (1, 0, 0) when the URDF gives none).
        lower: Lower position limit [rad or m] (-inf when none).
        upper: Upper position limit [rad or m] (+inf when none).
        effort: Effort limit [N·m or N] (0 when none).
        velocity: Velocity limit [rad/s or m/s] (0 when none).
        has_limits: Whether a ``<limit>`` gives both positions (revolute, prismatic).
        damping: ``<dynamics damping>`` [N·m·s/rad].
        friction: ``<dynamics friction>`` [N·m].
    """

    name: str
    type: str
    parent: str
    child: str
    xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    axis: tuple[float, float, float] = (1.0, 0.0, 0.0)
    lower: float = -math.inf
    upper: float = math.inf
    effort: float = 0.0
    velocity: float = 0.0
    has_limits: bool = False
    damping: float = 0.0
    friction: float = 0.0

    @property
    def movable(self) -> bool:
        """Whether the joint has one degree of freedom (revolute, continuous, prismatic)."""
        return self.type in MOVABLE


@dataclass(frozen=True)
class UrdfLink:
    """One ``<link>``.

    Attributes:
        name: Link name.
        mass_kg: ``<inertial><mass>`` [kg] (0 without an inertial).
        inertia_kgm2: (ixx, iyy, izz) [kg·m²].
        has_collision: Whether it has a ``<collision>``.
        has_visual: Whether it has a ``<visual>``.
        meshes: Mesh file names of its visuals and collisions, as written.
    """

    name: str
    mass_kg: float = 0.0
    inertia_kgm2: tuple[float, float, float] = (0.0, 0.0, 0.0)
    has_collision: bool = False
    has_visual: bool = False
    meshes: tuple[str, ...] = ()


@dataclass(frozen=True)
class UrdfInfo:
    """A URDF's robot: its links and joints in file order.

    Attributes:
        name: ``<robot name>``.
        links: Every link.
        joints: Every joint.
        path: The file it was read from (None: from text).
    """

    name: str
    links: tuple[UrdfLink, ...]
    joints: tuple[UrdfJoint, ...]
    path: Path | None = None

    @functools.cached_property
    def joint(self) -> dict[str, UrdfJoint]:
        """Joint name → joint."""
        return {j.name: j for j in self.joints}

    @functools.cached_property
    def link(self) -> dict[str, UrdfLink]:
        """Link name → link."""
        return {link.name: link for link in self.links}

    @functools.cached_property
    def parent_joint(self) -> dict[str, UrdfJoint]:
        """Child link name → the joint that carries it."""
        return {j.child: j for j in self.joints}

    @property
    def root_link(self) -> str:
        """The link no joint carries."""
        roots = [link.name for link in self.links if link.name not in self.parent_joint]
        return roots[0] if roots else ""

    @property
    def movable_joints(self) -> tuple[UrdfJoint, ...]:
        """Revolute, continuous and prismatic joints, in file order."""
        return tuple(j for j in self.joints if j.movable)

    def has_frame(self, name: str) -> bool:
        """Whether ``name`` is a link or a joint (both are Pinocchio frames)."""
        return name in self.link or name in self.joint

    def ancestors(self, link: str) -> tuple[UrdfJoint, ...]:
        """The joints from the root down to ``link``, root first."""
        chain: list[UrdfJoint] = []
        seen: set[str] = set()
        while link in self.parent_joint and link not in seen:
            seen.add(link)
            j = self.parent_joint[link]
            chain.append(j)
            link = j.parent
        return tuple(reversed(chain))

    def children(self, link: str) -> tuple[UrdfJoint, ...]:
        """The joints whose parent is ``link``."""
        return tuple(j for j in self.joints if j.parent == link)


def _joint(el: ET.Element) -> UrdfJoint:
    name = el.get("name", "")
    parent, child = el.find("parent"), el.find("child")
    origin, axis, limit, dyn = (
        el.find("origin"),
        el.find("axis"),
        el.find("limit"),
        el.find("dynamics"),
    )
    kind = el.get("type", "")
    lower, upper, effort, velocity, has_limits = -math.inf, math.inf, 0.0, 0.0, False
    if limit is not None:
        effort = float(limit.get("effort", 0.0))
        velocity = float(limit.get("velocity", 0.0))
        if kind != "continuous" and "lower" in limit.attrib and "upper" in limit.attrib:
            lower, upper, has_limits = float(limit.get("lower")), float(limit.get("upper")), True  # type: ignore[arg-type]
    ax = _floats(axis.get("xyz") if axis is not None else None, 3)
    norm = math.sqrt(sum(a * a for a in ax))
    ax = tuple(a / norm for a in ax) if norm > 0 else (1.0, 0.0, 0.0)
    return UrdfJoint(
        name=name,
        type=kind,
        parent=parent.get("link", "") if parent is not None else "",
        child=child.get("link", "") if child is not None else "",
        xyz=_floats(origin.get("xyz") if origin is not None else None, 3),  # type: ignore[arg-type]
        rpy=_floats(origin.get("rpy") if origin is not None else None, 3),  # type: ignore[arg-type]
        axis=ax,  # type: ignore[arg-type]
        lower=lower,
        upper=upper,
        effort=effort,
        velocity=velocity,
        has_limits=has_limits,
        damping=float(dyn.get("damping", 0.0)) if dyn is not None else 0.0,
        friction=float(dyn.get("friction", 0.0)) if dyn is not None else 0.0,
    )


def _link(el: ET.Element) -> UrdfLink:
    inertial = el.find("inertial")
    mass, inertia = 0.0, (0.0, 0.0, 0.0)
    if inertial is not None:
        m = inertial.find("mass")
        mass = float(m.get("value", 0.0)) if m is not None else 0.0
        i = inertial.find("inertia")
        if i is not None:
            inertia = (float(i.get("ixx", 0.0)), float(i.get("iyy", 0.0)), float(i.get("izz", 0.0)))
    meshes = tuple(m.get("filename", "") for m in el.iter("mesh") if m.get("filename"))
    return UrdfLink(
        name=el.get("name", ""),
        mass_kg=mass,
        inertia_kgm2=inertia,
        has_collision=el.find("collision") is not None,
        has_visual=el.find("visual") is not None,
        meshes=meshes,
    )


def read_urdf_text(text: str, path: Path | None = None) -> UrdfInfo:
    """Parse URDF text (:class:`UrdfInfo`).

    Raises:
        ModelError: Not XML, or not a ``<robot>``, or a number that is not one.
    """
    where = str(path) if path is not None else "the URDF text"
    try:
        root = ET.fromstring(text)
        if root.tag != "robot":
            raise ValueError(f"the root element is <{root.tag}>, not <robot>")
        return UrdfInfo(
            name=root.get("name", ""),
            links=tuple(_link(el) for el in root.findall("link")),
            joints=tuple(_joint(el) for el in root.findall("joint")),
            path=path,
        )
    except (ET.ParseError, ValueError, TypeError) as exc:
        raise ModelError(
            f"cannot read {where}: {exc}", hint="give a valid URDF file", path=where
        ) from None


@functools.lru_cache(maxsize=32)
def _read_cached(path: str, mtime_ns: int) -> UrdfInfo:
    p = Path(path)
    return read_urdf_text(p.read_text(), p)


def read_urdf(path: str | Path) -> UrdfInfo:
    """Parse a URDF file (cached per file and modification time).

    Raises:
        ModelError: The file is missing or is not a URDF.
    """
    p = Path(path)
    try:
        mtime = p.stat().st_mtime_ns
    except OSError:
        raise ModelError(
            f"no URDF file {str(p)!r}", hint="give the path of an existing .urdf", path=str(p)
        ) from None
    return _read_cached(str(p.resolve()), mtime)
