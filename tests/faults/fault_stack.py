"""The stack the fault tests run.

Sim (twil_wam, lockstep, apply log), twil_ctrl, wam_ctrl, supervisor (spawn list: twil_effort +
wam_gravity_hold), ident and recorder, as processes on loopback; plus the apply-log audit and the
liveness probes every fault test reports with.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from mobman.bus import BusConfig
from mobman.msgs import ControllerStatus, Empty, HostListReply, ListControllersReply, SimStats
from mobman.runtime.launch import ServiceProcess, bus_args
from mobman.scenarios.harness import twil_host, wam_host
from tests.supervisor_stack import SupervisedStack

#: The simulator's watchdog window [ticks] in these stacks (its default).
WATCHDOG_TICKS = 10
#: Lockstep deadline [s]: a dead owner costs this per tick until its watchdog trips.
LOCKSTEP_DEADLINE_S = 0.05
#: Services every fault stack runs beyond the sim and the hosts.
EXTRA_SERVICES = ("ident", "recorder")


class FaultStack(SupervisedStack):
    """:class:`SupervisedStack` with both hosts, ident and the recorder; ``lease_ms`` for every process."""

    def __init__(
        self, log_dir: Path, *, lease_ms: int = 10_000, sim_args: Sequence[str] = ()
    ) -> None:
        self.lease_ms = lease_ms
        self.LEASE_MS = lease_ms  # SupervisedStack gives every process (sim included) this lease
        super().__init__(
            "twil_wam",
            [twil_host(), wam_host()],
            log_dir,
            sim_args=(
                "--set",
                f"lockstep_deadline_s={LOCKSTEP_DEADLINE_S}",
                "--set",
                f"watchdog_ticks={WATCHDOG_TICKS}",
                *sim_args,
            ),
        )

    def start(self) -> FaultStack:  # type: ignore[override]
        super().start()
        try:
            for name in EXTRA_SERVICES:
                self.start_extra(name)
        except BaseException:
            self.close()
            raise
        return self

    def _sim_argv(self) -> list[str]:
        """The simulator's command line (as SupervisedStack starts it, on the same port)."""
        sim_bus = BusConfig(
            mode="peer",
            listen=(f"tcp/127.0.0.1:{self.sim_port}",),
            prefix=self.prefix,
            lease_ms=self.lease_ms,
        )
        return [
            "--world",
            self.world,
            "--mode",
            "lockstep",
            "--start-paused",
            *self.sim_args,
            *bus_args(sim_bus),
        ]

    def start_extra(self, name: str) -> ServiceProcess:
        """Start (or restart) ident or the recorder and wait for its liveliness token."""
        args = {
            "ident": ("services.ident", ["--robot", "twil"]),
            "recorder": (
                "services.recorder",
                ["-a", "-o", str(Path(self.log_dir) / f"rec_{time.monotonic_ns()}.mcap")],
            ),
        }[name]
        self.processes[name] = self.group.start_module(
            name, args[0], [*args[1], *bus_args(self.peer_config())]
        )
        watcher = self.bus.liveliness_watcher(self.keys.alive("**"))
        try:
            self._wait_alive(watcher, name, self.keys.alive(name))
        finally:
            watcher.close()
        return self.processes[name]

    def probe(self) -> dict[str, bool]:
        """Per service: alive and answering its stats / list query (the recorder: its liveliness token)."""
        out: dict[str, bool] = {}
        calls = {
            "sim": lambda: self.bus.call(self.keys.sim("stats"), Empty(), SimStats, timeout_s=10.0),
            "twil_ctrl": lambda: self.bus.call(
                self.keys.host("twil_ctrl", "list"), Empty(), HostListReply, timeout_s=10.0
            ),
            "wam_ctrl": lambda: self.bus.call(
                self.keys.host("wam_ctrl", "list"), Empty(), HostListReply, timeout_s=10.0
            ),
            "supervisor": lambda: self.bus.call(
                self.keys.supervisor("list_controllers"),
                Empty(),
                ListControllersReply,
                timeout_s=10.0,
            ),
            "ident": lambda: self.bus.call(
                self.bus.key("ident", "stats"), Empty(), ControllerStatus, timeout_s=10.0
            ),
        }
        alive_now = self.bus.liveliness_watcher(self.keys.alive("**"))
        try:
            time.sleep(0.3)
            tokens = set(alive_now.alive)
        finally:
            alive_now.close()
        for name, proc in self.processes.items():
            if not proc.alive():
                continue
            base = "supervisor" if name.startswith("supervisor") else name
            try:
                if base in calls:
                    calls[base]()
                    out[base] = True
                else:
                    out[base] = self.keys.alive(base) in tokens
            except Exception:
                out[base] = False
        return out

    def sim_stats(self) -> SimStats:
        """The simulator's counters."""
        return self.bus.call(self.keys.sim("stats"), Empty(), SimStats, timeout_s=10.0)


