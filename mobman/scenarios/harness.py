"""The scenario harness.

A simulator and controller hosts as separate processes, in lockstep over Zenoh on loopback, with a
session of its own that sets the initial state, sends references, steps the simulator and collects
topics. Everything is stopped on exit, even on error.

Each stack gets a fresh key prefix and fresh TCP ports (peer mode, multicast off, explicit
``tcp/127.0.0.1`` endpoints): several stacks (parallel tests) never see each other. With
``hosts_on`` the controller hosts run on another machine (:class:`~mobman.runtime.launch.Machine`),
and the simulator and the harness listen on ``address``, which that machine reaches. The
simulator starts paused at tick 0; :meth:`Stack.step` runs it for a number of ticks (as fast as
the slowest participant) and returns when they ran.
"""

from __future__ import annotations

import logging
import shlex
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Generic, TypeVar

from mobman.bus import Bus, BusConfig, Keys, Subscriber
from mobman.models.twil import ARM_JOINTS, WHEEL_JOINTS
from mobman.msgs import (
    Empty,
    JointState,
    LifecycleReply,
    Message,
    PlanarPose,
    SetInitialStateRequest,
    SetParametersRequest,
    SimControlReply,
    StepRequest,
)
from mobman.runtime.launch import Machine, ProcessGroup, ServiceProcess, bus_args, free_port

if TYPE_CHECKING:  # the row helpers import numpy where they run
    import numpy as np

#: Where controller hosts run: their own processes, or inside the simulator's.
PLACEMENTS = ("isolated", "colocated")
_placement: list[str] = []


def default_placement() -> str:
    """The placement of stacks that name none.

    :func:`set_default_placement`'s, else :data:`mobman.runtime.stack.DEFAULT_PLACEMENT` (``mobman
    up``'s and the main job's).
    """
    if _placement:
        return _placement[-1]
    from mobman.runtime.stack import DEFAULT_PLACEMENT

    return DEFAULT_PLACEMENT


def set_default_placement(placement: str | None) -> None:
    """Make ``placement`` the default of every stack started later in this process (None: keep).

    Raises:
        ValueError: Not one of :data:`PLACEMENTS`.
    """
    if placement is None:
        return
    if placement not in PLACEMENTS:
        raise ValueError(f"placement {placement!r}: use one of {', '.join(PLACEMENTS)}")
    _placement.append(placement)


M = TypeVar("M", bound=Message)
R = TypeVar("R", bound=Message)

log = logging.getLogger("mobman.scenarios")


@dataclass(frozen=True)
class HostSpec:
    """A controller host to start.

    Attributes:
        module: Its service module (``services.twil_ctrl``, ``services.wam_ctrl``).
        host_name: Its host name (``twil_ctrl``, ``wam_ctrl``).
        activate: Controllers it activates on the first joint state.
        config: controllers.yaml to use (None: the default).
        args: Extra arguments (``--plugin FILE``, ``--status-every 1`` …).
    """

    module: str
    host_name: str
    activate: tuple[str, ...] = ()
    config: Path | None = None
    args: tuple[str, ...] = ()

    def argv(self) -> list[str]:
        """Its command-line arguments (without the bus options)."""
        out = ["--host-name", self.host_name]
        for name in self.activate:
            out += ["--activate", name]
        if self.config is not None:
            out += ["--config", str(self.config)]
        return out + list(self.args)


def twil_host(*activate: str, args: Sequence[str] = (), config: Path | None = None) -> HostSpec:
    """The Twil host activating ``activate``."""
    return HostSpec("services.twil_ctrl", "twil_ctrl", tuple(activate), config, tuple(args))


def wam_host(*activate: str, args: Sequence[str] = (), config: Path | None = None) -> HostSpec:
    """The WAM host activating ``activate``."""
    return HostSpec("services.wam_ctrl", "wam_ctrl", tuple(activate), config, tuple(args))


