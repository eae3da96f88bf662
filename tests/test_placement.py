"""Placement (isolated or colocated controller hosts) changes nothing that is computed, and a colocated host that fails cannot take the simulator down."""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from mobman.bus import Bus, BusConfig
from mobman.runtime.host import parse_host_command
from mobman.runtime.launch import free_port
from services.sim.config import load_sim_config
from services.sim.service import SimService

TWIL_CLAIMS = {f"twil_wheel_{side}_joint/effort": "twil_effort" for side in ("right", "left")}


def _runs(tmp_path: Path, run: Any, **kwargs: Any) -> dict[str, tuple[dict[str, Any], str]]:
    """``run`` in both placements, each with the simulator's apply log (the claim history)."""
    out = {}
    for placement in ("isolated", "colocated"):
        log = tmp_path / f"apply_{placement}.jsonl"
        _, data = run(
            placement=placement,
            sim_args=("--apply-log", str(log)),
            log_dir=tmp_path / placement,
            **kwargs,
        )
        out[placement] = (data, log.read_text())
    return out


def _same_arrays(a: dict[str, Any], b: dict[str, Any], keys: tuple[str, ...]) -> None:
    for key in keys:
        assert a[key].shape == b[key].shape, key
        assert np.array_equal(a[key], b[key]), key


@pytest.mark.slow
def test_backstepping_is_bit_identical_in_both_placements(tmp_path: Path) -> None:
    """Lockstep backstepping.

    Ground truth, odometry, commands and the per-tick applied owners are bit-identical whether the
    host is its own process or runs in the simulator.
    """
    from mobman.scenarios import backstepping

    runs = _runs(tmp_path, backstepping.run, goal=(1.0, 1.0, 1.5708), duration_s=3.0, settle_s=1e9)
    (iso, iso_log), (colo, colo_log) = runs["isolated"], runs["colocated"]
    _same_arrays(iso, colo, ("ground_truth", "odometry", "commands"))
    assert len(iso["ground_truth"]) >= 3000 and np.ptp(iso["ground_truth"][:, 1]) > 0.05  # it moved
    assert iso_log == colo_log and iso_log.count("\n") > 3000


@pytest.mark.slow
def test_mobile_manipulator_is_bit_identical_in_both_placements(tmp_path: Path) -> None:
    """Lockstep mobile manipulator (base and arm, one claim switch of the arm).

    Ground truth, arm states, every command and the claim history are bit-identical in both
    placements.
    """
    from mobman.scenarios import mobile_manipulator

    runs = _runs(tmp_path, mobile_manipulator.run, duration_s=8.0)
    (iso, iso_log), (colo, colo_log) = runs["isolated"], runs["colocated"]
    _same_arrays(iso, colo, ("ground_truth", "t", "q", "qd", "base_commands", "arm_commands"))
    assert iso["switch_tick"] == colo["switch_tick"] > 0
    assert iso_log == colo_log
    assert (
        "wam_cartesian" in iso_log and "wam_trajectory" in iso_log
    )  # the switch is in the history


@pytest.fixture()
def colocated_sim() -> Any:
    """An in-process simulator (twil, lockstep) with the twil host colocated, on a loopback peer."""
    cfg = load_sim_config(
        None,
        {"world": "twil", "claims": TWIL_CLAIMS, "watchdog_ticks": 5, "lockstep_deadline_s": 0.01},
    )
    bus = Bus(
        BusConfig(
            mode="peer",
            listen=(f"tcp/127.0.0.1:{free_port()}",),
            multicast=False,
            prefix=f"place{free_port()}",
        )
    )
    service = SimService(
        cfg, bus, hosts=[parse_host_command(["services.twil_ctrl", "--activate", "twil_effort"])]
    )
    yield service
    service.close()
    bus.close()


def test_colocated_host_answers_every_tick_without_the_bus(colocated_sim: SimService) -> None:
    """The colocated host's commands reach the mixer within the tick: every owner-tick is fresh."""
    for _ in range(20):
        colocated_sim.run_tick()
    stats = colocated_sim.stats()
    assert stats.fresh_by_controller == {"twil_effort": 20}
    assert stats.misses == 0 and stats.host_faults == 0


def test_colocated_host_that_raises_is_counted_and_the_sim_goes_on(
    colocated_sim: SimService,
) -> None:
    """A host whose step raises misses its ticks.

    Counted as host faults, the safe command, the watchdog trips, and the simulator keeps stepping.
    """
    host, _ = colocated_sim.hosts[0]
    for _ in range(3):
        colocated_sim.run_tick()

    def broken(msg: Any) -> None:
        raise RuntimeError("host bug")

    host.step = broken  # type: ignore[method-assign]
    for _ in range(10):
        colocated_sim.run_tick()
    stats = colocated_sim.stats()
    assert stats.host_faults == 10 and stats.tick == 13
    assert stats.safe_by_controller == {"twil_effort": 10} and stats.watchdog_trips == 1
    assert colocated_sim.mixer.effort == [0.0, 0.0] and "twil_effort" in stats.tripped


