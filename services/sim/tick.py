"""The tick protocol of the simulator (see :mod:`services.sim.service` for the steps).

The claim boundary, the states out, the commands in (from other processes over the bus, from
colocated hosts directly), the stale-command policy, the watchdog and the physics step.

:class:`TickProtocol` is a mixin of :class:`services.sim.service.SimService`.
"""

from __future__ import annotations

import logging
import time
from typing import TYPE_CHECKING, Any

from mobman.msgs import (
    ActivityEvent,
    BasePose,
    BaseState,
    ClaimsReply,
    Clock,
    JointEffortCommand,
    JointState,
)

if TYPE_CHECKING:
    from mobman.bus.session import Publisher
    from services.sim.backend import Backend

log = logging.getLogger("mobman.sim")

#: SimStats on ``<prefix>/sim/statistics`` every this many ticks (and once at the end).
STATISTICS_EVERY_TICKS = 1000
#: Realtime: the collection of commands ends this long before the period does [s], at least,
#: and at most this share of the period. The reserve is adjusted on every tick whose collection
#: timed out, so that such a tick ends WORK_RESERVE_SLACK_S before its period: it covers the
#: work after the collection (mixing, events, the physics step) and how late a timed-out
#: receive wakes (the bus's alarm thread: 0.1-0.2 ms).
WORK_RESERVE_MIN_S = 50e-6
WORK_RESERVE_MAX_SHARE = 0.5
WORK_RESERVE_SLACK_S = 30e-6
#: Gains of the adjustment: up when a timed-out tick ended too late, down when it had slack.
WORK_RESERVE_GAIN_UP = 0.3
WORK_RESERVE_GAIN_DOWN = 0.02
WORK_RESERVE_STEP_MAX_S = 100e-6


