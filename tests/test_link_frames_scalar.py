"""The recorder's per-link transforms, computed in scalar arithmetic, equal the URDF joint transforms (4×4 products) for revolute and prismatic joints of descriptions nobody here wrote."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pybullet_data
import pytest

from mobman.models.urdf_kinematics import UrdfKinematics, pose_from_position_quaternion
from mobman.msgs import JointState
from mobman.viz.link_frames import LinkFrameStream


def _matrix(message: dict) -> np.ndarray:
    t, r = message["translation"], message["rotation"]
    return pose_from_position_quaternion((t["x"], t["y"], t["z"]), (r["x"], r["y"], r["z"], r["w"]))


@pytest.mark.parametrize("urdf", ["cartpole.urdf", "kuka_iiwa/model.urdf", "r2d2.urdf"])
def test_link_transforms_equal_the_joint_transforms(urdf: str) -> None:
    """Every link transform of a random joint state equals UrdfJoint.transform_child_in_parent to 1e-12."""
    path = Path(pybullet_data.getDataPath()) / urdf
    kinematics = UrdfKinematics(path.read_text(), source=str(path))
    moving = [j for j in kinematics.joints if j.movable]
    assert moving, f"{urdf} has no moving joint"
    stream = LinkFrameStream(kinematics, rate_hz=30.0, fixed_base=True)
    rng = np.random.default_rng(7)
    positions = rng.uniform(-2.0, 2.0, len(moving))
    state = JointState(
        robot="robot",
        tick=0,
        stamp_ns=0,
        names=tuple(j.name for j in moving),
        position=tuple(positions.tolist()),
        velocity=(0.0,) * len(moving),
        effort=(0.0,) * len(moving),
    )
    transforms = stream._joint_transforms(state, kinematics.joints)
    by_child = {t.child_frame: json.loads(t.payload) for t in transforms}
    q = dict(zip(state.names, positions))
    for joint in kinematics.joints:
        expected = joint.transform_child_in_parent(float(q.get(joint.name, 0.0)))
        np.testing.assert_allclose(_matrix(by_child[joint.child_link]), expected, atol=1e-12)
