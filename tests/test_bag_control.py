"""``mobman bag pause|resume|step|seek|rate|status`` against a ``mobman bag play`` process, and ``bag play`` found with no flags (the well-known endpoint, here ``$MOBMAN_CONNECT``)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from mobman.runtime.launch import ProcessGroup, free_port
from tests.test_record_replay import make_recording

N, PERIOD_NS = 300, 10_000_000  # 3 s at 100 Hz: one step is 10 ms of log time
DURATION_S = (N - 1) * PERIOD_NS * 1e-9


def mobman(
    *args: str, env: dict[str, str] | None = None, timeout_s: float = 30.0
) -> subprocess.CompletedProcess[str]:
    """Run ``mobman ARGS`` (the console entry point) to completion."""
    return subprocess.run(
        [sys.executable, "-m", "mobman.cli", *args],
        capture_output=True,
        text=True,
        timeout=timeout_s,
        env={**os.environ, **(env or {})},
    )


class Player:
    """A ``mobman bag play`` process on its own port and the controls sent to it."""

    def __init__(self, group: ProcessGroup, path: Path, *extra: str) -> None:
        self.port = free_port()
        self.endpoint = f"tcp/127.0.0.1:{self.port}"
        self.proc = group.start(
            "player",
            [
                sys.executable,
                "-m",
                "mobman.cli",
                "bag",
                "play",
                str(path),
                "--no-progress",
                "--listen",
                self.endpoint,
                *extra,
            ],
        )
        self.ready()

    def ready(self, timeout_s: float = 20.0) -> None:
        """Wait until the player answers (it reads the recording after opening its bus)."""
        deadline = time.monotonic() + timeout_s
        while self.run("status", "--wait", "1").returncode != 0:
            assert time.monotonic() < deadline and self.proc.alive(), self.proc.log_tail()
            time.sleep(0.2)

    def run(self, *args: str) -> subprocess.CompletedProcess[str]:
        """``mobman bag ARGS --connect <the player>``."""
        return mobman("bag", *args, "--connect", self.endpoint)

    def control(self, *args: str) -> dict[str, Any]:
        """``mobman bag ARGS --json``; the player's status after it."""
        done = self.run(*args, "--json")
        assert done.returncode == 0, (args, done.stderr, self.proc.log_tail())
        return json.loads(done.stdout)

    def status(self) -> dict[str, Any]:
        """``mobman bag status --json``."""
        return self.control("status")


@pytest.fixture()
def recording(tmp_path: Path) -> Path:
    """A 3 s, 100 Hz Clock recording."""
    path = tmp_path / "run.mcap"
    make_recording(path, "mobman", n=N, period_ns=PERIOD_NS)
    return path


@pytest.fixture()
def group(tmp_path: Path) -> Iterator[ProcessGroup]:
    """Processes stopped at the end of the test."""
    with ProcessGroup(tmp_path / "logs") as g:
        yield g


def test_status_reports_file_position_rate_paused_loop(
    recording: Path, group: ProcessGroup
) -> None:
    """Status --json gives the file, position, duration, rate, paused and loop; the table shows them with %."""
    player = Player(group, recording, "--start-paused", "--loop", "--rate", "2")
    s = player.status()
    assert (Path(s["file"]), s["paused"], s["loop"], s["rate"], s["position_s"]) == (
        recording.resolve(),
        True,
        True,
        2.0,
        0.0,
    )
    assert abs(s["duration_s"] - DURATION_S) < 0.05
    table = player.run("status").stdout
    assert [line.split()[0] for line in table.splitlines()] == [
        "file",
        "position",
        "rate",
        "paused",
        "loop",
        "played",
    ]
    assert "(0.0 %)" in table and "paused    yes" in table and "loop      yes" in table


def test_pause_freezes_the_position(recording: Path, group: ProcessGroup) -> None:
    """After pause the status says paused and neither position nor played count moves."""
    player = Player(group, recording, "--loop")
    paused = player.control("pause")
    assert paused["paused"]
    time.sleep(0.5)
    later = player.status()
    assert later["paused"] and (later["position_s"], later["played"]) == (
        paused["position_s"],
        paused["played"],
    )