class Collector(Generic[M]):
    """Every message of one type on one key, in arrival order (drained on :meth:`messages`)."""

    def __init__(self, subscriber: Subscriber[M]) -> None:
        self.subscriber = subscriber
        self._items: list[M] = []

    def messages(self) -> list[M]:
        """All messages received so far."""
        self._items.extend(r.message for r in self.subscriber.drain())
        return self._items

    def clear(self) -> None:
        """Forget what was received so far."""
        self.messages()
        self._items = []


@dataclass
class Stack:
    """A simulator and controller hosts on one loopback network, with the harness's session.

    Args:
        world: World to simulate (``twil``, ``wam``, ``twil_wam``).
        hosts: Controller hosts to start.
        claims: Initial claim table (``<joint>/effort`` → controller) of the simulator.
        log_dir: Where the processes' logs go (default: a temporary directory).
        sim_args: Extra simulator arguments (``--set key=value`` …).
        wait_s: How long to wait for each process to come up [s].
        placement: ``isolated`` (each host its own process) or ``colocated`` (the hosts run in
            the simulator's process, ``mobman sim --colocate``); nothing else changes. Default:
            :func:`default_placement`.
        hosts_on: The machine the controller hosts run on (None: this one); ``isolated`` only.
        address: The address the simulator and the harness's session listen on: one the
            machine of ``hosts_on`` reaches (default loopback).
    """

    world: str
    hosts: Sequence[HostSpec] = ()
    claims: dict[str, str] = field(default_factory=dict)
    log_dir: Path | None = None
    sim_args: Sequence[str] = ()
    wait_s: float = 30.0
    placement: str = field(default_factory=default_placement)
    hosts_on: Machine | None = None
    address: str = "127.0.0.1"
    group: ProcessGroup = field(init=False)
    prefix: str = field(init=False)
    processes: dict[str, ServiceProcess] = field(init=False, default_factory=dict)

    def __post_init__(self) -> None:
        if self.placement not in PLACEMENTS:
            raise ValueError(f"placement {self.placement!r}: use one of {', '.join(PLACEMENTS)}")
        if self.hosts_on is not None and self.placement != "isolated":
            raise ValueError(
                f"hosts_on another machine needs placement isolated, not {self.placement!r}"
            )
        if self.log_dir is None:
            self.log_dir = Path(tempfile.mkdtemp(prefix="mobman_stack_"))
        self.group = ProcessGroup(self.log_dir)
        self.sim_port = free_port(self.address)
        self.prefix = f"stack{self.sim_port}"
        self._bus: Bus | None = None
        self._publishers: dict[str, Any] = {}

    @property
    def keys(self) -> Keys:
        """Key builder of this stack's prefix."""
        return Keys(self.prefix)

    def peer_config(self, machine: Machine | None = None) -> BusConfig:
        """A peer listening on a fresh port of :attr:`address` (of ``machine``'s address, if given), connected to the simulator."""
        listen = (
            f"tcp/{self.address}:{free_port(self.address)}"
            if machine is None
            else machine.listen_endpoint
        )
        return BusConfig(
            mode="peer",
            listen=(listen,),
            connect=(f"tcp/{self.address}:{self.sim_port}",),
            multicast=False,
            prefix=self.prefix,
        )

    # ------------------------------------------------------------------ start / stop
    def start(self) -> Stack:
        """Start the simulator (paused) and the hosts; wait for their liveliness tokens."""
        try:
            self._start()
        except BaseException:
            self.close()
            raise
        return self

    def _start(self) -> None:
        sim_bus = BusConfig(
            mode="peer", listen=(f"tcp/{self.address}:{self.sim_port}",), prefix=self.prefix
        )
        claim_args: list[str] = []
        for interface, owner in self.claims.items():
            claim_args += ["--claim", f"{interface}={owner}"]
        colocated = self.placement == "colocated"
        if colocated:
            for spec in self.hosts:
                claim_args += ["--colocate", shlex.join([spec.module, *spec.argv()])]
        self.processes["sim"] = self.group.start_module(
            "sim",
            "services.sim",
            [
                "--world",
                self.world,
                "--mode",
                "lockstep",
                "--start-paused",
                *claim_args,
                *self.sim_args,
                *bus_args(sim_bus),
            ],
        )
        self._bus = Bus(self.peer_config())
        watcher = self._bus.liveliness_watcher(self.keys.alive("**"))
        self._wait_alive(watcher, "sim", self.keys.alive("sim"))
        if not colocated:
            for spec in self.hosts:
                self.processes[spec.host_name] = self.group.start_module(
                    spec.host_name,
                    spec.module,
                    [*spec.argv(), *bus_args(self.peer_config(self.hosts_on))],
                    machine=self.hosts_on,
                )
        for spec in self.hosts:
            self._wait_alive(
                watcher,
                spec.host_name if not colocated else "sim",
                self.keys.alive(f"host/{spec.host_name}"),
            )
        time.sleep(0.3)  # let every subscription propagate to every peer

    def start_service(self, name: str, module: str, args: Sequence[str]) -> ServiceProcess:
        """Start ``module`` as ``name`` (``processes[name]``) on this stack's bus; see :meth:`wait_alive`."""
        proc = self.group.start_module(name, module, [*args, *bus_args(self.peer_config())])
        self.processes[name] = proc
        return proc

    def start_adapter(
        self, name: str, robot: str, controllers: Sequence[str], config: str
    ) -> ServiceProcess:
        """``services.adapt`` as ``name``: ``robot``'s estimates through the gate of the packaged ``config`` to ``controllers`` (``NAME@HOST``), via their hosts."""
        from mobman.resources import config_file

        return self.start_service(
            name,
            "services.adapt",
            [
                *(a for c in controllers for a in ("--controller", c)),
                "--robot",
                robot,
                "--name",
                name,
                "--config",
                str(config_file(config)),
                "--via",
                "host",
            ],
        )

    def wait_alive(self, *names: str) -> None:
        """Wait until each service started by :meth:`start_service` shows its token ``alive/NAME``."""
        watcher = self.bus.liveliness_watcher(self.keys.alive("**"))
        for name in names:
            self._wait_alive(watcher, name, self.keys.alive(name))

    def _wait_alive(self, watcher: Any, name: str, key: str) -> None:
        deadline = time.monotonic() + self.wait_s
        proc = self.processes[name]
        while not watcher.wait_for(key, True, 0.2):
            if not proc.alive():
                raise RuntimeError(f"{name} exited during start:\n{proc.log_tail()}")
            if time.monotonic() > deadline:
                raise TimeoutError(
                    f"{name} did not come up within {self.wait_s:g} s:\n{proc.log_tail()}"
                )

    @property
    def bus(self) -> Bus:
        """The harness's session."""
        assert self._bus is not None, "start the stack first"
        return self._bus

    def check_alive(self) -> None:
        """Raise if a process has exited (with its log tail)."""
        for name, proc in self.processes.items():
            if not proc.alive():
                raise RuntimeError(f"{name} exited:\n{proc.log_tail()}")

    def close(self) -> None:
        """Close the session and stop every process (idempotent)."""
        if self._bus is not None:
            self._bus.close()
            self._bus = None
        self.group.stop()

    def __enter__(self) -> Stack:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ control
    def call_sim(
        self, verb: str, request: Message | None, reply_type: type[R], timeout_s: float = 10.0
    ) -> R:
        """A simulator control query; its typed reply (raises on an Error reply)."""
        return self.bus.call(
            self.keys.sim(verb), request or Empty(), reply_type, timeout_s=timeout_s
        )

    def call_host(
        self,
        host: str,
        verb: str,
        request: Message | None,
        reply_type: type[R],
        timeout_s: float = 10.0,
    ) -> R:
        """A host lifecycle query; its typed reply (raises on an Error reply)."""
        return self.bus.call(
            self.keys.host(host, verb), request or Empty(), reply_type, timeout_s=timeout_s
        )

    def set_parameters(self, host: str, controller: str, parameters: dict[str, Any]) -> None:
        """Set parameters of ``controller`` on ``host`` (applied at a tick boundary).

        Raises:
            RuntimeError: The host refused them (its message says why).
        """
        reply = self.call_host(
            host,
            "set_parameters",
            SetParametersRequest(name=controller, parameters=parameters),
            LifecycleReply,
        )
        if not reply.ok:
            raise RuntimeError(f"set_parameters on {controller} refused: {reply.message}")

    def set_initial_state(
        self,
        joint_positions: dict[str, float] | None = None,
        base_pose: tuple[float, float, float] | None = None,
    ) -> None:
        """Set (and apply) the simulator's initial state."""
        pose = (
            None
            if base_pose is None
            else PlanarPose(x_m=base_pose[0], y_m=base_pose[1], theta_rad=base_pose[2])
        )
        reply = self.call_sim(
            "set_initial_state",
            SetInitialStateRequest(joint_positions=joint_positions or {}, base_pose=pose),
            SimControlReply,
        )
        if not reply.ok:
            raise RuntimeError(f"set_initial_state refused: {reply.message}")

    def step(self, ticks: int, *, chunk: int = 2000) -> int:
        """Run the paused simulator for ``ticks`` ticks (in chunks); returns the next tick."""
        tick = -1
        left = ticks
        while left > 0:
            n = min(chunk, left)
            reply = self.call_sim(
                "step", StepRequest(ticks=n), SimControlReply, timeout_s=max(30.0, 0.05 * n)
            )
            if not reply.ok:
                raise RuntimeError(f"step refused: {reply.message}")
            tick = reply.tick
            left -= n
        return tick

    def publish(self, key: str, message: Message) -> None:
        """Publish one message (a reference) on ``key``."""
        pub = self._publishers.get(key)
        if pub is None:
            pub = self._publishers[key] = self.bus.publisher(key, type(message))
            time.sleep(0.1)  # let the new publisher meet its subscribers
        pub.put(message)

    def collect(self, key: str, message_type: type[M]) -> Collector[M]:
        """Start collecting every ``message_type`` on ``key``."""
        return Collector(self.bus.subscriber(key, message_type, mode="queue", depth=10**8))

    def joint_states(self, robot: str) -> Collector[JointState]:
        """Collector of ``robot``'s joint states."""
        return self.collect(self.keys.joint_states(robot), JointState)


