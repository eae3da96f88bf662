#!/usr/bin/env python3
"""Generate ``robots/wam.urdf`` (Barrett WAM 7-DOF) from the numbers in ``mobman/models/wam.py``.

Usage:
    python mobman/data/robots/make_wam_urdf.py            # (re)write wam.urdf beside it
    python mobman/data/robots/make_wam_urdf.py --check    # exit 1 if robots/wam.urdf is not what this writes

Sources of the numbers (all held in mobman/models/wam.py): DH table libbarrett ``wam7w.conf`` /
thesis Table 3 (d₇ = 0.06 m, thesis); base offset thesis eq. (131); masses, COMs and inertias Barrett
"WAM Inertial Specifications AC-02" (via OpenRAVE ``wam7.kinbody.xml``, link-1 mass from libbarrett);
limits: OpenRAVE (effort = its peak torques). Geometry: simple cylinders and boxes sized by eye.

Frame layout (how the URDF realises the standard DH chain Tᵢ = Rz(θᵢ)Tz(dᵢ)Tx(aᵢ)Rx(αᵢ)):
    * ``wam_mount`` (root) → fixed → ``wam_link_base`` at (0.22, 0.14, 0.346), no rotation:
      ``wam_link_base`` *is* DH frame 0 (the shoulder). The thesis's row "0: α = −π" is not applied.
    * URDF link i's frame Fᵢ = DH frame i−1 rotated by θᵢ about z: Fᵢ = ⁰Tᵢ₋₁ Rz(θᵢ). Joint i+1's
      ``<origin>`` is the constant part Tz(dᵢ)Tx(aᵢ)Rx(αᵢ): xyz = (aᵢ, 0, dᵢ), rpy = (αᵢ, 0, 0); every
      joint turns about its own z. So DH frame i = Fᵢ · (R = Rx(αᵢ), p = (aᵢ, 0, dᵢ)).
    * Barrett's COM cᵢ and tensor Lᵢ (in DH frame i) therefore become COM_urdf = R cᵢ + p and
      L_urdf = R Lᵢ Rᵀ in Fᵢ (the pitfall ufrgs_wam fell into).
    * ``wam_mount`` and ``wam_tool`` (fixed, no geometry for the tool) carry an explicit zero
      ``<inertial>``: PyBullet would otherwise give each 1 kg and 1 kg·m². ``wam_tool`` is
      DH frame 7, at (0, 0, d₇) from ``wam_link_7``.
    * Joint damping and friction are 0: the controllers' model (Pinocchio / Lagrange–Euler) has
      neither, and the simulator must match it (PyBullet adds linear/angular link damping 0.04 by
      default: the simulator has to set it to 0 with changeDynamics, or document the mismatch).
    * No rotor inertias (``<dynamics>`` has no armature in URDF) and no tool plate.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROBOTS_DIR = Path(__file__).resolve().parent
REPO_ROOT = ROBOTS_DIR.parents[2]  # mobman/data/robots → the checkout (run as a script)
if str(REPO_ROOT) not in sys.path:
    sys.path.insert(0, str(REPO_ROOT))

from mobman.models import wam  # noqa: E402 (after sys.path points at the checkout: run as a script)

URDF_PATH = ROBOTS_DIR / "wam.urdf"

# Shapes per URDF link, in that link's frame Fᵢ: (kind, size, xyz, rpy, material).
# kind "cylinder": size = (radius, length) along the shape's z; "box": size = (x, y, z).
_HALF_PI = np.pi / 2
_GEOMETRY: dict[
    str, list[tuple[str, tuple[float, ...], tuple[float, ...], tuple[float, ...], str]]
] = {
    "wam_link_base": [
        ("box", (0.30, 0.28, 0.25), (-0.04, 0.0, -0.22), (0.0, 0.0, 0.0), "wam_white")
    ],
    "wam_link_1": [("cylinder", (0.09, 0.20), (0.0, 0.0, -0.10), (0.0, 0.0, 0.0), "wam_grey")],
    "wam_link_2": [("cylinder", (0.08, 0.18), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), "wam_white")],
    "wam_link_3": [("cylinder", (0.045, 0.45), (0.0, 0.0, 0.275), (0.0, 0.0, 0.0), "wam_grey")],
    "wam_link_4": [
        ("box", (0.10, 0.10, 0.10), (-0.0225, 0.0, 0.0), (0.0, 0.0, 0.0), "wam_white"),
        ("cylinder", (0.04, 0.22), (-0.045, -0.16, 0.0), (_HALF_PI, 0.0, 0.0), "wam_grey"),
    ],
    "wam_link_5": [("cylinder", (0.045, 0.06), (0.0, 0.0, 0.27), (0.0, 0.0, 0.0), "wam_white")],
    "wam_link_6": [("cylinder", (0.04, 0.09), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), "wam_grey")],
    "wam_link_7": [("cylinder", (0.04, 0.03), (0.0, 0.0, 0.045), (0.0, 0.0, 0.0), "wam_black")],
}
_MOUNT_PLATE = ("box", (0.44, 0.28, 0.02), (0.22, 0.14, 0.01), (0.0, 0.0, 0.0), "wam_black")
_MATERIALS = {
    "wam_white": "0.9 0.9 0.9 1",
    "wam_grey": "0.55 0.55 0.6 1",
    "wam_black": "0.15 0.15 0.15 1",
}


_ZERO_INERTIAL = [
    "    <inertial>",
    '      <origin xyz="0 0 0" rpy="0 0 0"/>',
    '      <mass value="0"/>',
    '      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>',
    "    </inertial>",
]


def _num(value: float) -> str:
    """Shortest text of a value rounded to 15 significant digits (no -0, no float noise)."""
    value = float(f"{float(value):.15g}")
    if value == 0.0:
        value = 0.0
    return repr(value)


def _vec(values: np.ndarray | tuple[float, ...]) -> str:
    return " ".join(_num(v) for v in values)


def _rot_x(alpha: float) -> np.ndarray:
    """Rx(α) for α a multiple of π/2, with exact 0/±1 entries."""
    quarter = alpha / _HALF_PI
    if abs(quarter - round(quarter)) > 1e-12:
        raise ValueError(f"DH twist {alpha} is not a multiple of pi/2; extend _rot_x")
    c, s = round(np.cos(alpha)), round(np.sin(alpha))
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def dh_frame_in_urdf_link(i: int, d7: float = wam.D7_THESIS_M) -> tuple[np.ndarray, np.ndarray]:
    """(R, p) of DH frame i in URDF link i's frame Fᵢ: R = Rx(αᵢ), p = (aᵢ, 0, dᵢ); i is 1-based."""
    row = wam.wam_dh(d7)[i - 1]
    return _rot_x(row.alpha), np.array([row.a, 0.0, row.d])


