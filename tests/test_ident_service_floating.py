"""The identification service with ``--base-state``: arm and chassis states over a bus, paired by tick."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest
from typer.testing import CliRunner

from mobman.bus import Keys
from mobman.bus.memory import MemoryNetwork
from mobman.models.payload import Payload
from mobman.msgs import BaseState, JointState, ParameterEstimate
from services.ident.service import IdentService, cli_app, make_payload_identifier

PREFIX = "identfb"


@pytest.mark.parametrize("base_first", [False, True])
def test_service_pairs_arm_and_base_states_and_publishes_the_payload(base_first: bool) -> None:
    """Fed JointState and BaseState on the bus, either stream first (the simulator sends joint states first), the service samples every tick, publishes once every 100 ticks and gets the payload within 0.1 %."""
    from test_ident_payload import _moving_states

    payload = Payload(3.0, (0.04, 0.01, 0.05))
    joints, bases = _moving_states(400, payload, seed=11)
    network = MemoryNetwork()
    bus, feeder = network.bus(PREFIX), network.bus(PREFIX)
    keys = Keys(PREFIX)
    service = IdentService(
        bus, make_payload_identifier(floating_base=True), "wam", 100, "ident", "twil"
    )
    estimates = feeder.subscriber(keys.estimate("wam"), ParameterEstimate, mode="queue")
    arm_pub = feeder.publisher(keys.joint_states("wam"), JointState)
    base_pub = feeder.publisher(keys.base_state("twil"), BaseState)

    def publish_bases() -> None:
        for b in bases:
            base_pub.put(
                BaseState(
                    robot="twil",
                    frame="world",
                    tick=b.tick,
                    stamp_ns=b.stamp_ns,
                    position_m=b.position_m,
                    orientation_xyzw=b.orientation_xyzw,
                    linear_velocity_m_s=b.linear_velocity_m_s,
                    angular_velocity_rad_s=b.angular_velocity_rad_s,
                )
            )

    stop = threading.Event()
    thread = threading.Thread(target=service.run, args=(stop,), daemon=True)
    thread.start()
    try:

        def consumed(n: int) -> None:
            deadline = time.monotonic() + 10.0
            while time.monotonic() < deadline and service.identifier.states < n:
                time.sleep(0.01)

        if base_first:
            publish_bases()
            time.sleep(0.2)
        for j in joints:
            arm_pub.put(
                JointState(
                    robot="wam",
                    tick=j.tick,
                    stamp_ns=j.stamp_ns,
                    names=j.names,
                    position=tuple(j.position),
                    velocity=tuple(j.velocity),
                    effort=tuple(j.effort),
                )
            )
        consumed(len(joints))  # every joint state waits before a base state comes
        if not base_first:
            publish_bases()
        deadline = time.monotonic() + 20.0
        got: list[ParameterEstimate] = []
        while time.monotonic() < deadline and service.identifier.samples < 399:
            time.sleep(0.02)
        time.sleep(0.3)
        got += [r.message for r in estimates.drain()]
    finally:
        stop.set()
        thread.join(5.0)
        service.close()
    assert len(got) == 4, f"{len(got)} estimates for 400 ticks at decimation 100"
    assert service.identifier.samples == 399, {
        k: v for k, v in service.identifier.stats().items() if v
    }
    assert got[-1].values[0] == pytest.approx(3.0, rel=1e-3)
    np.testing.assert_allclose(got[-1].values[1:4], payload.com_in_tool_m, atol=1e-4)


def test_base_state_with_another_estimator_is_refused_with_a_hint() -> None:
    """``--base-state`` with ``--estimator twil`` exits non-zero and says it goes with the payload estimator."""
    result = CliRunner().invoke(cli_app, ["--estimator", "twil", "--base-state", "twil"])
    assert result.exit_code != 0
    assert "--estimator payload" in result.output
