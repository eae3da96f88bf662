"""The URDF a simulator loads for a robot file: meshes found, held joints welded.

:func:`prepared_urdf` returns the robot file's URDF itself when nothing needs changing. Otherwise
it writes a copy (once per content, under ``$MOBMAN_CACHE_DIR`` or the temporary folder's
``mobman-urdf/``) where

* every mesh ``filename`` is an absolute path: ``package://NAME/...`` resolved through the
  package path (:mod:`mobman.description.package_path`), a relative name resolved against the
  URDF's folder;
* every held joint (``hold:``) is a ``fixed`` joint whose origin is the old origin composed with
  the joint's motion at its hold position (a rotation about its axis, or a translation along it),
  so the links stand exactly where the moving joint would hold them, and no controller or motor
  has to hold them;
* every other link without an ``<inertial>`` gets :data:`BARE_LINK_MASS_KG`: PyBullet gives such
  a link 1 kg (a kilogram at a TIAGo's wrist frames that no model has), Pinocchio none;
* each drive wheel link (``wheel_links``) whose collision is a cylinder collides as a sphere of
  its radius: a flat cylinder stands on the floor on one point of a rim (PyBullet put the
  TIAGo's right wheel on its outer rim, the left on its inner, 4 cm apart), so the base turned
  about a point 19 mm off its axle centre and its odometry drifted 19 mm per radian; a sphere
  touches at the centre of the tread, where the rolling model has it;
* with ``free_root``, a root link without mass (a ``base_footprint``) gets
  :data:`ROOT_MASS_KG` and a tiny inertia: PyBullet makes a body whose root has no mass static,
  so a base whose root is a massless frame would never move.

The rest of the file is untouched, so PyBullet, Pinocchio and the viewers read the same robot.
"""

from __future__ import annotations

import hashlib
import math
import os
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from mobman.description.package_path import PACKAGE_PREFIX, resolve_package_uri
from mobman.errors import ModelError

#: Mass [kg] given to a link the URDF gives no ``<inertial>`` (see the module docstring).
BARE_LINK_MASS_KG = 1e-6
#: Its principal inertias [kg·m²].
BARE_LINK_INERTIA_KGM2 = 1e-12
#: Mass [kg] given to a massless root link of a free base (see the module docstring).
ROOT_MASS_KG = 1e-3
#: Its principal inertias [kg·m²].
ROOT_INERTIA_KGM2 = 1e-7

__all__ = [
    "ROOT_MASS_KG",
    "cache_dir",
    "prepared_urdf",
    "prepared_urdf_text",
    "rpy_of",
    "rotation_of_rpy",
]


def rotation_of_rpy(rpy: Sequence[float]) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll), URDF's fixed-axis convention (3×3)."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = (
        math.cos(r),
        math.sin(r),
        math.cos(p),
        math.sin(p),
        math.cos(y),
        math.sin(y),
    )
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def rpy_of(rotation: np.ndarray) -> tuple[float, float, float]:
    """(roll, pitch, yaw) [rad] of a rotation matrix (inverse of :func:`rotation_of_rpy`)."""
    pitch = math.asin(max(-1.0, min(1.0, -float(rotation[2, 0]))))
    if abs(math.cos(pitch)) > 1e-9:
        roll = math.atan2(float(rotation[2, 1]), float(rotation[2, 2]))
        yaw = math.atan2(float(rotation[1, 0]), float(rotation[0, 0]))
    else:  # gimbal lock: all of the rotation about z
        roll = 0.0
        yaw = math.atan2(-float(rotation[0, 1]), float(rotation[1, 1]))
    return roll, pitch, yaw


def _axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    x, y, z = axis
    c, s = math.cos(angle), math.sin(angle)
    k = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + s * k + (1.0 - c) * (k @ k)


def _numbers(text: str | None) -> np.ndarray:
    return np.array([float(v) for v in text.split()]) if text else np.zeros(3)


def _weld(joint: ET.Element, position: float) -> None:
    kind = joint.get("type", "")
    origin = joint.find("origin")
    if origin is None:
        origin = ET.SubElement(joint, "origin")
    xyz = _numbers(origin.get("xyz"))
    rot = rotation_of_rpy(tuple(_numbers(origin.get("rpy"))))
    ax_el = joint.find("axis")
    axis = _numbers(ax_el.get("xyz")) if ax_el is not None else np.array([1.0, 0.0, 0.0])
    axis = axis / np.linalg.norm(axis)
    if kind in ("revolute", "continuous"):
        rot = rot @ _axis_angle(axis, position)
    elif kind == "prismatic":
        xyz = xyz + rot @ (axis * position)
    joint.set("type", "fixed")
    origin.set("xyz", " ".join(repr(float(v)) for v in xyz))
    origin.set("rpy", " ".join(repr(v) for v in rpy_of(rot)))
    for tag in ("limit", "dynamics", "mimic", "safety_controller", "calibration"):
        for el in joint.findall(tag):
            joint.remove(el)


def _add_inertial(link: ET.Element, mass_kg: float, inertia_kgm2: float) -> None:
    inertial = ET.SubElement(link, "inertial")
    ET.SubElement(inertial, "mass", value=repr(mass_kg))
    i = repr(inertia_kgm2)
    ET.SubElement(inertial, "inertia", ixx=i, iyy=i, izz=i, ixy="0", ixz="0", iyz="0")