def urdf_inertial(i: int, d7: float = wam.D7_THESIS_M) -> tuple[float, np.ndarray, np.ndarray]:
    """(mass, COM, inertia about COM) of link i re-expressed in URDF link frame Fᵢ."""
    rotation, position = dh_frame_in_urdf_link(i, d7)
    com = rotation @ wam.LINK_COMS_IN_DH_M[i - 1] + position
    inertia = rotation @ wam.LINK_INERTIAS_ABOUT_COM_IN_DH_KG_M2[i - 1] @ rotation.T
    return float(wam.LINK_MASSES_KG[i - 1]), com, inertia


def _inertial_xml(mass: float, com: np.ndarray, inertia: np.ndarray) -> list[str]:
    return [
        "    <inertial>",
        f'      <origin xyz="{_vec(com)}" rpy="0 0 0"/>',
        f'      <mass value="{_num(mass)}"/>',
        (
            f'      <inertia ixx="{_num(inertia[0, 0])}" ixy="{_num(inertia[0, 1])}" '
            f'ixz="{_num(inertia[0, 2])}" iyy="{_num(inertia[1, 1])}" iyz="{_num(inertia[1, 2])}" '
            f'izz="{_num(inertia[2, 2])}"/>'
        ),
        "    </inertial>",
    ]


def _geometry_xml(kind: str, size: tuple[float, ...]) -> str:
    if kind == "cylinder":
        return f'<cylinder radius="{_num(size[0])}" length="{_num(size[1])}"/>'
    return f'<box size="{_vec(size)}"/>'


_Shape = tuple[str, tuple[float, ...], tuple[float, ...], tuple[float, ...], str]


def _shapes_xml(shapes: list[_Shape], *, collision: bool) -> list[str]:
    lines: list[str] = []
    for kind, size, xyz, rpy, material in shapes:
        origin = f'<origin xyz="{_vec(xyz)}" rpy="{_vec(rpy)}"/>'
        geometry = _geometry_xml(kind, size)
        lines += [
            "    <visual>",
            f"      {origin}",
            f"      <geometry>{geometry}</geometry>",
            f'      <material name="{material}"/>',
            "    </visual>",
        ]
        if collision:
            lines += [
                "    <collision>",
                f"      {origin}",
                f"      <geometry>{geometry}</geometry>",
                "    </collision>",
            ]
    return lines


