"""The adaptive loop (thesis Fig. 75): identified K5...K8 into the active base controller.

``python -m services.adapt --controller twil_backstepping[@twil_ctrl] [--robot twil]
[--config config/adapt.yaml] [--set KEY=VALUE ...] [--via auto|supervisor|host] [bus options]``

* Subscribes to ``<prefix>/ident/<robot>/estimate`` (ParameterEstimate of ``services.ident``,
  queue mode: every estimate is judged, in order).
* Judges each with :class:`mobman.ident.adaptation.AdaptationGate` (converged flag, covariance
  below a threshold, estimates stable over the last N estimates, change worth a push; thresholds
  in the ``adapt`` table of ``--config``, overridable with ``--set``).
* When the gate opens: ``set_parameters`` (``SetParametersRequest{name, parameters: {k5..k8}}``
  → ``LifecycleReply``) of the controller, which the host applies at its next tick boundary.
  Route (``--via auto``, the default): the supervisor's ``<prefix>/supervisor/set_parameters``
  when a supervisor is alive (token ``<prefix>/alive/supervisor``) and answers; otherwise, or if
  it does not answer, the controller host's ``<prefix>/host/<host>/set_parameters`` directly.
* Publishes an ActivityEvent on ``<prefix>/activity/adapt`` for every push: kind ``adapt``
  (accepted; details ``via``, ``k5``…``k8``, ``estimate_tick``, ``reply``) or ``adapt_failed``
  (refused or unanswered; details ``via``, ``error``). ``tick``/``stamp_ns`` are those of the
  estimate that opened the gate; the host's reply message names the tick it applies from.
* Query ``<prefix>/adapt/stats`` (Empty → ControllerStatus, ``controller="adapt"``; names
  offered, passed, pushed, failed, last_push_tick, and the gate's last reason as ``reason_<r>``
  counts). Liveliness token ``<prefix>/alive/adapt``.

The controller keeps whatever it was configured with until the first push; only the gated
parameters change (``wheel_radius_m``, gains … are left alone).
"""

from __future__ import annotations

import logging
import threading
from collections import Counter
from pathlib import Path

import typer

from mobman.bus import Bus, Keys, answer
from mobman.errors import BusError, MobmanError
from mobman.ident.adaptation import AdaptationGate, AdaptConfig, controller_parameters
from mobman.msgs import (
    ActivityEvent,
    ControllerStatus,
    Empty,
    LifecycleReply,
    ParameterEstimate,
    SetParametersRequest,
)
from mobman.resources import config_file
from mobman.runtime.service import (
    BusOptions,
    setup_logging,
    stop_event_on_signals,
    with_bus_options,
)

log = logging.getLogger("mobman.adapt")

DEFAULT_CONFIG = config_file("adapt.yaml")
DEFAULT_HOST = "twil_ctrl"
VIAS = ("auto", "supervisor", "host")


def load_adapt_config(
    path: str | Path | None = None, overrides: dict[str, object] | None = None
) -> AdaptConfig:
    """The ``adapt`` table of ``path`` (default config/adapt.yaml), then dotted ``overrides``.

    Raises:
        ConfigError: A bad key or value.
    """
    from mobman.runtime.config import load_config

    return load_config(
        AdaptConfig,
        path if path is not None else DEFAULT_CONFIG,
        section="adapt",
        overrides=overrides,
    )


def parse_target(spec: str) -> tuple[str, str]:
    """``CONTROLLER[@HOST]`` → (controller, host); the host defaults to ``twil_ctrl``."""
    controller, _, host = spec.partition("@")
    if not controller:
        raise MobmanError(
            f"bad controller {spec!r}",
            hint="give CONTROLLER or CONTROLLER@HOST, e.g. twil_backstepping@twil_ctrl",
        )
    return controller, host or DEFAULT_HOST


