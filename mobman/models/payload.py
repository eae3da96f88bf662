"""A payload at the WAM's tool: a point mass rigidly fixed to the tool frame (DH frame 7).

Frame: the payload's centre of mass is given in the **tool frame** ``wam_tool`` (URDF link, = DH
frame 7: ``wam_link_7`` translated by d7 = 0.06 m along its z axis, same axes), in metres. The
payload is a point mass (no rotational inertia about its centre of mass).

Two views of one payload, kept consistent here:

* the simulator's: :func:`urdf_with_payload` writes the payload into the URDF's ``wam_tool`` link
  (its ``<inertial>``: mass and origin = the centre of mass); PyBullet and Pinocchio both lump a
  fixed link's inertia into its parent (``wam_link_7``);
* the model's: :func:`add_payload` adds the same inertia to joint 7's body of a Pinocchio model.

:func:`payload_parameters_in_link7` gives the payload's 10 inertial parameters in joint 7's frame,
in the order of Pinocchio's joint-torque regressor (``pin.computeJointTorqueRegressor``):
(m, m·cx, m·cy, m·cz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz), inertia about joint 7's origin.

Pure numpy / Pinocchio.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import cast

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from mobman.errors import ModelError

__all__ = [
    "Payload",
    "TOOL_IN_LINK7_M",
    "TOOL_LINK",
    "LINK7_JOINT",
    "urdf_with_payload",
    "add_payload",
    "payload_parameters_in_link7",
    "payload_from_parameters",
]

#: The tool link of the URDFs (``robots/wam.urdf``, ``robots/twil_wam.urdf``).
TOOL_LINK = "wam_tool"
#: Pinocchio joint carrying the tool.
LINK7_JOINT = "wam_joint_7"
#: The tool frame's origin in joint 7's frame [m] (d7; same axes).
TOOL_IN_LINK7_M: tuple[float, float, float] = (0.0, 0.0, 0.06)


@dataclass(frozen=True)
class Payload:
    """A point mass at the tool.

    Attributes:
        mass_kg: Mass [kg] (>= 0; 0 = no payload).
        com_in_tool_m: Its position in the tool frame ``wam_tool`` [m].
    """

    mass_kg: float = 0.0
    com_in_tool_m: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.mass_kg) and self.mass_kg >= 0.0):
            raise ModelError(f"payload mass {self.mass_kg} kg", hint="give a finite mass >= 0 kg")
        if len(self.com_in_tool_m) != 3 or not all(math.isfinite(v) for v in self.com_in_tool_m):
            raise ModelError(
                f"payload centre of mass {self.com_in_tool_m}", hint="give three finite numbers [m]"
            )

    @property
    def com_in_link7_m(self) -> NDArray[np.float64]:
        """The centre of mass in joint 7's frame [m]."""
        return cast(
            "NDArray[np.float64]",
            np.asarray(self.com_in_tool_m, dtype=np.float64) + np.asarray(TOOL_IN_LINK7_M),
        )


#: A tool link this light [kg] counts as massless (the simulator gives links the URDF leaves
#: without an inertial a microgram).
BARE_MASS_KG = 1e-6


def urdf_with_payload(urdf_xml: str, payload: Payload, tool_link: str = TOOL_LINK) -> str:
    """The URDF text with ``payload`` as the tool link's inertial (mass, origin = COM).

    The tool link (the WAM's ``wam_tool`` by default; an arm group's tool frame) must be
    massless, as the shipped URDFs' is, so its inertial becomes exactly the payload's.

    Raises:
        ModelError: The URDF has no such link, or that link already has a mass.
    """
    pattern = re.compile(r'(<link\s+name="' + re.escape(tool_link) + r'"\s*>)(.*?)(</link>)', re.S)
    found = pattern.search(urdf_xml)
    if found is None:
        raise ModelError(
            f"the URDF has no link {tool_link!r}",
            hint="put the payload on an arm whose tool frame is a massless link",
        )
    mass = re.search(r'<mass\s+value="([^"]+)"', found.group(2))
    if mass is not None and float(mass.group(1)) > BARE_MASS_KG:
        raise ModelError(
            f"{tool_link} already has a mass ({mass.group(1)} kg)",
            hint="start from the shipped URDF",
        )
    x, y, z = (repr(float(v)) for v in payload.com_in_tool_m)
    inertial = (
        f'<inertial><origin xyz="{x} {y} {z}" rpy="0 0 0"/><mass value="{float(payload.mass_kg)!r}"/>'
        '<inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>'
    )
    body = re.sub(r"<inertial>.*?</inertial>", "", found.group(2), flags=re.S)
    return (
        urdf_xml[: found.start()]
        + found.group(1)
        + inertial
        + body
        + found.group(3)
        + urdf_xml[found.end() :]
    )


def _joint_id(model: pin.Model, joint: str) -> int:
    if not model.existJointName(joint):
        raise ModelError(
            f"the model has no joint {joint!r}",
            hint="build it from robots/wam.urdf or twil_wam.urdf",
        )
    return int(model.getJointId(joint))


def add_payload(model: pin.Model, payload: Payload, joint: str = LINK7_JOINT) -> pin.Model:
    """A copy of ``model`` with ``payload`` added to the body of ``joint`` (joint 7).

    Raises:
        ModelError: The model has no such joint.
    """
    out = model.copy()
    jid = _joint_id(out, joint)
    out.inertias[jid] = out.inertias[jid] + pin.Inertia(
        float(payload.mass_kg), payload.com_in_link7_m, np.zeros((3, 3))
    )
    return out


def payload_parameters_in_link7(payload: Payload) -> NDArray[np.float64]:
    """The 10 inertial parameters of the point mass in joint 7's frame, Pinocchio's order.

    M [kg], m·c [kg·m] ×3, Ixx, Ixy, Iyy, Ixz, Iyz, Izz [kg·m²] about joint 7's origin.
    """
    c = payload.com_in_link7_m
    return np.asarray(
        pin.Inertia(float(payload.mass_kg), c, np.zeros((3, 3))).toDynamicParameters(),
        dtype=np.float64,
    )


def payload_from_parameters(theta: ArrayLike, min_mass_kg: float = 1e-6) -> Payload:
    """The point mass of inertial parameters ``theta``: mass m and COM m·c / m in the tool frame.

    ``theta``'s first four are Pinocchio's order in joint 7's frame (m, m·c); the mass is floored at
    ``min_mass_kg`` for the division.
    """
    th = np.asarray(theta, dtype=np.float64).reshape(-1)
    mass = float(th[0])
    com = th[1:4] / max(mass, min_mass_kg) - np.asarray(TOOL_IN_LINK7_M)
    return Payload(max(mass, 0.0), (float(com[0]), float(com[1]), float(com[2])))
