"""Lost-message counting from the ticks (or sequence numbers) every message carries.

Per channel the counter follows the increasing counter values: the stride is the greatest common
divisor of the forward steps (1 for per-tick topics, N for topics decimated by N), and the lost
count of a run is ``(last - first) / stride + 1 - distinct values``. Repeats (a lockstep
simulator re-sending a tick while it waits) are duplicates, not losses; a jump backwards (a
simulator reset) closes the run and starts another.
"""

from __future__ import annotations

from dataclasses import dataclass
from math import gcd


@dataclass
class ChannelCounter:
    """Loss bookkeeping of one channel."""

    first: int = -1
    last: int = -1
    stride: int = 0
    distinct: int = 0
    duplicates: int = 0
    out_of_order: int = 0
    lost_before: int = 0

    def add(self, value: int) -> None:
        """Account one message whose counter (tick or seq) is ``value`` (>= 0)."""
        if self.distinct == 0:
            self.first = self.last = value
            self.distinct = 1
        elif value > self.last:
            self.stride = gcd(self.stride, value - self.last)
            self.last = value
            self.distinct += 1
        elif value == self.last:
            self.duplicates += 1
        elif value < self.first:  # a reset: close this run
            self.lost_before += self._run_lost()
            self.first = self.last = value
            self.stride = 0
            self.distinct = 1
        else:
            self.out_of_order += 1

    def _run_lost(self) -> int:
        if self.stride == 0:
            return 0
        return (self.last - self.first) // self.stride + 1 - self.distinct

    @property
    def lost(self) -> int:
        """Messages missing so far."""
        return self.lost_before + self._run_lost()


class LostCounter:
    """Lost-message counts per channel (key expression)."""

    def __init__(self) -> None:
        self.channels: dict[str, ChannelCounter] = {}

    def add(self, key_expr: str, value: int | None) -> None:
        """Account one message of ``key_expr``; ``value`` None or < 0 means it carries no counter."""
        if value is None or value < 0:
            return
        counter = self.channels.get(key_expr)
        if counter is None:
            counter = self.channels[key_expr] = ChannelCounter()
        counter.add(value)

    def lost(self) -> dict[str, int]:
        """Lost count per channel."""
        return {k: c.lost for k, c in sorted(self.channels.items())}

    @property
    def total(self) -> int:
        """Lost messages over every channel."""
        return sum(c.lost for c in self.channels.values())


def counter_of(message: object) -> int | None:
    """The loss counter of a message: ``seq`` when it has one (events), else ``tick``."""
    seq = getattr(message, "seq", None)
    if seq is not None:
        return int(seq)
    tick = getattr(message, "tick", None)
    return None if tick is None else int(tick)


__all__ = ["LostCounter", "ChannelCounter", "counter_of"]