def _give_bare_links_mass(root: ET.Element, root_link: str) -> bool:
    changed = False
    for link in root.findall("link"):
        if link.get("name", "") != root_link and link.find("inertial") is None:
            _add_inertial(link, BARE_LINK_MASS_KG, BARE_LINK_INERTIA_KGM2)
            changed = True
    return changed


def _round_wheels(root: ET.Element, wheel_links: frozenset[str]) -> bool:
    changed = False
    for link in root.findall("link"):
        if link.get("name", "") not in wheel_links:
            continue
        for collision in link.findall("collision"):
            geometry = collision.find("geometry")
            cylinder = geometry.find("cylinder") if geometry is not None else None
            if geometry is None or cylinder is None:
                continue
            radius = cylinder.get("radius", "0")
            geometry.remove(cylinder)
            ET.SubElement(geometry, "sphere", radius=radius)
            changed = True
    return changed


def _root_link(root: ET.Element) -> str:
    children = {
        c.get("link", "") for j in root.findall("joint") if (c := j.find("child")) is not None
    }
    roots = [
        el.get("name", "") for el in root.findall("link") if el.get("name", "") not in children
    ]
    return roots[0] if roots else ""


def _give_root_mass(root: ET.Element) -> bool:
    links = {el.get("name", ""): el for el in root.findall("link")}
    name = _root_link(root)
    roots = [name] if name else []
    if not roots:
        return False
    link = links[roots[0]]
    inertial = link.find("inertial")
    mass = inertial.find("mass") if inertial is not None else None
    if mass is not None and float(mass.get("value", "0")) > 0.0:
        return False
    if inertial is not None:
        link.remove(inertial)
    _add_inertial(link, ROOT_MASS_KG, ROOT_INERTIA_KGM2)
    return True


def prepared_urdf_text(
    text: str,
    folder: Path,
    hold: Mapping[str, float],
    search: Sequence[Path] | None = None,
    *,
    free_root: bool = False,
    wheel_links: Sequence[str] = (),
) -> str | None:
    """The URDF ``text`` with meshes made absolute and ``hold`` joints welded (None: unchanged).

    Args:
        text: URDF XML.
        folder: Its folder (relative mesh names are relative to it).
        hold: Joint name → position it is welded at [rad or m].
        search: Package path (default :func:`mobman.description.package_path.package_path`).
        free_root: The root is free (a base): give a massless root link a mass.
        wheel_links: Drive wheel links whose cylinder collisions become spheres.

    Raises:
        ModelError: Not XML, or a mesh whose package is on no folder of the package path.
    """
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise ModelError(f"cannot parse the URDF: {exc}", hint="give a valid URDF") from None
    changed = False
    for mesh in root.iter("mesh"):
        name = mesh.get("filename", "")
        if not name:
            continue
        if name.startswith(PACKAGE_PREFIX):
            mesh.set("filename", str(resolve_package_uri(name, search, folder)))
            changed = True
        elif name.startswith("file://"):
            mesh.set("filename", name[len("file://") :])
            changed = True
        elif not os.path.isabs(name):
            mesh.set("filename", str((folder / name).resolve()))
            changed = True
    if hold:
        for joint in root.findall("joint"):
            name = joint.get("name", "")
            if name in hold and joint.get("type") in ("revolute", "continuous", "prismatic"):
                _weld(joint, float(hold[name]))
                changed = True
    changed = _give_bare_links_mass(root, _root_link(root)) or changed
    changed = _round_wheels(root, frozenset(wheel_links)) or changed
    if free_root:
        changed = _give_root_mass(root) or changed
    if not changed:
        return None
    return ET.tostring(root, encoding="unicode")


def cache_dir() -> Path:
    """Where prepared URDFs are written (``$MOBMAN_CACHE_DIR`` or ``<tmp>/mobman-urdf``)."""
    base = os.environ.get("MOBMAN_CACHE_DIR")
    folder = Path(base) if base else Path(tempfile.gettempdir()) / "mobman-urdf"
    folder.mkdir(parents=True, exist_ok=True)
    return folder


def prepared_urdf(
    urdf_path: Path,
    hold: Mapping[str, float],
    *,
    free_root: bool = False,
    wheel_links: Sequence[str] = (),
) -> Path:
    """The file to load for ``urdf_path`` with ``hold`` (module docstring).

    Raises:
        ModelError: The URDF cannot be read, or a mesh's package is not found.
    """
    try:
        text = urdf_path.read_text()
    except OSError as exc:
        raise ModelError(f"cannot read {urdf_path}: {exc}", hint="give an existing URDF") from None
    out = prepared_urdf_text(
        text, urdf_path.parent, hold, free_root=free_root, wheel_links=wheel_links
    )
    if out is None:
        return urdf_path
    digest = hashlib.sha256(out.encode()).hexdigest()[:16]
    target = cache_dir() / f"{urdf_path.stem}-{digest}.urdf"
    if not target.is_file():
        fd, tmp = tempfile.mkstemp(dir=target.parent, suffix=".urdf")
        with os.fdopen(fd, "w") as f:
            f.write(out)
        os.replace(tmp, target)
    return target
