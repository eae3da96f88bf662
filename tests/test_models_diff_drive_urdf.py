"""K1...K8 from any differential-drive URDF (mobman.models.twil.diff_drive_parameters_from_urdf).

The Twil (bit for bit against ``twil_parameters_from_urdf``) and the TIAGo of example-robot-data
(root ``base_footprint`` on the floor, axle centre 0.0985 m above it, fixed casters, an arm,
torso and head), checked against Pinocchio's mass matrix projected on the unicycle velocities:
H = Sᵀ M S with S mapping u = (v, ω) to the planar root velocity and the wheel rates (v ± b ω)/r,
all joints but the wheels locked at the pose (as mobman.models.whole_body_dynamics does).
"""

from __future__ import annotations

import dataclasses
import re
import sys
import sysconfig
import xml.etree.ElementTree as ET
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from mobman import ROBOTS_DIR
from mobman.errors import ModelError
from mobman.models.twil import (
    ARM_INITIAL_Q,
    ARM_JOINTS,
    CASTOR_SWIVEL_JOINT,
    CASTOR_WHEEL_JOINT,
    WHEEL_JOINTS,
    DiffDriveParameters,
    diff_drive_parameters_from_urdf,
    twil_parameters_from_urdf,
)

TIAGO_WHEELS = ("wheel_right_joint", "wheel_left_joint")
TWIL_CASTOR = (CASTOR_SWIVEL_JOINT, CASTOR_WHEEL_JOINT)
REL = 1e-9


def _tiago_urdf() -> Path | None:
    folders = [Path(sysconfig.get_paths()["purelib"]), *(Path(p) for p in sys.path if p)]
    for folder in folders:
        path = (
            folder
            / "cmeel.prefix/share/example-robot-data/robots/tiago_description/robots"
            / "tiago_no_hand.urdf"
        )
        if path.is_file():
            return path
    return None


@pytest.fixture(scope="module")
def tiago() -> Path:
    path = _tiago_urdf()
    if path is None:
        pytest.skip("example-robot-data (TIAGo URDF) not installed")
    return path


def _attribute(el: ET.Element, path: str, attr: str) -> str:
    sub = el.find(path)
    assert sub is not None and sub.get(attr) is not None, (el.get("name"), path, attr)
    return str(sub.get(attr))


def _edited(tmp_path: Path, source: Path, old: str, new: str, count: int = 1) -> Path:
    text = source.read_text(encoding="utf-8")
    assert text.count(old) >= count, old
    out = tmp_path / source.name
    out.write_text(text.replace(old, new), encoding="utf-8")
    return out


# ----- Pinocchio reference ------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class _Reference:
    H: np.ndarray  # (2, 2) Sᵀ M S
    f: Callable[[np.ndarray], np.ndarray]  # u -> Sᵀ (C(q, S u) S u), no gravity
    axle_centre: np.ndarray  # in the root frame
    non_wheel_com: np.ndarray  # in the root frame


def _pinocchio_reference(
    urdf: Path, wheels: tuple[str, str], r: float, b: float, pose: dict[str, float] | None = None
) -> _Reference:
    full = pin.buildModelFromUrdf(str(urdf), pin.JointModelPlanar())
    q_full = pin.neutral(full)
    for name, value in (pose or {}).items():
        j = full.joints[full.getJointId(name)]
        assert j.nq == 1, name
        q_full[j.idx_q] = value
    lock = [i for i in range(2, full.njoints) if full.names[i] not in wheels]
    model = pin.buildReducedModel(full, lock, q_full)
    model.gravity.linear[:] = 0.0
    data = model.createData()
    q = pin.neutral(model)
    pin.forwardKinematics(model, data, q)
    ids = [model.getJointId(w) for w in wheels]
    centre = 0.5 * (data.oMi[ids[0]].translation + data.oMi[ids[1]].translation)
    # Planar root velocity (body frame) of the root origin o for u = (v, ω) of the axle centre c:
    # v_o = v e_x + ω e_z × (o - c).
    s = np.zeros((model.nv, 2))
    s[0] = (1.0, centre[1])
    s[1] = (0.0, -centre[0])
    s[2] = (0.0, 1.0)
    s[model.joints[ids[0]].idx_v] = (1.0 / r, b / r)
    s[model.joints[ids[1]].idx_v] = (1.0 / r, -b / r)
    m = pin.crba(model, data, q)
    m = np.triu(m) + np.triu(m, 1).T

    def f(u: np.ndarray) -> np.ndarray:
        return s.T @ pin.rnea(model, data, q, s @ u, np.zeros(model.nv))

    return _Reference(
        H=s.T @ m @ s,
        f=f,
        axle_centre=np.array(centre),
        non_wheel_com=np.array(model.inertias[1].lever),
    )


