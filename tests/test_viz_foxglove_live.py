"""`mobman view --foxglove` as a process against a running simulator.

A Foxglove WebSocket client gets joint states, per-link transforms that give the WAM's forward
kinematics, and the URDF.
"""

from __future__ import annotations

import asyncio
import json
import socket
import struct
import time
from collections import defaultdict

import numpy as np
import pytest

pytest.importorskip("foxglove", reason="the foxglove extra (foxglove-sdk) is not installed")
websockets_client = pytest.importorskip("websockets.asyncio.client")

import msgspec

from mobman import ROBOTS_DIR
from mobman.models.wam import JOINT_NAMES, forward_kinematics_in_mount
from mobman.msgs import JointState
from mobman.runtime.launch import bus_args, free_port
from mobman.viz.link_frames import link_topic
from services.sim.harness import SimHarness
from tests.test_record_link_frames import _matrix, _stamp_ns

#: foxglove-sdk's server accepts only ``foxglove.sdk.v1`` (the ``foxglove.websocket.v1`` protocol under a new
#: name); a client offering both, as Foxglove does, gets it.
SUBPROTOCOL = "foxglove.sdk.v1"
OFFERED = [SUBPROTOCOL, "foxglove.websocket.v1"]
TF_RATE_HZ = 20.0
MESSAGE_DATA = 0x01
FETCH_ASSET_RESPONSE = 0x04


def _wait_for_port(port: int, proc, timeout_s: float = 30.0) -> None:  # type: ignore[no-untyped-def]
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        assert proc.alive(), "mobman view --foxglove exited:\n" + proc.log_tail()
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.1)
    raise TimeoutError("the Foxglove server did not listen:\n" + proc.log_tail())


async def _session(
    port: int, topics: list[str], *, states_wanted: int, link_sets_wanted: int
) -> dict:
    """Connect, subscribe to ``topics`` once advertised, collect messages; also ask the parameter and the asset."""
    async with websockets_client.connect(
        f"ws://127.0.0.1:{port}", subprotocols=OFFERED, max_size=None
    ) as ws:
        assert ws.subprotocol == SUBPROTOCOL
        channels: dict[str, dict] = {}
        got: dict[str, list[tuple[int, bytes]]] = defaultdict(list)
        by_subscription: dict[int, str] = {}
        replies: dict[str, object] = {}
        deadline = time.monotonic() + 60.0
        subscribed = False
        while time.monotonic() < deadline:
            raw = await asyncio.wait_for(ws.recv(), timeout=max(0.1, deadline - time.monotonic()))
            if isinstance(raw, str):
                op = json.loads(raw)
                if op["op"] == "advertise":
                    channels.update({c["topic"]: c for c in op["channels"]})
                elif op["op"] == "parameterValues":
                    replies["parameters"] = op["parameters"]
            elif raw[0] == MESSAGE_DATA:
                sub_id, log_ns = struct.unpack_from("<IQ", raw, 1)
                got[by_subscription[sub_id]].append((log_ns, raw[13:]))
            elif raw[0] == FETCH_ASSET_RESPONSE:
                _, status, error_len = struct.unpack_from("<IBI", raw, 1)
                replies["asset"] = (status, raw[10 + error_len :])
            if not subscribed and all(t in channels for t in topics):
                subscriptions = [
                    {"id": i + 1, "channelId": channels[t]["id"]} for i, t in enumerate(topics)
                ]
                by_subscription = {i + 1: t for i, t in enumerate(topics)}
                await ws.send(json.dumps({"op": "subscribe", "subscriptions": subscriptions}))
                await ws.send(
                    json.dumps(
                        {"op": "getParameters", "parameterNames": ["/robot_description"], "id": "p"}
                    )
                )
                await ws.send(
                    json.dumps(
                        {
                            "op": "fetchAsset",
                            "uri": "package://mobman/robots/twil_wam.urdf",
                            "requestId": 7,
                        }
                    )
                )
                subscribed = True
            if (
                subscribed
                and len(got[topics[0]]) >= states_wanted
                and len(got[topics[1]]) >= 10 * link_sets_wanted
                and got[topics[2]]
                and len(replies) == 2
            ):
                break
        return {"channels": channels, "got": got, "replies": replies}


