"""The stack's topology, read from ``docker-compose.yml``, run as local processes (``mobman up``).

One definition serves both deployments: ``docker compose up`` runs the file's services in
containers around an ``eclipse/zenoh`` router; :class:`LocalStack` runs the same services, with the
same commands and environment, as child processes of this machine:

* the service with ``x-mobman: {role: router}`` is replaced by its ``x-mobman.local`` command (a
  Python Zenoh router, :mod:`services.router`) listening on a free ``tcp/127.0.0.1`` port;
* every endpoint naming a compose service (``tcp/zenoh:7447``) is rewritten to that local port,
  and each peer listens on a free port of its own on the router's address (peers then meet
  through gossip);
* services given a :class:`~mobman.runtime.launch.Machine` in ``machines`` run there (through its
  launcher, listening on its address, connected to the router's endpoint): a stack spread over
  hosts, whose router address must then be one that machine reaches;
* ``python`` in a command is this interpreter, ``mobman`` is ``python -m mobman.cli``;
* ``${VAR}``, ``${VAR:-default}`` and ``$$`` are interpolated as docker compose does, from the
  variables :func:`stack_variables` builds out of ``mobman up``'s options;
* services with ``profiles`` start only when one of their profiles is enabled (``record``,
  ``view``), as with ``docker compose --profile``;
* the file's topology is the thesis robot's (``--world twil|wam|twil_wam``); :func:`robot_topology`
  turns it into the stack of any robot file (``mobman up --robot robot.yaml``): one generic
  controller host per group of the robot in place of the file's hosts.

Each service declares a liveliness token ``<prefix>/alive/<x-mobman.alive>``; :meth:`LocalStack.start`
waits for all of them, :meth:`LocalStack.poll` reports services that exited or lost their token,
and :meth:`LocalStack.stop` terminates everything (SIGTERM, then SIGKILL per process group).
"""

from __future__ import annotations

import os
import re
import shlex
import signal
import sys
import time
import uuid
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml

from mobman.errors import ConfigError
from mobman.resources import data_dir
from mobman.runtime.launch import Machine, ProcessGroup, ServiceProcess, free_port

if TYPE_CHECKING:
    from mobman.description import RobotFile

#: The compose file shipped with the repository.
COMPOSE_FILE = data_dir() / "docker-compose.yml"
#: Placement of ``mobman up`` and of the main job: the controller hosts in the simulator's process.
#: Measured (README, benchmarks): twil_wam lockstep with every service runs several times faster
#: than ``isolated`` and realtime 1 kHz keeps its deadlines; compose keeps ``isolated``.
DEFAULT_PLACEMENT = "colocated"
#: Environment variable set in every process ``mobman up`` starts (finds them all again).
MARKER_ENV = "MOBMAN_UP_ID"
#: The packaged robots of the thesis: the worlds of the compose file's own topology (``--world``).
THESIS_WORLDS = ("twil", "wam", "twil_wam")
#: The compose file's services that only a thesis robot runs (the Twil's identification).
THESIS_ONLY = ("ident",)

_VAR = re.compile(
    r"\$(?:\$|\{(?P<braced>[A-Za-z_][A-Za-z0-9_]*)(?::?-(?P<default>[^}]*))?\}|(?P<plain>[A-Za-z_][A-Za-z0-9_]*))"
)


def interpolate(text: str, variables: Mapping[str, str]) -> str:
    """Compose-style interpolation: ``${VAR}``, ``${VAR:-default}``, ``${VAR-default}``, ``$VAR``, ``$$``."""

    def sub(m: re.Match[str]) -> str:
        if m.group(0) == "$$":
            return "$"
        name = m.group("braced") or m.group("plain")
        value = variables.get(name)
        if m.group("default") is not None and (
            value is None or (value == "" and ":-" in m.group(0))
        ):
            return m.group("default")
        return "" if value is None else value

    return _VAR.sub(sub, text)


