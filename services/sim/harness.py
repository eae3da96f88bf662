"""Start a simulator and effort players as processes on loopback, for tests and benchmarks.

Peer mode, multicast off, explicit ``tcp/127.0.0.1`` endpoints on free ports, a key prefix of
its own, everything stopped on exit.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TypeVar

from mobman.bus import Bus, BusConfig, Keys
from mobman.msgs import Empty, Message
from mobman.runtime.launch import ProcessGroup, ServiceProcess, bus_args, free_port

R = TypeVar("R", bound=Message)


@dataclass(frozen=True)
class Player:
    """An effort player to start: it answers ``robot``'s states as ``controller``."""

    robot: str
    controller: str
    joints: tuple[str, ...]
    steps: tuple[str, ...] = ()
    delay_ms: float = 0.0

    def args(self) -> list[str]:
        """Its command-line arguments (without the bus options)."""
        out = [
            "--robot",
            self.robot,
            "--controller",
            self.controller,
            "--joints",
            ",".join(self.joints),
        ]
        for s in self.steps:
            out += ["--step", s]
        if self.delay_ms:
            out += ["--delay-ms", f"{self.delay_ms:g}"]
        return out


@dataclass
class SimHarness:
    """A simulator process, effort players and a bus session of the test, on one loopback net.

    Args:
        log_dir: Where the processes' logs go.
        world: World to simulate.
        sim_args: Extra simulator arguments (``--set key=value`` …).
        players: Effort players to start with it.
        backend: The simulator's backend (``pybullet``, ``model``); None: its default, or
            ``MOBMAN_SIM_BACKEND``, which the process inherits.
    """

    log_dir: Path
    world: str = "twil"
    sim_args: Sequence[str] = ()
    players: Sequence[Player] = ()
    backend: str | None = None
    group: ProcessGroup = field(init=False)
    sim_port: int = field(init=False, default=0)
    prefix: str = field(init=False, default="")
    bus: Bus | None = field(init=False, default=None)
    sim: ServiceProcess | None = field(init=False, default=None)
    player_procs: dict[str, ServiceProcess] = field(init=False, default_factory=dict)

    def __post_init__(self) -> None:
        self.group = ProcessGroup(self.log_dir)
        self.sim_port = free_port()
        self.prefix = f"simtest{self.sim_port}"

    @property
    def keys(self) -> Keys:
        """Key builder of this harness's prefix."""
        return Keys(self.prefix)

    def peer_config(self) -> BusConfig:
        """A peer that listens on a fresh loopback port and connects to the simulator."""
        return BusConfig(
            mode="peer",
            listen=(f"tcp/127.0.0.1:{free_port()}",),
            connect=(f"tcp/127.0.0.1:{self.sim_port}",),
            multicast=False,
            prefix=self.prefix,
        )

    def start(self, *, wait_s: float = 20.0) -> SimHarness:
        """Start the simulator and the players, open the test's session, wait for them all."""
        sim_bus = BusConfig(
            mode="peer", listen=(f"tcp/127.0.0.1:{self.sim_port}",), prefix=self.prefix
        )
        self.sim = self.group.start_module(
            "sim",
            "services.sim",
            [
                "--world",
                self.world,
                *(["--backend", self.backend] if self.backend else []),
                *self.sim_args,
                *bus_args(sim_bus),
            ],
        )
        self.bus = Bus(self.peer_config())
        watcher = self.bus.liveliness_watcher(self.keys.alive("**"))
        deadline = time.monotonic() + wait_s
        while not watcher.wait_for(self.keys.alive("sim"), True, 0.2):
            self._check_alive()
            if time.monotonic() > deadline:
                raise TimeoutError("simulator did not come up:\n" + self.sim.log_tail())
        for player in self.players:
            self.start_player(player, watcher=watcher, wait_s=wait_s)
        time.sleep(0.2)  # let subscriptions propagate to every peer
        return self

    def start_player(self, player: Player, *, watcher=None, wait_s: float = 20.0) -> ServiceProcess:  # type: ignore[no-untyped-def]
        """Start one more effort player and wait for its liveliness token (its robot's: another robot's player may have the controller's)."""
        assert self.bus is not None
        proc = self.group.start_module(
            f"player_{player.controller}_{len(self.group.processes)}",
            "services.sim.effort_player",
            [*player.args(), *bus_args(self.peer_config())],
        )
        self.player_procs[player.controller] = proc
        watcher = watcher or self.bus.liveliness_watcher(self.keys.alive("**"))
        if not watcher.wait_for(
            self.keys.alive(f"effort_player/{player.controller}/{player.robot}"), True, wait_s
        ):
            raise TimeoutError(f"player {player.controller} did not come up:\n" + proc.log_tail())
        return proc

    def _check_alive(self) -> None:
        assert self.sim is not None
        if not self.sim.alive():
            raise RuntimeError("simulator exited:\n" + self.sim.log_tail())

    def call(
        self, verb: str, request: Message | None, reply_type: type[R], timeout_s: float = 10.0
    ) -> R:
        """Send a control query to the simulator and return its typed reply."""
        assert self.bus is not None
        return self.bus.call(
            self.keys.sim(verb), request or Empty(), reply_type, timeout_s=timeout_s
        )

    def wait_sim_exit(self, timeout_s: float = 30.0) -> int | None:
        """Wait for the simulator process to end (``max_ticks``); its exit code."""
        assert self.sim is not None and self.sim.popen is not None
        self.sim.popen.wait(timeout=timeout_s)
        return self.sim.popen.returncode

    def close(self) -> None:
        """Close the session and stop every process."""
        if self.bus is not None:
            self.bus.close()
            self.bus = None
        self.group.stop()

    def __enter__(self) -> SimHarness:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()


__all__ = ["SimHarness", "Player"]
