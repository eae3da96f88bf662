"""Starting and stopping service processes: used by `mobman up`, the scenarios and the tests.

Every child runs in its own process group, its output goes to a log file, and all children are
terminated (SIGTERM, then SIGKILL) when their :class:`ProcessGroup` closes or the parent exits.
"""

from __future__ import annotations

import atexit
import contextlib
import os
import signal
import socket
import subprocess
import sys
import time
import weakref
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from mobman.bus.config import BusConfig

_LIVE: weakref.WeakSet[ServiceProcess] = weakref.WeakSet()


def free_port(host: str = "127.0.0.1") -> int:
    """A TCP port that is free on ``host`` now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


def bus_args(config: BusConfig) -> list[str]:
    """CLI arguments that give a child process the same bus configuration."""
    args = [
        "--prefix",
        config.prefix,
        "--zenoh-mode",
        config.mode,
        "--lease-ms",
        str(config.lease_ms),
    ]
    for endpoint in config.listen:
        args += ["--listen", endpoint]
    for endpoint in config.connect:
        args += ["--connect", endpoint]
    if config.multicast:
        args.append("--multicast")
    return args


@dataclass(frozen=True)
class Machine:
    """Another machine that service processes run on, reached over the network.

    A stack spread over hosts: :class:`mobman.runtime.stack.LocalStack`'s ``machines``, the scenario
    :class:`~mobman.scenarios.harness.Stack`'s ``hosts_on``.

    Attributes:
        address: Its IP address: its processes listen on it (``tcp/<address>:0``, a port of
            Zenoh's choosing), so the other machine's processes must reach it.
        launcher: The command prefix that runs a command there, e.g. ``("ip", "netns", "exec",
            "lab")`` for a network namespace (``tests/test_distributed_netem.py``). The command
            run is this interpreter's own command line, so the other machine needs the same paths.
    """

    address: str
    launcher: tuple[str, ...] = ()

    @property
    def listen_endpoint(self) -> str:
        """Where a process of this machine listens."""
        host = f"[{self.address}]" if ":" in self.address else self.address
        return f"tcp/{host}:0"


@dataclass(eq=False)
class ServiceProcess:
    """One child process.

    Attributes:
        name: Service name (for logs and reports).
        argv: Command line.
        log_path: Where its stdout and stderr go.
        env: Environment entries on top of this process's.
        launcher: Command prefix that runs ``argv`` elsewhere (:attr:`Machine.launcher`); it must
            exec the command, so that the process group and its signals reach it.
    """

    name: str
    argv: list[str]
    log_path: Path
    env: dict[str, str] | None = None
    launcher: tuple[str, ...] = ()
    popen: subprocess.Popen[bytes] | None = field(default=None, repr=False)

    def start(self) -> ServiceProcess:
        """Start the process in its own process group."""
        self.log_path.parent.mkdir(parents=True, exist_ok=True)
        log = open(self.log_path, "ab")  # noqa: SIM115 (the child's output; closed once it is started)
        env = dict(os.environ)
        env.setdefault("PYTHONUNBUFFERED", "1")
        if self.env:
            env.update(self.env)
        env["MOBMAN_GUARD_PARENT"] = str(os.getpid())
        # Through the orphan guard: the child gets SIGTERM if this process dies, however it dies.
        argv = [sys.executable, "-m", "mobman.runtime.orphan_guard", *self.launcher, *self.argv]
        self.popen = subprocess.Popen(
            argv,
            stdout=log,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            env=env,
            start_new_session=True,
        )
        log.close()
        _LIVE.add(self)
        return self

    @property
    def pid(self) -> int:
        """Process id (the process-group id too)."""
        assert self.popen is not None
        return self.popen.pid

    def alive(self) -> bool:
        """Whether the process is still running."""
        return self.popen is not None and self.popen.poll() is None

    def signal(self, sig: int) -> None:
        """Send ``sig`` to the process group."""
        if self.popen is not None and self.popen.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(self.popen.pid, sig)

    def kill(self) -> None:
        """SIGKILL now (fault injection)."""
        self.signal(signal.SIGKILL)
        if self.popen is not None:
            with contextlib.suppress(subprocess.TimeoutExpired):
                self.popen.wait(timeout=5)

    def stop(self, timeout_s: float = 5.0) -> int | None:
        """SIGTERM, wait, then SIGKILL; returns the exit code."""
        if self.popen is None:
            return None
        if self.popen.poll() is None:
            self.signal(signal.SIGTERM)
            try:
                self.popen.wait(timeout=timeout_s)
            except subprocess.TimeoutExpired:
                self.signal(signal.SIGKILL)
                self.popen.wait(timeout=5)
        # reap anything left in the group
        self.signal(signal.SIGKILL)
        return self.popen.returncode

    def log_tail(self, lines: int = 30) -> str:
        """Last lines of the process's log."""
        try:
            return "\n".join(self.log_path.read_text(errors="replace").splitlines()[-lines:])
        except FileNotFoundError:
            return ""


class ProcessGroup:
    """A set of service processes stopped together (context manager)."""

    def __init__(self, log_dir: Path) -> None:
        self.log_dir = Path(log_dir)
        self.processes: list[ServiceProcess] = []

    def start(
        self,
        name: str,
        argv: Sequence[str],
        env: dict[str, str] | None = None,
        machine: Machine | None = None,
    ) -> ServiceProcess:
        """Start ``argv`` as service ``name`` (on ``machine``, None: here)."""
        launcher = machine.launcher if machine is not None else ()
        proc = ServiceProcess(name, list(argv), self.log_dir / f"{name}.log", env, launcher).start()
        self.processes.append(proc)
        return proc

    def start_module(
        self,
        name: str,
        module: str,
        args: Sequence[str],
        env: dict[str, str] | None = None,
        machine: Machine | None = None,
    ) -> ServiceProcess:
        """Start ``python -m module args…`` with this interpreter (on ``machine``, None: here)."""
        return self.start(name, [sys.executable, "-m", module, *args], env, machine)

    def dead(self) -> list[ServiceProcess]:
        """Processes that have exited."""
        return [p for p in self.processes if not p.alive()]

    def stop(self) -> None:
        """Stop every process (reverse start order)."""
        for proc in reversed(self.processes):
            proc.stop()

    def __enter__(self) -> ProcessGroup:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def wait_until(predicate, timeout_s: float, period_s: float = 0.02) -> bool:  # type: ignore[no-untyped-def]
    """Poll ``predicate()`` until true or ``timeout_s`` passes."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(period_s)
    return bool(predicate())


@atexit.register
def _stop_all() -> None:
    for proc in list(_LIVE):
        with contextlib.suppress(Exception):
            proc.stop(timeout_s=2.0)
