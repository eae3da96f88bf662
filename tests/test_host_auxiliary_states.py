"""The host hands other robots' joint states to controllers that ask for them (``Controller.auxiliary_robots``): the arm's state reaches the base's gain-scheduled controller.

In-process: one bus, a host stepped directly (as the simulator steps a colocated one), the arm's
states published on the bus.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from mobman.bus import Bus, BusConfig, Keys
from mobman.models.twil import ARM_JOINTS, WHEEL_JOINTS
from mobman.models.whole_body_dynamics import WholeBodyModel
from mobman.msgs import JointState
from mobman.runtime.host import ControllerHost, HostConfig
from mobman.runtime.host.auxiliary import copy_robot
from mobman.runtime.launch import free_port

WHEELS = WHEEL_JOINTS
CONFIG = """
controller_manager:
  update_rate: 1000
base:
  type: linearizing
  robot: twil
  host: twil_ctrl
  params:
    gain_schedule: true
    schedule_period_s: 0.0
    schedule_coupling: false
  active: true
"""


def make_host(
    tmp_path: Path, local_robots: frozenset[str] = frozenset()
) -> tuple[ControllerHost, Bus]:
    """A twil host on a bus of its own, stepped directly as the simulator steps a colocated one."""
    (tmp_path / "controllers.yaml").write_text(CONFIG)
    bus = Bus(
        BusConfig(
            mode="peer",
            listen=(f"tcp/127.0.0.1:{free_port()}",),
            multicast=False,
            prefix=f"aux{free_port()}",
        )
    )
    config = HostConfig(
        host_name="twil_ctrl",
        robot="twil",
        controllers_file=tmp_path / "controllers.yaml",
        odometry=False,
        robot_description="twil_wam.urdf",
        activate=("base",),
    )
    try:
        return (
            ControllerHost(
                config, bus, command_sink=lambda command: None, local_robots=local_robots
            ),
            bus,
        )
    except BaseException:
        bus.close()
        raise


@pytest.fixture
def host(tmp_path: Path) -> Iterator[tuple[ControllerHost, Bus]]:
    h, bus = make_host(tmp_path)
    try:
        yield h, bus
    finally:
        h.close()
        bus.close()


def state(robot: str, names: tuple[str, ...], q: np.ndarray, tick: int) -> JointState:
    z = tuple(0.0 for _ in names)
    return JointState(
        robot=robot,
        tick=tick,
        stamp_ns=tick * 1_000_000,
        names=names,
        position=tuple(float(v) for v in q),
        velocity=z,
        effort=z,
    )


def test_the_arm_state_reaches_the_scheduled_controller(host: tuple[ControllerHost, Bus]) -> None:
    """An arm state on wam/joint_states before tick 1 sets the base controller's K's to the model's at that pose."""
    h, bus = host
    q_arm = np.array([0.4, -1.2, 0.3, 2.1, -0.5, 0.8, 0.2])
    arm = bus.publisher(Keys(bus.prefix).joint_states("wam"), JointState, express=False)
    arm.put(state("wam", ARM_JOINTS, q_arm, 0))
    h.step(state("twil", WHEELS, np.zeros(2), 1))
    c = h.slots["base"].controller
    bc = WholeBodyModel().base_constants(q_arm)
    assert (c.model.k5, c.model.k6, c.model.k8) == pytest.approx((bc.K5, bc.K6, bc.K8), rel=1e-12)


def test_the_controller_gets_the_newest_state_of_a_tick_before_its_own(
    host: tuple[ControllerHost, Bus],
) -> None:
    """With the arm's states of ticks 1 and 2 both in, the update of tick 2 gets tick 1's (either placement's order)."""
    h, bus = host
    arm = bus.publisher(Keys(bus.prefix).joint_states("wam"), JointState, express=False)
    for tick in (0, 1, 2):
        arm.put(state("wam", ARM_JOINTS, np.full(7, 0.1 * tick), tick))
    h.step(state("twil", WHEELS, np.zeros(2), 2))
    schedule = h.slots["base"].controller.schedule
    assert schedule is not None and schedule.tick == 1


def test_a_copy_reads_its_own_arm() -> None:
    """The host of twil_2 (a world copy) reads wam_2 for 'wam'; the first copy reads wam."""
    assert (copy_robot("wam", "twil_2"), copy_robot("wam", "twil")) == ("wam_2", "wam")


def test_a_colocated_host_is_handed_the_arm_state_without_subscribing(tmp_path: Path) -> None:
    """A host colocated with the arm (local_robots) subscribes to nothing and its controller gets the newest offered state of a tick before its own."""
    h, bus = make_host(tmp_path, frozenset({"twil", "wam"}))
    try:
        assert h.auxiliary.robots == ("wam",) and h.auxiliary._subs == {"wam": None}

        # what the simulator's loop does at each tick: the host's step, then every robot's state
        def tick(k: int) -> None:
            h.step(state("twil", WHEELS, np.zeros(2), k))
            h.auxiliary.offer(state("wam", ARM_JOINTS, np.full(7, 0.1 * k), k))
            h.auxiliary.offer(state("twil", WHEELS, np.zeros(2), k))  # its own: ignored

        for k in (0, 1, 2, 3):
            tick(k)
        schedule = h.slots["base"].controller.schedule
        assert schedule is not None and schedule.tick == 2
        assert h.auxiliary.received == {"wam": 3}
        # a reset (the tick goes back to 0): the state of the reset's tick reaches tick 1
        tick(0)
        tick(1)
        assert schedule.tick == 0
    finally:
        h.close()
        bus.close()