class AdaptService:
    """The loop of the adaptive service.

    Args:
        bus: An open bus (not closed by the service).
        gate: The adaptation gate.
        controller: Controller whose parameters to set.
        host: Controller host running it.
        robot: Robot whose estimates to read.
        via: ``auto`` (supervisor if alive, else host), ``supervisor`` or ``host``.
        timeout_s: Query timeout [s].
        also: More (controller, host) targets that get the same parameters on every push, in
            order after the first (#18: the identified payload into the arm's computed torque
            and the base's scheduled K(q_arm)). The gate counts a push only when every target
            accepted it.
        name: The service's name in its keys (``activity/<name>``, ``<name>/stats``,
            ``alive/<name>``): two gates on one bus need two names (#18: the payload's and the
            chassis's).
    """

    def __init__(
        self,
        bus: Bus,
        gate: AdaptationGate,
        controller: str,
        host: str = DEFAULT_HOST,
        robot: str = "twil",
        via: str = "auto",
        timeout_s: float = 5.0,
        also: tuple[tuple[str, str], ...] = (),
        name: str = "adapt",
    ) -> None:
        if via not in VIAS:
            raise MobmanError(f"via {via!r}", hint="use auto, supervisor or host")
        self.bus, self.gate, self.controller, self.host, self.robot = (
            bus,
            gate,
            controller,
            host,
            robot,
        )
        self.via, self.timeout_s = via, timeout_s
        #: Every (controller, host) pushed to, the first one first.
        self.targets: tuple[tuple[str, str], ...] = ((controller, host), *also)
        self.keys = keys = Keys(bus.prefix)
        self._estimates = bus.subscriber(
            keys.estimate(robot), ParameterEstimate, mode="queue", depth=100_000
        )
        self.name = name
        self._activity = bus.publisher(keys.activity(name), ActivityEvent, express=False)
        self._stats_q = bus.queryable(bus.key(name, "stats"), Empty)
        self._supervisor = bus.liveliness_watcher(keys.alive("supervisor"))
        self._token = bus.liveliness_token(keys.alive(name))
        self.counts: Counter[str] = Counter()
        self.reasons: Counter[str] = Counter()
        self.last_push_tick = -1
        self._seq = 0

    # ------------------------------------------------------------------ pushing
    def _routes(self, host_name: str) -> list[tuple[str, str]]:
        supervisor = ("supervisor", self.keys.supervisor("set_parameters"))
        host = ("host", self.keys.host(host_name, "set_parameters"))
        if self.via == "supervisor":
            return [supervisor]
        if self.via == "host":
            return [host]
        return (
            [supervisor, host]
            if self.keys.alive("supervisor") in self._supervisor.alive
            else [host]
        )

    def _send(
        self, parameters: dict[str, float], controller: str, host: str
    ) -> tuple[str, LifecycleReply | None, str]:
        request = SetParametersRequest(
            name=controller, parameters=controller_parameters(parameters)
        )
        error = ""
        via = ""
        for via, key in self._routes(host):
            try:
                reply = self.bus.call(key, request, LifecycleReply, timeout_s=self.timeout_s)
            except BusError as exc:  # no answer (QueryTimeout) or an Error reply (RemoteError)
                error = exc.message
                log.warning("set_parameters via %s failed: %s", via, error)
                continue
            if reply.ok:
                return via, reply, ""
            error = reply.message
        return via, None, error

    def _event(
        self, kind: str, message: str, estimate: ParameterEstimate, details: dict[str, str]
    ) -> None:
        self._seq += 1
        self._activity.put(
            ActivityEvent(
                seq=self._seq,
                source="adapt",
                kind=kind,
                message=message,
                tick=estimate.tick,
                stamp_ns=estimate.stamp_ns,
                details=details,
            )
        )

    def handle(self, estimate: ParameterEstimate) -> None:
        """Judge one estimate; push when the gate opens."""
        self.counts["offered"] += 1
        decision = self.gate.offer(
            estimate.names, estimate.values, estimate.covariance, estimate.converged
        )
        self.reasons[decision.reason] += 1
        if decision.reason in ("ok", "no_change"):
            self.counts["passed"] += 1
        if not decision.push:
            return
        values = {k.lower(): f"{v:.12g}" for k, v in decision.parameters.items()}
        accepted = True
        for controller, host in self.targets:
            via, reply, error = self._send(decision.parameters, controller, host)
            if reply is None:
                accepted = False
                self.counts["failed"] += 1
                self._event(
                    "adapt_failed",
                    f"set_parameters of '{controller}' failed: {error}",
                    estimate,
                    {"via": via, "controller": controller, "error": error[:1000], **values},
                )
                continue
            log.info("pushed %s to %s via %s: %s", values, controller, via, reply.message)
            self._event(
                "adapt",
                f"{controller}: {', '.join(f'{k}={v}' for k, v in values.items())} ({reply.message})",
                estimate,
                {
                    "via": via,
                    "controller": controller,
                    "estimate_tick": str(estimate.tick),
                    "reply": reply.message[:1000],
                    **values,
                },
            )
        if not accepted:
            return
        self.gate.pushed(decision.parameters)
        self.counts["pushed"] += 1
        self.last_push_tick = estimate.tick

    def stats(self) -> ControllerStatus:
        """Counters as a ControllerStatus."""
        counts: dict[str, float] = {
            k: float(self.counts.get(k, 0)) for k in ("offered", "passed", "pushed", "failed")
        }
        counts["last_push_tick"] = float(self.last_push_tick)
        counts.update({f"reason_{k}": float(v) for k, v in sorted(self.reasons.items())})
        return ControllerStatus(
            controller="adapt",
            tick=max(self.last_push_tick, -1),
            stamp_ns=0,
            ok=self.counts.get("failed", 0) == 0,
            names=tuple(counts),
            values=tuple(counts.values()),
        )

    def run(self, stop: threading.Event) -> None:
        """Judge estimates and answer stats until ``stop`` is set."""
        log.info(
            "adapting %s@%s from %s estimates (via %s): %s",
            self.controller,
            self.host,
            self.robot,
            self.via,
            self.gate.config,
        )
        while not stop.is_set():
            received = self._estimates.recv(0.05)
            if received is not None:
                try:
                    self.handle(received.message)
                except Exception:
                    self.counts["errors"] += 1
                    log.exception("estimate at tick %s failed", received.message.tick)
            while (incoming := self._stats_q.recv(0.0)) is not None:
                answer(incoming, lambda _: self.stats())