@pytest.fixture(scope="module")
def live(tmp_path_factory: pytest.TempPathFactory) -> dict:
    """A realtime twil_wam simulator (the arm falls: no owner) and `mobman view --foxglove` on a free port."""
    tmp = tmp_path_factory.mktemp("fox")
    with SimHarness(tmp / "logs", "twil_wam", ["--mode", "realtime"]) as h:
        port = free_port()
        proc = h.group.start_module(
            "view",
            "mobman.cli",
            [
                "view",
                "--foxglove",
                "--port",
                str(port),
                "--world",
                "twil_wam",
                "--tf-rate",
                str(TF_RATE_HZ),
                *bus_args(h.peer_config()),
            ],
        )
        _wait_for_port(port, proc)
        prefix = h.prefix
        topics = [
            f"{prefix}/wam/joint_states",
            link_topic(f"{prefix}/wam/joint_states"),
            "/robot_description",
            f"{prefix}/twil/ground_truth",
        ]
        result = asyncio.run(_session(port, topics, states_wanted=1500, link_sets_wanted=20))
        assert proc.alive(), proc.log_tail()
        code = proc.stop()
        result.update(prefix=prefix, topics=topics, exit=code, log=proc.log_tail())
    return result


def test_channels_are_advertised_with_their_schemas(live: dict) -> None:
    """Joint states, ground truth, link transforms and the URDF are advertised as JSON with their schema names."""
    channels = live["channels"]
    names = {t: (channels[t]["encoding"], channels[t]["schemaName"]) for t in live["topics"]}
    assert names == {
        live["topics"][0]: ("json", "mobman.JointState"),
        live["topics"][1]: ("json", "foxglove.FrameTransform"),
        live["topics"][2]: ("json", "std_msgs/String"),
        live["topics"][3]: ("json", "mobman.BasePose"),
    }


def test_joint_states_arrive_as_valid_messages(live: dict) -> None:
    """The wam joint states a client receives decode as JointState with the seven WAM joints, one per tick."""
    states = [msgspec.json.decode(p, type=JointState) for _, p in live["got"][live["topics"][0]]]
    assert len(states) >= 1500
    assert all(s.robot == "wam" and tuple(s.names) == JOINT_NAMES for s in states)
    ticks = [s.tick for s in states]
    assert ticks == sorted(ticks) and len(set(ticks)) == len(ticks)


def test_link_transforms_give_the_forward_kinematics_at_the_rate(live: dict) -> None:
    """Transforms come every 1/rate s of sim time, and wam_mount → wam_tool composed from them equals the DH forward kinematics of the joint state of the same stamp (1e-6)."""
    states = {
        s.stamp_ns: s
        for s in (
            msgspec.json.decode(p, type=JointState) for _, p in live["got"][live["topics"][0]]
        )
    }
    frames: dict[int, dict[str, dict]] = defaultdict(dict)
    for _, payload in live["got"][live["topics"][1]]:
        m = json.loads(payload)
        frames[_stamp_ns(m)][m["child_frame_id"]] = m
    stamps = np.array(sorted(frames), dtype=float) * 1e-9
    assert len(stamps) >= 20
    np.testing.assert_allclose(np.diff(stamps), 1.0 / TF_RATE_HZ, atol=1.001e-3)
    chain = ["wam_link_base", *[f"wam_link_{i}" for i in range(1, 8)], "wam_tool"]
    checked = 0
    for stamp, by_child in frames.items():
        if stamp not in states or not set(chain) <= set(by_child):
            continue
        pose = np.eye(4)
        for child in chain:
            pose = pose @ _matrix(by_child[child])
        state = states[stamp]
        np.testing.assert_allclose(
            pose, forward_kinematics_in_mount(list(state.position)), atol=1e-6
        )
        checked += 1
    assert checked >= 10


def test_urdf_is_served(live: dict) -> None:
    """The URDF text arrives on /robot_description, as the /robot_description parameter and as a package:// asset."""
    urdf = (ROBOTS_DIR / "twil_wam.urdf").read_text()
    assert json.loads(live["got"]["/robot_description"][0][1]) == {"data": urdf}
    [parameter] = live["replies"]["parameters"]
    assert parameter["name"] == "/robot_description" and parameter["value"] == urdf
    status, data = live["replies"]["asset"]
    assert status == 0 and data == urdf.encode()


def test_server_exits_cleanly(live: dict) -> None:
    """`mobman view --foxglove` ends with exit code 0 on SIGTERM."""
    assert live["exit"] == 0, live["log"]
