"""Test helper: a simulator, controller hosts and the supervisor as processes on loopback (:class:`mobman.scenarios.harness.Stack` plus a supervisor process), with the simulator's per-tick apply log."""

from __future__ import annotations

import contextlib
import dataclasses
import shlex
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

from mobman.bus import Bus, BusConfig, Keys
from mobman.msgs import (
    ControllerState,
    Empty,
    Error,
    ListControllersReply,
    SimControlReply,
    SwitchReply,
    SwitchRequest,
)
from mobman.runtime.launch import ServiceProcess, bus_args
from mobman.scenarios.harness import HostSpec, Stack
from services.sim.apply_log import read_apply_log


class SupervisedStack(Stack):
    """A :class:`Stack` whose simulator writes an apply log, plus a supervisor process.

    Args (beyond Stack's):
        supervisor_args: Extra supervisor arguments (``--config``, ``--spawn``, ``--plugin`` …).
        placement: ``isolated`` (hosts as processes) or ``colocated`` (in the simulator's process).
    """

    def __init__(
        self,
        world: str,
        hosts: Sequence[HostSpec],
        log_dir: Path,
        *,
        supervisor_args: Sequence[str] = (),
        sim_args: Sequence[str] = (),
        placement: str = "isolated",
    ) -> None:
        self.apply_log = Path(log_dir) / "apply.jsonl"
        # lockstep waits long for a tick's commands: on a loaded machine a late command must not
        # become a miss (the switch audit checks every tick)
        super().__init__(
            world,
            hosts,
            log_dir=Path(log_dir),
            sim_args=(
                "--apply-log",
                str(self.apply_log),
                "--set",
                "lockstep_deadline_s=10",
                *sim_args,
            ),
            placement=placement,
        )
        self.supervisor_args = tuple(supervisor_args)
        self.supervisor: ServiceProcess | None = None

    #: Zenoh lease of every process [ms]: a loaded 2-core machine can stall a process for over a
    #: second, which must not count as a death (SIGKILL is seen at once: the TCP links close).
    LEASE_MS = 10_000

    def peer_config(self) -> BusConfig:
        """As Stack's, with a long lease."""
        return dataclasses.replace(super().peer_config(), lease_ms=self.LEASE_MS)

    def _start(self) -> None:
        sim_bus = BusConfig(
            mode="peer",
            listen=(f"tcp/127.0.0.1:{self.sim_port}",),
            prefix=self.prefix,
            lease_ms=self.LEASE_MS,
        )
        colocated = (
            [
                a
                for spec in self.hosts
                for a in ("--colocate", shlex.join([spec.module, *spec.argv()]))
            ]
            if self.placement == "colocated"
            else []
        )
        self.processes["sim"] = self.group.start_module(
            "sim",
            "services.sim",
            [
                "--world",
                self.world,
                "--mode",
                "lockstep",
                "--start-paused",
                *self.sim_args,
                *colocated,
                *bus_args(sim_bus),
            ],
        )
        self._bus = Bus(self.peer_config())
        watcher = self._bus.liveliness_watcher(self.keys.alive("**"))
        self._wait_alive(watcher, "sim", self.keys.alive("sim"))
        for spec in self.hosts:
            if colocated:
                self._wait_alive(watcher, "sim", self.keys.alive(f"host/{spec.host_name}"))
            else:
                self.start_host(spec, watcher)
        time.sleep(0.3)

    def start_host(
        self, spec: HostSpec, watcher: object = None, extra: Sequence[str] = ()
    ) -> ServiceProcess:
        """Start (or restart) a host and wait for its liveliness token."""
        watcher = watcher or self.bus.liveliness_watcher(self.keys.alive("**"))
        self.processes[spec.host_name] = self.group.start_module(
            spec.host_name, spec.module, [*spec.argv(), *extra, *bus_args(self.peer_config())]
        )
        self._wait_alive(watcher, spec.host_name, self.keys.alive(f"host/{spec.host_name}"))
        return self.processes[spec.host_name]

    def start(self) -> SupervisedStack:  # type: ignore[override]
        super().start()
        try:
            self.step(1)  # every host has a joint state
            self.start_supervisor()
        except BaseException:
            self.close()
            raise
        return self

    def start_supervisor(self, extra: Sequence[str] = ()) -> ServiceProcess:
        """Start (or restart) the supervisor and wait until it answers with a registry."""
        name = (
            f"supervisor{sum(1 for p in self.group.processes if p.name.startswith('supervisor'))}"
        )
        self.supervisor = self.group.start_module(
            name,
            "services.supervisor",
            [*self.supervisor_args, *extra, *bus_args(self.peer_config())],
        )
        self.processes[name] = self.supervisor
        watcher = self.bus.liveliness_watcher(self.keys.alive("supervisor"))
        deadline = time.monotonic() + self.wait_s
        while not watcher.wait_for(self.keys.alive("supervisor"), True, 0.2):
            if not self.supervisor.alive() or time.monotonic() > deadline:
                raise RuntimeError(f"supervisor did not come up:\n{self.supervisor.log_tail()}")
        watcher.close()
        time.sleep(0.2)
        return self.supervisor

    def resume(self) -> None:
        """Let the lockstep simulator run freely."""
        assert self.call_sim("resume", None, SimControlReply).ok

    def pause(self) -> int:
        """Pause; returns the tick it stands at."""
        reply = self.call_sim("pause", None, SimControlReply)
        assert reply.ok
        return reply.tick

    def switch(
        self,
        activate: Sequence[str] = (),
        deactivate: Sequence[str] = (),
        *,
        strict: bool = True,
        timeout_s: float = 20.0,
        timeout_ticks: int = 0,
    ) -> SwitchReply | Error:
        """A switch request to the supervisor (its reply or Error)."""
        request = SwitchRequest(
            activate=tuple(activate),
            deactivate=tuple(deactivate),
            strictness="STRICT" if strict else "BEST_EFFORT",
            timeout_s=timeout_s,
            timeout_ticks=timeout_ticks,
        )
        return self.bus.query(
            Keys(self.prefix).supervisor("switch"), request, SwitchReply, timeout_s=timeout_s + 10.0
        )

    def controllers(self) -> dict[str, ControllerState]:
        """The supervisor's registry."""
        reply = self.bus.call(
            self.keys.supervisor("list_controllers"), Empty(), ListControllersReply, timeout_s=5.0
        )
        return {c.name: c for c in reply.controllers}

    def wait_controllers(
        self, predicate: Callable[[dict[str, ControllerState]], bool], timeout_s: float = 20.0
    ) -> dict[str, ControllerState]:
        """Poll the registry until ``predicate`` holds (raises on timeout with the last registry)."""
        deadline = time.monotonic() + timeout_s
        while True:
            states = self.controllers()
            if predicate(states):
                return states
            if time.monotonic() > deadline:
                raise TimeoutError({n: (c.state, c.claimed_interfaces) for n, c in states.items()})
            time.sleep(0.05)

    def read_log(self) -> tuple[list[str], list[dict[str, object]]]:
        """The simulator's apply log (interfaces, tick records)."""
        return read_apply_log(self.apply_log)


def owning(states: dict[str, ControllerState], *names: str) -> bool:
    """Whether every one of ``names`` is active and owns every interface it requires."""
    return all(
        n in states
        and states[n].state == "active"
        and states[n].claimed_interfaces
        and set(states[n].required_command_interfaces) <= set(states[n].claimed_interfaces)
        for n in names
    )


__all__ = ["SupervisedStack", "owning"]


@contextlib.contextmanager
def running(
    world: str, hosts: Sequence[HostSpec], log_dir: Path, spawn: str
) -> Iterator[SupervisedStack]:
    """A supervised stack whose supervisor spawned ``spawn``, running (resumed) once it owns its interfaces: the module fixture of the CLI tests."""
    with SupervisedStack(world, hosts, log_dir, supervisor_args=("--spawn", spawn)) as s:
        s.wait_controllers(lambda st: owning(st, spawn))
        s.resume()
        yield s
