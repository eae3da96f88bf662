"""The supervisor's registry and the validation of a switch (pure Python, no I/O).

The registry mirrors what the hosts and the simulator report: every controller's
:class:`ControllerState` as its host last reported it (``dead`` once the host's liveliness token
is gone), the simulator's claim table (command interface → owner) and its interfaces.
:func:`plan_switch` turns a :class:`SwitchRequest` into a :class:`SwitchPlan` (or refuses it):

* every name must be known; an incoming controller must be ``inactive`` (or ``active`` on its
  host without owning its interfaces: it only needs the claims), on a live host, and need only
  interfaces the hardware has; an outgoing one must be active (or own claims);
* STRICT refuses the request if any entry is invalid; BEST_EFFORT drops the invalid entries and
  says why;
* a **conflict** refuses the request whatever the strictness: an interface wanted by an incoming
  controller that is held by a controller not being deactivated, or wanted by two incoming ones.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field

from mobman.errors import ErrorCode, SwitchRejected
from mobman.msgs import ControllerState, DroppedController, HardwareInterface, SwitchRequest


@dataclass
class HostInfo:
    """A controller host as the supervisor knows it."""

    name: str
    robot: str = ""
    alive: bool = False
    types: tuple[str, ...] = ()


@dataclass
class Registry:
    """Controllers, hosts, claim table and hardware interfaces."""

    controllers: dict[str, ControllerState] = field(default_factory=dict)
    hosts: dict[str, HostInfo] = field(default_factory=dict)
    claims: dict[str, str] = field(default_factory=dict)
    claims_tick: int = -1
    command_interfaces: tuple[HardwareInterface, ...] = ()
    state_interfaces: tuple[HardwareInterface, ...] = ()

    # ------------------------------------------------------------------ views
    def claimed_by(self, name: str) -> tuple[str, ...]:
        """Interfaces ``name`` owns in the simulator's table (sorted)."""
        return tuple(sorted(i for i, o in self.claims.items() if o == name))

    def owns_all(self, name: str) -> bool:
        """Whether ``name`` owns every interface it requires (and at least one)."""
        c = self.controllers.get(name)
        if c is None:
            return False
        mine = set(self.claimed_by(name))
        return bool(c.required_command_interfaces) and set(c.required_command_interfaces) <= mine

    def view(self, name: str) -> ControllerState:
        """A controller's state with ``claimed_interfaces`` from the claim table."""
        c = self.controllers[name]
        return _replace(c, claimed_interfaces=self.claimed_by(name))

    def views(self) -> tuple[ControllerState, ...]:
        """Every controller (sorted by name)."""
        return tuple(self.view(n) for n in sorted(self.controllers))

    def known_names(self) -> str:
        """``a, b, c`` or ``none``."""
        return ", ".join(sorted(self.controllers)) or "none"

    def interface_names(self) -> frozenset[str]:
        """Names of the hardware's command interfaces (empty if unknown yet)."""
        return frozenset(i.name for i in self.command_interfaces)

    def hardware_interfaces(
        self,
    ) -> tuple[tuple[HardwareInterface, ...], tuple[HardwareInterface, ...]]:
        """Command interfaces with their current owners, and state interfaces."""
        commands = tuple(
            HardwareInterface(
                name=i.name,
                robot=i.robot,
                kind=i.kind,
                owner=self.claims.get(i.name, ""),
                limit=i.limit,
            )
            for i in self.command_interfaces
        )
        return commands, self.state_interfaces

    # ------------------------------------------------------------------ updates
    def set_host_controllers(self, host: str, states: Iterable[ControllerState]) -> None:
        """Replace the controllers of ``host`` with what it reported."""
        for name in [n for n, c in self.controllers.items() if c.host == host]:
            del self.controllers[name]
        for s in states:
            if s.state != "finalized":
                self.controllers[s.name] = s

    def update(self, state: ControllerState) -> None:
        """Apply one controller state a host reported (finalized = forgotten)."""
        if state.state == "finalized":
            self.controllers.pop(state.name, None)
        else:
            self.controllers[state.name] = state

    def mark_host_dead(self, host: str) -> list[str]:
        """Mark every controller of ``host`` dead; returns their names."""
        info = self.hosts.setdefault(host, HostInfo(host))
        info.alive = False
        dead = []
        for name, c in self.controllers.items():
            if c.host == host and c.state != "dead":
                self.controllers[name] = _replace(
                    c, state="dead", last_error=f"host {host} is gone (liveliness lost)"
                )
                dead.append(name)
        return sorted(dead)


def _replace(controller: ControllerState, **changes: object) -> ControllerState:
    import msgspec

    return msgspec.structs.replace(controller, **changes)


@dataclass
class SwitchPlan:
    """What a validated switch does.

    Attributes:
        activate: Incoming controllers to activate on their hosts (prepare).
        claim_only: Incoming controllers already active on their hosts (they only get claims).
        deactivate: Outgoing controllers to deactivate on their hosts (after the commit).
        release_only: Outgoing controllers that only lose their claims (dead hosts).
        dropped: Entries left out (BEST_EFFORT) and why.
        claims: The claim table to commit.
    """

    activate: list[str]
    claim_only: list[str]
    deactivate: list[str]
    release_only: list[str]
    dropped: list[DroppedController]
    claims: dict[str, str]

    @property
    def incoming(self) -> list[str]:
        """Every controller that gets claims."""
        return self.activate + self.claim_only

    @property
    def outgoing(self) -> list[str]:
        """Every controller that loses its claims / is deactivated."""
        return self.deactivate + self.release_only

    @property
    def empty(self) -> bool:
        """Nothing to do."""
        return not (self.activate or self.claim_only or self.deactivate or self.release_only)


