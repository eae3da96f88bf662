"""Loop pacing: absolute-deadline periodic timing and real-time-factor measurement.

A periodic loop that sleeps "one period" after its work drifts by the work's duration every
cycle. :class:`Pacer` instead keeps an absolute schedule ``t0 + k·period`` on the monotonic
clock and sleeps until the next deadline, so errors do not accumulate. When the loop falls more
than ``max_lag_periods`` behind, the schedule is re-anchored at now (the overrun is counted,
not caught up in a burst).
"""

from __future__ import annotations

import time

_NS = 1_000_000_000


def sleep_until_ns(deadline_ns: int, spin_ns: int = 0) -> int:
    """Sleep until ``time.monotonic_ns()`` reaches ``deadline_ns``.

    Args:
        deadline_ns: Absolute monotonic deadline [ns].
        spin_ns: Busy-wait the last ``spin_ns`` [ns] for precision (0 = never spin: kind to a
            shared CPU, at the cost of the kernel's wake-up latency, typically 50–100 µs).

    Returns:
        Lateness at return [ns] (>= 0 unless the deadline was already past, then how late).
    """
    now = time.monotonic_ns()
    remaining = deadline_ns - now - spin_ns
    if remaining > 0:
        time.sleep(remaining / _NS)
    if spin_ns:
        while time.monotonic_ns() < deadline_ns:
            pass
    return time.monotonic_ns() - deadline_ns


class Pacer:
    """Keeps a loop on an absolute periodic schedule.

    Args:
        period_s: Loop period [s].
        max_lag_periods: Re-anchor the schedule when this many periods behind.
        spin_s: Busy-wait the last ``spin_s`` [s] of each wait.
    """

    def __init__(self, period_s: float, *, max_lag_periods: int = 10, spin_s: float = 0.0) -> None:
        if period_s <= 0:
            raise ValueError(f"period_s must be > 0, got {period_s}")
        self.period_ns = int(round(period_s * _NS))
        self.max_lag_ns = max(1, max_lag_periods) * self.period_ns
        self.spin_ns = int(spin_s * _NS)
        self.next_deadline_ns = time.monotonic_ns() + self.period_ns
        self.overruns = 0
        self.reanchors = 0

    def reset(self) -> None:
        """Start the schedule again from now (after a pause)."""
        self.next_deadline_ns = time.monotonic_ns() + self.period_ns

    def remaining_s(self) -> float:
        """Time left until the next deadline [s] (negative when late)."""
        return (self.next_deadline_ns - time.monotonic_ns()) / _NS

    def wait(self) -> bool:
        """Sleep until the next deadline and advance the schedule by one period.

        Returns:
            True if the deadline was already past on entry (an overrun, counted).
        """
        now = time.monotonic_ns()
        late = now > self.next_deadline_ns
        if late:
            self.overruns += 1
            if now - self.next_deadline_ns > self.max_lag_ns:
                self.reanchors += 1
                self.next_deadline_ns = now
        else:
            sleep_until_ns(self.next_deadline_ns, self.spin_ns)
        self.next_deadline_ns += self.period_ns
        return late


class RealTimeFactor:
    """Simulated time over wall-clock time, accumulated only while running.

    Call :meth:`start` when the loop starts or resumes, :meth:`stop` when it pauses.
    """

    def __init__(self) -> None:
        self.wall_ns = 0
        self.sim_ns = 0
        self._started_ns: int | None = None

    def start(self) -> None:
        """Start (or resume) timing."""
        if self._started_ns is None:
            self._started_ns = time.monotonic_ns()

    def stop(self) -> None:
        """Stop timing (pause)."""
        if self._started_ns is not None:
            self.wall_ns += time.monotonic_ns() - self._started_ns
            self._started_ns = None

    def advance(self, sim_ns: int) -> None:
        """Count ``sim_ns`` of simulated time."""
        self.sim_ns += sim_ns

    @property
    def wall_s(self) -> float:
        """Wall-clock running time so far [s]."""
        running = 0 if self._started_ns is None else time.monotonic_ns() - self._started_ns
        return (self.wall_ns + running) / _NS

    @property
    def factor(self) -> float:
        """Simulated / wall-clock time (0 before any time has passed)."""
        wall = self.wall_s
        return self.sim_ns / _NS / wall if wall > 0 else 0.0


__all__ = ["Pacer", "RealTimeFactor", "sleep_until_ns"]
