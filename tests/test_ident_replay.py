"""Replaying a recording into the live ident service reproduces the on-line estimates (issue 7/9).

One on-line identification run (lockstep sim + excitation source + services.ident) is recorded
by services.recorder (the Twil's joint states and the published estimates); the recording is then
played by :class:`mobman.record.player.Player` (faster than recorded, order kept, blocking
publishers) into a fresh services.ident on another prefix, and read offline by
``mobman ident run FILE.mcap``. Both must give the on-line final ParameterEstimate to 1e-9.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from mobman.bus import Bus, BusConfig
from mobman.models.twil import WHEEL_JOINTS
from mobman.msgs import ControllerStatus, Empty, JointState, ParameterEstimate, SimControlReply
from mobman.record.player import Player, PlayerOptions
from mobman.record.reader import read_messages
from mobman.runtime.launch import ProcessGroup, bus_args, free_port
from services.sim.harness import SimHarness

pytestmark = pytest.mark.slow

TICKS = 5000
RATE = 4.0
WHEELS = WHEEL_JOINTS
K = ("K5", "K6", "K7", "K8")


def _stats(bus: Bus) -> dict[str, int]:
    st = bus.call(bus.key("ident", "stats"), Empty(), ControllerStatus, timeout_s=5.0)
    return dict(zip(st.names, (int(v) for v in st.values)))


def _final_estimate(bus: Bus, last_tick: int, timeout_s: float = 30.0) -> ParameterEstimate:
    deadline = time.monotonic() + timeout_s
    while True:
        est = bus.call(bus.key("ident", "estimate"), Empty(), ParameterEstimate, timeout_s=5.0)
        if est.tick >= last_tick or time.monotonic() > deadline:
            return est
        time.sleep(0.1)


@pytest.fixture(scope="module")
def online(tmp_path_factory: pytest.TempPathFactory) -> dict:
    d = tmp_path_factory.mktemp("ident_replay")
    out = d / "ident.mcap"
    sim_args = ["--max-ticks", str(TICKS), "--start-paused", "--set", "lockstep_deadline_s=2.0"]
    for w in WHEELS:
        sim_args += ["--claim", f"{w}/effort=excite"]
    with SimHarness(d / "logs", "twil", sim_args) as h:
        assert h.bus is not None
        keys = h.keys
        seen = h.bus.subscriber(
            keys.joint_states("twil"), JointState, mode="queue", depth=10 * TICKS
        )
        watcher = h.bus.liveliness_watcher(keys.alive("**"))
        ident = h.group.start_module(
            "ident", "services.ident", ["--decimation", "100", *bus_args(h.peer_config())]
        )
        rec = h.group.start_module(
            "recorder",
            "services.recorder",
            [
                "twil/joint_states",
                "ident/twil/estimate",
                "-o",
                str(out),
                *bus_args(h.peer_config()),
            ],
        )
        source = h.group.start_module(
            "excitation",
            "services.ident.excitation",
            ["--world", "twil", *bus_args(h.peer_config())],
        )
        for name, proc in (("ident", ident), ("recorder", rec), ("effort_player/excite", source)):
            assert watcher.wait_for(keys.alive(name), True, 30.0), proc.log_tail()
        time.sleep(0.5)
        assert h.call("resume", Empty(), SimControlReply).ok
        assert h.wait_sim_exit(timeout_s=120.0) == 0
        estimate = _final_estimate(h.bus, TICKS - 1)
        stats = _stats(h.bus)
        time.sleep(0.5)  # the recorder takes the last samples
        assert rec.stop() == 0, rec.log_tail()
        seen_count = len(seen.drain())
    return {"path": out, "estimate": estimate, "stats": stats, "seen": seen_count, "dir": d}


@pytest.fixture(scope="module")
def replayed(online: dict) -> dict:
    port = free_port()
    prefix = f"replay{port}"
    player_cfg = BusConfig(
        mode="peer", listen=(f"tcp/127.0.0.1:{port}",), multicast=False, prefix=prefix
    )
    ident_cfg = BusConfig(
        mode="peer",
        listen=(f"tcp/127.0.0.1:{free_port()}",),
        connect=(f"tcp/127.0.0.1:{port}",),
        multicast=False,
        prefix=prefix,
    )
    with ProcessGroup(online["dir"] / "replay_logs") as group, Bus(player_cfg) as bus:
        watcher = bus.liveliness_watcher(f"{prefix}/alive/**")
        ident = group.start_module(
            "ident", "services.ident", ["--decimation", "100", *bus_args(ident_cfg)]
        )
        assert watcher.wait_for(f"{prefix}/alive/ident", True, 30.0), ident.log_tail()
        player = Player(
            bus,
            online["path"],
            PlayerOptions(rate=RATE, topics=("twil/joint_states",), delay_s=0.5),
        )
        t0 = time.monotonic()
        played = player.run()
        play_s = time.monotonic() - t0
        estimate = _final_estimate(bus, online["estimate"].tick)
        stats = _stats(bus)
        player.close()
    return {
        "estimate": estimate,
        "stats": stats,
        "played": played,
        "to_play": len(player.messages),
        "play_s": play_s,
    }


def test_recording_holds_every_state_the_service_saw(online: dict) -> None:
    """The recording has as many twil joint states as an independent subscriber and the on-line service saw."""
    n = sum(1 for m in read_messages(online["path"]) if m.key_expr.endswith("/twil/joint_states"))
    assert n == online["seen"] == online["stats"]["states"], (n, online["seen"], online["stats"])
    assert online["stats"]["gap"] == 0 and online["stats"]["dropped"] == 0


def test_player_drops_nothing_and_keeps_order(online: dict, replayed: dict) -> None:
    """The player published every recorded state; the replayed service received them all, without gaps or drops."""
    assert replayed["played"] == replayed["to_play"] == online["stats"]["states"]
    st = replayed["stats"]
    assert st["states"] == online["stats"]["states"], (st, online["stats"])
    assert st["dropped"] == 0 and st["gap"] == 0 and st["stale"] == 0, st
    print(f"played {replayed['played']} states in {replayed['play_s']:.2f} s (rate {RATE})")


def test_replay_into_live_service_reproduces_the_online_estimate(
    online: dict, replayed: dict
) -> None:
    """The final ParameterEstimate of the replayed service equals the on-line one to 1e-9."""
    a, b = online["estimate"], replayed["estimate"]
    print(
        f"online vs replayed: max |dvalues| {np.max(np.abs(np.subtract(a.values, b.values))):.3g}"
    )
    assert b.tick == a.tick and b.samples == a.samples and b.rejected == a.rejected
    assert np.max(np.abs(np.subtract(a.values, b.values))) <= 1e-9, (a.values, b.values)
    assert np.allclose(a.covariance, b.covariance, rtol=1e-9, atol=0.0)


def test_ident_run_over_the_mcap_equals_online(online: dict, tmp_path: Path) -> None:
    """`mobman ident run FILE.mcap --json OUT` reproduces the on-line estimates to 1e-9."""
    from mobman.cli import app

    out = tmp_path / "offline.json"
    result = CliRunner().invoke(app, ["ident", "run", str(online["path"]), "--json", str(out)])
    assert result.exit_code == 0, result.output
    offline = json.loads(out.read_text())
    est = online["estimate"]
    assert max(abs(offline["estimates"][k] - v) for k, v in zip(K, est.values)) <= 1e-9
    assert np.allclose([offline["covariance"][k] for k in K], est.covariance, rtol=1e-9, atol=0.0)
    assert offline["samples"] == est.samples and offline["skipped_lines"] == 0
