"""Loss and gap accounting of a recording, from the tick (or sequence number) every message carries.

A channel's messages are judged against the channel's own period, and only while its publisher
was there to publish them:

- **period** — of the forward steps of the channel's counter that make at least a tenth of them,
  the one covering the most counter units (1 for per-tick topics, 10 for statuses decimated by
  10, 1000 for the simulator's statistics, 10 again for two publishers of a 10-tick stream on one
  key at phases 0 and 3, whose steps alternate 3 and 7). A step of ``s`` misses
  ``round(s / period) - 1`` messages, so an extra message off the grid (a status published at
  once when a controller fails or reaches its goal, the simulator's last statistics when it
  stops) or a grid whose phase moved (a controller re-activated at another tick) is no loss. A
  gcd of the steps, which one off-grid message collapses to 1, is what this replaced.
- **inactive** — a controller's streams (``<robot>/effort_command/<ctrl>``,
  ``<robot>/<ctrl>/status``, ``<robot>/<ctrl>/reference``) stop while it is not active: a step
  spanning a host's ``controller_state`` event saying the controller was not active (switched
  out, deactivated) is neither loss nor gap.
- **gap** — a step across a time the publisher was gone: its counter went back (a simulator reset
  or restart, a restarted service's sequence numbers), its host or the simulator was lost (the
  supervisor's ``host_lost`` / ``sim_lost``), its host's own events restarted from a lower seq (a
  restarted host), or its controller was activated again without having been deactivated. Gaps are reported on their own (count, ticks, seconds), never as loss.
- **lost** — what remains: messages the channel's schedule expected while its publisher was
  there and publishing, that are not in the recording — missed by the recorder, or never
  published (a realtime host that skipped states it was too late for: the simulator's statistics
  tell those apart). Stretches at a channel's very start and end are not judged.

The events that say who was active or gone (``<prefix>/activity/<source>``, ActivityEvent) are
recorded with the data: :class:`LossCounter` takes both and judges the steps at the end
(:meth:`LossCounter.report`), so an event received a little after the data it explains still
counts. Pure: no I/O, no bus.
"""

from __future__ import annotations

import bisect
import itertools
from dataclasses import dataclass, field
from typing import Any

#: A counter going back by more than this many periods (at least :data:`REORDER_MIN`), or to or
#: before its run's first value, starts a new run (a reset); a smaller step back is a late message.
REORDER_PERIODS = 4
REORDER_MIN = 100
#: A step is a candidate period when it makes at least this share of a channel's steps.
PERIOD_MIN_SHARE = 0.1
#: Steps recorded one by one (to be judged against the events) while the period is uncertain;
#: afterwards only steps longer than the running period are.
WARMUP_STEPS = 32
#: An event explains a step when it was received within the step's receive times widened by this [ns]
#: (events and data travel on different publishers; their order on arrival is not guaranteed).
EVENT_SLACK_NS = 50_000_000
#: Activity kinds of the supervisor that say a host (``details["host"]``) or the simulator was gone
#: (``host_joined`` / ``sim_joined`` are not: the supervisor says them too when it first meets one).
HOST_GONE_KINDS = frozenset({"host_lost"})
SIM_GONE_KINDS = frozenset({"sim_lost"})
#: Key suffixes published by the simulator (``<prefix>/sim/...`` too).
SIM_SUFFIXES = frozenset({"joint_states", "ground_truth"})


