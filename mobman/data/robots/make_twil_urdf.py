#!/usr/bin/env python3
"""Generate ``robots/twil.urdf``: the Twil differential-drive base (thesis §2.2.10).

Every number of the description lives in :data:`PARAMS` below, each tagged with its source:

* ``THESIS`` — taken from the thesis (Fig. 25 URDF excerpt, Table 2, eq. 190);
* ``ASSUMED`` — not given anywhere; a plausible value for a base of this size. Change it here,
  re-run ``python mobman/data/robots/make_twil_urdf.py`` and commit the regenerated ``robots/twil.urdf``
  (``tests/test_models_twil_urdf.py`` fails while the two disagree).

Frames and conventions (documented once, here):

* ``twil_base_link`` is the thesis frame {Xc, Yc} (§2.2.10): origin at the centre of the wheel
  axle, **at axle height** (z = wheel radius above the floor), x forward, y to the left, z up.
  The thesis chassis link of Fig. 25 is assumed to have its origin there, so the chassis
  inertial of Fig. 25 is put on ``twil_base_link`` unchanged.
* Wheels: ``twil_wheel_right_joint`` at y = -b, ``twil_wheel_left_joint`` at y = +b, both
  ``continuous`` with axis +y, so a positive joint velocity / positive joint torque drives the
  wheel — and the robot — forward (+x). Wheel 1 of Table 2 is the right wheel (alpha = -pi/2,
  beta = pi), wheel 2 the left one (alpha = pi/2, beta = 0).
* Castor (Table 2 wheel 3, alpha = pi, l = c, d = d3): ``twil_castor_swivel_joint`` (continuous,
  axis +z) at x = -c behind the axle; the castor wheel centre sits d3 further behind the swivel
  axis at zero swivel angle (trailing for forward motion); ``twil_castor_wheel_joint``
  (continuous, axis +y, positive = rolling towards +x of the swivel frame). Campion's castor
  angle is beta_3 = swivel angle + pi/2 and his wheel angle phi_3 = -(castor wheel joint angle)
  (see ``mobman.models.twil``).
* Collision: the wheels collide as **spheres** of the wheel radius (a single contact point gives
  clean rolling contact in PyBullet; a cylinder's rim contact jitters between edge points);
  visuals are cylinders. Chassis, battery and CPU collide as boxes/cylinders above the floor.
* Joint damping and friction are 0 everywhere (the thesis's model has none).
* ``wam_mount`` (fixed, on the top plate) is where the WAM's mounting origin (the corner of its
  base plate) goes: the transform chassis_T_base of eq. (190) with theta_base = 0 and
  (x_base, y_base, z_base) below. The WAM's shoulder lies at (0.22, 0.14, 0.346) m from that
  corner (thesis eq. 131), so y_base = -0.14 puts the shoulder on the robot's symmetry plane;
  ``wam_mount_balance_y`` (-3.6 mm) then moves it so that the arm's mass, not its shoulder
  axis, is on that plane.
  The shoulder is set back behind the axle (ASSUMED, x = -0.14 m): Twil has a single castor,
  behind the axle, and a centred arm reaching forward would put the centre of mass of the
  mobile manipulator in front of the axle, where nothing supports it.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

THESIS = "THESIS"
ASSUMED = "ASSUMED"

#: name -> (value, source, note). Lengths in m, masses in kg, inertias in kg·m².
PARAMS: dict[str, tuple[float, str, str]] = {
    # Chassis: thesis Fig. 25 (inertia about the COM, in the chassis frame).
    "chassis_mass": (6.4923, THESIS, "Fig. 25"),
    "chassis_com_x": (6.3955e-06, THESIS, "Fig. 25"),
    "chassis_com_y": (-2.1963e-17, THESIS, "Fig. 25"),
    "chassis_com_z": (0.27338, THESIS, "Fig. 25"),
    "chassis_ixx": (0.67525, THESIS, "Fig. 25"),
    "chassis_ixy": (0.0014553, THESIS, "Fig. 25"),
    "chassis_ixz": (-0.00017525, THESIS, "Fig. 25"),
    "chassis_iyy": (0.69058, THESIS, "Fig. 25"),
    "chassis_iyz": (-6.3289e-18, THESIS, "Fig. 25"),
    "chassis_izz": (0.28611, THESIS, "Fig. 25"),
    # Drive wheels.
    "half_track_b": (
        0.161,
        THESIS,
        "Fig. 25 right_wheel_suport_joint y; wheel plane assumed there",
    ),
    "wheel_radius_r": (0.10, ASSUMED, ""),
    "wheel_width": (0.04, ASSUMED, ""),
    "wheel_mass": (0.80, ASSUMED, "tyre + hub"),
    "wheel_effort_limit": (20.0, ASSUMED, "N·m at the wheel"),
    "wheel_velocity_limit": (20.0, ASSUMED, "rad/s (2 m/s at r = 0.1 m)"),
    # Castor (Table 2 wheel 3: alpha = pi, l = c, d = d3).
    "castor_l_c": (0.22, ASSUMED, "swivel axis behind the axle"),
    "castor_offset_d3": (0.04, ASSUMED, "trail of the castor wheel behind its swivel axis"),
    "castor_wheel_radius": (0.04, ASSUMED, ""),
    "castor_wheel_width": (0.03, ASSUMED, ""),
    # A light castor (40 g with its fork): the K-model lumps it rigidly into the body, which is
    # accurate only while its swivel inertia and mass are small next to the body's (with 250 g
    # the identified K5, K6 came out ~10 % smaller than the model's).
    "castor_wheel_mass": (0.025, ASSUMED, "small nylon wheel"),
    "castor_fork_mass": (
        0.015,
        ASSUMED,
        "pressed-steel fork + bearing, COM halfway along the trail",
    ),
    # Battery (Bosch 12 V lead-acid, thesis Fig. 29 lists it) and CPU: boxes.
    "battery_mass": (2.60, ASSUMED, "12 V 7 Ah lead-acid"),
    # The chassis inertial of Fig. 25 is on the axle (x = 6e-6 m) and the CPU is put there too,
    # but the battery is ballast behind the axle, over the castor: Twil has a single castor,
    # behind the axle, so a base whose COM were on the axle line would pitch forward onto its
    # bottom plate under any braking (forward tipping starts at a deceleration
    # g·|d|/h_COM; measured in PyBullet with both on the axle, d = -0.9 mm: 10-11 deg pitch in
    # every backstepping goal). With the battery at -0.12 m the base's COM is 3 cm behind the
    # axle (tipping starts at ~1.0 m/s², twice the largest deceleration the backstepping
    # controller asks for), so K5, K6 are small but not zero.
    "battery_x": (-0.12, ASSUMED, "ballast over the castor (forward-tipping margin)"),
    "battery_z": (-0.01, ASSUMED, ""),
    "battery_size_x": (0.15, ASSUMED, ""),
    "battery_size_y": (0.065, ASSUMED, ""),
    "battery_size_z": (0.095, ASSUMED, ""),
    "cpu_mass": (1.50, ASSUMED, "mini-ITX computer"),
    "cpu_x": (0.0, ASSUMED, "on the axle line, with the chassis COM of Fig. 25"),
    "cpu_z": (0.15, ASSUMED, ""),
    "cpu_size_x": (0.17, ASSUMED, ""),
    "cpu_size_y": (0.17, ASSUMED, ""),
    "cpu_size_z": (0.06, ASSUMED, ""),
    # Chassis shape (collision/visual only; the inertia is Fig. 25's).
    "chassis_radius": (0.28, ASSUMED, "round body"),
    "chassis_bottom_z": (-0.05, ASSUMED, "5 cm ground clearance"),
    "top_plate_z": (0.50, ASSUMED, "mid-plane of the top plate, above the axle"),
    # WAM mount, eq. (190): chassis_T_base, theta_base = 0.
    "wam_shoulder_x": (-0.14, ASSUMED, "shoulder set back behind the axle (stability)"),
    "wam_mount_theta": (0.0, THESIS, "eq. 190 with the arm aligned with the base"),
    "wam_shoulder_in_mount_x": (0.22, THESIS, "eq. 131"),
    "wam_shoulder_in_mount_y": (0.14, THESIS, "eq. 131"),
    # The WAM's links carry their masses 3.6 mm (30 kg-weighted) to the +y side of the shoulder
    # axis at every pose with joint 1 = 0 (INITIAL and HOME alike), which puts the mobile
    # manipulator's COM 2.6 mm off the symmetry plane: a v/omega coupling (-m_c y_c) the K-form
    # cannot hold (measured: 17 % of the K5 omega^2 effect in a turn). Shifting the mount by the
    # same amount centres the arm's mass, not its shoulder axis, on the symmetry plane.
    "wam_mount_balance_y": (
        -0.0036,
        ASSUMED,
        "arm's mass on the symmetry plane (twil_wam com_y ~ 0)",
    ),
}


def value(name: str) -> float:
    """The value of one parameter of :data:`PARAMS`."""
    return PARAMS[name][0]


def _f(x: float) -> str:
    """Format a float reproducibly (12 significant digits, no '-0')."""
    text = f"{x:.12g}"
    return "0" if text == "-0" else text


def _cyl_inertia(m: float, radius: float, length: float) -> tuple[float, float]:
    """(about the axis, about a diameter) of a solid cylinder."""
    return 0.5 * m * radius**2, m * (3.0 * radius**2 + length**2) / 12.0


def _box_inertia(m: float, sx: float, sy: float, sz: float) -> tuple[float, float, float]:
    return m * (sy**2 + sz**2) / 12.0, m * (sx**2 + sz**2) / 12.0, m * (sx**2 + sy**2) / 12.0


def _inertial(
    m: float,
    xyz: tuple[float, float, float],
    ixx: float,
    iyy: float,
    izz: float,
    ixy: float = 0.0,
    ixz: float = 0.0,
    iyz: float = 0.0,
) -> str:
    return (
        "    <inertial>\n"
        f'      <origin xyz="{_f(xyz[0])} {_f(xyz[1])} {_f(xyz[2])}" rpy="0 0 0"/>\n'
        f'      <mass value="{_f(m)}"/>\n'
        f'      <inertia ixx="{_f(ixx)}" ixy="{_f(ixy)}" ixz="{_f(ixz)}" iyy="{_f(iyy)}" '
        f'iyz="{_f(iyz)}" izz="{_f(izz)}"/>\n'
        "    </inertial>\n"
    )


def _shape(
    tag: str,
    geometry: str,
    xyz: tuple[float, float, float] = (0, 0, 0),
    rpy: tuple[float, float, float] = (0, 0, 0),
    material: str = "",
) -> str:
    mat = f'      <material name="{material}"/>\n' if (material and tag == "visual") else ""
    return (
        f"    <{tag}>\n"
        f'      <origin xyz="{_f(xyz[0])} {_f(xyz[1])} {_f(xyz[2])}" '
        f'rpy="{_f(rpy[0])} {_f(rpy[1])} {_f(rpy[2])}"/>\n'
        f"      <geometry>{geometry}</geometry>\n"
        f"{mat}"
        f"    </{tag}>\n"
    )


def _joint(
    name: str,
    kind: str,
    parent: str,
    child: str,
    xyz: tuple[float, float, float],
    axis: tuple[float, float, float] | None = None,
    effort: float | None = None,
    velocity: float | None = None,
) -> str:
    lines = [
        f'  <joint name="{name}" type="{kind}">',
        f'    <origin xyz="{_f(xyz[0])} {_f(xyz[1])} {_f(xyz[2])}" rpy="0 0 0"/>',
        f'    <parent link="{parent}"/>',
        f'    <child link="{child}"/>',
    ]
    if axis is not None:
        lines.append(f'    <axis xyz="{_f(axis[0])} {_f(axis[1])} {_f(axis[2])}"/>')
    if effort is not None:
        lines.append(f'    <limit effort="{_f(effort)}" velocity="{_f(velocity or 0.0)}"/>')
    if kind != "fixed":
        lines.append('    <dynamics damping="0" friction="0"/>')
    lines.append("  </joint>")
    return "\n".join(lines) + "\n"


def wam_mount_xyz() -> tuple[float, float, float]:
    """(x_base, y_base, z_base) of eq. (190): the WAM mounting corner in ``twil_base_link``."""
    return (
        value("wam_shoulder_x") - value("wam_shoulder_in_mount_x"),
        -value("wam_shoulder_in_mount_y") + value("wam_mount_balance_y"),
        value("top_plate_z"),
    )


def build_urdf() -> str:
    """The URDF text of the Twil base (deterministic)."""
    r, w, mw = value("wheel_radius_r"), value("wheel_width"), value("wheel_mass")
    b = value("half_track_b")
    c, d3 = value("castor_l_c"), value("castor_offset_d3")
    rc, wc = value("castor_wheel_radius"), value("castor_wheel_width")
    mcw, mcf = value("castor_wheel_mass"), value("castor_fork_mass")
    i_spin, i_diam = _cyl_inertia(mw, r, w)
    ic_spin, ic_diam = _cyl_inertia(mcw, rc, wc)
    # Castor fork: a small box from the swivel to the castor wheel axle.
    fork_len_z = r - rc
    fork_xyz = (-0.5 * d3, 0.0, -0.5 * fork_len_z)
    fxx, fyy, fzz = _box_inertia(mcf, d3 + 0.02, wc + 0.02, fork_len_z)
    half_pi = _f(math.pi / 2)
    z0 = value("chassis_bottom_z")
    ztop = value("top_plate_z")
    body_h = ztop - z0
    rad = value("chassis_radius")

    def cyl(radius: float, length: float) -> str:
        return f'<cylinder radius="{_f(radius)}" length="{_f(length)}"/>'

    def box(sx: float, sy: float, sz: float) -> str:
        return f'<box size="{_f(sx)} {_f(sy)} {_f(sz)}"/>'

    def sph(radius: float) -> str:
        return f'<sphere radius="{_f(radius)}"/>'

    out = [
        '<?xml version="1.0"?>\n',
        "<!-- GENERATED by robots/make_twil_urdf.py: edit the script, not this file. -->\n",
        "<!-- Twil mobile base (thesis 2.2.10). Values marked ASSUMED in the script are not\n"
        "     from the thesis. Frame twil_base_link = {Xc, Yc}: centre of the wheel axle, at\n"
        "     axle height; x forward, z up. -->\n",
        '<robot name="twil">\n',
        '  <material name="grey"><color rgba="0.75 0.75 0.75 1"/></material>\n',
        '  <material name="black"><color rgba="0.1 0.1 0.1 1"/></material>\n',
        '  <material name="blue"><color rgba="0.2 0.3 0.8 1"/></material>\n',
    ]
    # Chassis = root link (thesis Fig. 25 inertial).
    out.append('  <link name="twil_base_link">\n')
    out.append(
        _inertial(
            value("chassis_mass"),
            (value("chassis_com_x"), value("chassis_com_y"), value("chassis_com_z")),
            value("chassis_ixx"),
            value("chassis_iyy"),
            value("chassis_izz"),
            value("chassis_ixy"),
            value("chassis_ixz"),
            value("chassis_iyz"),
        )
    )
    # Bottom plate and top plate, plus a column: simple shapes.
    for tag in ("visual", "collision"):
        out.append(_shape(tag, cyl(rad, 0.01), (0, 0, z0 + 0.005), material="grey"))
        out.append(_shape(tag, cyl(rad, 0.01), (0, 0, ztop), material="grey"))
        out.append(_shape(tag, box(0.06, 0.06, body_h), (0, 0, z0 + 0.5 * body_h), material="grey"))
    out.append("  </link>\n")

    # Drive wheels.
    for side, sign in (("right", -1.0), ("left", 1.0)):
        link = f"twil_wheel_{side}_link"
        out.append(
            _joint(
                f"twil_wheel_{side}_joint",
                "continuous",
                "twil_base_link",
                link,
                (0.0, sign * b, 0.0),
                (0.0, 1.0, 0.0),
                value("wheel_effort_limit"),
                value("wheel_velocity_limit"),
            )
        )
        out.append(f'  <link name="{link}">\n')
        out.append(_inertial(mw, (0, 0, 0), i_diam, i_spin, i_diam))
        out.append(_shape("visual", cyl(r, w), rpy=(float(half_pi), 0, 0), material="black"))
        out.append(_shape("collision", sph(r)))
        out.append("  </link>\n")

    # Castor: swivel (fork) + wheel.
    out.append(
        _joint(
            "twil_castor_swivel_joint",
            "continuous",
            "twil_base_link",
            "twil_castor_swivel_link",
            (-c, 0.0, 0.0),
            (0.0, 0.0, 1.0),
        )
    )
    out.append('  <link name="twil_castor_swivel_link">\n')
    out.append(_inertial(mcf, fork_xyz, fxx, fyy, fzz))
    out.append(_shape("visual", box(d3 + 0.02, wc + 0.02, fork_len_z), fork_xyz, material="grey"))
    out.append("  </link>\n")
    out.append(
        _joint(
            "twil_castor_wheel_joint",
            "continuous",
            "twil_castor_swivel_link",
            "twil_castor_wheel_link",
            (-d3, 0.0, -(r - rc)),
            (0.0, 1.0, 0.0),
        )
    )
    out.append('  <link name="twil_castor_wheel_link">\n')
    out.append(_inertial(mcw, (0, 0, 0), ic_diam, ic_spin, ic_diam))
    out.append(_shape("visual", cyl(rc, wc), rpy=(float(half_pi), 0, 0), material="black"))
    out.append(_shape("collision", sph(rc)))
    out.append("  </link>\n")

    # Battery and CPU: separate fixed links (thesis Fig. 29 lists them as bodies).
    for name, mass, x, zc, sx, sy, sz in (
        (
            "battery",
            value("battery_mass"),
            value("battery_x"),
            value("battery_z"),
            value("battery_size_x"),
            value("battery_size_y"),
            value("battery_size_z"),
        ),
        (
            "cpu",
            value("cpu_mass"),
            value("cpu_x"),
            value("cpu_z"),
            value("cpu_size_x"),
            value("cpu_size_y"),
            value("cpu_size_z"),
        ),
    ):
        link = f"twil_{name}_link"
        out.append(_joint(f"twil_{name}_joint", "fixed", "twil_base_link", link, (x, 0.0, zc)))
        ixx, iyy, izz = _box_inertia(mass, sx, sy, sz)
        out.append(f'  <link name="{link}">\n')
        out.append(_inertial(mass, (0, 0, 0), ixx, iyy, izz))
        out.append(_shape("visual", box(sx, sy, sz), material="blue"))
        out.append(_shape("collision", box(sx, sy, sz)))
        out.append("  </link>\n")

    # WAM mount (eq. 190), massless frame.
    out.append(
        _joint("twil_wam_mount_joint", "fixed", "twil_base_link", "wam_mount", wam_mount_xyz())
    )
    # An explicit zero inertial: without one PyBullet gives a link mass 1 kg and inertia 1.
    out.append('  <link name="wam_mount">\n')
    out.append(_inertial(0.0, (0, 0, 0), 0.0, 0.0, 0.0))
    out.append("  </link>\n")
    out.append("</robot>\n")
    return "".join(out)


def main(argv: list[str] | None = None) -> int:
    """Write ``twil.urdf`` next to this script (or to the path given as the only argument)."""
    args = sys.argv[1:] if argv is None else argv
    path = Path(args[0]) if args else Path(__file__).with_name("twil.urdf")
    path.write_text(build_urdf(), encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
