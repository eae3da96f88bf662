"""The identification service as a process: estimates, queries, and bad input that never kills it."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

from mobman.bus import Bus, BusConfig, Keys
from mobman.msgs import ControllerStatus, Empty, JointState, ParameterEstimate
from mobman.runtime.launch import ProcessGroup, bus_args, free_port, wait_until
from tests.ident_synthetic import exciting_torques, simulate, twil_model

pytestmark = pytest.mark.slow


def _msg(s, tick: int | None = None, names: tuple[str, ...] | None = None) -> JointState:  # type: ignore[no-untyped-def]
    t = s.tick if tick is None else tick
    return JointState(
        robot="twil",
        tick=t,
        stamp_ns=t * 1_000_000,
        names=names or s.names,
        position=s.position,
        velocity=s.velocity,
        effort=s.effort,
    )


def test_service_estimates_and_survives_bad_input(tmp_path: Path) -> None:
    """Fed K-model states plus malformed, duplicate, stale and wheel-less ones, the service stays alive, counts each kind, publishes estimates every N ticks, and reset clears them."""
    port = free_port()
    prefix = f"identtest{port}"
    svc_bus = BusConfig(listen=(f"tcp/127.0.0.1:{port}",), prefix=prefix)
    me = BusConfig(
        listen=(f"tcp/127.0.0.1:{free_port()}",), connect=(f"tcp/127.0.0.1:{port}",), prefix=prefix
    )
    keys = Keys(prefix)
    p = twil_model()
    rng = np.random.default_rng(1234)
    states = simulate(p, exciting_torques(3000, rng), rng, noise_rad_s=1e-3)
    with ProcessGroup(tmp_path) as group:
        proc = group.start_module(
            "ident", "services.ident", ["--decimation", "500", *bus_args(svc_bus)]
        )
        with Bus(me) as bus:
            watcher = bus.liveliness_watcher(keys.alive("**"))
            assert watcher.wait_for(keys.alive("ident"), True, 30.0), proc.log_tail()
            estimates = bus.subscriber(keys.estimate("twil"), ParameterEstimate, mode="queue")
            pub = bus.publisher(keys.joint_states("twil"), JointState)
            time.sleep(0.3)
            for i, s in enumerate(states):
                pub.put(_msg(s))
                if i == 100:
                    pub.put_raw(
                        b"{not json", "application/json;mobman.JointState"
                    )  # malformed: bus rejects it
                    pub.put(_msg(s))  # duplicate
                    pub.put(_msg(states[50]))  # stale
                    pub.put(_msg(s, tick=s.tick, names=("a", "b", "c")))  # no wheel joints
                if i % 200 == 0:
                    time.sleep(0.01)  # do not flood the queue
            assert wait_until(
                lambda: (
                    bus.call(keys.prefix + "/ident/estimate", Empty(), ParameterEstimate).tick
                    == 2999
                ),
                20.0,
            )
            est = bus.call(keys.prefix + "/ident/estimate", Empty(), ParameterEstimate)
            stats = bus.call(keys.prefix + "/ident/stats", Empty(), ControllerStatus)
            counts = dict(zip(stats.names, stats.values))
            assert proc.alive()
            assert counts["duplicate"] == 1 and counts["stale"] == 1 and counts["malformed"] == 1
            assert counts["gap"] == 0 and counts["errors"] == 0
            assert counts["samples"] == 2999
            true = np.array([p.K5, p.K6, p.K7, p.K8])
            assert np.all(np.abs(np.array(est.values) - true) < 0.05 * np.abs(true))
            assert counts["published"] == 6  # 3000 new ticks / decimation 500
            got = estimates.drain()
            assert got and all(g.message.names == ("K5", "K6", "K7", "K8") for g in got)
            reset = bus.call(keys.prefix + "/ident/reset", Empty(), ControllerStatus)
            assert dict(zip(reset.names, reset.values))["samples"] == 0
            after = bus.call(keys.prefix + "/ident/estimate", Empty(), ParameterEstimate)
            assert after.values == (0.0, 0.0, 0.0, 0.0) and after.samples == 0