def _tiago_pose(seed: int) -> dict[str, float]:
    """Random positions within limits of the TIAGo's torso, head and arm joints."""
    full = pin.buildModelFromUrdf(str(_tiago_urdf()))
    rng = np.random.default_rng(seed)
    pose = {}
    for i in range(1, full.njoints):
        name, j = full.names[i], full.joints[i]
        if name in TIAGO_WHEELS or j.nq != 1:
            continue
        lo, hi = full.lowerPositionLimit[j.idx_q], full.upperPositionLimit[j.idx_q]
        pose[name] = float(rng.uniform(lo, hi))
    return pose


# ----- the Twil: bit for bit -----------------------------------------------------------------
@pytest.mark.parametrize(
    ("urdf", "arm_q"),
    [
        ("twil.urdf", None),
        ("twil_wam.urdf", ARM_INITIAL_Q),
        ("twil_wam.urdf", tuple(np.random.default_rng(7).uniform(-2.5, 2.5, 7))),
    ],
)
def test_twil_generic_equals_twil_parameters_exactly(
    urdf: str, arm_q: tuple[float, ...] | None
) -> None:
    """On the Twil the generic function gives twil_parameters_from_urdf's fields bit for bit."""
    pose = None if arm_q is None else dict(zip(ARM_JOINTS, arm_q))
    generic = diff_drive_parameters_from_urdf(
        ROBOTS_DIR / urdf, WHEEL_JOINTS, pose, castor=TWIL_CASTOR
    )
    twil = twil_parameters_from_urdf(ROBOTS_DIR / urdf, arm_q)
    assert isinstance(generic, DiffDriveParameters)
    assert dataclasses.asdict(generic) == dataclasses.asdict(twil)


def test_twil_wam_effective_inertias_equal_pinocchio() -> None:
    """Twil + WAM at ARM_INITIAL_Q: m_e, I_e, -m_c y_c equal Pinocchio's projected H."""
    pose = dict(zip(ARM_JOINTS, ARM_INITIAL_Q))
    p = diff_drive_parameters_from_urdf(ROBOTS_DIR / "twil_wam.urdf", WHEEL_JOINTS, pose)
    ref = _pinocchio_reference(
        ROBOTS_DIR / "twil_wam.urdf", WHEEL_JOINTS, p.radius_m, p.half_track_m, pose
    )
    assert p.effective_mass_kg == pytest.approx(ref.H[0, 0], rel=REL)
    assert p.effective_inertia_kgm2 == pytest.approx(ref.H[1, 1], rel=REL)
    assert -p.body_mass_kg * p.com_y_m == pytest.approx(ref.H[0, 1], rel=REL)


# ----- the TIAGo -----------------------------------------------------------------------------
def test_tiago_wheel_radius_is_the_wheel_collision_cylinder(tiago: Path) -> None:
    """The wheel radius r is the radius of the TIAGo wheel link's collision cylinder."""
    link = ET.parse(tiago).getroot().find("link[@name='wheel_right_link']")
    assert link is not None
    cylinder = link.find("collision/geometry/cylinder")
    assert cylinder is not None
    p = diff_drive_parameters_from_urdf(tiago, TIAGO_WHEELS)
    assert p.radius_m == float(cylinder.get("radius", "nan")) == 0.0985


