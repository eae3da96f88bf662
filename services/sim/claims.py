"""The claim table: which controller owns each command interface, and the per-tick mixing.

The mixing turns the controllers' commands into one effort vector (pure Python, no I/O).

Rules (ros2_control's exclusivity per command interface, plus the tick boundary):

* A command interface is ``<joint>/effort``; it has at most one owner.
* A new table replaces the whole old one and is installed only at a tick boundary, between
  stepping tick k-1 and publishing tick k: no tick ever mixes two tables. A table requested for
  tick N is installed at the boundary before tick N (or the next boundary, if N has passed).
* Per tick, every actuated joint starts at the safe command (zero effort). An owner's command
  entry for a joint it owns overwrites it; an entry for a joint it does not own (or an unknown
  joint) is rejected and counted. So unowned interfaces and owners that missed the tick both
  get the safe command.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field

from mobman.errors import ControllerError

EFFORT_SUFFIX = "/effort"


def effort_interface(joint: str) -> str:
    """The effort command interface name of ``joint``."""
    return joint + EFFORT_SUFFIX


def joint_of_interface(interface: str) -> str:
    """The joint of an ``<joint>/effort`` interface name."""
    return interface[: -len(EFFORT_SUFFIX)] if interface.endswith(EFFORT_SUFFIX) else interface


@dataclass
class PendingClaims:
    """A table waiting for its tick boundary.

    Attributes:
        claims: Interface → controller.
        at_tick: Requested first tick (-1 = next boundary).
        installed_tick: The tick from which it applies, once installed (-1 before).
    """

    claims: dict[str, str]
    at_tick: int = -1
    installed_tick: int = -1
    superseded: bool = False

    @property
    def installed(self) -> bool:
        """Whether the table has reached its boundary and is in force (or was)."""
        return self.installed_tick >= 0


@dataclass
class ClaimTable:
    """Interface → owner for a fixed set of command interfaces.

    Args:
        interfaces: Every command interface of the hardware (``<joint>/effort``).
        claims: The initial table (installed at tick 0).
    """

    interfaces: tuple[str, ...]
    claims: dict[str, str] = field(default_factory=dict)
    effective_tick: int = 0
    pending: list[PendingClaims] = field(default_factory=list)
    version: int = 0

    def __post_init__(self) -> None:
        self.interfaces = tuple(self.interfaces)
        self._known = frozenset(self.interfaces)
        self.claims = self.validate(self.claims)

    def validate(self, claims: Mapping[str, str]) -> dict[str, str]:
        """A checked copy of ``claims``.

        Raises:
            ControllerError: An unknown interface or an empty controller name.
        """
        out: dict[str, str] = {}
        for interface, owner in claims.items():
            if interface not in self._known:
                raise ControllerError(
                    f"unknown command interface {interface!r}",
                    hint="claim one of: " + ", ".join(self.interfaces),
                    interface=interface,
                )
            if not owner:
                raise ControllerError(
                    f"empty owner for {interface!r}", hint="name the owning controller"
                )
            out[interface] = owner
        return out

    def request(self, claims: Mapping[str, str], at_tick: int = -1) -> PendingClaims:
        """Queue a table for installation at a boundary (validated now).

        Raises:
            ControllerError: See :meth:`validate`.
        """
        pending = PendingClaims(self.validate(claims), at_tick)
        self.pending.append(pending)
        return pending

    def boundary(self, tick: int) -> list[PendingClaims]:
        """Install, at the boundary before ``tick``, every pending table that is due.

        In request order; the last one wins, the earlier ones are in force for zero ticks.

        Returns:
            The tables installed at this boundary.
        """
        if not self.pending:
            return []
        due = [p for p in self.pending if p.at_tick <= tick]
        if not due:
            return []
        self.pending = [p for p in self.pending if p.at_tick > tick]
        for p in due:
            p.installed_tick = tick
            p.superseded = p is not due[-1]
        self.claims = dict(due[-1].claims)
        self.effective_tick = tick
        self.version += 1
        return due

    def owner(self, interface: str) -> str | None:
        """The controller owning ``interface`` (None = unowned)."""
        return self.claims.get(interface)

    def owners(self) -> frozenset[str]:
        """Every controller that owns at least one interface."""
        return frozenset(self.claims.values())

    def interfaces_of(self, controller: str) -> tuple[str, ...]:
        """The interfaces ``controller`` owns."""
        return tuple(i for i in self.interfaces if self.claims.get(i) == controller)


class CommandMixer:
    """Mixes the commands of one tick into the effort vector of the actuated joints.

    Args:
        joints: Actuated joints, in the order of the effort vector.
        limits: Effort limit of each joint [N·m] (commands are clamped to ±limit; <= 0 = none).
        table: The claim table (read at :meth:`begin`).
    """

    def __init__(self, joints: Sequence[str], limits: Sequence[float], table: ClaimTable) -> None:
        self.joints = tuple(joints)
        self.limits = tuple(float(x) for x in limits)
        self.table = table
        self.slot_of = {name: i for i, name in enumerate(self.joints)}
        self.effort = [0.0] * len(self.joints)
        self.tick = -1
        self.answered: set[str] = set()
        #: Per joint, the controller whose command for the current tick was applied (None = safe).
        self.applied_by: list[str | None] = [None] * len(self.joints)
        self.rejected = 0
        self.late = 0
        self._slot_owner: list[str | None] = [None] * len(self.joints)
        self._version = -1
        #: Per controller, its newest command: (tick, names, efforts), on time or late.
        self.newest: dict[str, tuple[int, tuple[str, ...], tuple[float, ...]]] = {}
        #: Per controller, the owner-ticks it was given its fresh command, its held (stale) one,
        #: or the safe command (see :meth:`hold`).
        self.fresh_by_controller: dict[str, int] = {}
        self.stale_by_controller: dict[str, int] = {}
        self.safe_by_controller: dict[str, int] = {}

    def _refresh(self) -> None:
        claims = self.table.claims
        self._slot_owner = [claims.get(effort_interface(j)) for j in self.joints]
        self._version = self.table.version

    def begin(self, tick: int) -> None:
        """Start tick ``tick``: every joint at the safe command (zero), nobody answered."""
        if self._version != self.table.version:
            self._refresh()
        self.tick = tick
        effort = self.effort
        applied_by = self.applied_by
        for i in range(len(effort)):
            effort[i] = 0.0
            applied_by[i] = None
        self.answered.clear()

    def offer(
        self, controller: str, tick: int, names: Iterable[str], efforts: Iterable[float]
    ) -> bool:
        """Offer one command; apply the entries its sender owns.

        Returns:
            True if it answered the current tick (even if some entries were rejected), False if
            it is late/stale (counted in ``late``, nothing applied; its entries for joints the
            sender does not own are counted in ``rejected`` all the same).
        """
        if tick != self.tick:
            self.late += 1
            slot_of, slot_owner = self.slot_of, self._slot_owner
            for name in names:
                slot = slot_of.get(name)
                if slot is None or slot_owner[slot] != controller:
                    self.rejected += 1
            held = self.newest.get(controller)
            if tick < self.tick and (held is None or tick > held[0]):
                self.newest[controller] = (tick, tuple(names), tuple(efforts))
            return False
        names, efforts = tuple(names), tuple(efforts)
        self.newest[controller] = (tick, names, efforts)
        self._apply(controller, names, efforts)
        self.answered.add(controller)
        return True

    def _apply(
        self, controller: str, names: Iterable[str], efforts: Iterable[float], count: bool = True
    ) -> None:
        slot_of = self.slot_of
        slot_owner = self._slot_owner
        limits = self.limits
        effort = self.effort
        for name, value in zip(names, efforts):
            slot = slot_of.get(name)
            if slot is None or slot_owner[slot] != controller:
                self.rejected += count
                continue
            limit = limits[slot]
            if limit > 0.0:
                value = limit if value > limit else (-limit if value < -limit else value)
            effort[slot] = value
            self.applied_by[slot] = controller

    def hold(
        self, owners: Iterable[str], max_age_ticks: int, exclude: Iterable[str] = ()
    ) -> list[str]:
        """End of the collection of the current tick: the stale-command policy.

        An owner that answered the tick is counted fresh. One that did not gets its newest
        command (late, or of an earlier tick) again if that command is at most ``max_age_ticks``
        ticks old, as a real drive holds its last setpoint for a bounded time (counted stale);
        otherwise, or if it is in ``exclude`` (tripped), its joints keep the safe command
        (counted safe). ``max_age_ticks = 0`` never holds.

        Returns:
            The owners given their held command.
        """
        held: list[str] = []
        excluded = set(exclude)
        for owner in owners:
            if owner in self.answered:
                self.fresh_by_controller[owner] = self.fresh_by_controller.get(owner, 0) + 1
                continue
            newest = self.newest.get(owner)
            if (
                max_age_ticks > 0
                and owner not in excluded
                and newest is not None
                and 0 < self.tick - newest[0] <= max_age_ticks
            ):
                self._apply(owner, newest[1], newest[2], count=False)
                self.stale_by_controller[owner] = self.stale_by_controller.get(owner, 0) + 1
                held.append(owner)
            else:
                self.safe_by_controller[owner] = self.safe_by_controller.get(owner, 0) + 1
        return held

    def forget_commands(self, controllers: Iterable[str] | None = None) -> None:
        """Drop the newest command of ``controllers``.

        None: of every controller; a reset, the tick goes back. At a claim change, the new owners'
        (their commands of before it, computed while not owning, are never held).
        """
        if controllers is None:
            self.newest.clear()
            return
        for name in controllers:
            self.newest.pop(name, None)

    @property
    def slot_owners(self) -> list[str | None]:
        """Per joint, the owner in the claim table read at :meth:`begin` (None = unowned)."""
        return self._slot_owner


__all__ = ["ClaimTable", "PendingClaims", "CommandMixer", "effort_interface", "joint_of_interface"]
