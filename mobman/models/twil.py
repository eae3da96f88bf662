"""The Twil differential-drive base.

Kinematics (90), (94), the (v, omega) dynamic model (121)-(123) with K1...K8 from physical
parameters read from a URDF and G^-1 (196). Wheel-speed conversions and odometry (dead reckoning)
are in :mod:`mobman.models.differential_drive`.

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
from collections.abc import Sequence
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


def _wheel_radius(link: ET.Element) -> float:
    for tag in ("collision", "visual"):
        for el in link.findall(tag):
            g = el.find("geometry")
            if g is None:
                continue
            for shape in ("sphere", "cylinder"):
                s = g.find(shape)
                if s is not None:
                    return float(_attribute(s, "radius", f"the {shape} of {link.get('name')}"))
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


def twil_parameters_from_urdf(
    path: str | Path, arm_q: Sequence[float] | None = None
) -> TwilParameters:
    """Physical parameters and K1...K8 of a Twil described by a URDF.

    All links but the two drive wheels (chassis, battery, CPU, castor at swivel angle 0 and,
    for ``twil_wam.urdf``, the arm frozen at ``arm_q``) are lumped into one rigid body.

    Args:
        path: ``robots/twil.urdf`` or ``robots/twil_wam.urdf``.
        arm_q: Seven arm joint angles [rad] (``wam_joint_1..7``); zeros if None.

    Raises:
        ModelError: if the URDF lacks the Twil wheel joints or is malformed.
    """
    inertials, links, joints = _read_urdf(path)
    q: dict[str, float] = {}
    if arm_q is not None:
        if len(arm_q) != 7:
            raise ModelError(f"arm_q has {len(arm_q)} values", hint="give 7 arm joint angles")
        q.update(dict(zip(ARM_JOINTS, (float(a) for a in arm_q))))
    poses, _ = _link_poses(joints, ROOT_LINK, q)
    jmap = {j.name: j for j in joints}
    for name in (RIGHT_WHEEL_JOINT, LEFT_WHEEL_JOINT):
        if name not in jmap:
            raise ModelError(
                f"URDF {path} has no joint {name}", hint="use robots/twil.urdf or twil_wam.urdf"
            )
    wheel_links = {jmap[RIGHT_WHEEL_JOINT].child, jmap[LEFT_WHEEL_JOINT].child}

    # Drive wheels.
    wr = jmap[RIGHT_WHEEL_JOINT]
    wl = jmap[LEFT_WHEEL_JOINT]
    b = 0.5 * (abs(poses[wr.child][1, 3]) + abs(poses[wl.child][1, 3]))
    r = _wheel_radius(links[wr.child])
    iw = inertials[wr.child]
    rot = poses[wr.child][:3, :3]
    axis_world = rot @ (wr.axis / np.linalg.norm(wr.axis))
    tensor = rot @ iw.inertia @ rot.T
    i_spin = float(axis_world @ tensor @ axis_world)
    i_diam = float(tensor[2, 2])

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
    com = first / mass
    izz = sum(i[2, 2] + m * ((c[0] - com[0]) ** 2 + (c[1] - com[1]) ** 2) for m, c, i in items)

    # Castor inertial data (for the generic model).
    castor: dict[str, float] = {}
    if CASTOR_SWIVEL_JOINT in jmap and CASTOR_WHEEL_JOINT in jmap:
        sw, cw = jmap[CASTOR_SWIVEL_JOINT], jmap[CASTOR_WHEEL_JOINT]
        p_sw = poses[sw.child][:3, 3]
        p_cw = poses[cw.child][:3, 3]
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
        com_x_m=float(com[0]),
        com_y_m=float(com[1]),
        com_z_m=float(com[2]),
        body_inertia_z_kgm2=float(izz),
        wheel_mass_kg=iw.mass,
        wheel_spin_inertia_kgm2=i_spin,
        wheel_diameter_inertia_kgm2=i_diam,
        **castor,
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