def _deep(value: Any, variables: Mapping[str, str]) -> Any:
    if isinstance(value, str):
        return interpolate(value, variables)
    if isinstance(value, list):
        return [_deep(v, variables) for v in value]
    if isinstance(value, dict):
        return {k: _deep(v, variables) for k, v in value.items()}
    return value


@dataclass(frozen=True)
class ServiceSpec:
    """One service of the topology (after interpolation).

    Attributes:
        name: Compose service name.
        command: Its command (as in the compose file).
        environment: Its environment.
        alive: Liveliness key under ``<prefix>/alive/`` (None: declares none).
        profiles: Compose profiles that enable it (empty: always on).
        role: ``router`` for the Zenoh router, else ``service``.
        local_command: What runs locally instead of the container (router), else None.
        image: Its image.
        also_alive: Liveliness keys of the services colocated in its process (placement).
        guests: Names of those services, in the order of ``also_alive``.
    """

    name: str
    command: tuple[str, ...]
    environment: Mapping[str, str]
    alive: str | None
    profiles: tuple[str, ...] = ()
    role: str = "service"
    local_command: tuple[str, ...] | None = None
    image: str = ""
    also_alive: tuple[str, ...] = ()
    guests: tuple[str, ...] = ()

    def enabled(self, profiles: Sequence[str]) -> bool:
        """Whether it runs with these profiles enabled."""
        return not self.profiles or any(p in profiles for p in self.profiles)


@dataclass(frozen=True)
class Topology:
    """Every service of a compose file, in file order, and its placements.

    Attributes:
        services: The services.
        path: The compose file.
        placements: ``x-mobman.placements``: placement name → {host service: guest services run
            inside the host's process}. ``isolated`` (every service its own process) always exists.
        placement: The placement applied (:meth:`placed`).
    """

    services: tuple[ServiceSpec, ...]
    path: Path
    placements: Mapping[str, Mapping[str, tuple[str, ...]]] = field(
        default_factory=lambda: {"isolated": {}}
    )
    placement: str = "isolated"

    def placed(self, placement: str, without: Sequence[str] = ()) -> Topology:
        """The topology with ``placement`` applied.

        Each guest service leaves the list and its command is handed to its host service as
        ``--colocate "<command>"`` (its liveliness token is then declared by the host's process).

        Raises:
            ConfigError: An unknown placement, or one naming unknown services.
        """
        if placement not in self.placements:
            raise ConfigError(
                "--placement",
                "one of " + ", ".join(self.placements),
                placement,
                source=str(self.path),
            )
        # a host service left out (--without sim) leaves its guests as services of their own
        groups = {h: m for h, m in self.placements[placement].items() if h not in without}
        by_name = {s.name: s for s in self.services}
        guests = {g for members in groups.values() for g in members}
        out = []
        for spec in self.services:
            if spec.name in guests:
                continue
            members = groups.get(spec.name, ())
            if members:
                extra: list[str] = []
                alive: list[str] = []
                names: list[str] = []
                for g in members:
                    if g in without:
                        continue
                    guest = by_name[g]
                    command = list(guest.command)
                    if command[:2] == ["python", "-m"]:
                        command = command[2:]
                    extra += ["--colocate", shlex.join(command)]
                    if guest.alive is not None:
                        alive.append(guest.alive)
                        names.append(g)
                spec = replace(
                    spec,
                    command=spec.command + tuple(extra),
                    also_alive=spec.also_alive + tuple(alive),
                    guests=spec.guests + tuple(names),
                )
            out.append(spec)
        return replace(self, services=tuple(out), placement=placement)

    @property
    def router(self) -> ServiceSpec:
        """The Zenoh router service."""
        for s in self.services:
            if s.role == "router":
                return s
        raise ConfigError(
            f"{self.path}: services", "one service with x-mobman: {role: router}", "none"
        )

    def get(self, name: str) -> ServiceSpec:
        """The service called ``name``."""
        for s in self.services:
            if s.name == name:
                return s
        raise ConfigError(
            f"{self.path}: services",
            f"a service named {name!r}",
            ", ".join(s.name for s in self.services),
        )

    def selected(
        self, profiles: Sequence[str] = (), without: Sequence[str] = ()
    ) -> list[ServiceSpec]:
        """The non-router services that run with ``profiles``, minus ``without``."""
        names = {s.name for s in self.services}
        for n in without:
            if n not in names:
                raise ConfigError("--without", f"one of {', '.join(sorted(names))}", n)
        return [
            s
            for s in self.services
            if s.role != "router" and s.enabled(profiles) and s.name not in without
        ]