def test_tiago_half_track_is_half_the_wheel_joint_separation(tiago: Path) -> None:
    """The half track b is half the distance between the wheel joints' origins."""
    root = ET.parse(tiago).getroot()
    y = {
        j.get("name"): float(_attribute(j, "origin", "xyz").split()[1])
        for j in root.findall("joint")
        if j.get("name") in TIAGO_WHEELS
    }
    p = diff_drive_parameters_from_urdf(tiago, TIAGO_WHEELS)
    assert p.half_track_m == pytest.approx(0.5 * (y["wheel_left_joint"] - y["wheel_right_joint"]))
    assert p.half_track_m == pytest.approx(0.2022, abs=1e-15)


def test_tiago_body_mass_is_total_mass_minus_drive_wheels(tiago: Path) -> None:
    """m_c is the URDF's total mass minus the two drive wheels."""
    masses = {
        link.get("name"): float(_attribute(link, "inertial/mass", "value"))
        for link in ET.parse(tiago).getroot().findall("link")
        if link.find("inertial/mass") is not None
    }
    wheels = masses["wheel_right_link"] + masses["wheel_left_link"]
    p = diff_drive_parameters_from_urdf(tiago, TIAGO_WHEELS)
    assert p.body_mass_kg == pytest.approx(sum(masses.values()) - wheels, rel=1e-12)
    assert p.total_mass_kg == pytest.approx(sum(masses.values()), rel=1e-12)


def test_tiago_effective_mass_equals_pinocchio_h_vv(tiago: Path) -> None:
    """m_e = m_c + 2 m_w + 2 I_s / r² equals H_vv of Pinocchio's projected mass matrix."""
    p = diff_drive_parameters_from_urdf(tiago, TIAGO_WHEELS)
    ref = _pinocchio_reference(tiago, TIAGO_WHEELS, p.radius_m, p.half_track_m)
    assert p.effective_mass_kg == pytest.approx(ref.H[0, 0], rel=REL)


def test_tiago_effective_inertia_equals_pinocchio_h_ww(tiago: Path) -> None:
    """I_e (yaw inertia about the axle centre, wheel spin reflected) equals H_ωω."""
    p = diff_drive_parameters_from_urdf(tiago, TIAGO_WHEELS)
    ref = _pinocchio_reference(tiago, TIAGO_WHEELS, p.radius_m, p.half_track_m)
    assert p.effective_inertia_kgm2 == pytest.approx(ref.H[1, 1], rel=REL)


def test_tiago_lateral_com_gives_pinocchio_h_vw(tiago: Path) -> None:
    """-m_c y_c equals the v/ω coupling H_vω the K form leaves out."""
    p = diff_drive_parameters_from_urdf(tiago, TIAGO_WHEELS)
    ref = _pinocchio_reference(tiago, TIAGO_WHEELS, p.radius_m, p.half_track_m)
    assert -p.body_mass_kg * p.com_y_m == pytest.approx(ref.H[0, 1], rel=REL)


def test_tiago_forward_com_gives_pinocchio_centripetal_term(tiago: Path) -> None:
    """The v row of Pinocchio's f is -m_c d ω² at random (v, ω)."""
    p = diff_drive_parameters_from_urdf(tiago, TIAGO_WHEELS)
    ref = _pinocchio_reference(tiago, TIAGO_WHEELS, p.radius_m, p.half_track_m)
    md = p.body_mass_kg * p.com_x_m
    for v, w in np.random.default_rng(11).uniform(-1.0, 1.0, (5, 2)):
        assert ref.f(np.array([v, w]))[0] == pytest.approx(-md * w * w, rel=REL)


