"""A recording of the twil_wam simulator (real processes) carries per-link foxglove.FrameTransform channels at the configured rate whose chains give the WAM's forward kinematics, and the URDF."""

from __future__ import annotations

import json
import time
from collections import defaultdict

import numpy as np
import pytest
from mcap.reader import make_reader

from mobman import ROBOTS_DIR
from mobman.models.wam import JOINT_NAMES, forward_kinematics_in_mount
from mobman.msgs import SimControlReply, StepRequest
from mobman.runtime.launch import bus_args
from mobman.viz.link_frames import link_topic
from services.sim.harness import SimHarness
from tests.record_helpers import validate_mcap

TICKS = 3000  # 3 s of simulation time at 1 kHz
TF_RATE_HZ = 25.0


def _stamp_ns(message: dict) -> int:
    return message["timestamp"]["sec"] * 1_000_000_000 + message["timestamp"]["nsec"]


def _matrix(transform: dict) -> np.ndarray:
    t, r = transform["translation"], transform["rotation"]
    x, y, z, w = r["x"], r["y"], r["z"], r["w"]
    out = np.eye(4)
    out[:3, :3] = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ]
    out[:3, 3] = [t["x"], t["y"], t["z"]]
    return out


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> dict:
    """The free-falling arm (no owner: zero efforts) on the standing base, recorded by the recorder service."""
    tmp = tmp_path_factory.mktemp("links")
    out = tmp / "run.mcap"
    with SimHarness(tmp / "logs", "twil_wam", ["--start-paused"]) as h:
        assert h.bus is not None
        rec = h.group.start_module(
            "recorder",
            "services.recorder",
            [
                "-a",
                "-o",
                str(out),
                "--world",
                "twil_wam",
                "--tf-rate",
                str(TF_RATE_HZ),
                *bus_args(h.peer_config()),
            ],
        )
        watcher = h.bus.liveliness_watcher(h.keys.alive("**"))
        assert watcher.wait_for(h.keys.alive("recorder"), True, 20.0), rec.log_tail()
        time.sleep(0.3)
        h.call("step", StepRequest(ticks=TICKS), SimControlReply, timeout_s=120.0)
        time.sleep(0.5)
        assert rec.stop() == 0, rec.log_tail()
        prefix = h.prefix
    by_topic: dict[str, list[tuple[str, dict]]] = defaultdict(list)
    with open(out, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages(log_time_order=False):
            by_topic[channel.topic].append((schema.name, json.loads(message.data)))
    return {"path": out, "prefix": prefix, "by_topic": by_topic}


def test_file_with_link_channels_passes_independent_validator(recording: dict) -> None:
    """The file, link transforms and robot description included, validates against its schemas."""
    counts = validate_mcap(recording["path"])
    assert counts[link_topic(f"{recording['prefix']}/wam/joint_states")] > 0


def test_link_transforms_come_at_the_configured_rate(recording: dict) -> None:
    """Each source's transforms are stamped every 1/rate s of sim time (±1 tick), not at the 1 kHz of the states."""
    prefix = recording["prefix"]
    for source in ("wam/joint_states", "twil/joint_states", "twil/ground_truth"):
        messages = recording["by_topic"][link_topic(f"{prefix}/{source}")]
        assert {name for name, _ in messages} == {"foxglove.FrameTransform"}
        stamps = np.array(sorted({_stamp_ns(m) for _, m in messages}), dtype=float) * 1e-9
        duration_s = (TICKS - 1) * 1e-3
        rate_hz = (len(stamps) - 1) / (stamps[-1] - stamps[0])
        assert rate_hz == pytest.approx(TF_RATE_HZ, rel=0.02), source
        assert stamps[-1] - stamps[0] >= duration_s - 2.0 / TF_RATE_HZ, source
        np.testing.assert_allclose(np.diff(stamps), 1.0 / TF_RATE_HZ, atol=1.001e-3, err_msg=source)


def test_tool_chain_equals_wam_forward_kinematics(recording: dict) -> None:
    """At every transform stamp, wam_mount → … → wam_tool composed from the recorded transforms equals the DH forward kinematics of the recorded wam joint state of that stamp to 1e-6 m; the arm really moved."""
    prefix = recording["prefix"]
    states = {m["stamp_ns"]: m for _, m in recording["by_topic"][f"{prefix}/wam/joint_states"]}
    frames: dict[int, dict[str, dict]] = defaultdict(dict)
    for _, m in recording["by_topic"][link_topic(f"{prefix}/wam/joint_states")]:
        frames[_stamp_ns(m)][m["child_frame_id"]] = m
    chain = ["wam_link_base", *[f"wam_link_{i}" for i in range(1, 8)], "wam_tool"]
    positions = []
    for stamp, by_child in frames.items():
        pose = np.eye(4)
        parent = "wam_mount"
        for child in chain:
            assert by_child[child]["parent_frame_id"] == parent
            pose = pose @ _matrix(by_child[child])
            parent = child
        state = states[stamp]
        q = [state["position"][state["names"].index(n)] for n in JOINT_NAMES]
        np.testing.assert_allclose(pose, forward_kinematics_in_mount(q), atol=1e-6)
        positions.append(q)
    assert len(positions) > 50
    assert np.ptp(np.array(positions), axis=0).max() > 0.1  # the arm fell: the test sees motion


def test_world_to_base_follows_ground_truth(recording: dict) -> None:
    """World → twil_base_link is the ground-truth pose of its stamp at the axle height (0.1 m), and the base's chain reaches wam_mount, so world → wam_tool is connected."""
    prefix = recording["prefix"]
    truth = {m["stamp_ns"]: m for _, m in recording["by_topic"][f"{prefix}/twil/ground_truth"]}
    base = recording["by_topic"][link_topic(f"{prefix}/twil/ground_truth")]
    assert len(base) > 50
    for _, m in base:
        pose = truth[_stamp_ns(m)]
        assert m["parent_frame_id"] == "world" and m["child_frame_id"] == "twil_base_link"
        assert m["translation"]["x"] == pose["x_m"] and m["translation"]["y"] == pose["y_m"]
        assert m["translation"]["z"] == pytest.approx(0.1)
        assert 2 * np.arctan2(m["rotation"]["z"], m["rotation"]["w"]) == pytest.approx(
            pose["theta_rad"], abs=1e-12
        )
    twil_children = {
        m["child_frame_id"]: m["parent_frame_id"]
        for _, m in recording["by_topic"][link_topic(f"{prefix}/twil/joint_states")]
    }
    assert twil_children["wam_mount"] == "twil_base_link"
    assert {"twil_wheel_left_link", "twil_wheel_right_link", "twil_castor_wheel_link"} <= set(
        twil_children
    )


def test_robot_description_carries_the_urdf(recording: dict) -> None:
    """/robot_description (std_msgs/String) holds the text of robots/twil_wam.urdf."""
    [(schema, message)] = recording["by_topic"]["/robot_description"]
    assert schema == "std_msgs/String"
    assert message["data"] == (ROBOTS_DIR / "twil_wam.urdf").read_text()