# ---------------------------------------------------------------------- helpers shared by scenarios

TWIL_WHEELS: tuple[str, str] = WHEEL_JOINTS
WAM_JOINTS: tuple[str, ...] = ARM_JOINTS

#: Time scale s of the arm's limits while the base drives (velocity × s, acceleration × s², jerk ×
#: s³). At s = 1 (the fixed-base WAM's limits) the arm's reaction on the base made the wheels slip:
#: 0.17 rad of heading lost in one second of the Cartesian move (ground truth against odometry).
ARM_TIME_SCALE = 0.5
#: Computed-torque gains of the arm while the base drives: ω_n = 20 rad/s, critically damped.
#: The base's accelerations are disturbances the arm's fixed-base model does not see, and the
#: tracking error they leave is about disturbance / Kp: with the fixed-base defaults (25, 10) the
#: arm lagged 0.063 rad, with these 0.006 rad (measured), at 22 N·m peak on joint 2 (limit 160.6).
ARM_KP, ARM_KD = 400.0, 40.0


def arm_parameters(time_scale: float = ARM_TIME_SCALE) -> dict[str, Any]:
    """Parameters of the arm's trajectory controllers while the base drives.

    For ``joint_trajectory``/``cartesian_goal``: :data:`ARM_KP`, :data:`ARM_KD` and the WAM's limits
    time-scaled by ``time_scale`` (velocity × s, acceleration × s², jerk × s³: the same trajectory
    shapes, 1/s as long).
    """
    from mobman.control.joint_trajectory import (
        WAM_ACCELERATION_LIMITS_RAD_S2,
        WAM_JERK_LIMITS_RAD_S3,
        WAM_VELOCITY_LIMITS_RAD_S,
    )

    sc = float(time_scale)
    return {
        "kp": ARM_KP,
        "kd": ARM_KD,
        "max_velocity": tuple(float(v) * sc for v in WAM_VELOCITY_LIMITS_RAD_S),
        "max_acceleration": tuple(float(v) * sc**2 for v in WAM_ACCELERATION_LIMITS_RAD_S2),
        "max_jerk": tuple(float(v) * sc**3 for v in WAM_JERK_LIMITS_RAD_S3),
    }