def test_resume_plays_on(recording: Path, group: ProcessGroup) -> None:
    """A player started paused plays after resume: not paused, played count grows."""
    player = Player(group, recording, "--start-paused", "--loop")
    assert player.status()["played"] == 0
    assert not player.control("resume")["paused"]
    time.sleep(0.5)
    assert player.status()["played"] > 10


def test_seek_moves_the_position(recording: Path, group: ProcessGroup) -> None:
    """Seek 1.5 puts the paused player's position at 1.5 s (within one message)."""
    player = Player(group, recording, "--start-paused")
    assert abs(player.control("seek", "1.5")["position_s"] - 1.5) <= 0.011
    assert abs(player.status()["position_s"] - 1.5) <= 0.011


def test_seek_past_the_end_is_refused(recording: Path, group: ProcessGroup) -> None:
    """Seek beyond the duration exits 1 with one line naming the duration; the position stays."""
    player = Player(group, recording, "--start-paused")
    done = player.run("seek", "100")
    assert done.returncode == 1 and done.stderr.count("\n") == 1 and "past the end" in done.stderr
    assert player.status()["position_s"] == 0.0


def test_rate_sets_and_prints_the_speed(recording: Path, group: ProcessGroup) -> None:
    """Rate 4 sets the speed (status says 4); rate without a value prints it."""
    player = Player(group, recording, "--start-paused")
    assert player.control("rate", "4")["rate"] == 4.0
    assert player.status()["rate"] == 4.0
    assert "rate 4" in player.run("rate").stdout


def test_step_publishes_the_next_message(recording: Path, group: ProcessGroup) -> None:
    """Step advances a paused player by one message (10 ms), step -n 5 by five; it stays paused."""
    player = Player(group, recording, "--start-paused")
    before = player.status()
    one = player.control("step")
    assert one["paused"] and one["played"] == before["played"] + 1
    assert abs(one["position_s"] - before["position_s"] - 0.010) < 0.003
    five = player.control("step", "-n", "5")
    assert (
        five["played"] == one["played"] + 5
        and abs(five["position_s"] - one["position_s"] - 0.050) < 0.005
    )


def test_step_while_playing_is_refused(recording: Path, group: ProcessGroup) -> None:
    """Step on a playing player exits 1 with a one-line error saying to pause first."""
    player = Player(group, recording, "--loop")
    done = player.run("step")
    assert done.returncode == 1 and done.stderr.count("\n") == 1 and "pause first" in done.stderr


def test_no_player_is_a_one_line_error() -> None:
    """With nothing at the endpoint, a control exits 1 with one line saying to start `mobman bag play`."""
    done = mobman("bag", "status", "--connect", f"tcp/127.0.0.1:{free_port()}", "--wait", "1")
    assert done.returncode == 1 and done.stdout == ""
    assert (
        done.stderr.count("\n") == 1
        and "no bag player" in done.stderr
        and "mobman bag play FILE" in done.stderr
    )


def test_play_and_shell_commands_meet_with_no_flags(recording: Path, group: ProcessGroup) -> None:
    """With only MOBMAN_CONNECT set, `bag play` listens there and `echo` and `bag status` find it."""
    env = {"MOBMAN_CONNECT": f"tcp/127.0.0.1:{free_port()}"}
    proc = group.start(
        "player",
        [
            sys.executable,
            "-m",
            "mobman.cli",
            "bag",
            "play",
            str(recording),
            "--no-progress",
            "--loop",
        ],
        env,
    )
    echo = mobman("echo", "sim/clock", "-n", "1", env=env)
    assert echo.returncode == 0, (echo.stderr, proc.log_tail())
    assert json.loads(echo.stdout)["type"] == "mobman.Clock"
    status = mobman("bag", "status", "--json", env=env)
    assert status.returncode == 0, (status.stderr, proc.log_tail())
    assert json.loads(status.stdout)["loop"] is True
    assert f"listening on {env['MOBMAN_CONNECT']}" in proc.log_tail()