def build_wam_urdf(d7: float = wam.D7_THESIS_M) -> str:
    """The WAM URDF text.

    Args:
        d7: Tool offset d₇ [m] placing ``wam_tool`` and link 7's inertial data.

    Returns:
        The URDF document as a string (ends with a newline).
    """
    dh = wam.wam_dh(d7)
    lines = [
        '<?xml version="1.0"?>',
        "<!-- GENERATED by robots/make_wam_urdf.py from mobman/models/wam.py: do not edit by hand. -->",
        "<!-- Barrett WAM 7-DOF. wam_link_base = DH frame 0 (shoulder); wam_tool = DH frame 7;",
        "     link i's frame = DH frame i-1 rotated by q_i; inertials are Barrett AC-02 re-expressed there.",
        "     Joint damping/friction 0 on purpose (the controllers' model has none). -->",
        '<robot name="wam">',
    ]
    lines += [
        f'  <material name="{name}"><color rgba="{rgba}"/></material>'
        for name, rgba in _MATERIALS.items()
    ]
    # Explicit zero inertials: without one PyBullet gives a link 1 kg and 1 kg·m² (a phantom tool plate).
    lines += [
        '  <link name="wam_mount">',
        *_ZERO_INERTIAL,
        *_shapes_xml([_MOUNT_PLATE], collision=False),
        "  </link>",
    ]
    shoulder = wam.T_SHOULDER_IN_MOUNT[:3, 3]
    lines += [
        '  <joint name="wam_mount_to_base" type="fixed">',
        '    <parent link="wam_mount"/>',
        '    <child link="wam_link_base"/>',
        f'    <origin xyz="{_vec(shoulder)}" rpy="0 0 0"/>',
        "  </joint>",
        '  <link name="wam_link_base">',
        *_inertial_xml(
            wam.BASE_MASS_KG, wam.BASE_COM_IN_SHOULDER_M, wam.BASE_INERTIA_ABOUT_COM_KG_M2
        ),
        *_shapes_xml(_GEOMETRY["wam_link_base"], collision=True),
        "  </link>",
    ]
    parent = "wam_link_base"
    for i in range(1, wam.N_JOINTS + 1):
        link = f"wam_link_{i}"
        if i == 1:
            xyz, rpy = (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
        else:
            previous = dh[i - 2]
            xyz, rpy = (previous.a, 0.0, previous.d), (previous.alpha, 0.0, 0.0)
        lower, upper = wam.POSITION_LIMITS_RAD[i - 1]
        lines += [
            f'  <joint name="{wam.JOINT_NAMES[i - 1]}" type="revolute">',
            f'    <parent link="{parent}"/>',
            f'    <child link="{link}"/>',
            f'    <origin xyz="{_vec(xyz)}" rpy="{_vec(rpy)}"/>',
            '    <axis xyz="0 0 1"/>',
            (
                f'    <limit lower="{_num(lower)}" upper="{_num(upper)}" '
                f'velocity="{_num(wam.VELOCITY_LIMITS_RAD_S[i - 1])}" effort="{_num(wam.EFFORT_LIMITS_NM[i - 1])}"/>'
            ),
            '    <dynamics damping="0" friction="0"/>',
            "  </joint>",
            f'  <link name="{link}">',
            *_inertial_xml(*urdf_inertial(i, d7)),
            *_shapes_xml(_GEOMETRY[link], collision=True),
            "  </link>",
        ]
        parent = link
    last = dh[-1]
    lines += [
        '  <joint name="wam_tool_joint" type="fixed">',
        '    <parent link="wam_link_7"/>',
        '    <child link="wam_tool"/>',
        f'    <origin xyz="{_vec((last.a, 0.0, last.d))}" rpy="{_vec((last.alpha, 0.0, 0.0))}"/>',
        "  </joint>",
        '  <link name="wam_tool">',
        *_ZERO_INERTIAL,
        "  </link>",
        "</robot>",
    ]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Write robots/wam.urdf, or with --check compare it with what would be written."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--check", action="store_true", help="exit 1 if robots/wam.urdf is out of date"
    )
    args = parser.parse_args(argv)
    text = build_wam_urdf()
    if args.check:
        current = URDF_PATH.read_text() if URDF_PATH.exists() else ""
        if current != text:
            print(
                f"{URDF_PATH} is out of date: run python mobman/data/robots/make_wam_urdf.py",
                file=sys.stderr,
            )
            return 1
        print(f"{URDF_PATH} is up to date")
        return 0
    URDF_PATH.write_text(text)
    print(f"wrote {URDF_PATH}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