def _check_incoming(reg: Registry, name: str) -> tuple[str, str]:
    """('activate'|'claim_only', '') or ('', reason)."""
    c = reg.controllers.get(name)
    if c is None:
        return "", f"unknown controller '{name}' (known: {reg.known_names()})"
    host = reg.hosts.get(c.host)
    if c.state == "dead" or (host is not None and not host.alive):
        return "", f"'{name}' is dead: its host {c.host} is gone"
    if c.state == "unconfigured":
        return "", f"'{name}' is unconfigured: configure it first"
    if not c.required_command_interfaces:
        return "", f"'{name}' requires no command interface"
    known = reg.interface_names()
    if known:
        missing = [i for i in c.required_command_interfaces if i not in known]
        if missing:
            return "", f"'{name}' requires {', '.join(missing)}, which the hardware does not have"
    if c.state == "active":
        if reg.owns_all(name):
            return "", f"'{name}' is already active"
        return "claim_only", ""
    if c.state != "inactive":
        return "", f"'{name}' is {c.state}, not inactive"
    return "activate", ""


def _check_outgoing(reg: Registry, name: str) -> tuple[str, str]:
    """('deactivate'|'release_only', '') or ('', reason)."""
    c = reg.controllers.get(name)
    if c is None:
        return "", f"unknown controller '{name}' (known: {reg.known_names()})"
    owns = bool(reg.claimed_by(name))
    if c.state == "dead":
        return ("release_only", "") if owns else ("", f"'{name}' is dead and owns nothing")
    if c.state == "active":
        return "deactivate", ""
    if owns:
        return "release_only", ""
    return "", f"'{name}' is not active (state {c.state})"


def plan_switch(reg: Registry, request: SwitchRequest) -> SwitchPlan:
    """Validate ``request`` against the registry.

    Raises:
        SwitchRejected: STRICT with an invalid entry, or a conflict (whatever the strictness).
    """
    strict = request.strictness == "STRICT"
    dropped: list[DroppedController] = []
    both = set(request.activate) & set(request.deactivate)
    plan = SwitchPlan([], [], [], [], dropped, {})

    def sort(names: Iterable[str], check: Callable[[Registry, str], tuple[str, str]]) -> None:
        """Each name once, into the plan list ``check`` names, or dropped with its reason."""
        for name in dict.fromkeys(names):
            if name in both:
                if not any(d.name == name for d in dropped):
                    dropped.append(
                        DroppedController(
                            name=name, reason=f"'{name}' is both to activate and to deactivate"
                        )
                    )
                continue
            kind, reason = check(reg, name)
            if not kind:
                dropped.append(DroppedController(name=name, reason=reason))
            else:
                getattr(plan, kind).append(name)

    sort(request.deactivate, _check_outgoing)
    sort(request.activate, _check_incoming)
    if strict and dropped:
        code = (
            ErrorCode.UNKNOWN_CONTROLLER
            if all(d.reason.startswith("unknown controller") for d in dropped)
            else ErrorCode.INVALID_STATE
        )
        raise SwitchRejected(code, "; ".join(d.reason for d in dropped), tuple(dropped))
    # conflicts, whatever the strictness
    outgoing = set(plan.outgoing)
    wanted: dict[str, str] = {}
    held: dict[tuple[str, str], list[str]] = {}
    twice: dict[tuple[str, str], list[str]] = {}
    for name in plan.incoming:
        for interface in reg.controllers[name].required_command_interfaces:
            holder = reg.claims.get(interface)
            if holder is not None and holder != name and holder not in outgoing:
                held.setdefault((holder, name), []).append(interface)
            elif interface in wanted:
                twice.setdefault((wanted[interface], name), []).append(interface)
            wanted[interface] = name
    conflicts = [
        f"{_plural(ifaces)} held by '{holder}' (requested by '{name}')"
        for (holder, name), ifaces in held.items()
    ] + [f"{_plural(ifaces)} requested by both '{a}' and '{b}'" for (a, b), ifaces in twice.items()]
    if conflicts:
        raise SwitchRejected(
            ErrorCode.CONFLICT,
            "conflict: " + "; ".join(conflicts) + " — deactivate the holder in the same switch",
            tuple(dropped),
        )
    claims = {i: o for i, o in reg.claims.items() if o not in outgoing}
    claims.update(wanted)
    plan.claims = claims
    return plan


def _plural(interfaces: list[str]) -> str:
    if len(interfaces) == 1:
        return f"interface {interfaces[0]} is"
    return f"interfaces {', '.join(interfaces)} are"


def claims_without(claims: Mapping[str, str], owners: Iterable[str]) -> dict[str, str]:
    """``claims`` minus every interface owned by ``owners``."""
    gone = set(owners)
    return {i: o for i, o in claims.items() if o not in gone}


__all__ = ["Registry", "HostInfo", "SwitchPlan", "SwitchRejected", "plan_switch", "claims_without"]