def test_realtime_steps_keep_the_period() -> None:
    """Stepping a paused realtime simulator runs the ticks at its period (remote owners get theirs to answer; a real-time-priority loop never spins): 200 ticks take about 200 ms, none missed."""
    import threading
    import time

    from mobman.msgs import Empty, SimControlReply, SimStats, StepRequest

    port = free_port()
    prefix = f"rtstep{port}"
    cfg = load_sim_config(
        None, {"world": "twil", "claims": TWIL_CLAIMS, "mode": "realtime", "start_paused": True}
    )
    bus = Bus(
        BusConfig(mode="peer", listen=(f"tcp/127.0.0.1:{port}",), multicast=False, prefix=prefix)
    )
    service = SimService(
        cfg, bus, hosts=[parse_host_command(["services.twil_ctrl", "--activate", "twil_effort"])]
    )
    stop = threading.Event()
    loop = threading.Thread(target=service.run, args=(stop,), daemon=True)
    loop.start()
    try:
        with Bus(
            BusConfig(
                mode="peer",
                connect=(f"tcp/127.0.0.1:{port}",),
                listen=(f"tcp/127.0.0.1:{free_port()}",),
                multicast=False,
                prefix=prefix,
            )
        ) as client:
            time.sleep(0.5)
            t0 = time.monotonic()
            reply = client.call(
                f"{prefix}/sim/step", StepRequest(ticks=200), SimControlReply, timeout_s=10.0
            )
            wall_s = time.monotonic() - t0
            stats = client.call(f"{prefix}/sim/stats", Empty(), SimStats, timeout_s=5.0)
        assert reply.ok and reply.tick == 200
        assert 0.18 <= wall_s < 2.0, wall_s
        assert stats.fresh_by_controller == {"twil_effort": 200} and stats.misses == 0
    finally:
        stop.set()
        loop.join(timeout=5.0)
        service.close()
        bus.close()


@contextlib.contextmanager
def realtime_sim_answering_late(prefix: str) -> Iterator[tuple[SimService, Callable[[bool], None]]]:
    """An in-process realtime simulator (twil, watchdog 5 ticks) with the twil host colocated, and ``late(on)``: with True, the host answers every tick with a command of the tick before (1 N·m); with False, it answers on time again."""
    from mobman.msgs import JointEffortCommand

    cfg = load_sim_config(
        None, {"world": "twil", "claims": TWIL_CLAIMS, "mode": "realtime", "watchdog_ticks": 5}
    )
    bus = Bus(
        BusConfig(
            mode="peer",
            listen=(f"tcp/127.0.0.1:{free_port()}",),
            multicast=False,
            prefix=f"{prefix}{free_port()}",
        )
    )
    service = SimService(
        cfg, bus, hosts=[parse_host_command(["services.twil_ctrl", "--activate", "twil_effort"])]
    )
    host, _ = service.hosts[0]
    on_time = host.step
    names = ("twil_wheel_right_joint", "twil_wheel_left_joint")

    def answer_late(msg: Any) -> None:
        service._offer_local(
            JointEffortCommand(
                controller="twil_effort", tick=msg.tick - 1, names=names, effort=(1.0, 1.0)
            )
        )

    def late(on: bool) -> None:
        host.step = answer_late if on else on_time  # type: ignore[method-assign]

    service.pacer.reset()
    try:
        yield service, late
    finally:
        service.close()
        bus.close()


def run_paced(service: SimService, ticks: int) -> None:
    """``ticks`` ticks at the realtime period."""
    for _ in range(ticks):
        service.run_tick()
        service.pacer.wait()


def test_an_always_late_owner_stays_tripped_in_realtime() -> None:
    """Realtime: an owner whose command always comes one tick late is held (stale) at first, then trips once and keeps the safe command; it does not trip and recover every few ticks."""
    with realtime_sim_answering_late("late") as (service, late):
        late(True)
        run_paced(service, 40)
        stats = service.stats()
        assert stats.watchdog_trips == 1 and stats.tripped == ("twil_effort",)
        assert (
            stats.stale_by_controller["twil_effort"] >= 3
            and stats.safe_by_controller["twil_effort"] >= 30
        )
        assert service.mixer.effort == [0.0, 0.0]


def test_a_tripped_owner_that_answers_on_time_again_recovers_in_realtime() -> None:
    """Realtime: an owner tripped while it was late recovers as soon as it answers on time again."""
    with realtime_sim_answering_late("back") as (service, late):
        late(True)
        run_paced(service, 20)
        assert service.stats().tripped == ("twil_effort",)
        late(False)
        run_paced(service, 5)
        stats = service.stats()
        assert stats.tripped == () and stats.fresh_by_controller["twil_effort"] >= 4