def claims_for(controller: str, joints: Sequence[str]) -> dict[str, str]:
    """A claim table giving ``joints`` to ``controller``."""
    return {f"{j}/effort": controller for j in joints}


def pose_rows(messages: Sequence[Any]) -> np.ndarray:
    """BasePose messages as rows (t [s], x, y, θ, v, ω)."""
    import numpy as np

    return np.array(
        [(m.stamp_ns * 1e-9, m.x_m, m.y_m, m.theta_rad, m.v_m_s, m.omega_rad_s) for m in messages],
        dtype=float,
    ).reshape(-1, 6)


def command_rows(messages: Sequence[Any], names: Sequence[str]) -> np.ndarray:
    """JointEffortCommand messages as rows (t [s], effort per name in ``names`` order)."""
    import numpy as np

    rows = []
    for m in messages:
        where = dict(zip(m.names, m.effort))
        rows.append((m.stamp_ns * 1e-9, *(where[n] for n in names)))
    return np.array(rows, dtype=float).reshape(-1, 1 + len(names))


def status_table(messages: Sequence[Any]) -> dict[str, np.ndarray]:
    """ControllerStatus messages as columns: ``t`` [s], ``ok`` and one array per status name."""
    import numpy as np

    good = [m for m in messages if m.names]
    out: dict[str, np.ndarray] = {"t": np.array([m.stamp_ns * 1e-9 for m in good])}
    out["ok"] = np.array([m.ok for m in good], dtype=bool)
    if good:
        for i, name in enumerate(good[0].names):
            out[name] = np.array([m.values[i] for m in good])
    return out