def test_tiago_with_axisymmetric_wheels_f_equals_pinocchio(tiago: Path, tmp_path: Path) -> None:
    """With wheel inertias symmetric about the axle, f = (-m_c d ω², m_c d v ω) exactly."""
    text = tiago.read_text(encoding="utf-8")
    text, n = re.subn(
        r'<inertia ixx="0.00499743171" ixy="-?4.464e-08" ixz="-0.00000002245" '
        r'iyy="0.00499741733" iyz="-?1.64e-09"',
        '<inertia ixx="0.0049974" ixy="0" ixz="0" iyy="0.0049974" iyz="0"',
        text,
    )
    assert n == 2
    urdf = tmp_path / "tiago_symmetric_wheels.urdf"
    urdf.write_text(text, encoding="utf-8")
    p = diff_drive_parameters_from_urdf(urdf, TIAGO_WHEELS)
    ref = _pinocchio_reference(urdf, TIAGO_WHEELS, p.radius_m, p.half_track_m)
    md = p.body_mass_kg * p.com_x_m
    for v, w in np.random.default_rng(12).uniform(-1.0, 1.0, (5, 2)):
        expected = np.array([-md * w * w, md * v * w])
        assert np.allclose(ref.f(np.array([v, w])), expected, rtol=REL, atol=1e-12)


def test_tiago_k5_to_k8_equal_pinocchio_base_constants(tiago: Path) -> None:
    """K5 = m d/H_vv, K6 = -m d/H_ωω, K7 = 1/(r H_vv), K8 = b/(r H_ωω) from Pinocchio's H and f."""
    p = diff_drive_parameters_from_urdf(tiago, TIAGO_WHEELS)
    r, b = p.radius_m, p.half_track_m
    ref = _pinocchio_reference(tiago, TIAGO_WHEELS, r, b)
    md = -ref.f(np.array([0.0, 1.0]))[0]
    h_vv, h_ww = ref.H[0, 0], ref.H[1, 1]
    expected = {"K5": md / h_vv, "K6": -md / h_ww, "K7": 1 / (r * h_vv), "K8": b / (r * h_ww)}
    for name, value in expected.items():
        assert getattr(p, name) == pytest.approx(value, rel=REL), name


def test_tiago_h_diagonal_at_a_random_pose_equals_pinocchio(tiago: Path) -> None:
    """With torso, head and arm frozen at a random pose, m_e and I_e equal Pinocchio's H there."""
    pose = _tiago_pose(seed=3)
    p = diff_drive_parameters_from_urdf(tiago, TIAGO_WHEELS, pose)
    ref = _pinocchio_reference(tiago, TIAGO_WHEELS, p.radius_m, p.half_track_m, pose)
    assert p.effective_mass_kg == pytest.approx(ref.H[0, 0], rel=REL)
    assert p.effective_inertia_kgm2 == pytest.approx(ref.H[1, 1], rel=REL)
    assert p.effective_inertia_kgm2 != pytest.approx(
        diff_drive_parameters_from_urdf(tiago, TIAGO_WHEELS).effective_inertia_kgm2, rel=1e-3
    )


def test_tiago_com_is_measured_from_the_axle_centre(tiago: Path) -> None:
    """(d, y_c, z_c) are the non-wheel COM minus the axle centre (0.0985 m above base_footprint)."""
    p = diff_drive_parameters_from_urdf(tiago, TIAGO_WHEELS)
    ref = _pinocchio_reference(tiago, TIAGO_WHEELS, p.radius_m, p.half_track_m)
    assert ref.axle_centre == pytest.approx([0.0, 0.0, 0.0985], abs=1e-15)
    offset = ref.non_wheel_com - ref.axle_centre
    assert [p.com_x_m, p.com_y_m, p.com_z_m] == pytest.approx(offset, rel=REL, abs=1e-12)


