"""The Twil differential-drive base.

Kinematics (90), (94), the (v, omega) dynamic model (121)-(123) with K1...K8 from physical
parameters read from a URDF and G^-1 (196). Wheel-speed conversions and odometry (dead reckoning)
are in :mod:`mobman.models.differential_drive`.

The parameters come from any differential-drive URDF: :func:`diff_drive_parameters_from_urdf`
takes the drive wheels' joints, freezes every other joint at a pose (an arm, a torso) and measures
from the axle centre in the root link's axes (e.g. the TIAGo of example-robot-data, whose root
``base_footprint`` is on the floor); :func:`twil_parameters_from_urdf` is its Twil case.
:data:`DiffDriveParameters` is :class:`TwilParameters` under its generic name.

Sign conventions (consistent with ``robots/twil.urdf``):

* u = (v, omega): v [m/s] is the forward (+Xc) speed of the centre of the wheel axle, omega
  [rad/s] the yaw rate about +z (counter-clockwise seen from above).
* tau = (tau_right, tau_left) [N·m]: torques on the joints ``twil_wheel_right_joint`` (at
  y = -b) and ``twil_wheel_left_joint`` (y = +b); both have axis +y, so a positive torque drives
  its wheel forward. Hence K7 > 0, and tau_right > tau_left turns left: K8 > 0 (the thesis's
  Gazebo model has K8 < 0, i.e. the opposite sign convention for one of tau or omega).
* phi_dot_right = (v + b omega) / r, phi_dot_left = (v - b omega) / r (113)-(116).

The dynamic model (121), derived here from the Lagrange-d'Alembert equations of a rigid body of
mass m_c with COM at (d, y_c) from the axle centre, plus two wheels (mass m_w, spin inertia I_s,
diameter inertia I_d) at (0, -/+b); the printed closed forms (105)-(121) have slips, so they are
not used:

    m_e v_dot     - m_c d omega^2  = (tau_r + tau_l) / r
    I_e omega_dot + m_c d v omega  = b (tau_r - tau_l) / r

with m_e = m_c + 2 m_w + 2 I_s / r^2 and I_e = I_c + m_c (d^2 + y_c^2) + 2 (I_d + m_w b^2)
+ 2 I_s b^2 / r^2 (I_c about the body's own COM). So K5 = m_c d / m_e, K6 = -m_c d / I_e,
K7 = 1 / (r m_e), K8 = b / (r I_e); the wheel-speed form (105), (111) gives K1 = (K7 + b K8)/r,
K2 = (K7 - b K8)/r, K3 = r (K5 / b^2 + K6) / 4, K4 = r (K5 / b^2 - K6) / 4. A lateral COM
offset y_c adds a v/omega inertial coupling -m_c y_c that the K-form cannot hold; it is reported
(``com_y_m``) and ignored by the K's (exact model: :func:`generic_base`).

The castor is lumped rigidly into the body at swivel angle 0 (trailing behind the axle, as in
straight forward motion). Its dynamics (swivelling) are in the generic model
(:func:`generic_base` with ``castor_dynamics=True``); tests/test_models_twil_pybullet.py measures
both against PyBullet.

Pure numpy + the standard library (xml.etree) for URDF reading.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import cast

import numpy as np

from mobman.errors import ModelError
from mobman.models.wmr import PlanarBody, Wheel, WheeledBase, WheelType

RIGHT_WHEEL_JOINT = "twil_wheel_right_joint"
LEFT_WHEEL_JOINT = "twil_wheel_left_joint"
#: The drive wheels' joints, (right, left): the order of tau and of the wheel speeds.
WHEEL_JOINTS: tuple[str, str] = (RIGHT_WHEEL_JOINT, LEFT_WHEEL_JOINT)
CASTOR_SWIVEL_JOINT = "twil_castor_swivel_joint"
CASTOR_WHEEL_JOINT = "twil_castor_wheel_joint"
ARM_JOINTS = tuple(f"wam_joint_{i}" for i in range(1, 8))
ROOT_LINK = "twil_base_link"


def twil_urdf_name(world: str) -> str:
    """The URDF file name of the Twil in simulator world ``world``.

    Args:
        world: A simulator world (``twil``, ``twil_wam``, …).

    Returns:
        ``twil_wam.urdf`` (the base carrying the WAM) on ``twil_wam``, else ``twil.urdf``.
    """
    return "twil_wam.urdf" if world == "twil_wam" else "twil.urdf"


#: Thesis/ufrgs_wam scripted arm pose "initial".
ARM_INITIAL_Q = (0.0, 0.75, 0.0, 1.5, 0.0, 0.9, 0.0)


# ----- minimal URDF reader -------------------------------------------------------------------
def _rpy_to_matrix(rpy: Sequence[float]) -> np.ndarray:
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


def _axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    a = axis / np.linalg.norm(axis)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return cast("np.ndarray", np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k)


def _origin(el: ET.Element | None) -> np.ndarray:
    t = np.eye(4)
    if el is None:
        return t
    xyz = [float(v) for v in el.get("xyz", "0 0 0").split()]
    rpy = [float(v) for v in el.get("rpy", "0 0 0").split()]
    t[:3, :3] = _rpy_to_matrix(rpy)
    t[:3, 3] = xyz
    return t


def _attribute(el: ET.Element | None, attr: str, where: str) -> str:
    """The attribute ``attr`` of the URDF element ``el``; a ModelError naming it when absent."""
    value = None if el is None else el.get(attr)
    if value is None:
        raise ModelError(
            f"URDF: {where} has no {attr!r}", hint="give the element the attribute URDF requires"
        )
    return value


@dataclass(frozen=True)
class _Inertial:
    mass: float
    com: np.ndarray  # in the link frame
    inertia: np.ndarray  # about the COM, in the link frame


@dataclass(frozen=True)
class _Joint:
    name: str
    kind: str
    parent: str
    child: str
    origin: np.ndarray
    axis: np.ndarray


def _read_urdf(
    path: str | Path,
) -> tuple[dict[str, _Inertial], dict[str, ET.Element], list[_Joint]]:
    try:
        root = ET.parse(str(path)).getroot()
    except (OSError, ET.ParseError) as exc:
        raise ModelError(
            f"cannot read URDF {path}: {exc}", hint="pass an existing, valid URDF file"
        ) from exc
    inertials: dict[str, _Inertial] = {}
    links: dict[str, ET.Element] = {}
    for link in root.findall("link"):
        name = link.get("name", "")
        links[name] = link
        el = link.find("inertial")
        if el is None:
            inertials[name] = _Inertial(0.0, np.zeros(3), np.zeros((3, 3)))
            continue
        o = _origin(el.find("origin"))
        mass = float(_attribute(el.find("mass"), "value", f"the mass of link {name}"))
        inertia = el.find("inertia")
        if inertia is None:
            raise ModelError(
                f"URDF: link {name} has an inertial without an inertia",
                hint="give every <inertial> its <inertia ixx=… …/>",
            )
        i = {k: float(inertia.get(k, "0")) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
        tensor = np.array(
            [
                [i["ixx"], i["ixy"], i["ixz"]],
                [i["ixy"], i["iyy"], i["iyz"]],
                [i["ixz"], i["iyz"], i["izz"]],
            ]
        )
        inertials[name] = _Inertial(mass, o[:3, 3].copy(), o[:3, :3] @ tensor @ o[:3, :3].T)
    joints = []
    for j in root.findall("joint"):
        ax = j.find("axis")
        axis = (
            np.array([float(v) for v in ax.get("xyz", "1 0 0").split()])
            if ax is not None
            else np.array([1.0, 0, 0])
        )
        joints.append(
            _Joint(
                j.get("name", ""),
                j.get("type", "fixed"),
                _attribute(j.find("parent"), "link", f"the parent of joint {j.get('name')}"),
                _attribute(j.find("child"), "link", f"the child of joint {j.get('name')}"),
                _origin(j.find("origin")),
                axis,
            )
        )
    return inertials, links, joints


def _link_poses(
    joints: list[_Joint], root: str, q: dict[str, float]
) -> tuple[dict[str, np.ndarray], dict[str, _Joint]]:
    """Pose of every link in the root frame; also the joint whose child each link is."""
    poses = {root: np.eye(4)}
    by_child = {j.child: j for j in joints}
    pending = list(joints)
    while pending:
        progressed = False
        for j in list(pending):
            if j.parent in poses:
                t = poses[j.parent] @ j.origin
                angle = q.get(j.name, 0.0)
                m = np.eye(4)
                if j.kind in ("revolute", "continuous"):
                    m[:3, :3] = _axis_angle(j.axis, angle)
                elif j.kind == "prismatic":
                    m[:3, 3] = j.axis / np.linalg.norm(j.axis) * angle
                poses[j.child] = t @ m
                pending.remove(j)
                progressed = True
        if not progressed:
            raise ModelError(
                "URDF tree not connected to " + root, hint="check the joints' parent links"
            )
    return poses, by_child


def _primitive_radius(link: ET.Element) -> float | None:
    """The radius of the link's first sphere/cylinder (collision before visual); None if none."""
    for tag in ("collision", "visual"):
        for el in link.findall(tag):
            g = el.find("geometry")
            if g is None:
                continue
            for shape in ("sphere", "cylinder"):
                s = g.find(shape)
                if s is not None:
                    return float(_attribute(s, "radius", f"the {shape} of {link.get('name')}"))
    return None


