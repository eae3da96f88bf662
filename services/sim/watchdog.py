"""The command watchdog of the simulated hardware (pure Python, no I/O).

Every tick, each owner in the claim table either answered the tick or missed it. An owner that
missed ``trip_ticks`` ticks in a row trips: the simulator gives its interfaces the safe command
(it does so on every miss anyway) and, in lockstep, stops waiting for it, so a dead controller
does not slow the simulation. It recovers as soon as any command of it arrives again (on time or
late: it is alive); lockstep then waits for it again from the next tick.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field


@dataclass
class Watchdog:
    """Consecutive-miss counters per owner.

    Args:
        trip_ticks: Consecutive missed ticks after which an owner trips (>= 1).
    """

    trip_ticks: int = 10
    missed_in_row: dict[str, int] = field(default_factory=dict)
    tripped: set[str] = field(default_factory=set)
    misses_by_controller: dict[str, int] = field(default_factory=dict)
    trips: int = 0
    misses: int = 0

    def __post_init__(self) -> None:
        if self.trip_ticks < 1:
            raise ValueError(f"trip_ticks must be >= 1, got {self.trip_ticks}")

    def end_tick(self, owners: Iterable[str], answered: set[str]) -> tuple[list[str], list[str]]:
        """Account for one tick.

        Args:
            owners: Controllers owning interfaces during the tick.
            answered: Those that answered it on time.

        Returns:
            (newly tripped, recovered) controllers.
        """
        newly: list[str] = []
        recovered: list[str] = []
        for owner in owners:
            if owner in answered:
                self.missed_in_row[owner] = 0
                if owner in self.tripped:
                    self.tripped.discard(owner)
                    recovered.append(owner)
                continue
            self.misses += 1
            self.misses_by_controller[owner] = self.misses_by_controller.get(owner, 0) + 1
            n = self.missed_in_row.get(owner, 0) + 1
            self.missed_in_row[owner] = n
            if n >= self.trip_ticks and owner not in self.tripped:
                self.tripped.add(owner)
                self.trips += 1
                newly.append(owner)
        return newly, recovered

    def heard(self, controller: str) -> bool:
        """A command of ``controller`` arrived (any tick).

        Returns True if it was tripped and has now recovered.
        """
        if controller in self.tripped:
            self.tripped.discard(controller)
            self.missed_in_row[controller] = 0
            return True
        return False

    def forget(self, keep: Iterable[str]) -> None:
        """Drop the state of controllers that own nothing any more."""
        keep_set = set(keep)
        for name in list(self.missed_in_row):
            if name not in keep_set:
                del self.missed_in_row[name]
        self.tripped &= keep_set


__all__ = ["Watchdog"]