def joint_rows(
    messages: Sequence[Any], names: Sequence[str]
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """JointState messages (one per tick, re-sent ones dropped) as (t, q, q̇, τ) arrays in ``names`` order."""
    import numpy as np

    seen: set[int] = set()
    t, q, qd, tau = [], [], [], []
    for m in messages:
        if m.tick in seen:
            continue
        seen.add(m.tick)
        idx = [m.names.index(n) for n in names]
        t.append(m.stamp_ns * 1e-9)
        q.append([m.position[i] for i in idx])
        qd.append([m.velocity[i] for i in idx])
        tau.append([m.effort[i] for i in idx])
    return (
        np.array(t),
        np.array(q).reshape(-1, len(names)),
        np.array(qd).reshape(-1, len(names)),
        np.array(tau).reshape(-1, len(names)),
    )


def write_json(path: Path, summary: dict[str, Any]) -> Path:
    """Write a summary as indented JSON."""
    import json

    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(summary, indent=2, sort_keys=False) + "\n")
    return path


__all__ = [
    "Stack",
    "HostSpec",
    "Collector",
    "twil_host",
    "wam_host",
    "claims_for",
    "pose_rows",
    "command_rows",
    "status_table",
    "joint_rows",
    "write_json",
    "TWIL_WHEELS",
    "WAM_JOINTS",
    "arm_parameters",
    "ARM_TIME_SCALE",
    "ARM_KP",
    "ARM_KD",
    "PLACEMENTS",
    "default_placement",
    "set_default_placement",
]
