"""What a running ``mobman up`` leaves behind for ``mobman status``, ``logs`` and ``down``.

A stack is named by its endpoint (``tcp/127.0.0.1:7447`` by default): ``mobman up`` writes one
JSON state file per endpoint once every service is live, and removes it when it stops. The file
says which ``mobman up`` process owns the stack, its marker (``MOBMAN_UP_ID`` in every child's
environment, so nothing it started can be missed), the log folder and one row per service.

The folder is ``$MOBMAN_STATE_DIR``, else ``$XDG_RUNTIME_DIR/mobman``, else
``/tmp/mobman-<uid>``.
"""

from __future__ import annotations

import json
import os
import re
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

from mobman.bus.config import endpoint_host_port

STATE_DIR_ENV = "MOBMAN_STATE_DIR"


def state_dir(environ: dict[str, str] | None = None) -> Path:
    """The folder of the state files (created on demand by :func:`write_state`)."""
    env = os.environ if environ is None else environ
    if env.get(STATE_DIR_ENV):
        return Path(env[STATE_DIR_ENV])
    if env.get("XDG_RUNTIME_DIR"):
        return Path(env["XDG_RUNTIME_DIR"]) / "mobman"
    return Path("/tmp") / f"mobman-{os.getuid()}"


def state_path(endpoint: str) -> Path:
    """The state file of the stack listening on ``endpoint``."""
    host, port = endpoint_host_port(endpoint)
    return state_dir() / f"stack-{re.sub(r'[^A-Za-z0-9.]', '_', host)}-{port}.json"


@dataclass(frozen=True)
class ServiceRow:
    """One service of a running stack.

    Attributes:
        name: Service name (``twil_ctrl (in sim)`` for a colocated one).
        pid: Its process id.
        alive_key: Its full liveliness key (None: it declares none).
        process: The service whose process (and log) it runs in ("" = its own).
    """

    name: str
    pid: int
    alive_key: str | None
    process: str = ""

    @property
    def process_name(self) -> str:
        """The service whose log holds this one's output."""
        return self.process or self.name


@dataclass(frozen=True)
class StackState:
    """A running ``mobman up`` stack, as its state file says.

    Attributes:
        endpoint: Where its router listens.
        prefix: Its key prefix.
        up_pid: Process id of the ``mobman up`` that owns it.
        up_id: The marker in every child's environment (``MOBMAN_UP_ID``).
        log_dir: The folder of the services' logs.
        placement: Which services share a process.
        started_unix_s: When it became live [s since the epoch].
        services: One row per service.
    """

    endpoint: str
    prefix: str
    up_pid: int
    up_id: str
    log_dir: str
    placement: str = ""
    started_unix_s: float = field(default_factory=time.time)
    services: tuple[ServiceRow, ...] = ()

    def to_json(self) -> str:
        """The state file's text."""
        return json.dumps(asdict(self), indent=2)

    @classmethod
    def from_json(cls, text: str) -> StackState:
        """Parse a state file (ValueError/KeyError/TypeError if it is not one)."""
        data = json.loads(text)
        services = tuple(ServiceRow(**row) for row in data.pop("services", ()))
        return cls(**data, services=services)

    def log_path(self, service: str) -> Path:
        """The log file of ``service`` (a colocated one's is its host process's)."""
        for row in self.services:
            if service in (row.name, row.name.split(" ")[0]):
                return Path(self.log_dir) / f"{row.process_name}.log"
        return Path(self.log_dir) / f"{service}.log"

    def describe(self) -> str:
        """One phrase naming this stack for error messages."""
        since = time.strftime("%H:%M:%S", time.localtime(self.started_unix_s))
        return f"the mobman stack of `mobman up` pid {self.up_pid} (prefix {self.prefix}, up since {since}, logs {self.log_dir})"


def pid_running(pid: int) -> bool:
    """Whether ``pid`` is a live (not zombie) process."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return False
        except PermissionError:
            return True
        return True
    return stat.rsplit(")", 1)[1].split()[0] not in ("Z", "X")


def write_state(state: StackState, path: Path | None = None) -> Path:
    """Write ``state`` atomically to its endpoint's file (or ``path``); returns the path."""
    path = path or state_path(state.endpoint)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(f".{os.getpid()}.tmp")
    tmp.write_text(state.to_json())
    tmp.replace(path)
    return path


def read_state(endpoint: str, path: Path | None = None) -> StackState | None:
    """The state of the stack on ``endpoint``, or None if none runs.

    A file left by a ``mobman up`` that died is removed.
    """
    path = path or state_path(endpoint)
    try:
        state = StackState.from_json(path.read_text())
    except (OSError, ValueError, KeyError, TypeError):
        return None
    if not pid_running(state.up_pid):
        remove_state(state, path)
        return None
    return state


def remove_state(state: StackState, path: Path | None = None) -> None:
    """Remove the state file if it is still ``state``'s (another stack may have taken the endpoint)."""
    path = path or state_path(state.endpoint)
    try:
        if StackState.from_json(path.read_text()).up_id == state.up_id:
            path.unlink()
    except (OSError, ValueError, KeyError, TypeError):
        pass


def listening_pids(port: int) -> list[int]:
    """Processes holding a TCP socket listening on ``port``.

    Linux ``/proc``; [] elsewhere or when they cannot be seen.
    """
    inodes: set[str] = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        try:
            lines = Path(table).read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            cols = line.split()
            if (
                len(cols) > 9 and cols[3] == "0A" and int(cols[1].rsplit(":", 1)[1], 16) == port
            ):  # 0A = LISTEN
                inodes.add(cols[9])
    if not inodes:
        return []
    needles = {f"socket:[{inode}]" for inode in inodes}
    pids = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            for fd in (entry / "fd").iterdir():
                if os.readlink(fd) in needles:
                    pids.append(int(entry.name))
                    break
        except OSError:
            continue
    return pids


def command_line(pid: int) -> str:
    """The command line of ``pid`` ('' if unknown)."""
    try:
        return " ".join(
            a.decode(errors="replace")
            for a in Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
            if a
        )
    except OSError:
        return ""


def endpoint_holder(endpoint: str) -> str:
    """Who holds ``endpoint``.

    A ``mobman up`` stack (from its state file), else the process that listens on it, else "another
    process".
    """
    state = read_state(endpoint)
    if state is not None:
        return state.describe()
    try:
        _, port = endpoint_host_port(endpoint)
    except Exception:
        return "another process"
    for pid in listening_pids(port):
        cmd = command_line(pid)
        if (
            "orphan_guard" in cmd or "services.router" in cmd
        ):  # a router of a `mobman up` without a state file
            return f"a mobman router (pid {pid}: {cmd})"
        return f"pid {pid} ({cmd})" if cmd else f"pid {pid}"
    return "another process (not visible from here: another user, or a container's published port)"


__all__ = [
    "STATE_DIR_ENV",
    "ServiceRow",
    "StackState",
    "command_line",
    "endpoint_holder",
    "listening_pids",
    "pid_running",
    "read_state",
    "remove_state",
    "state_dir",
    "state_path",
    "write_state",
]
