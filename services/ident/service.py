"""The identification service (thesis 3.2.5, Fig. 49): joint states in, ParameterEstimate out.

``python -m services.ident [--robot twil] [--urdf twil.urdf]
[--decimation N] [--config adapt.yaml] [bus options]``

``python -m services.ident --estimator payload --robot wam [--decimation N] [bus options]``
identifies a payload at the WAM's tool instead (:class:`mobman.ident.payload.PayloadIdentifier`:
estimate names ``payload_mass_kg``, ``payload_com_{x,y,z}_in_tool_m``; the arm's base must be
still). With ``--base-state ROBOT`` (``twil`` on ``twil_wam``) it identifies on a moving base: it
also reads ``<prefix>/ROBOT/base_state`` (the simulator's ``publish_base_state``) and pairs each
arm state with the chassis's motion of its tick (:mod:`mobman.models.floating_base`).

``python -m services.ident --estimator base [--decimation N] [bus options]`` identifies the
base's inertial parameters while the arm moves, on ``twil_wam`` (#18:
:class:`mobman.ident.base_inertia.BaseInertiaIdentifier`: estimate names ``chassis_mass_kg``,
``chassis_inertia_kgm2`` and the payload's; it reads ``twil``'s and ``wam``'s joint states and
publishes on ``ident/twil/estimate``).

(``--config``: the ``ident.convergence`` table sets the convergence test, see
:class:`mobman.ident.estimator.ConvergenceConfig`; used by the adaptive loop, ``services/adapt``.)

* Subscribes to ``<prefix>/<robot>/joint_states`` in **queue** mode (every sample is one
  difference quotient: a dropped one is a gap, counted by the identifier).
* Runs :class:`mobman.ident.estimator.TwilIdentifier` (r and b from the URDF) on every state,
  in arrival order, in the service's one loop thread.
* Publishes a :class:`~mobman.msgs.ParameterEstimate` on ``<prefix>/ident/<robot>/estimate``
  every ``decimation`` accepted new ticks (``covariance`` = diag(sigma^2 P), see
  :mod:`mobman.ident.rls`).
* Liveliness token ``<prefix>/alive/ident``.
* Queries ``<prefix>/ident/<verb>`` (request :class:`~mobman.msgs.Empty`), answered in the loop
  thread between samples (within :data:`IDLE_POLL_S`):

  | verb | reply |
  |---|---|
  | ``estimate`` | ParameterEstimate now (flags not cleared) |
  | ``stats`` | ControllerStatus with ``controller="ident"``: names = counters (states, samples, rejected, updates_linear, updates_angular, each guard flag, published, dropped, errors), values = counts |
  | ``reset`` | ControllerStatus (counters after the reset): estimates back to the initial values, P to P0 |

Never dies on bad input: malformed payloads are rejected by the bus (counted), bad samples by the
identifier's guards (counted and flagged), and any exception of one sample is logged and counted
(``errors``).
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import typer

from mobman.bus import Bus, Keys
from mobman.errors import MobmanError
from mobman.ident.estimator import ConvergenceConfig, GuardConfig, TwilIdentifier
from mobman.msgs import BaseState, ControllerStatus, Empty, JointState, ParameterEstimate
from mobman.resources import robot_file, robot_path
from mobman.runtime.component import ComponentBase, Query, run_component
from mobman.runtime.service import BusOptions, with_bus_options

log = logging.getLogger("mobman.ident")

DEFAULT_URDF = robot_file("twil.urdf")
VERBS = ("estimate", "stats", "reset")
#: When no state is waiting, the loop sleeps this long before looking again [s]. Estimates (every
#: ``decimation`` ticks) and query replies wait at most this long; each wake-up costs more than the
#: states it finds at 1 kHz (twil_wam lockstep, CPU per simulated tick of the loop thread: 86 µs
#: at 5 ms, 57 µs at 20 ms, 43 µs at 50 ms), so 20 ms.
IDLE_POLL_S = 0.02


ESTIMATORS = ("twil", "payload", "base")
#: The second robot the ``base`` estimator reads (``update_arm``).
ARM_ROBOT = "wam"


def make_base_inertia_identifier(**kwargs: object) -> Any:
    """The base-inertia identifier the service runs with ``--estimator base``.

    The known robot: the whole-body model of ``robots/twil_wam.urdf``.
    """
    from mobman.ident.base_inertia import BaseInertiaIdentifier

    return BaseInertiaIdentifier(**kwargs)  # type: ignore[arg-type]


def make_payload_identifier(floating_base: bool = False, **kwargs: object) -> Any:
    """The payload identifier the service runs with ``--estimator payload``.

    The known arm: Pinocchio's model of ``robots/wam.urdf``; with ``floating_base``, the arm rows
    of ``robots/twil_wam.urdf`` on a free-flyer root (it then needs the base's states).
    """
    from mobman.ident.payload import PayloadIdentifier

    if floating_base:
        from mobman.models.floating_base import FloatingBaseArm

        kwargs["floating_base"] = FloatingBaseArm()
    return PayloadIdentifier(**kwargs)  # type: ignore[arg-type]


def make_identifier(
    urdf: str | Path = DEFAULT_URDF, arm_q: list[float] | None = None, **kwargs: object
) -> TwilIdentifier:
    """The identifier the service runs (r, b from ``urdf``); offline tools use the same one."""
    from mobman.models.twil import twil_parameters_from_urdf

    return TwilIdentifier.from_parameters(twil_parameters_from_urdf(urdf, arm_q), **kwargs)  # type: ignore[arg-type]


def convergence_config(path: str | Path | None) -> ConvergenceConfig:
    """The convergence test of the ``ident.convergence`` table of ``path`` (defaults without a file).

    Raises:
        ConfigError: A bad key or value.
    """
    from mobman.runtime.config import build, read_file

    if path is None:
        return ConvergenceConfig()
    table = read_file(path).get("ident", {}).get("convergence", {})
    if "scale_floor" in table:
        table = {**table, "scale_floor": tuple(table["scale_floor"])}
    return build(ConvergenceConfig, table, prefix="ident.convergence.", source=str(path))


class IdentService(ComponentBase):
    """The loop of the identification service.

    Args:
        bus: An open bus (not closed by the service).
        identifier: The estimator (:class:`TwilIdentifier` or
            :class:`mobman.ident.payload.PayloadIdentifier`: ``update``, ``estimate``, ``stats``,
            ``reset``, ``last_tick``, ``last_stamp_ns``).
        robot: Robot whose joint states to read.
        decimation: Publish an estimate every this many new ticks.
        name: The service's name in its keys (``<name>/<verb>``, ``alive/<name>``): two
            identifiers on one bus need two names (#18: the payload's and the base's).
    """

    name = "ident"

    def __init__(
        self,
        bus: Bus,
        identifier: Any,
        robot: str = "twil",
        decimation: int = 100,
        name: str = "ident",
        base_state_robot: str | None = None,
    ) -> None:
        if decimation < 1:
            raise MobmanError(f"decimation {decimation} < 1", hint="publish every N >= 1 ticks")
        self.bus = bus
        self.identifier = identifier
        self.robot = robot
        self.decimation = decimation
        keys = Keys(bus.prefix)
        self._states = bus.subscriber(
            keys.joint_states(robot), JointState, mode="queue", depth=100_000
        )
        #: The arm's states for an identifier of the whole robot (one with ``update_arm``).
        self._arm_states = (
            bus.subscriber(keys.joint_states(ARM_ROBOT), JointState, mode="queue", depth=100_000)
            if hasattr(identifier, "update_arm")
            else None
        )
        #: The chassis's 6-DOF states for an identifier on a moving base (one with ``update_base``).
        self._base_states = (
            bus.subscriber(
                keys.base_state(base_state_robot), BaseState, mode="queue", depth=100_000
            )
            if base_state_robot is not None
            else None
        )
        if self._base_states is not None and getattr(identifier, "floating_base", None) is None:
            raise MobmanError(
                f"{type(identifier).__name__} has no floating base to read base states with",
                hint="--base-state goes with --estimator payload "
                "(make_payload_identifier(floating_base=True))",
            )
        self._pub = bus.publisher(keys.estimate(robot), ParameterEstimate, express=False)
        self.name = name
        self.open_queries(bus, lambda verb: bus.key(name, verb))
        self._token = bus.liveliness_token(keys.alive(name))
        self.published = 0
        self.errors = 0
        self._since_publish = 0

    def _estimate(self, clear_flags: bool = True) -> ParameterEstimate:
        return ParameterEstimate(robot=self.robot, **self.identifier.estimate(clear_flags))

    def stats(self) -> ControllerStatus:
        """The counters as a ControllerStatus (names = counter names)."""
        counts = self.identifier.stats()
        counts.update(published=self.published, dropped=self._states.dropped, errors=self.errors)
        if self._base_states is not None:
            counts["dropped_base_states"] = self._base_states.dropped
        return ControllerStatus(
            controller="ident",
            tick=max(self.identifier.last_tick, -1),
            stamp_ns=self.identifier.last_stamp_ns,
            ok=self.errors == 0,
            names=tuple(counts),
            values=tuple(float(v) for v in counts.values()),
        )

    def _reset(self) -> ControllerStatus:
        self.identifier.reset()
        self._since_publish = 0
        log.info("estimates reset")
        return self.stats()

    def handle(self, state: JointState) -> None:
        """Feed one state; publish every ``decimation`` ticks that advanced the chain."""
        self._feed(self.identifier.update, state, "sample")

    def handle_base(self, state: BaseState) -> None:
        """Feed one base state: it may complete the waiting joint states of its tick."""
        self._feed(self.identifier.update_base, state, "base state")

    def _feed(self, update: Callable[[Any], Any], state: Any, what: str) -> None:
        before = self.identifier.last_tick
        try:
            update(state)
        except Exception:
            self.errors += 1
            log.exception("%s at tick %s failed", what, getattr(state, "tick", "?"))
            return
        # the ticks the chain advanced by (a base state can complete several waiting ones); a
        # chain that restarted lower (after a reset) counts as one
        after = self.identifier.last_tick
        advanced = after - before if after > before else int(after != before)
        self._since_publish += advanced
        if advanced and self._since_publish >= self.decimation:
            self._since_publish = 0
            self._pub.put(self._estimate())
            self.published += 1

    def queries(self) -> Sequence[Query[Any]]:
        """``estimate``, ``stats`` and ``reset``: loop queries, answered between two batches of states."""
        handlers: dict[str, Callable[[Empty], Any]] = {
            "estimate": lambda _: self._estimate(clear_flags=False),
            "stats": lambda _: self.stats(),
            "reset": lambda _: self._reset(),
        }
        return tuple(Query(verb, Empty, handlers[verb], runs_in="loop") for verb in VERBS)

    def run(self, stop: threading.Event) -> None:
        """Process states and queries until ``stop`` is set."""
        log.info(
            "identifying %s on prefix %s (publish every %d ticks)",
            self.robot,
            self.bus.prefix,
            self.decimation,
        )
        while not stop.is_set():
            # drain in batches and sleep when caught up: the estimate is not needed within the
            # tick, and a consumer that never blocks on the channel is never woken per message
            handled = 0
            arm = self._arm_states
            while arm is not None and handled < 1000 and (got := arm.poll()) is not None:
                try:
                    self.identifier.update_arm(got.message)
                except Exception:
                    self.errors += 1
                    log.exception("arm state failed")
                handled += 1
            bases = self._base_states
            while bases is not None and handled < 1000 and (base := bases.poll()) is not None:
                self.handle_base(base.message)
                handled += 1
            while handled < 2000 and (received := self._states.poll()) is not None:
                self.handle(received.message)
                handled += 1
            assert self.dispatch is not None
            self.dispatch.poll()
            if handled == 0:
                stop.wait(IDLE_POLL_S)
        log.info("ident stopped: %s", dict(zip(self.stats().names, self.stats().values)))


@with_bus_options
def run(
    robot: str | None = typer.Option(
        None,
        "--robot",
        help="Robot whose joint_states to identify (default twil, wam for payload).",
    ),
    estimator: str = typer.Option(
        "twil",
        "--estimator",
        help="twil (K5...K8 of the base), payload (a payload at the WAM's tool) or base "
        "(the chassis's mass and yaw inertia and the payload, on twil_wam with the arm moving).",
    ),
    urdf: Path = typer.Option(
        DEFAULT_URDF,
        "--urdf",
        help="URDF giving the wheel radius and track (path or packaged name).",
    ),
    decimation: int = typer.Option(100, "--decimation", help="Publish an estimate every N ticks."),
    forgetting: float = typer.Option(
        1.0, "--forgetting", help="RLS forgetting factor lambda (1 = thesis)."
    ),
    p0: float = typer.Option(1e6, "--p0", help="Initial P = p0 I."),
    min_phi_norm: float = typer.Option(
        GuardConfig.min_phi_norm, "--min-phi-norm", help="Excitation threshold on |phi|."
    ),
    config: Path | None = typer.Option(
        None,
        "--config",
        help="YAML/TOML with an 'ident.convergence' table (ConvergenceConfig), e.g. config/adapt.yaml.",
    ),
    service_name: str = typer.Option(
        "ident", "--name", help="Name in the keys (NAME/<verb>, alive/NAME)."
    ),
    base_state: str | None = typer.Option(
        None,
        "--base-state",
        help="Payload on a moving base: also read ROBOT/base_state (the simulator's "
        "publish_base_state), e.g. twil on twil_wam.",
    ),
    *,
    bus_options: BusOptions,
    log_level: str = typer.Option("INFO", "--log-level", help="Logging level."),
) -> None:
    """Identify the Twil's K5...K8 on line by recursive least squares (thesis 3.2.5)."""

    def prepare() -> tuple[Any, Callable[[Bus], IdentService]]:
        if estimator not in ESTIMATORS:
            raise MobmanError(
                f"unknown estimator {estimator!r}",
                hint="use --estimator " + " or ".join(ESTIMATORS),
            )
        if base_state is not None and estimator != "payload":
            raise MobmanError(
                f"--base-state with --estimator {estimator}",
                hint="--base-state goes with --estimator payload",
            )
        if estimator == "payload":
            identifier: Any = make_payload_identifier(
                floating_base=base_state is not None, forgetting=forgetting
            )
        elif estimator == "base":
            identifier = make_base_inertia_identifier(forgetting=forgetting)
        else:
            identifier = make_identifier(
                robot_path(urdf),
                None,
                p0=p0,
                forgetting=forgetting,
                guards=GuardConfig(min_phi_norm=min_phi_norm),
                convergence=convergence_config(config),
            )
        name = robot or ("wam" if estimator == "payload" else "twil")
        return bus_options.config(), lambda bus: IdentService(
            bus, identifier, name, decimation, service_name, base_state
        )

    run_component("ident", prepare, log_level=log_level)


cli_app = typer.Typer(add_completion=False, help="The identification service.")
cli_app.command()(run)

__all__ = [
    "IdentService",
    "make_identifier",
    "make_payload_identifier",
    "make_base_inertia_identifier",
    "ESTIMATORS",
    "convergence_config",
    "run",
    "cli_app",
    "VERBS",
]