@with_bus_options
def run(
    controller: list[str] = typer.Option(
        ["twil_backstepping"],
        "--controller",
        "--adapt",
        help="CONTROLLER[@HOST] to adapt (host default twil_ctrl); repeat for more targets of "
        "the same parameters (e.g. the payload into wam_trajectory@wam_ctrl and "
        "twil_backstepping@twil_ctrl).",
    ),
    robot: str = typer.Option("twil", "--robot", help="Robot whose estimates to use."),
    config: Path = typer.Option(
        DEFAULT_CONFIG, "--config", help="YAML/TOML with an 'adapt' table (AdaptConfig)."
    ),
    override: list[str] | None = typer.Option(
        None, "--set", help="Override a gate threshold, KEY=VALUE (repeatable)."
    ),
    via: str = typer.Option(
        "auto", "--via", help="auto (supervisor if alive, else host), supervisor or host."
    ),
    timeout: float = typer.Option(
        5.0, "--timeout", help="set_parameters query timeout in seconds."
    ),
    service_name: str = typer.Option(
        "adapt", "--name", help="Name in the keys (activity/NAME, NAME/stats, alive/NAME)."
    ),
    *,
    bus_options: BusOptions,
    log_level: str = typer.Option("INFO", "--log-level", help="Logging level."),
) -> None:
    """Push identified K5...K8 into the base controller when the estimates are trustworthy (thesis Fig. 75)."""
    from mobman.runtime.config import parse_override

    setup_logging("adapt", log_level)
    try:
        targets = [parse_target(c) for c in controller]
        name, host = targets[0]
        gate = AdaptationGate(
            load_adapt_config(config, dict(parse_override(o) for o in (override or ())))
        )
        cfg = bus_options.config()
        if via not in VIAS:
            raise MobmanError(f"--via {via!r}", hint="use auto, supervisor or host")
    except MobmanError as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(2) from None
    stop = stop_event_on_signals()
    with Bus(cfg) as bus:
        AdaptService(
            bus, gate, name, host, robot, via, timeout, tuple(targets[1:]), service_name
        ).run(stop)


cli_app = typer.Typer(
    add_completion=False, help="The adaptive loop: identified K's into the base controller."
)
cli_app.command()(run)

__all__ = ["AdaptService", "load_adapt_config", "parse_target", "run", "cli_app", "VIAS"]