@dataclass
class Audit:
    """What the apply log says about a stretch of ticks.

    Attributes:
        ticks: Tick records read.
        contiguous: No tick missing or repeated.
        consistent: Every applied controller is the owner in force (or none: the safe command).
        longest_uncommanded: Per owned interface, the longest run of ticks whose owner's command
            was missing (the safe command was applied instead).
        first_tick, last_tick: Range of the records.
        runs: Every such run, (interface, owner, first tick, length).
    """

    ticks: int
    contiguous: bool
    consistent: bool
    longest_uncommanded: dict[str, int] = field(default_factory=dict)
    first_tick: int = -1
    last_tick: int = -1
    runs: list[tuple[str, str, int, int]] = field(default_factory=list)

    def beyond_watchdog(self, window: int = WATCHDOG_TICKS) -> dict[str, int]:
        """Interfaces whose owner's command was missing for more than ``window`` ticks in a row."""
        return {i: n for i, n in self.longest_uncommanded.items() if n > window}


def audit(stack: SupervisedStack, since_tick: int = 0) -> Audit:
    """Audit the simulator's apply log from ``since_tick`` on."""
    interfaces, records = stack.read_log()
    records = [r for r in records if int(r["tick"]) >= since_tick]  # type: ignore[arg-type]
    ticks = [int(r["tick"]) for r in records]  # type: ignore[arg-type]
    # a reset restarts at 0; within one run ticks rise by one
    contiguous = all(b == a + 1 for a, b in zip(ticks, ticks[1:]))
    consistent = True
    run = [0] * len(interfaces)
    start = [0] * len(interfaces)
    owner_of = [""] * len(interfaces)
    longest = [0] * len(interfaces)
    runs: list[tuple[str, str, int, int]] = []
    for r in records:
        tick = int(r["tick"])  # type: ignore[arg-type]
        owners, applied = r["owners"], r["applied"]  # type: ignore[index]
        for i, (o, a) in enumerate(zip(owners, applied)):  # type: ignore[arg-type]
            if a is not None and a != o:
                consistent = False
            if o is not None and a is None and (run[i] == 0 or owner_of[i] == o):
                if run[i] == 0:
                    start[i], owner_of[i] = tick, o
                run[i] += 1
                longest[i] = max(longest[i], run[i])
            else:
                if run[i]:
                    runs.append((interfaces[i], owner_of[i], start[i], run[i]))
                run[i] = 1 if (o is not None and a is None) else 0
                start[i], owner_of[i] = tick, o or ""
    runs += [
        (interfaces[i], owner_of[i], start[i], run[i]) for i in range(len(interfaces)) if run[i]
    ]
    return Audit(
        len(records),
        contiguous,
        consistent,
        {i: n for i, n in zip(interfaces, longest) if n},
        ticks[0] if ticks else -1,
        ticks[-1] if ticks else -1,
        runs,
    )


def unguarded(
    a: Audit, trips: dict[str, list[int]], window: int = WATCHDOG_TICKS
) -> list[tuple[str, str, int, int]]:
    """Runs longer than ``window`` whose owner's watchdog did not trip within ``window`` + 1 ticks of the run's start (``trips``: controller → ticks of its watchdog trip events): an actuator left uncommanded beyond the watchdog."""
    return [
        (i, o, t0, n)
        for i, o, t0, n in a.runs
        if n > window and not any(t0 <= t <= t0 + window + 1 for t in trips.get(o, ()))
    ]


def wait_ticks(stack: FaultStack, ticks: int, timeout_s: float = 30.0) -> SimStats:
    """Wait until the running simulator advanced ``ticks`` ticks."""
    start = stack.sim_stats().ticks
    deadline = time.monotonic() + timeout_s
    while True:
        s = stack.sim_stats()
        if s.ticks - start >= ticks or time.monotonic() > deadline:
            return s
        time.sleep(0.05)


__all__ = [
    "FaultStack",
    "Audit",
    "audit",
    "unguarded",
    "wait_ticks",
    "WATCHDOG_TICKS",
    "LOCKSTEP_DEADLINE_S",
    "EXTRA_SERVICES",
]
