"""A recorder really stopped (SIGSTOP) under a realtime stack.

The control loop runs on at the wall clock, and the recording's ``lost`` is the ticks the recorder
really missed, not a gap.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from mobman.runtime.launch import free_port
from mobman.runtime.stack import marked_processes
from mobman.runtime.stack_state import read_state

ROOT = Path(__file__).resolve().parents[1]
STOP_S = 6.0
BASELINE_S = 4.0
#: Longest the resumed recorder takes to be linked again [s] (a retry period and the handshake).
RECONNECT_S = 2.0

pytestmark = pytest.mark.slow


def _mobman(
    env: dict[str, str], *args: str, timeout_s: float = 120.0
) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "mobman.cli", *args],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout_s,
    )


def _sim_tick(env: dict[str, str]) -> tuple[int, float]:
    reply = _mobman(env, "call", "sim/stats", "Empty", "--json")
    assert reply.returncode == 0, reply.stdout + reply.stderr
    return int(json.loads(reply.stdout)["message"]["tick"]), time.monotonic()


def _recorder_live(env: dict[str, str]) -> bool:
    status = _mobman(env, "status", "--json")
    rows = json.loads(status.stdout)["services"] if status.stdout.strip().startswith("{") else []
    return any(row["name"] == "recorder" and row["live"] for row in rows)


def test_a_stopped_recorder_loses_what_it_missed_and_stalls_nothing(tmp_path: Path) -> None:
    """SIGSTOP on the recorder for 6 s (longer than the lease): the realtime sim keeps ≥ 75 % of real time (0.31 when publishers block) and bag info counts ~the stopped ticks as lost on the per-tick keys."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    env = {
        **os.environ,
        "MOBMAN_CONNECT": endpoint,
        "COLUMNS": "200",
    }  # state files: the tests' folder (conftest)
    env.setdefault(
        "MOBMAN_CONGESTION_CONTROL", "drop"
    )  # what mobman up --realtime gives the others (a realtime sim always drops)
    record = tmp_path / "stopped.mcap"
    up = _mobman(
        env,
        "up",
        "--detach",
        "--realtime",
        "--world",
        "twil_wam",
        "--record",
        str(record),
        "--log-dir",
        str(tmp_path / "logs"),
        timeout_s=180,
    )
    state = read_state(endpoint)
    try:
        assert up.returncode == 0 and state is not None, up.stdout + up.stderr
        recorder = next(row.pid for row in state.services if row.name == "recorder")
        time.sleep(2.0)
        tick_start, wall_start = _sim_tick(env)
        time.sleep(
            BASELINE_S
        )  # the same stack with nothing stopped: this machine's real-time fraction now
        tick_before, wall_before = _sim_tick(env)
        os.kill(recorder, signal.SIGSTOP)
        try:
            time.sleep(STOP_S)
        finally:
            os.kill(recorder, signal.SIGCONT)
        tick_after, wall_after = _sim_tick(env)
        # Zenoh's lease (3 s) closed the frozen recorder's links: it reconnects (retrying every
        # ≤ 1 s), then records on; give it that time so the file has ticks after the hole
        deadline = time.monotonic() + 20.0
        while time.monotonic() < deadline and not _recorder_live(env):
            time.sleep(0.5)
        time.sleep(3.0)
    finally:
        down = _mobman(env, "down", timeout_s=60)
        if state is not None:
            for pid in marked_processes(state.up_id):
                os.kill(pid, signal.SIGKILL)
    assert down.returncode == 0, down.stdout + down.stderr
    baseline_fraction = (tick_before - tick_start) * 1e-3 / (wall_before - wall_start)
    real_time_fraction = (tick_after - tick_before) * 1e-3 / (wall_after - wall_before)
    print(
        f"sim at {real_time_fraction:.3f} of real time while the recorder was stopped {STOP_S:g} s"
        f" ({baseline_fraction:.3f} in the {BASELINE_S:g} s before)"
    )
    # A sim that blocks on the stopped recorder stalls the loop: 0.31 of real time measured
    # (congestion control "block" in the sim, before a realtime sim forced "drop"). Not blocked, the loop keeps what this machine gives it: 0.97-1.0
    # on a quiet machine, 0.88 once on a busy CI machine; so the floor sits between the two.
    assert real_time_fraction >= 0.75, (
        f"the sim ran at {real_time_fraction:.2f} of real time while the recorder was stopped"
        f" ({baseline_fraction:.2f} before)"
    )
    info = _mobman(env, "bag", "info", str(record), "--json")
    assert info.returncode == 0, info.stderr
    channels = json.loads(info.stdout)["channels"]
    for key in (
        "mobman/twil/joint_states",
        "mobman/twil/ground_truth",
        "mobman/twil/effort_command/twil_effort",
    ):
        channel = channels[key]
        assert channel["count"] >= 4000, (
            key,
            channel,
        )  # about 6 s before the stop and 3 s after it
        # what the kernel's socket buffers held while it was stopped still arrives, and the
        # recorder, whose links the lease closed, reconnects (retrying every <= 1 s): the loss is
        # most of the stopped ticks plus the reconnection (5,900-7,100 measured), never much more
        assert 0.3 * STOP_S * 1000 <= channel["lost"] <= (STOP_S + RECONNECT_S) * 1000, (
            key,
            channel,
        )
        assert channel["gaps"] == 0, (key, channel)
        print(key, "lost", channel["lost"], "gaps", channel["gaps"])
