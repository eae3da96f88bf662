"""Key expressions of the stack, all under a prefix namespace (see schemas/README.md)."""

from __future__ import annotations

from dataclasses import dataclass

#: The chunk under the prefix holding one liveliness token per typed publisher (no ``@``: chunks
#: starting with ``@`` are reserved by Zenoh and match no wildcard).
PUBLISHER_TOKENS = "_pub"


@dataclass(frozen=True)
class PublisherToken:
    """What a publisher's liveliness token says: who publishes what, where.

    Attributes:
        session: Zenoh id of the publishing session (hex).
        schema: Schema name of the messages (``mobman.JointState``).
        key: The publisher's key under the prefix (``twil/joint_states``).
    """

    session: str
    schema: str
    key: str


@dataclass(frozen=True)
class Keys:
    """Builds every key expression of one stack.

    Args:
        prefix: The stack's namespace (``mobman`` by default).
    """

    prefix: str = "mobman"

    def _k(self, *parts: str) -> str:
        return "/".join((self.prefix, *parts))

    # data plane
    def joint_states(self, robot: str) -> str:
        """JointState of ``robot`` every tick."""
        return self._k(robot, "joint_states")

    def effort_command(self, robot: str, controller: str = "*") -> str:
        """JointEffortCommand of ``controller`` for ``robot`` (``*`` for all)."""
        return self._k(robot, "effort_command", controller)

    def reference(self, robot: str, controller: str) -> str:
        """Controller-specific reference (goal, accelerations, joint targets)."""
        return self._k(robot, controller, "reference")

    def status(self, robot: str, controller: str = "*") -> str:
        """ControllerStatus of a controller."""
        return self._k(robot, controller, "status")

    def ground_truth(self, robot: str) -> str:
        """BasePose from the simulator."""
        return self._k(robot, "ground_truth")

    def base_state(self, robot: str) -> str:
        """BaseState (6-DOF ground truth) from the simulator, when ``publish_base_state`` is on."""
        return self._k(robot, "base_state")

    def odometry(self, robot: str) -> str:
        """BasePose estimated from the wheels."""
        return self._k(robot, "odometry")

    def clock(self) -> str:
        """Simulation Clock."""
        return self._k("sim", "clock")

    def sim(self, verb: str) -> str:
        """Simulator control queries (pause, resume, step, claims, stats …)."""
        return self._k("sim", verb)

    def estimate(self, robot: str) -> str:
        """ParameterEstimate from the identification service."""
        return self._k("ident", robot, "estimate")

    def ident(self, verb: str) -> str:
        """Identification-service queries (estimate, stats, reset)."""
        return self._k("ident", verb)

    def player(self, verb: str) -> str:
        """Bag-player controls (pause, resume, seek …) and its ``clock``."""
        return self._k("player", verb)

    def supervisor(self, verb: str) -> str:
        """Supervisor queries (list_controllers, switch …)."""
        return self._k("supervisor", verb)

    def host(self, host: str, verb: str) -> str:
        """Controller-host lifecycle queries."""
        return self._k("host", host, verb)

    def activity(self, source: str = "*") -> str:
        """ActivityEvent stream of a service."""
        return self._k("activity", source)

    def alive(self, service: str = "*") -> str:
        """Liveliness token of a service."""
        return self._k("alive", service)

    def publisher_token(self, session: str, schema: str, key: str) -> str:
        """Liveliness token of a typed publisher: ``<prefix>/_pub/<session>/<schema>/<key>``.

        ``key`` under the prefix, ``session`` the Zenoh id of the publishing session.
        """
        return self._k(PUBLISHER_TOKENS, session, schema, key)

    def publisher_tokens(self) -> str:
        """Every publisher token of this stack."""
        return self._k(PUBLISHER_TOKENS, "**")

    def parse_publisher_token(self, token_key: str) -> PublisherToken | None:
        """The :class:`PublisherToken` a token key names, or None if it is not one of this prefix."""
        head = self._k(PUBLISHER_TOKENS, "")
        if not token_key.startswith(head):
            return None
        parts = token_key[len(head) :].split("/", 2)
        if len(parts) != 3 or not all(parts):
            return None
        return PublisherToken(session=parts[0], schema=parts[1], key=parts[2])

    def all(self) -> str:
        """Every key of this stack."""
        return self._k("**")