def test_tiago_root_link_choice_keeps_the_same_model(tiago: Path) -> None:
    """Root base_link (at the axle centre) gives the same parameters as the URDF's root."""
    by_root = dataclasses.asdict(diff_drive_parameters_from_urdf(tiago, TIAGO_WHEELS))
    by_base = dataclasses.asdict(
        diff_drive_parameters_from_urdf(tiago, TIAGO_WHEELS, root_link="base_link")
    )
    assert by_base == pytest.approx(by_root, rel=1e-12, abs=1e-15)


def _tiago_on_new_root(tiago: Path, tmp_path: Path, xyz: str, rpy: str = "0 0 0") -> Path:
    """The TIAGo on a new root link ``offset_root`` with base_footprint at ``xyz``, ``rpy``."""
    return _edited(
        tmp_path,
        tiago,
        '<link name="base_footprint">',
        '<link name="offset_root"/>\n  <joint name="offset_root_joint" type="fixed">'
        '<parent link="offset_root"/><child link="base_footprint"/>'
        f'<origin xyz="{xyz}" rpy="{rpy}"/></joint>\n  <link name="base_footprint">',
    )


def test_tiago_root_away_from_the_axle_gives_the_same_model(tiago: Path, tmp_path: Path) -> None:
    """A root origin 0.1 m ahead, 0.03 m right and 0.2 m below leaves every parameter unchanged."""
    urdf = _tiago_on_new_root(tiago, tmp_path, "0.1 -0.03 0.2")
    moved = dataclasses.asdict(diff_drive_parameters_from_urdf(urdf, TIAGO_WHEELS))
    assert moved == pytest.approx(
        dataclasses.asdict(diff_drive_parameters_from_urdf(tiago, TIAGO_WHEELS)),
        rel=1e-12,
        abs=1e-15,
    )


def test_tiago_root_away_from_the_axle_matches_pinocchio(tiago: Path, tmp_path: Path) -> None:
    """With the root away from the axle, m_e and I_e still equal Pinocchio's H about the axle."""
    urdf = _tiago_on_new_root(tiago, tmp_path, "0.1 -0.03 0.2")
    p = diff_drive_parameters_from_urdf(urdf, TIAGO_WHEELS)
    ref = _pinocchio_reference(urdf, TIAGO_WHEELS, p.radius_m, p.half_track_m)
    assert ref.axle_centre == pytest.approx([0.1, -0.03, 0.2985], abs=1e-15)
    assert p.effective_mass_kg == pytest.approx(ref.H[0, 0], rel=REL)
    assert p.effective_inertia_kgm2 == pytest.approx(ref.H[1, 1], rel=REL)


def test_root_not_along_the_axle_raises(tiago: Path, tmp_path: Path) -> None:
    """A root yawed from the chassis (axle not along its y) raises ModelError."""
    urdf = _tiago_on_new_root(tiago, tmp_path, "0 0 0", "0 0 0.5")
    with pytest.raises(ModelError, match="not along the root's y axis"):
        diff_drive_parameters_from_urdf(urdf, TIAGO_WHEELS)


def test_root_link_argument_picks_the_chassis_axes(tiago: Path, tmp_path: Path) -> None:
    """On that yawed root, root_link='base_footprint' gives the TIAGo's own parameters."""
    urdf = _tiago_on_new_root(tiago, tmp_path, "0.3 0.2 0", "0 0 0.5")
    chosen = dataclasses.asdict(
        diff_drive_parameters_from_urdf(urdf, TIAGO_WHEELS, root_link="base_footprint")
    )
    assert chosen == pytest.approx(
        dataclasses.asdict(diff_drive_parameters_from_urdf(tiago, TIAGO_WHEELS)),
        rel=1e-12,
        abs=1e-15,
    )