def missed(step: int, period: int) -> int:
    """Messages missing in a forward ``step`` of a channel whose period is ``period``.

    Rounded to the nearest multiple: an off-grid step is no loss.
    """
    if period <= 0 or step <= period:
        return 0
    return max(0, (2 * step + period) // (2 * period) - 1)


@dataclass(frozen=True, slots=True)
class Step:
    """A forward step of a channel's counter worth judging.

    Attributes:
        before: Counter value of the message before it (tick or seq).
        after: Counter value of the message after it.
        before_ns: Receive time of the message before [ns since the Unix epoch].
        after_ns: Receive time of the message after [ns].
    """

    before: int
    after: int
    before_ns: int
    after_ns: int


@dataclass(frozen=True, slots=True)
class Gap:
    """A stretch of a channel while its publisher was gone.

    Attributes:
        before: Counter value of the last message before it.
        after: Counter value of the first message after it.
        ticks: Counter units between them (``after - before``); after a reset (the counter went
            back) the units the new run had counted before its first message (``after``).
        duration_s: Receive-time span between the two messages [s].
        cause: ``reset`` (counter went back), ``gone`` (host/simulator lost or restarted) or
            ``activated`` (its controller activated again without a deactivation).
    """

    before: int
    after: int
    ticks: int
    duration_s: float
    cause: str


@dataclass
class ChannelLoss:
    """The verdict on one channel.

    Attributes:
        period: Its period in counter units (ticks or seq), 0 if it has fewer than two values.
        lost: Messages missed while its publisher was there and active.
        gaps: Stretches while its publisher was gone.
        inactive: Stretches skipped because its controller was not active.
        duplicates: Messages repeating the previous counter value (a lockstep re-send).
        late: Messages whose counter was behind the newest one (received out of order).
    """

    period: int = 0
    lost: int = 0
    gaps: list[Gap] = field(default_factory=list)
    inactive: int = 0
    duplicates: int = 0
    late: int = 0

    @property
    def gap_ticks(self) -> int:
        """Counter units spent in gaps."""
        return sum(g.ticks for g in self.gaps)


class ChannelCounter:
    """The counter values of one channel, as they arrive (cheap enough for every message)."""

    __slots__ = (
        "first",
        "last",
        "last_ns",
        "distinct",
        "duplicates",
        "steps",
        "period",
        "period_count",
        "n_steps",
        "long_steps",
        "resets",
        "late",
    )

    def __init__(self) -> None:
        self.first = -1
        self.last = -1
        self.last_ns = 0
        self.distinct = 0
        self.duplicates = 0
        #: forward step → how many times it occurred
        self.steps: dict[int, int] = {}
        #: the running period (most frequent step; ties to the longer) and its count
        self.period = 0
        self.period_count = 0
        self.n_steps = 0
        self.long_steps: list[Step] = []
        self.resets: list[Step] = []
        self.late: list[int] = []

    def add(self, value: int, receive_ns: int = 0) -> None:
        """Account one message whose counter (tick or seq) is ``value`` (>= 0), received at ``receive_ns`` [ns since the Unix epoch]."""
        if self.distinct == 0:
            self.first = self.last = value
            self.last_ns = receive_ns
            self.distinct = 1
            return
        last = self.last
        if value > last:
            step = value - last
            steps = self.steps
            n = steps.get(step, 0) + 1
            steps[step] = n
            if n > self.period_count or (n == self.period_count and step > self.period):
                self.period, self.period_count = step, n
            self.n_steps += 1
            if step > self.period or self.n_steps <= WARMUP_STEPS:
                self.long_steps.append(Step(last, value, self.last_ns, receive_ns))
            self.last = value
            self.last_ns = receive_ns
            self.distinct += 1
        elif value == last:
            self.duplicates += 1
        elif value <= self.first or last - value > max(REORDER_MIN, REORDER_PERIODS * self.period):
            self.resets.append(Step(last, value, self.last_ns, receive_ns))
            self.first = self.last = value
            self.last_ns = receive_ns
            self.distinct += 1
        else:
            self.late.append(value)

    @property
    def judged_period(self) -> int:
        """The channel's period (see the module docstring); 0 with fewer than two values."""
        if not self.steps:
            return 0
        least = max(1, PERIOD_MIN_SHARE * self.n_steps)
        candidates = [(s * n, s) for s, n in self.steps.items() if n >= least] or [
            (n, s) for s, n in self.steps.items()
        ]
        return max(candidates)[1]

    def lost_by_period(self, period: int) -> int:
        """Messages missing by ``period`` alone (no activity or gap taken into account)."""
        return sum(n * missed(s, period) for s, n in self.steps.items())


@dataclass(frozen=True, slots=True)
class _Marker:
    receive_ns: int
    tick: int
    kind: str  # "inactive", "activated", "gone"


class LossCounter:
    """Loss and gap accounting of every channel of a recording (see the module docstring).

    Feed it every message with a counter (:meth:`add`) and every ActivityEvent (:meth:`add_event`,
    which also counts the event's own seq), in any order across channels; :meth:`report` judges.
    """

    def __init__(self) -> None:
        self.channels: dict[str, ChannelCounter] = {}
        #: scope → markers, scope ``("controller", name)``, ``("host", name)`` or ``("sim",)``
        self._markers: dict[tuple[str, ...], list[_Marker]] = {}
        self._controller_hosts: dict[str, str] = {}
        self._robot_hosts: dict[str, str] = {}
        self._event_seq: dict[str, int] = {}

    # -- input
    def add(self, key_expr: str, value: int | None, receive_ns: int = 0) -> None:
        """Account one message of ``key_expr``; ``value`` None or < 0 means it carries no counter."""
        if value is None or value < 0:
            return
        counter = self.channels.get(key_expr)
        if counter is None:
            counter = self.channels[key_expr] = ChannelCounter()
        counter.add(value, receive_ns)

    def add_event(self, key_expr: str, event: Any, receive_ns: int = 0) -> None:
        """Account one ActivityEvent received on ``key_expr``.

        Its seq, and what it says about who was active or gone.
        """
        self.add(key_expr, event.seq, receive_ns)
        source = event.source
        previous = self._event_seq.get(key_expr)
        self._event_seq[key_expr] = event.seq
        if previous is not None and event.seq < previous:  # the source restarted
            self._mark(("sim",) if source == "sim" else ("host", source), receive_ns, -1, "gone")
        kind = event.kind
        if kind == "controller_state" and source != "supervisor":
            for c in event.controllers:
                host = c.host or source
                self._controller_hosts[c.name] = host
                if c.robot:
                    self._robot_hosts[c.robot] = host
                self._mark(
                    ("controller", c.name),
                    receive_ns,
                    event.tick,
                    "activated" if c.state == "active" else "inactive",
                )
        elif kind in HOST_GONE_KINDS and event.details.get("host"):
            self._mark(("host", event.details["host"]), receive_ns, -1, "gone")
        elif kind in SIM_GONE_KINDS:
            self._mark(("sim",), receive_ns, -1, "gone")

    def _mark(self, scope: tuple[str, ...], receive_ns: int, tick: int, kind: str) -> None:
        self._markers.setdefault(scope, []).append(_Marker(receive_ns, tick, kind))

    # -- judging
    def scopes(self, key_expr: str) -> list[tuple[str, ...]]:
        """Whose absence or inactivity explains a stop of ``key_expr``.

        Its controller, the host that runs it (or publishes it: odometry), the simulator.
        """
        parts = key_expr.split("/")
        if len(parts) < 2:
            return []
        controller = None
        if len(parts) >= 3 and parts[-2] == "effort_command":
            controller = parts[-1]
        elif (
            len(parts) >= 3
            and parts[-1] in ("status", "reference")
            and parts[-2] not in ("sim", "player", "ident")
        ):
            controller = parts[-2]
        if controller is not None:
            scopes: list[tuple[str, ...]] = [("controller", controller)]
            host = self._controller_hosts.get(controller)
            if host is not None:
                scopes.append(("host", host))
            return scopes
        if parts[-1] == "odometry":
            host = self._robot_hosts.get(parts[-2])
            return [("host", host)] if host is not None else []
        if parts[-1] in SIM_SUFFIXES or (len(parts) >= 2 and parts[-2] == "sim"):
            return [("sim",)]
        return []

    def _explain(self, step: Step, scopes: list[tuple[str, ...]]) -> str:
        """``inactive``, ``gone``, ``activated`` or '' (nothing explains the step)."""
        lo, hi = step.before_ns - EVENT_SLACK_NS, step.after_ns + EVENT_SLACK_NS
        kinds: set[str] = set()
        for scope in scopes:
            for m in self._markers.get(scope, ()):
                if not lo <= m.receive_ns <= hi:
                    continue
                if scope[0] == "controller":
                    # a host stamps a transition with its newest state's tick: a deactivation at d
                    # ends the answers at d - 1 or d, an activation at a starts them at a or a + 1;
                    # a host without a state yet (tick -1) has published nothing to explain
                    if m.tick < 0:
                        continue
                    if m.kind == "activated" and not step.before < m.tick <= step.after:
                        continue
                    if m.kind == "inactive" and not step.before <= m.tick <= step.after:
                        continue
                kinds.add(m.kind)
        for kind in ("gone", "inactive", "activated"):
            if kind in kinds:
                return kind
        return ""

    def judge(self, key_expr: str) -> ChannelLoss:
        """The verdict on one channel."""
        counter = self.channels[key_expr]
        period = counter.judged_period
        result = ChannelLoss(period=period, duplicates=counter.duplicates, late=len(counter.late))
        scopes = self.scopes(key_expr)
        late = sorted(counter.late)
        lost = counter.lost_by_period(period)
        for step in counter.long_steps:
            m = missed(step.after - step.before, period)
            if m == 0:
                continue
            lost -= m
            why = self._explain(step, scopes) if scopes else ""
            if why == "inactive":
                result.inactive += 1
            elif why:
                result.gaps.append(
                    Gap(
                        step.before,
                        step.after,
                        step.after - step.before,
                        max(0, step.after_ns - step.before_ns) * 1e-9,
                        why,
                    )
                )
            else:  # lost, less the late messages that fill it
                i, j = bisect.bisect_right(late, step.before), bisect.bisect_left(late, step.after)
                inside = sorted(set(late[i:j]))
                points = [step.before, *inside, step.after]
                lost += sum(missed(b - a, period) for a, b in itertools.pairwise(points))
        for reset in counter.resets:
            result.gaps.append(
                Gap(
                    reset.before,
                    reset.after,
                    reset.after,
                    max(0, reset.after_ns - reset.before_ns) * 1e-9,
                    "reset",
                )
            )
        result.lost = max(0, lost)
        return result

    def report(self) -> dict[str, ChannelLoss]:
        """The verdict on every channel, by key expression."""
        return {k: self.judge(k) for k in sorted(self.channels)}

    def lost(self) -> dict[str, int]:
        """Lost count per channel."""
        return {k: v.lost for k, v in self.report().items()}

    @property
    def total(self) -> int:
        """Lost messages over every channel."""
        return sum(self.lost().values())


#: The former name.
LostCounter = LossCounter


def counter_of(message: object) -> int | None:
    """The loss counter of a message: ``seq`` when it has one (events), else ``tick``."""
    seq = getattr(message, "seq", None)
    if seq is not None:
        return int(seq)
    tick = getattr(message, "tick", None)
    return None if tick is None else int(tick)


__all__ = [
    "LossCounter",
    "LostCounter",
    "ChannelCounter",
    "ChannelLoss",
    "Gap",
    "Step",
    "missed",
    "counter_of",
]