class TickProtocol:
    """One tick of the simulator, and its events and outputs (mixin)."""

    #: Set by the service (``SimService.__init__``).
    world: Backend
    _base_state_pubs: list[tuple[str, int, Publisher[BaseState]]]

    def _recovers(self, tick: int) -> bool:
        """Whether a command of ``tick`` may recover a tripped owner.

        Any command in lockstep (which stopped waiting for it, so its commands arrive late until it
        is waited for again); in realtime only one for the current tick: an owner that is always
        late stays tripped and gets the safe command, instead of tripping and recovering every few
        ticks on held commands (the stale-command policy).
        """
        return self._hold_age == 0 or tick == self.mixer.tick

    def _heard(self, msg: JointEffortCommand) -> None:
        """Tell the watchdog ``msg``'s owner answered; an event if that recovers it."""
        if self._recovers(msg.tick) and self.watchdog.heard(msg.controller):
            self._event(
                "watchdog",
                f"controller {msg.controller} answers again: its commands are applied",
                controller=msg.controller,
                state="recovered",
            )

    # ------------------------------------------------------------------ events and outputs
    def _event(self, kind: str, message: str, **details: str) -> None:
        self._activity_pub.put(
            ActivityEvent(
                seq=self._event_seq,
                source="sim",
                kind=kind,
                message=message,
                tick=self.tick,
                stamp_ns=self.tick * self.period_ns,
                details=details,
            )
        )
        self._event_seq += 1
        log.info("%s: %s", kind, message)

    def _publish_clock(self) -> None:
        self._clock_pub.put(
            Clock(
                tick=self.tick,
                stamp_ns=self.tick * self.period_ns,
                period_ns=self.period_ns,
                paused=self.paused,
            )
        )

    def _boundary(self) -> None:
        before = self.table.owners()
        installed = self.table.boundary(self.tick)
        if not installed:
            return
        self.mixer.forget_commands(self.table.owners() - before)
        reply = ClaimsReply(claims=dict(self.table.claims), effective_tick=self.tick)
        done = [(p, d) for p, d in self._claim_waiters if p.installed]
        self._claim_waiters = [(p, d) for p, d in self._claim_waiters if not p.installed]
        for _, deferred in done:
            deferred.reply(reply)
        self.watchdog.forget(self.table.owners())
        self._event(
            "claims",
            f"claim table installed at tick {self.tick}",
            **{k: v for k, v in sorted(self.table.claims.items())},
        )

    def _publish_states(self, tick: int, stamp_ns: int) -> None:
        position, velocity, effort = self.world.read_joints()
        last = self._last_states
        last.clear()
        for robot, pub, slots, names in self._robots:
            if slots is None:
                msg = JointState(
                    robot=robot,
                    tick=tick,
                    stamp_ns=stamp_ns,
                    names=names,
                    position=tuple(position),
                    velocity=tuple(velocity),
                    effort=tuple(effort),
                )
            else:
                msg = JointState(
                    robot=robot,
                    tick=tick,
                    stamp_ns=stamp_ns,
                    names=names,
                    position=tuple([position[i] for i in slots]),
                    velocity=tuple([velocity[i] for i in slots]),
                    effort=tuple([effort[i] for i in slots]),
                )
            pub.put(msg)
            last.append((pub, msg))

    def _publish_truth(self, tick: int, stamp_ns: int) -> None:
        self._publish_clock()
        for robot, copy, pub in self._truth_pubs:
            x, y, theta, v, omega = self.world.base_pose(copy)
            pub.put(
                BasePose(
                    robot=robot,
                    frame="world",
                    tick=tick,
                    stamp_ns=stamp_ns,
                    x_m=x,
                    y_m=y,
                    theta_rad=theta,
                    v_m_s=v,
                    omega_rad_s=omega,
                )
            )
        for robot, copy, pub in self._base_state_pubs:
            position, orientation, velocity, angular = self.world.base_state(copy)
            pub.put(
                BaseState(
                    robot=robot,
                    frame="world",
                    tick=tick,
                    stamp_ns=stamp_ns,
                    position_m=position,
                    orientation_xyzw=orientation,
                    linear_velocity_m_s=velocity,
                    angular_velocity_rad_s=angular,
                )
            )

    # ------------------------------------------------------------------ the tick
    def _accept(self, received: Any) -> None:
        msg: JointEffortCommand = received.message
        key_controller = received.key_expr.rsplit("/", 1)[-1]
        if msg.controller != key_controller:
            self.mixer.rejected += len(msg.names) or 1
            return
        self._heard(msg)
        names = msg.names
        if self._qualified:  # <prefix>/<robot>/effort_command/<controller>
            table = self._qualified.get(received.key_expr.rsplit("/", 3)[-3])
            if (
                table is not None
            ):  # a name the robot does not have maps to "" (rejected by the mixer)
                names = tuple(table.get(n, "") for n in names)
        self.mixer.offer(msg.controller, msg.tick, names, msg.effort)

    def _collect(self, owners: frozenset[str]) -> bool:
        """Take commands until every awaited owner answered tick k or the deadline passed.

        Returns:
            True if the deadline passed with an awaited owner silent.
        """
        lockstep = self.config.mode == "lockstep"
        answered = self.mixer.answered
        tripped = self.watchdog.tripped
        # lockstep stops waiting for a tripped owner (a dead one must not slow the run); realtime
        # waits for every owner until the period ends anyway, so a tripped one that answers on
        # time again is heard within its tick (and recovers: see _recovers)
        waiting = [o for o in owners if o not in tripped] if lockstep else list(owners)
        commands = self._commands
        now = time.monotonic()
        if lockstep:
            deadline = now + self.config.lockstep_deadline_s
            republish_s = self.config.republish_s
            next_republish = now + republish_s if republish_s > 0 else float("inf")
        else:
            # the rest of the tick must fit before the period ends: an owner whose command has not
            # come by then is late whatever the simulator waits (it is held, then safe), and a
            # wait to the period's very end made every such tick an overrun (the loop then left
            # SCHED_FIFO after FIFO_GIVE_UP_TICKS of them, for a remote host over a 2 ms round trip)
            deadline = self.pacer.next_deadline_ns / 1e9 - self._work_reserve_s
            next_republish = float("inf")
        # take what has already arrived (late ones are counted, early ones applied)
        while (r := commands.poll()) is not None:
            self._accept(r)
        while True:
            if all(o in answered for o in waiting):
                return False
            now = time.monotonic()
            if now >= deadline:
                return True
            if now >= next_republish:
                for pub, msg in self._last_states:
                    pub.put(msg)
                self.outbox.flush()
                self.republished += 1
                next_republish = now + self.config.republish_s
            r = commands.recv(min(deadline, next_republish) - now)
            if r is not None:
                self._accept(r)

    def run_tick(self) -> None:
        """One tick of the protocol (boundary, publish, collect, apply, step)."""
        self._boundary()
        tick = self.tick
        stamp_ns = tick * self.period_ns
        self.mixer.begin(tick)
        owners = self.table.owners()
        self._publish_states(tick, stamp_ns)
        if self.hosts:
            if not self._all_local(owners):
                self.outbox.flush()  # an owner in another process waits for the states: now
            self._step_hosts()
        if tick % self.config.publish_every_ticks == 0:
            self._publish_truth(tick, stamp_ns)
        self.outbox.flush()  # states, clock, ground truth (colocated: the hosts' messages too) in one burst
        timed_out = self._collect(owners)
        self.mixer.hold(owners, self._hold_age, self.watchdog.tripped)
        if tick % STATISTICS_EVERY_TICKS == 0 and tick > 0:
            self._stats_pub.put(self.stats())
        if self._apply_log is not None:
            self._apply_log.write(tick, self.mixer.slot_owners, self.mixer.applied_by)
        newly, recovered = self.watchdog.end_tick(owners, self.mixer.answered)
        for name in newly:
            self._event(
                "watchdog",
                f"controller {name} missed {self.config.watchdog_ticks} ticks: safe command on "
                + ", ".join(self.table.interfaces_of(name)),
                controller=name,
                state="tripped",
                interfaces=",".join(self.table.interfaces_of(name)),
            )
        for name in recovered:
            self._event(
                "watchdog", f"controller {name} answers again", controller=name, state="recovered"
            )
        self.outbox.flush()  # statistics, if due
        self.world.step(self.mixer.effort, self.config.control_period_ticks)
        if timed_out and self.config.mode == "realtime":
            # a tick preempted for milliseconds says nothing of the work: one late tick moves the
            # reserve by at most WORK_RESERVE_GAIN_UP * WORK_RESERVE_STEP_MAX_S
            error_s = min(
                time.monotonic() - self.pacer.next_deadline_ns / 1e9 + WORK_RESERVE_SLACK_S,
                WORK_RESERVE_STEP_MAX_S,
            )
            gain = WORK_RESERVE_GAIN_UP if error_s > 0 else WORK_RESERVE_GAIN_DOWN
            limit_s = WORK_RESERVE_MAX_SHARE * self.pacer.period_ns / 1e9
            self._work_reserve_s = min(
                max(self._work_reserve_s + gain * error_s, WORK_RESERVE_MIN_S), limit_s
            )
        self.physics_steps += self.config.control_period_ticks
        self.rtf.advance(self.period_ns)
        self.ticks += 1
        self.tick = tick + 1


__all__ = ["TickProtocol", "STATISTICS_EVERY_TICKS", "WORK_RESERVE_MIN_S"]