def test_tiago_mesh_wheel_needs_wheel_radius(tiago: Path, tmp_path: Path) -> None:
    """A wheel with no sphere/cylinder geometry and no wheel_radius_m raises ModelError."""
    urdf = _edited(
        tmp_path, tiago, '<cylinder length="0.04" radius="0.0985"/>', '<mesh filename="w.stl"/>', 2
    )
    with pytest.raises(ModelError, match="sphere/cylinder") as info:
        diff_drive_parameters_from_urdf(urdf, TIAGO_WHEELS)
    assert "wheel_radius_m" in (info.value.hint or "")


def test_tiago_wheel_radius_argument_replaces_geometry(tiago: Path, tmp_path: Path) -> None:
    """wheel_radius_m on a mesh wheel gives the parameters of the cylinder wheel of that radius."""
    urdf = _edited(
        tmp_path, tiago, '<cylinder length="0.04" radius="0.0985"/>', '<mesh filename="w.stl"/>', 2
    )
    given = diff_drive_parameters_from_urdf(urdf, TIAGO_WHEELS, wheel_radius_m=0.0985)
    assert dataclasses.asdict(given) == dataclasses.asdict(
        diff_drive_parameters_from_urdf(tiago, TIAGO_WHEELS)
    )


def test_tiago_fixed_casters_are_no_jointed_castor(tiago: Path) -> None:
    """Naming the TIAGo's fixed caster joints as a jointed castor raises ModelError."""
    with pytest.raises(ModelError, match="castor"):
        diff_drive_parameters_from_urdf(
            tiago, TIAGO_WHEELS, castor=("caster_back_left_1_joint", "caster_back_left_2_joint")
        )


# ----- refusals ------------------------------------------------------------------------------
_LEFT = '<origin xyz="0 0.161 0" rpy="0 0 0"/>\n    <parent link="twil_base_link"/>\n    <child link="twil_wheel_left_link"/>\n    <axis xyz="0 1 0"/>'


@pytest.mark.parametrize(
    "new",
    [
        _LEFT.replace('xyz="0 0.161 0"', 'xyz="0.05 0.161 0"'),  # left wheel ahead of the right
        _LEFT.replace('xyz="0 0.161 0"', 'xyz="0 0.161 0.02"'),  # left wheel higher
        _LEFT.replace('axis xyz="0 1 0"', 'axis xyz="0 1 0.1"'),  # tilted left axis
        _LEFT.replace('rpy="0 0 0"', 'rpy="0 0 0.1"'),  # left wheel yawed
    ],
    ids=["ahead", "higher", "tilted-axis", "yawed"],
)
def test_non_coaxial_wheels_raise(tmp_path: Path, new: str) -> None:
    """Wheels whose axes are not one line through both wheel centres raise ModelError."""
    urdf = _edited(tmp_path, ROBOTS_DIR / "twil.urdf", _LEFT, new)
    with pytest.raises(ModelError, match="not coaxial"):
        diff_drive_parameters_from_urdf(urdf, WHEEL_JOINTS)


def test_opposite_wheel_axes_raise(tmp_path: Path) -> None:
    """A left wheel axis along -y (positive rate drives backward) raises ModelError."""
    urdf = _edited(tmp_path, ROBOTS_DIR / "twil.urdf", _LEFT, _LEFT.replace("0 1 0", "0 -1 0"))
    with pytest.raises(ModelError, match="opposite directions"):
        diff_drive_parameters_from_urdf(urdf, WHEEL_JOINTS)


def test_swapped_wheels_raise() -> None:
    """Wheels given as (left, right) raise ModelError."""
    with pytest.raises(ModelError, match="right wheel is on the \\+y side"):
        diff_drive_parameters_from_urdf(ROBOTS_DIR / "twil.urdf", WHEEL_JOINTS[::-1])


def test_unknown_joint_position_raises() -> None:
    """A joint_positions entry naming no movable joint raises ModelError."""
    with pytest.raises(ModelError, match="no movable joints"):
        diff_drive_parameters_from_urdf(
            ROBOTS_DIR / "twil.urdf", WHEEL_JOINTS, {"wam_joint_1": 0.1}
        )
