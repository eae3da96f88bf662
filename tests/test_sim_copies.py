"""N robots in one simulation (``copies``): each copy has its own keys, interfaces and owner."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from mobman.errors import ConfigError
from mobman.msgs import (
    BasePose,
    Empty,
    JointState,
    ListHardwareInterfacesReply,
    SimControlReply,
    SimStats,
)
from services.sim.config import load_sim_config
from services.sim.harness import Player, SimHarness
from services.sim.world import World

LEFT = "twil_wheel_left_joint"
RIGHT = "twil_wheel_right_joint"
TICKS = 600


def test_world_copies_have_their_own_robots_and_bases() -> None:
    """Three copies of twil: robots twil, twil_2, twil_3 with 4 joints each, bases 2 m apart along +y."""
    world = World("twil", copies=3)
    try:
        assert {r: len(s) for r, s in world.robots.items()} == {"twil": 4, "twil_2": 4, "twil_3": 4}
        assert f"twil_3/{LEFT}" in world.actuated_names and LEFT in world.actuated_names
        assert len(world.actuated_names) == 6 and world.bases == {
            "twil": 0,
            "twil_2": 1,
            "twil_3": 2,
        }
        ys = [world.base_pose(k)[1] for k in range(3)]
        assert ys == pytest.approx([0.0, 2.0, 4.0], abs=1e-6)
    finally:
        world.close()


def test_torque_on_one_copy_moves_only_that_copy() -> None:
    """Efforts on copy 2's wheels drive copy 2 forward; copy 1, with zero effort, stays where it was."""
    world = World("twil", copies=2)
    try:
        efforts = [0.0 if "/" not in name else 0.2 for name in world.actuated_names]
        for _ in range(500):
            world.step(efforts)
        assert world.base_pose(1)[0] > 0.01
        assert abs(world.base_pose(0)[0]) < 1e-4
    finally:
        world.close()


def test_copies_below_one_are_refused() -> None:
    """Copies = 0 is a configuration error that names the key."""
    with pytest.raises(ConfigError, match="copies"):
        load_sim_config(None, {"copies": 0})


@pytest.mark.slow
def test_each_copy_is_commanded_by_its_own_player_over_zenoh(tmp_path: Path) -> None:
    """Over Zenoh, twil_2's player drives twil_2 on its own keys while twil's player holds twil still; a command for twil_2 from a controller that owns only twil's wheels is rejected."""
    claims = [
        "--claim",
        f"{LEFT}/effort=one",
        "--claim",
        f"{RIGHT}/effort=one",
        "--claim",
        f"twil_2/{LEFT}/effort=two",
        "--claim",
        f"twil_2/{RIGHT}/effort=two",
    ]
    players = [
        Player("twil", "one", (RIGHT, LEFT), (f"{RIGHT}@0=0.0", f"{LEFT}@0=0.0")),
        Player("twil_2", "two", (RIGHT, LEFT), (f"{RIGHT}@0=0.2", f"{LEFT}@0=0.2")),
    ]
    sim_args = [*claims, "--copies", "2", "--start-paused"]
    with SimHarness(tmp_path, "twil", sim_args, players) as h:
        assert h.bus is not None
        interfaces = h.call("list_interfaces", Empty(), ListHardwareInterfacesReply)
        owners = {i.name: (i.robot, i.owner) for i in interfaces.command_interfaces}
        assert owners[f"twil_2/{LEFT}/effort"] == ("twil_2", "two") and owners[
            f"{LEFT}/effort"
        ] == ("twil", "one")
        truth = {
            r: h.bus.subscriber(h.keys.ground_truth(r), BasePose, mode="latest")
            for r in ("twil", "twil_2")
        }
        states = h.bus.subscriber(h.keys.joint_states("twil_2"), JointState, mode="latest")
        # "one" owns twil's wheels, not twil_2's: its command on twil_2's key must be rejected
        h.start_player(Player("twil_2", "one", (RIGHT, LEFT), (f"{RIGHT}@0=5.0", f"{LEFT}@0=-5.0")))
        time.sleep(0.2)
        assert h.call("resume", Empty(), SimControlReply).ok
        deadline = time.monotonic() + 30.0
        while h.call("stats", Empty(), SimStats).ticks < TICKS - 1 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert h.call("pause", Empty(), SimControlReply).ok
        stats = h.call("stats", Empty(), SimStats)
        last = {r: s.recv(2.0) for r, s in truth.items()}
        state = states.recv(2.0)
    assert stats.rejected_commands > 0 and stats.misses == 0
    assert last["twil_2"] is not None and last["twil"] is not None
    two, one = last["twil_2"].message, last["twil"].message
    assert (
        two.robot == "twil_2" and two.x_m > 0.01 and abs(two.theta_rad) < 0.01
    )  # straight ahead, not spun
    assert abs(one.x_m) < 1e-3 and abs(one.y_m) < 1e-3
    assert state is not None and set(state.message.names) >= {LEFT, RIGHT}  # plain URDF names