def _wheel_radius(link: ET.Element) -> float:
    radius = _primitive_radius(link)
    if radius is not None:
        return radius
    raise ModelError(
        f"no sphere/cylinder geometry on wheel link {link.get('name')}",
        hint="give the wheel a sphere or cylinder collision shape of the wheel radius",
    )


# ----- parameters ------------------------------------------------------------------------------
@dataclass(frozen=True)
class TwilParameters:
    """Physical parameters of the Twil (v, omega) model and the constants K1...K8.

    Attributes:
        radius_m: Drive wheel radius r.
        half_track_m: Half the distance between the drive wheels, b.
        body_mass_kg: m_c, everything but the two drive wheels lumped into one rigid body.
        com_x_m: d, forward offset of that body's COM from the axle centre.
        com_y_m: Lateral offset of that COM (ignored by the K's).
        com_z_m: Height of that COM above the axle.
        body_inertia_z_kgm2: I_c, inertia of the body about the vertical through its COM.
        wheel_mass_kg: m_w, one drive wheel.
        wheel_spin_inertia_kgm2: I_s, one drive wheel about its axle.
        wheel_diameter_inertia_kgm2: I_d, one drive wheel about the vertical.
        castor_l_m: c, swivel axis distance behind the axle (Table 2, alpha = pi).
        castor_d_m: d3, castor trail.
        castor_radius_m: Castor wheel radius.
        castor_wheel_mass_kg, castor_wheel_spin_inertia_kgm2, castor_wheel_diameter_inertia_kgm2,
        castor_fork_mass_kg, castor_fork_com_m, castor_fork_inertia_kgm2: castor inertial data
            (already included in the lumped body; used by :func:`generic_base`).
        K1 ... K8: Constants of (105), (111), (121).

    From :func:`diff_drive_parameters_from_urdf`, ``com_x_m``, ``com_y_m`` and
    ``body_inertia_z_kgm2`` also hold what the URDF's drive wheels have beyond the ideal ones
    (a COM off the wheel joint, inertia products); for the Twil's ideal wheels they are the
    body's own.
    """

    radius_m: float
    half_track_m: float
    body_mass_kg: float
    com_x_m: float
    com_y_m: float
    com_z_m: float
    body_inertia_z_kgm2: float
    wheel_mass_kg: float
    wheel_spin_inertia_kgm2: float
    wheel_diameter_inertia_kgm2: float
    castor_l_m: float = 0.2
    castor_d_m: float = 0.04
    castor_radius_m: float = 0.04
    castor_wheel_mass_kg: float = 0.0
    castor_wheel_spin_inertia_kgm2: float = 0.0
    castor_wheel_diameter_inertia_kgm2: float = 0.0
    castor_fork_mass_kg: float = 0.0
    castor_fork_com_m: float = 0.0
    castor_fork_inertia_kgm2: float = 0.0
    K1: float = field(init=False)
    K2: float = field(init=False)
    K3: float = field(init=False)
    K4: float = field(init=False)
    K5: float = field(init=False)
    K6: float = field(init=False)
    K7: float = field(init=False)
    K8: float = field(init=False)

    def __post_init__(self) -> None:
        r, b = self.radius_m, self.half_track_m
        mc, d = self.body_mass_kg, self.com_x_m
        k5, k6, k7, k8 = _k5_to_k8(self)
        values = {
            "K5": k5,
            "K6": k6,
            "K7": k7,
            "K8": k8,
            "K1": (k7 + b * k8) / r,
            "K2": (k7 - b * k8) / r,
            "K3": r * (k5 / b**2 + k6) / 4.0,
            "K4": r * (k5 / b**2 - k6) / 4.0,
        }
        del mc, d
        for k, v in values.items():
            object.__setattr__(self, k, float(v))

    @property
    def effective_mass_kg(self) -> float:
        """m_e = m_c + 2 m_w + 2 I_s / r^2."""
        return (
            self.body_mass_kg
            + 2 * self.wheel_mass_kg
            + 2 * self.wheel_spin_inertia_kgm2 / self.radius_m**2
        )

    @property
    def effective_inertia_kgm2(self) -> float:
        """I_e: yaw inertia about the axle centre, wheel spin reflected."""
        b, r = self.half_track_m, self.radius_m
        return (
            self.body_inertia_z_kgm2
            + self.body_mass_kg * (self.com_x_m**2 + self.com_y_m**2)
            + 2 * (self.wheel_diameter_inertia_kgm2 + self.wheel_mass_kg * b**2)
            + 2 * self.wheel_spin_inertia_kgm2 * b**2 / r**2
        )

    @property
    def total_mass_kg(self) -> float:
        """Body and both drive wheels [kg]."""
        return self.body_mass_kg + 2 * self.wheel_mass_kg

    @property
    def G(self) -> np.ndarray:
        """Input matrix of (123): [[K7, K7], [K8, -K8]]."""
        return np.array([[self.K7, self.K7], [self.K8, -self.K8]])

    @property
    def G_inv(self) -> np.ndarray:
        """Linearising inverse (196): [[1/(2 K7), 1/(2 K8)], [1/(2 K7), -1/(2 K8)]]."""
        return np.array([[0.5 / self.K7, 0.5 / self.K8], [0.5 / self.K7, -0.5 / self.K8]])

    def f(self, u: np.ndarray) -> np.ndarray:
        """The velocity term of (123): -[[0, K5], [K6, 0]] [u1 u2, u2^2] for u = (u1, u2)."""
        v, w = float(u[0]), float(u[1])
        return -np.array([self.K5 * w * w, self.K6 * v * w])

    def acceleration(self, u: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """u_dot = -f(u) + G tau (123); tau = (tau_right, tau_left) [N·m] -> (v_dot, omega_dot)."""
        return cast("np.ndarray", -self.f(u) + self.G @ np.asarray(tau, dtype=float))

    def linearizing_torque(self, u: np.ndarray, accel: np.ndarray) -> np.ndarray:
        """Tau = G^-1 (a + f(u)) (195): the torques giving u_dot = a."""
        return cast("np.ndarray", self.G_inv @ (np.asarray(accel, dtype=float) + self.f(u)))

    def as_dict(self) -> dict[str, float]:
        """Every parameter by field name, as floats (``mobman model twil --json``)."""
        from dataclasses import fields

        return {f.name: float(getattr(self, f.name)) for f in fields(self)}


def _k5_to_k8(p: TwilParameters) -> tuple[float, float, float, float]:
    me, ie = p.effective_mass_kg, p.effective_inertia_kgm2
    md = p.body_mass_kg * p.com_x_m
    return md / me, -md / ie, 1.0 / (p.radius_m * me), p.half_track_m / (p.radius_m * ie)


#: The generic name of :class:`TwilParameters`: the (v, omega) model of any differential drive.
DiffDriveParameters = TwilParameters

_DIRECTION_TOL = 1e-6  # on unit vectors: the sine of the largest angle taken as parallel
_MOVABLE = ("revolute", "continuous", "prismatic")


def _tree_root(joints: list[_Joint], links: dict[str, ET.Element]) -> str:
    """The URDF's root link: the one link no joint carries (isolated links aside)."""
    children = {j.child for j in joints}
    parents = {j.parent for j in joints}
    roots = sorted(n for n in links if n not in children and (n in parents or len(links) == 1))
    if len(roots) != 1:
        raise ModelError(
            f"URDF has {len(roots)} root links {roots}, expected one",
            hint="give the URDF one tree, or pass root_link",
        )
    return roots[0]


def _root_of(link: str, joints: list[_Joint]) -> str:
    """The root of the tree holding ``link`` (walking parent joints up)."""
    by_child = {j.child: j for j in joints}
    seen = {link}
    while link in by_child:
        link = by_child[link].parent
        if link in seen:
            raise ModelError(f"URDF has a joint loop through {link}", hint="URDF must be a tree")
        seen.add(link)
    return link


def _subtree(link: str, joints: list[_Joint]) -> list[str]:
    """``link`` and every link below it."""
    out, stack = [], [link]
    while stack:
        name = stack.pop()
        out.append(name)
        stack.extend(j.child for j in joints if j.parent == name)
    return out


@dataclass(frozen=True)
class _DriveWheel:
    mass: float
    centre: np.ndarray  # wheel joint origin, relative to the axle centre (root axes)
    com: np.ndarray  # relative to the axle centre
    axis: np.ndarray  # unit spin axis (root axes)
    inertia: np.ndarray  # about the COM (root axes)
    spin_inertia: float  # about the axle line


def _drive_wheel(
    joint: _Joint,
    joints: list[_Joint],
    inertials: dict[str, _Inertial],
    poses: dict[str, np.ndarray],
    mid: np.ndarray,
) -> _DriveWheel:
    """One drive wheel: its link and everything rigid below it, in axle-centre coordinates."""
    t = poses[joint.child]
    rot = t[:3, :3]
    axis = rot @ (joint.axis / np.linalg.norm(joint.axis))
    parts = [n for n in _subtree(joint.child, joints) if n in poses and inertials[n].mass != 0.0]
    if parts == [joint.child] or not parts:
        iw = inertials[joint.child]
        mass, com = iw.mass, rot @ iw.com + t[:3, 3]
        tensor = rot @ iw.inertia @ rot.T
    else:  # a wheel link carrying e.g. a tyre or hub link: one rigid wheel
        mass = float(sum(inertials[n].mass for n in parts))
        coms = {n: poses[n][:3, :3] @ inertials[n].com + poses[n][:3, 3] for n in parts}
        com = sum(inertials[n].mass * coms[n] for n in parts) / mass
        tensor = np.zeros((3, 3))
        for n in parts:
            r_n, dc = poses[n][:3, :3], coms[n] - com
            tensor = tensor + r_n @ inertials[n].inertia @ r_n.T
            tensor = tensor + inertials[n].mass * (float(dc @ dc) * np.eye(3) - np.outer(dc, dc))
    centre = t[:3, 3] - mid
    off = com - t[:3, 3]
    off_axis = np.cross(axis, off)  # the COM's offset from the axle line (balanced wheel: 0)
    spin = float(axis @ tensor @ axis) + mass * float(off_axis @ off_axis)
    return _DriveWheel(float(mass), centre, com - mid, axis, tensor, spin)


def _check_coaxial(
    path: str | Path, names: tuple[str, str], right: _DriveWheel, left: _DriveWheel
) -> None:
    """The drive wheels share one axle along the root's +y, right wheel at -y, axes along +y."""
    where = f"URDF {path}: drive wheels {names[0]!r} (right), {names[1]!r} (left)"
    sep = left.centre - right.centre
    dist = float(np.linalg.norm(sep))
    if dist < 1e-9:
        raise ModelError(f"{where} have the same centre", hint="give two distinct wheel joints")
    u = sep / dist
    if (
        np.linalg.norm(np.cross(right.axis, left.axis)) > _DIRECTION_TOL
        or np.linalg.norm(np.cross(u, right.axis)) > _DIRECTION_TOL
    ):
        raise ModelError(
            f"{where} are not coaxial (axes {np.round(right.axis, 6).tolist()}, "
            f"{np.round(left.axis, 6).tolist()}, centres {np.round(sep, 6).tolist()} apart)",
            hint="a differential drive needs both wheel axes on the line through the two wheel "
            "centres; check the wheel joints' origins and axes",
        )
    if float(right.axis @ left.axis) < 0.0:
        raise ModelError(
            f"{where}: the wheel axes point in opposite directions",
            hint="the model needs both axes along the root's +y (a positive rate of each wheel "
            "drives forward); flip one joint's <axis>",
        )
    e_y = np.array([0.0, 1.0, 0.0])
    if np.linalg.norm(np.cross(u, e_y)) > _DIRECTION_TOL:
        raise ModelError(
            f"{where}: the axle {np.round(u, 6).tolist()} is not along the root's y axis",
            hint="pass a root_link whose x is forward, y along the axle and z up",
        )
    if float(u @ e_y) < 0.0:
        raise ModelError(
            f"{where}: the right wheel is on the +y side",
            hint="pass wheels=(right, left): the right wheel is at -y of the root",
        )
    if float(right.axis @ e_y) < 0.0:
        raise ModelError(
            f"{where}: both wheel axes point along -y (a positive wheel rate drives backward)",
            hint="the model needs the axes along +y; flip the wheel joints' <axis>",
        )


def diff_drive_parameters_from_urdf(
    path: str | Path,
    wheels: tuple[str, str],
    joint_positions: Mapping[str, float] | None = None,
    root_link: str | None = None,
    *,
    wheel_radius_m: float | None = None,
    castor: tuple[str, str] | None = None,
) -> DiffDriveParameters:
    """Physical parameters and K1...K8 of any differential-drive robot described by a URDF.

    Every link but the two drive wheels (each with whatever is rigid below it) is lumped into one
    rigid body, every movable joint frozen at ``joint_positions`` (0 when not given): an arm at a
    pose, a torso, castors. The reference point is the thesis's: the centre of the wheel axle
    (midpoint of the two wheel centres), axes those of ``root_link`` (x forward, y along the
    axle to the left, z up); COM offsets (``com_x_m`` = d, ``com_y_m``, ``com_z_m``) are from
    that point. The odometry parameters are ``radius_m`` (r) and ``half_track_m`` (b).

    The K-form idealises each drive wheel as mass m_w at (0, -/+b) spinning about +y; what the
    URDF's wheels have beyond that (a COM off the joint origin, unequal wheels, inertia products
    between the spin and yaw axes) is moved into the body's effective first moments and yaw
    inertia, so that m_e, I_e, -m_c y_c and m_c d equal the exact H_vv, H_omega-omega,
    H_v-omega and centripetal coefficient of the rigid robot at that pose (the spin of a wheel
    whose COM is off its axle is taken about the axle line; its coupling with the other
    velocities is ignored). With ideal wheels, as on the Twil, nothing is moved.

    Args:
        path: The URDF.
        wheels: The drive wheels' joints, (right, left): the order of tau and of the wheel
            speeds. Revolute or continuous, coaxial, axes along the root's +y (a positive rate
            drives forward), the right wheel at -y.
        joint_positions: Positions [rad or m] of movable joints by name; others are at 0.
        root_link: The link whose axes the model uses; the URDF's root link if None.
        wheel_radius_m: The drive wheel radius r [m]; if None, the radius of the right wheel
            link's sphere or cylinder (collision before visual).
        castor: The (swivel, wheel) joints of a Twil-like castor whose inertial data to report
            for :func:`generic_base` (the castor stays lumped in the body); None for none (fixed
            casters, as the TIAGo's: the ``castor_*`` fields then keep their defaults, the
            Twil's nominal castor, which :func:`generic_base` would use).

    Raises:
        ModelError: the URDF is malformed, lacks a named joint, the wheels are not coaxial along
            the root's y (or are swapped, or their axes point along -y), ``joint_positions``
            names a joint that does not move, or the wheel radius is neither given nor
            readable from sphere/cylinder geometry.
    """
    urdf = _read_urdf(path)
    _, _, joints = urdf
    jmap = {j.name: j for j in joints}
    q = {str(k): float(v) for k, v in (joint_positions or {}).items()}
    bad = sorted(n for n in q if n not in jmap or jmap[n].kind not in _MOVABLE)
    if bad:
        raise ModelError(
            f"URDF {path} has no movable joints {bad}",
            hint="joint_positions names revolute, continuous or prismatic joints of the URDF",
        )
    if wheel_radius_m is not None and not (math.isfinite(wheel_radius_m) and wheel_radius_m > 0.0):
        raise ModelError(
            f"wheel_radius_m = {wheel_radius_m}", hint="give the wheel radius in metres (> 0)"
        )
    if len(wheels) != 2 or wheels[0] == wheels[1]:
        raise ModelError(
            f"wheels = {wheels}", hint="give the two drive wheel joints, (right, left)"
        )
    pair = (str(wheels[0]), str(wheels[1]))
    radius = None if wheel_radius_m is None else float(wheel_radius_m)
    return _diff_drive_parameters(urdf, path, pair, q, root_link, radius, castor)


def _diff_drive_parameters(
    urdf: tuple[dict[str, _Inertial], dict[str, ET.Element], list[_Joint]],
    path: str | Path,
    wheels: tuple[str, str],
    q: dict[str, float],
    root_link: str | None,
    wheel_radius_m: float | None,
    castor_joints: tuple[str, str] | None,
) -> TwilParameters:
    inertials, links, joints = urdf
    jmap = {j.name: j for j in joints}
    for name in wheels:
        if name not in jmap:
            raise ModelError(
                f"URDF {path} has no joint {name}", hint="pass the drive wheel joints' names"
            )
        if jmap[name].kind not in ("revolute", "continuous"):
            raise ModelError(
                f"URDF {path}: wheel joint {name} is {jmap[name].kind}",
                hint="the drive wheels' joints are continuous (or revolute)",
            )
    if root_link is not None and root_link not in links:
        raise ModelError(f"URDF {path} has no link {root_link}", hint="pass one of its links")
    tree_root = _tree_root(joints, links) if root_link is None else _root_of(root_link, joints)
    poses, _ = _link_poses(joints, tree_root, q)
    if root_link is not None and root_link != tree_root:
        t_inv = np.eye(4)
        t_inv[:3, :3] = poses[root_link][:3, :3].T
        t_inv[:3, 3] = -t_inv[:3, :3] @ poses[root_link][:3, 3]
        poses = {n: t_inv @ t for n, t in poses.items()}
    wr, wl = jmap[wheels[0]], jmap[wheels[1]]
    wheel_links: set[str] = set()
    for w in (wr, wl):
        wheel_links.update(_subtree(w.child, joints))

    # Drive wheels, about the axle centre (the model's reference point).
    mid = 0.5 * (poses[wr.child][:3, 3] + poses[wl.child][:3, 3])
    right = _drive_wheel(wr, joints, inertials, poses, mid)
    left = _drive_wheel(wl, joints, inertials, poses, mid)
    _check_coaxial(path, wheels, right, left)
    b = 0.5 * (abs(right.centre[1]) + abs(left.centre[1]))
    if wheel_radius_m is not None:
        r = float(wheel_radius_m)
    else:
        radius = _primitive_radius(links[wr.child])
        if radius is None:
            raise ModelError(
                f"URDF {path}: wheel link {wr.child} has no sphere/cylinder geometry",
                hint="pass wheel_radius_m (the robot file's wheel radius)",
            )
        r = radius
        other = _primitive_radius(links[wl.child])
        if other is not None and abs(other - r) > 1e-9 * r:
            raise ModelError(
                f"URDF {path}: drive wheel radii differ ({r} m, {other} m)",
                hint="the model needs equal wheels; pass wheel_radius_m to choose one",
            )
    if not (math.isfinite(r) and r > 0.0):
        raise ModelError(f"URDF {path}: wheel radius {r}", hint="give the wheel a radius > 0")
    m_w = 0.5 * (right.mass + left.mass)
    i_spin = 0.5 * (right.spin_inertia + left.spin_inertia)
    i_diam = 0.5 * (float(right.inertia[2, 2]) + float(left.inertia[2, 2]))

    # Lumped body.
    mass, first = 0.0, np.zeros(3)
    items = []
    for name, inert in inertials.items():
        if name in wheel_links or name not in poses or inert.mass == 0.0:
            continue
        t = poses[name]
        com = t[:3, :3] @ inert.com + t[:3, 3]
        items.append((inert.mass, com, t[:3, :3] @ inert.inertia @ t[:3, :3].T))
        mass += inert.mass
        first += inert.mass * com
    if mass <= 0.0:
        raise ModelError(f"URDF {path}: no mass besides the drive wheels", hint="check <inertial>s")
    com = first / mass
    izz = sum(i[2, 2] + m * ((c[0] - com[0]) ** 2 + (c[1] - com[1]) ** 2) for m, c, i in items)
    com = com - mid

    # What the real wheels have beyond the ideal ones (exactly 0 for the Twil's): into the body.
    e_z = np.array([0.0, 0.0, 1.0])
    j_za = [float(e_z @ w.inertia @ w.axis) for w in (right, left)]
    d_x = right.mass * right.com[0] + left.mass * left.com[0]
    d_y = (right.mass * right.com[1] + left.mass * left.com[1]) - (j_za[0] + j_za[1]) / r
    d_y -= b * (right.spin_inertia - left.spin_inertia) / r**2
    d_z = sum(
        w.mass * (w.com[0] ** 2 + w.com[1] ** 2 - b**2) for w in (right, left)
    ) + 2.0 * b / r * (j_za[0] - j_za[1])
    izz = izz + d_z - d_x * (2.0 * com[0] + d_x / mass) - d_y * (2.0 * com[1] + d_y / mass)
    com_x = com[0] + d_x / mass
    com_y = com[1] + d_y / mass

    # Castor inertial data (for the generic model).
    castor: dict[str, float] = {}
    if castor_joints is not None:
        for name in castor_joints:
            if name not in jmap or jmap[name].kind not in ("revolute", "continuous"):
                raise ModelError(
                    f"URDF {path} has no revolute/continuous castor joint {name}",
                    hint="castor = (swivel joint, wheel joint) of a jointed castor, or None",
                )
        sw, cw = jmap[castor_joints[0]], jmap[castor_joints[1]]
        p_sw = poses[sw.child][:3, 3] - mid
        p_cw = poses[cw.child][:3, 3] - mid
        fork = inertials[sw.child]
        fork_com = poses[sw.child][:3, :3] @ fork.com + p_sw
        cwi = inertials[cw.child]
        rc = poses[cw.child][:3, :3]
        cax = rc @ (cw.axis / np.linalg.norm(cw.axis))
        ct = rc @ cwi.inertia @ rc.T
        ft = poses[sw.child][:3, :3] @ fork.inertia @ poses[sw.child][:3, :3].T
        castor = dict(
            castor_l_m=float(-p_sw[0]),
            castor_d_m=float(np.hypot(*(p_cw[:2] - p_sw[:2]))),
            castor_radius_m=_wheel_radius(links[cw.child]),
            castor_wheel_mass_kg=cwi.mass,
            castor_wheel_spin_inertia_kgm2=float(cax @ ct @ cax),
            castor_wheel_diameter_inertia_kgm2=float(ct[2, 2]),
            castor_fork_mass_kg=fork.mass,
            castor_fork_com_m=float(np.hypot(*(fork_com[:2] - p_sw[:2]))),
            castor_fork_inertia_kgm2=float(ft[2, 2]),
        )
    return TwilParameters(
        radius_m=r,
        half_track_m=float(b),
        body_mass_kg=float(mass),
        com_x_m=float(com_x),
        com_y_m=float(com_y),
        com_z_m=float(com[2]),
        body_inertia_z_kgm2=float(izz),
        wheel_mass_kg=m_w,
        wheel_spin_inertia_kgm2=i_spin,
        wheel_diameter_inertia_kgm2=i_diam,
        **castor,
    )


def twil_parameters_from_urdf(
    path: str | Path, arm_q: Sequence[float] | None = None
) -> TwilParameters:
    """Physical parameters and K1...K8 of a Twil described by a URDF.

    All links but the two drive wheels (chassis, battery, CPU, castor at swivel angle 0 and,
    for ``twil_wam.urdf``, the arm frozen at ``arm_q``) are lumped into one rigid body. The Twil
    case of :func:`diff_drive_parameters_from_urdf` (wheels :data:`WHEEL_JOINTS`, root
    ``twil_base_link``, the castor :data:`CASTOR_SWIVEL_JOINT`, :data:`CASTOR_WHEEL_JOINT` when
    the URDF has it).

    Args:
        path: ``robots/twil.urdf`` or ``robots/twil_wam.urdf``.
        arm_q: Seven arm joint angles [rad] (``wam_joint_1..7``); zeros if None.

    Raises:
        ModelError: if the URDF lacks the Twil wheel joints or is malformed.
    """
    urdf = _read_urdf(path)
    q: dict[str, float] = {}
    if arm_q is not None:
        if len(arm_q) != 7:
            raise ModelError(f"arm_q has {len(arm_q)} values", hint="give 7 arm joint angles")
        q.update(dict(zip(ARM_JOINTS, (float(a) for a in arm_q))))
    _link_poses(urdf[2], ROOT_LINK, q)  # twil_base_link must be the root ("not connected")
    jmap = {j.name: j for j in urdf[2]}
    for name in (RIGHT_WHEEL_JOINT, LEFT_WHEEL_JOINT):
        if name not in jmap:
            raise ModelError(
                f"URDF {path} has no joint {name}", hint="use robots/twil.urdf or twil_wam.urdf"
            )
    castor = (CASTOR_SWIVEL_JOINT, CASTOR_WHEEL_JOINT)
    has_castor = all(name in jmap for name in castor)
    return _diff_drive_parameters(
        urdf, path, WHEEL_JOINTS, q, ROOT_LINK, None, castor if has_castor else None
    )


def generic_base(p: TwilParameters, castor_dynamics: bool = False) -> WheeledBase:
    """The Twil as a generic :class:`~mobman.models.wmr.WheeledBase` (Table 2).

    Args:
        p: Twil parameters.
        castor_dynamics: If False the castor is massless and its mass stays lumped in the body
            (the model of the K's); if True the castor's wheel and fork are taken out of the
            lumped body (at swivel angle 0) and given their own swivelling dynamics.
    """
    body_m, body_com, body_i = (
        p.body_mass_kg,
        np.array([p.com_x_m, p.com_y_m]),
        p.body_inertia_z_kgm2,
    )
    castor = Wheel(
        WheelType.CASTOR,
        math.pi,
        p.castor_l_m,
        math.pi / 2,
        p.castor_radius_m,
        p.castor_d_m,
        name="castor",
    )
    if castor_dynamics:
        parts = [  # (mass, xy at swivel 0, inertia about own COM)
            (
                p.castor_wheel_mass_kg,
                np.array([-p.castor_l_m - p.castor_d_m, 0.0]),
                p.castor_wheel_diameter_inertia_kgm2,
            ),
            (
                p.castor_fork_mass_kg,
                np.array([-p.castor_l_m - p.castor_fork_com_m, 0.0]),
                p.castor_fork_inertia_kgm2,
            ),
        ]
        m_all, first, i_all = (
            body_m,
            body_m * body_com,
            body_i + body_m * float(body_com @ body_com),
        )
        for m, c, i in parts:
            m_all -= m
            first = first - m * c
            i_all -= i + m * float(c @ c)
        body_com = first / m_all
        body_i = i_all - m_all * float(body_com @ body_com)
        body_m = m_all
        castor = replace(
            castor,
            mass_kg=p.castor_wheel_mass_kg,
            spin_inertia_kgm2=p.castor_wheel_spin_inertia_kgm2,
            diameter_inertia_kgm2=p.castor_wheel_diameter_inertia_kgm2,
            fork_mass_kg=p.castor_fork_mass_kg,
            fork_com_m=p.castor_fork_com_m,
            fork_inertia_kgm2=p.castor_fork_inertia_kgm2,
        )
    kw = dict(
        radius_m=p.radius_m,
        mass_kg=p.wheel_mass_kg,
        spin_inertia_kgm2=p.wheel_spin_inertia_kgm2,
        diameter_inertia_kgm2=p.wheel_diameter_inertia_kgm2,
    )
    right = Wheel(WheelType.FIXED, -math.pi / 2, p.half_track_m, math.pi, name="right", **kw)
    left = Wheel(WheelType.FIXED, math.pi / 2, p.half_track_m, 0.0, name="left", **kw)
    return WheeledBase(
        (right, left, castor), PlanarBody(body_m, (float(body_com[0]), float(body_com[1])), body_i)
    )


def castor_angles_from_joints(swivel_rad: float, wheel_rad: float) -> tuple[float, float]:
    """(beta_3, phi_3) of Table 2 / (94) from the URDF castor joint angles."""
    return swivel_rad + math.pi / 2, -wheel_rad


# ----- kinematics -----------------------------------------------------------------------------
SIGMA = np.array([[1.0, 0.0], [0.0, 0.0], [0.0, 1.0]])  # (89)


def pose_model(theta: float) -> np.ndarray:
    """B(x) = 0R_c Sigma of (90): xi_dot = B u."""
    return np.array([[math.cos(theta), 0.0], [math.sin(theta), 0.0], [0.0, 1.0]])


def configuration_model(q: np.ndarray, p: TwilParameters) -> np.ndarray:
    """S(q) of (94) for q = (x, y, theta, beta_3, phi_r, phi_l, phi_3), derived (not copied).

    Rows from (55)-(56) with the Table 2 parameters.
    """
    return generic_base(p).configuration_model(np.asarray(q, dtype=float))


__all__ = [
    "TwilParameters",
    "twil_parameters_from_urdf",
    "DiffDriveParameters",
    "diff_drive_parameters_from_urdf",
    "generic_base",
    "castor_angles_from_joints",
    "pose_model",
    "configuration_model",
    "SIGMA",
    "ARM_INITIAL_Q",
    "RIGHT_WHEEL_JOINT",
    "LEFT_WHEEL_JOINT",
    "WHEEL_JOINTS",
    "twil_urdf_name",
    "CASTOR_SWIVEL_JOINT",
    "CASTOR_WHEEL_JOINT",
]