def load_topology(
    path: Path = COMPOSE_FILE, variables: Mapping[str, str] | None = None
) -> Topology:
    """Read the compose file's services (interpolated with ``variables``, default the environment).

    Raises:
        ConfigError: The file is missing or a service lacks a command list or an ``x-mobman`` entry.
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError(
            "compose", "an existing docker-compose.yml", str(path), hint="pass --compose FILE"
        )
    raw = yaml.safe_load(path.read_text()) or {}
    variables = dict(os.environ if variables is None else variables)
    services = []
    for name, entry in (raw.get("services") or {}).items():
        entry = _deep(entry, variables)
        ext = entry.get("x-mobman")
        if not isinstance(ext, dict):
            raise ConfigError(
                f"services.{name}.x-mobman",
                "a mapping with 'alive' (and 'role'/'local' for the router)",
                ext,
                source=str(path),
            )
        role = str(ext.get("role", "service"))
        command = entry.get("command")
        if role != "router" and (not isinstance(command, list) or not command):
            raise ConfigError(
                f"services.{name}.command",
                "a non-empty list (exec form)",
                command,
                source=str(path),
            )
        local = ext.get("local")
        if role == "router" and not isinstance(local, list):
            raise ConfigError(
                f"services.{name}.x-mobman.local",
                "the local router command (a list)",
                local,
                source=str(path),
            )
        env = entry.get("environment") or {}
        if isinstance(env, list):
            env = dict(item.split("=", 1) for item in env)
        services.append(
            ServiceSpec(
                name=name,
                command=tuple(str(c) for c in (command or ())),
                environment={str(k): str(v) for k, v in env.items()},
                alive=None if ext.get("alive") is None else str(ext["alive"]),
                profiles=tuple(entry.get("profiles") or ()),
                role=role,
                local_command=tuple(str(c) for c in local) if local else None,
                image=str(entry.get("image", "")),
            )
        )
    names = {s.name for s in services}
    placements: dict[str, dict[str, tuple[str, ...]]] = {"isolated": {}}
    ext = raw.get("x-mobman") or {}
    for pname, groups in ((ext.get("placements") or {}) if isinstance(ext, dict) else {}).items():
        if not isinstance(groups, dict):
            raise ConfigError(
                f"x-mobman.placements.{pname}",
                "a mapping host service -> [guest services]",
                groups,
                source=str(path),
            )
        parsed: dict[str, tuple[str, ...]] = {}
        for host, members in groups.items():
            members = tuple(str(m) for m in (members or ()))
            for n in (host, *members):
                if n not in names:
                    raise ConfigError(
                        f"x-mobman.placements.{pname}", "services of this file", n, source=str(path)
                    )
            parsed[str(host)] = members
        placements[str(pname)] = parsed
    return Topology(tuple(services), path, placements)


def stack_variables(
    *,
    prefix: str = "mobman",
    world: str = "twil_wam",
    realtime: bool = False,
    record: Path | None = None,
    controllers: Path | None = None,
    router_port: int | None = None,
    router_host: str | None = None,
    extra: Mapping[str, str] | None = None,
    robot: RobotFile | None = None,
) -> dict[str, str]:
    """The interpolation variables of ``mobman up``'s options (on top of the environment).

    With ``robot`` (``mobman up --robot``) the world is that robot file (:func:`robot_world`) and
    ``world`` is not used.
    """
    if robot is None and world not in THESIS_WORLDS:
        raise ConfigError("--world", "twil, wam or twil_wam", world)
    out = dict(os.environ)
    out.update(extra or {})
    out.update(
        {
            "MOBMAN_PREFIX": prefix,
            "MOBMAN_WORLD": world if robot is None else robot_world(robot),
            "MOBMAN_SIM_MODE": "realtime" if realtime else "lockstep",
        }
    )
    # realtime: publishers drop for a subscriber whose link is full rather than wait for it
    # (BusConfig.congestion_control); lockstep: they wait, so recordings are complete
    out.setdefault("MOBMAN_CONGESTION_CONTROL", "drop" if realtime else "block")
    if record is not None:
        out["MOBMAN_RECORD"] = str(Path(record).resolve())
    if controllers is not None:
        out["MOBMAN_CONTROLLERS"] = str(Path(controllers).resolve())
    if router_port is not None:
        out["MOBMAN_ROUTER_PORT"] = str(router_port)
    if router_host is not None:
        out["MOBMAN_ROUTER_HOST"] = router_host
    return out


def is_thesis_robot(robot: RobotFile) -> bool:
    """Whether ``robot`` is a packaged thesis robot (``twil``, ``wam``, ``twil_wam``)."""
    from mobman.resources import robots_dir

    return (
        robot.name in THESIS_WORLDS
        and robot.path == (robots_dir() / f"{robot.name}.yaml").resolve()
    )


def robot_world(robot: RobotFile) -> str:
    """What the services' ``--world`` names for ``robot``: a thesis robot's name, else its file."""
    if is_thesis_robot(robot):
        return robot.name
    if robot.path is None:
        raise ConfigError("--robot", "a robot file (YAML)", robot.name)
    return str(robot.path)


def robot_hosts(robot: RobotFile) -> list[tuple[str, str]]:
    """(group, controller host) of each group of ``robot``, in file order (``<group>_ctrl``).

    The thesis's ``twil_wam`` gives the compose file's own hosts: (twil, twil_ctrl), (wam, wam_ctrl).
    """
    from mobman.control.generate import host_of_group

    return [(name, host_of_group(name)) for name in robot.groups]


def _is_host(spec: ServiceSpec) -> bool:
    return spec.alive is not None and spec.alive.startswith("host/")


def robot_topology(topology: Topology, robot: RobotFile, controllers: Path) -> Topology:
    """``topology`` (the thesis's) running ``robot`` instead: the stack of ``mobman up --robot``.

    * The file's controller hosts (``x-mobman.alive: host/…``) make way, at the first one's place
      and with its environment, for one generic host per group (:func:`robot_hosts`):
      ``python -m services.ctrl --robot-file FILE --robot GROUP --config CONTROLLERS``,
      liveliness ``host/<group>_ctrl``; placements naming the file's hosts name these instead.
    * :data:`THESIS_ONLY` services are left out unless ``robot`` is a thesis robot.

    The ``--world`` of the sim, the recorder and the viewer and the supervisor's ``--config`` come
    from the variables (``stack_variables(robot=robot, controllers=controllers)``: the robot file,
    and the same controllers file as the hosts').

    Raises:
        ConfigError: The topology has no controller host to replace, or ``robot`` no file.
    """
    old = [s for s in topology.services if _is_host(s)]
    if not old:
        raise ConfigError(
            f"{topology.path}: services",
            "controller hosts (x-mobman.alive: host/<name>) to run the robot's groups on",
            "none",
        )
    where = str(robot.path) if robot.path is not None else robot_world(robot)
    hosts = [
        replace(
            old[0],
            name=host,
            command=(
                "python",
                "-m",
                "services.ctrl",
                "--robot-file",
                where,
                "--robot",
                group,
                "--config",
                str(Path(controllers).resolve()),
            ),
            alive=f"host/{host}",
        )
        for group, host in robot_hosts(robot)
    ]
    names = [h.name for h in hosts]
    old_names = {s.name for s in old}
    thesis = is_thesis_robot(robot)
    services: list[ServiceSpec] = []
    for spec in topology.services:
        if _is_host(spec):
            if spec is old[0]:
                services += hosts
            continue
        if spec.name in THESIS_ONLY and not thesis:
            continue
        services.append(spec)
    placements: dict[str, dict[str, tuple[str, ...]]] = {}
    for pname, groups in topology.placements.items():
        placed: dict[str, tuple[str, ...]] = {}
        for host, members in groups.items():
            if host in old_names:
                continue
            out: list[str] = []
            for m in members:
                if m not in old_names:
                    out.append(m)
                elif not set(names) & set(out):
                    out += names
            placed[host] = tuple(out)
        placements[pname] = placed
    return replace(topology, services=tuple(services), placements=placements)


def local_argv(command: Sequence[str]) -> list[str]:
    """A compose command as a local command line (``python`` → this interpreter, ``mobman`` → its CLI)."""
    argv = list(command)
    if argv and argv[0] in ("python", "python3"):
        argv[0] = sys.executable
    elif argv and argv[0] == "mobman":
        argv = [sys.executable, "-m", "mobman.cli", *argv[1:]]
    return argv


def rewrite_endpoints(value: str, hosts: Mapping[str, str]) -> str:
    """Replace endpoints naming a compose service (``tcp/zenoh:7447``) by their local ones."""
    parts = []
    for endpoint in value.split(","):
        endpoint = endpoint.strip()
        m = re.fullmatch(r"(?P<proto>[a-z]+)/(?P<host>[^:/]+):(?P<port>\d+)", endpoint)
        if m and m.group("host") in hosts:
            endpoint = hosts[m.group("host")]
        parts.append(endpoint)
    return ",".join(parts)


@dataclass
class ServiceStatus:
    """What :meth:`LocalStack.status` reports for one service."""

    name: str
    pid: int | None
    running: bool
    live: bool
    exit_code: int | None
    alive_key: str | None
    since_s: float | None = None
    process: str = ""  # the service whose process it runs in ("" = its own)

    @property
    def process_name(self) -> str:
        """The started service whose process (and log) this row's service runs in."""
        return self.process or self.name


@dataclass
class LocalStack:
    """The compose topology as local processes.

    Args:
        topology: The services (from :func:`load_topology`).
        prefix: Key prefix (must equal the one the variables gave the services).
        log_dir: Where each service's log goes.
        profiles: Enabled compose profiles.
        without: Services not to start.
        router_port: The local router's port (default: a free one).
        router_host: The address it listens on (127.0.0.1 by default); the services of this
            machine and the stack's own session listen on it too.
        wait_s: How long to wait for each liveliness token [s].
        machines: Services that run on another machine (service name → machine).
    """

    topology: Topology
    prefix: str
    log_dir: Path
    profiles: Sequence[str] = ()
    without: Sequence[str] = ()
    router_port: int = 0
    wait_s: float = 60.0
    router_host: str = "127.0.0.1"
    machines: Mapping[str, Machine] = field(default_factory=dict)
    up_id: str = field(default_factory=lambda: uuid.uuid4().hex)
    processes: dict[str, ServiceProcess] = field(default_factory=dict)
    started_at: dict[str, float] = field(default_factory=dict)
    live_at: dict[str, float] = field(default_factory=dict)
    _bus: Any = None
    _watcher: Any = None

    def __post_init__(self) -> None:
        self.group = ProcessGroup(Path(self.log_dir))
        if not self.router_port:
            self.router_port = free_port(self.router_host)
        unknown = sorted(
            set(self.machines) - {s.name for s in self.topology.services if s.role != "router"}
        )
        if unknown:
            raise ConfigError(
                "machines", "services of the topology (not the router)", ", ".join(unknown)
            )
        self.reported: set[str] = set()

    @property
    def router_endpoint(self) -> str:
        """The local router's endpoint (what every service connects to)."""
        host = f"[{self.router_host}]" if ":" in self.router_host else self.router_host
        return f"tcp/{host}:{self.router_port}"

    def alive_key(self, spec: ServiceSpec) -> str | None:
        """The full liveliness key of ``spec``."""
        return None if spec.alive is None else f"{self.prefix}/alive/{spec.alive}"

    def services(self) -> list[ServiceSpec]:
        """Router first, then the selected services in file order."""
        return [self.topology.router, *self.topology.selected(self.profiles, self.without)]

    def environment(self, spec: ServiceSpec) -> dict[str, str]:
        """``spec``'s compose environment made local (endpoints, a listen port, the marker)."""
        hosts = {self.topology.router.name: self.router_endpoint}
        env = {
            k: rewrite_endpoints(v, hosts)
            if k in ("MOBMAN_BUS_CONNECT", "MOBMAN_BUS_LISTEN")
            else v
            for k, v in spec.environment.items()
        }
        if spec.role != "router" and "MOBMAN_BUS_LISTEN" not in spec.environment:
            machine = self.machines.get(spec.name)
            env["MOBMAN_BUS_LISTEN"] = (
                machine.listen_endpoint if machine is not None else self._local_endpoint()
            )
        env[MARKER_ENV] = self.up_id
        return env

    def _local_endpoint(self) -> str:
        """A free port on the router's address, for a peer of this machine."""
        host = f"[{self.router_host}]" if ":" in self.router_host else self.router_host
        return f"tcp/{host}:{free_port(self.router_host)}"

    def argv(self, spec: ServiceSpec) -> list[str]:
        """``spec``'s local command line."""
        return local_argv(spec.local_command if spec.local_command is not None else spec.command)

    # ------------------------------------------------------------------ lifecycle
    def start(self, on_live: Any = None) -> LocalStack:
        """Start the router, then every service; wait for each liveliness token.

        Raises:
            TimeoutError: A service did not become live within ``wait_s`` (everything is stopped).
            RuntimeError: A service exited during start (everything is stopped).
        """
        from mobman.bus import Bus, BusConfig

        try:
            router = self.topology.router
            self._start(router)
            self._wait(router)
            self._bus = Bus(
                BusConfig(
                    mode="peer",
                    connect=(self.router_endpoint,),
                    listen=(self._local_endpoint(),),
                    prefix=self.prefix,
                )
            )
            self._watcher = self._bus.liveliness_watcher(f"{self.prefix}/alive/**")
            specs = self.topology.selected(self.profiles, self.without)
            for spec in specs:
                self._start(spec)
            for spec in specs:
                self._wait(spec)
                if on_live is not None:
                    on_live(spec.name)
        except BaseException:
            self.stop()
            raise
        return self

    def _start(self, spec: ServiceSpec) -> None:
        self.processes[spec.name] = self.group.start(
            spec.name, self.argv(spec), self.environment(spec), self.machines.get(spec.name)
        )
        self.started_at[spec.name] = time.monotonic()

    def _wait(self, spec: ServiceSpec) -> None:
        proc = self.processes[spec.name]
        key = self.alive_key(spec)
        deadline = time.monotonic() + self.wait_s
        if key is None:
            return
        if self._watcher is None:  # the router: its port accepting connections is its liveliness
            import socket

            while True:
                try:
                    with socket.create_connection(
                        (self.router_host, self.router_port), timeout=0.2
                    ):
                        break
                except OSError:
                    pass
                self._check_start(spec, proc, deadline)
                time.sleep(0.05)
        else:
            for k in (key, *(f"{self.prefix}/alive/{a}" for a in spec.also_alive)):
                while not self._watcher.wait_for(k, True, 0.2):
                    self._check_start(spec, proc, deadline)
        self.live_at[spec.name] = time.monotonic()

    def _check_start(self, spec: ServiceSpec, proc: ServiceProcess, deadline: float) -> None:
        if not proc.alive():
            raise RuntimeError(
                f"{spec.name} exited during start (code {proc.popen.returncode if proc.popen else '?'}); log {proc.log_path}:\n{proc.log_tail()}"
            )
        if time.monotonic() > deadline:
            raise TimeoutError(
                f"{spec.name} did not declare {self.alive_key(spec)} within {self.wait_s:g} s; log {proc.log_path}:\n{proc.log_tail()}"
            )

    def status(self) -> list[ServiceStatus]:
        """One row per started service."""
        alive = self._watcher.alive if self._watcher is not None else set()
        rows = []
        for spec in self.services():
            proc = self.processes.get(spec.name)
            if proc is None:
                continue
            key = self.alive_key(spec)
            running = proc.alive()
            live = running and (
                key is None or key in alive or (spec.role == "router" and spec.name in self.live_at)
            )
            since = self.live_at.get(spec.name)
            rows.append(
                ServiceStatus(
                    spec.name,
                    proc.pid,
                    running,
                    live,
                    None if running else proc.popen.returncode,
                    key,
                    None if since is None else since - self.started_at[spec.name],
                )
            )
            for guest, guest_alive in zip(
                spec.guests, spec.also_alive
            ):  # colocated in this process
                guest_key = f"{self.prefix}/alive/{guest_alive}"
                rows.append(
                    ServiceStatus(
                        f"{guest} (in {spec.name})",
                        proc.pid,
                        running,
                        running and guest_key in alive,
                        None if running else proc.popen.returncode,
                        guest_key,
                        None if since is None else since - self.started_at[spec.name],
                        process=spec.name,
                    )
                )
        return rows

    def poll(self) -> list[ServiceStatus]:
        """Services whose state changed since the last poll.

        Exited, lost their liveliness token, or live again after losing it (each transition reported
        once).
        """
        if self._watcher is not None:
            while self._watcher.next_event(0.0) is not None:
                pass
        out = []
        for row in self.status():
            if not row.live and row.name not in self.reported:
                self.reported.add(row.name)
                out.append(row)
            elif row.live and row.name in self.reported:
                self.reported.discard(row.name)
                out.append(row)
        return out

    def pids(self) -> dict[str, int]:
        """Process id of every started service."""
        return {name: proc.pid for name, proc in self.processes.items()}

    def stop(self, timeout_s: float = 10.0) -> None:
        """Close the session and stop every service, the router last.

        SIGTERM to every service at once, SIGKILL to what is left after ``timeout_s``; the router
        last, so the services can say goodbye through it.
        """
        if self._bus is not None:
            try:
                self._bus.close()
            finally:
                self._bus = None
                self._watcher = None
        router = self.topology.router.name
        services = [p for n, p in self.processes.items() if n != router]
        for batch in (services, [p for n, p in self.processes.items() if n == router]):
            for proc in batch:
                proc.signal(signal.SIGTERM)
            deadline = time.monotonic() + timeout_s
            for proc in batch:
                while proc.alive() and time.monotonic() < deadline:
                    time.sleep(0.02)
            for proc in batch:
                proc.stop(timeout_s=0.0)  # SIGKILL if still running, reap, clear the group

    def __enter__(self) -> LocalStack:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()


def marked_processes(up_id: str) -> list[int]:
    """Pids of live processes whose environment carries ``MOBMAN_UP_ID=up_id`` (Linux /proc)."""
    needle = f"{MARKER_ENV}={up_id}".encode()
    out = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            if needle in (entry / "environ").read_bytes().split(b"\0"):
                stat = (entry / "stat").read_text()
                if stat.rsplit(")", 1)[1].split()[0] != "Z":
                    out.append(int(entry.name))
        except (OSError, IndexError):
            continue
    return out


__all__ = [
    "COMPOSE_FILE",
    "MARKER_ENV",
    "DEFAULT_PLACEMENT",
    "ServiceSpec",
    "Topology",
    "LocalStack",
    "ServiceStatus",
    "THESIS_WORLDS",
    "THESIS_ONLY",
    "load_topology",
    "stack_variables",
    "is_thesis_robot",
    "robot_world",
    "robot_hosts",
    "robot_topology",
    "interpolate",
    "local_argv",
    "rewrite_endpoints",
    "marked_processes",
]
