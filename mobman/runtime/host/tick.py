"""One tick of a controller host.

At the boundary the queries waiting, then per active controller its reference, its update (or the
zero-order hold between updates of a slower controller), its command and its status, then the wheel
odometry.

:class:`Tick` is a mixin of :class:`mobman.runtime.host.service.ControllerHost`.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Sequence

import numpy as np

from mobman.bus import Publisher
from mobman.control import JointStateView, Odometry
from mobman.msgs import BasePose, ControllerStatus, JointEffortCommand, JointState
from mobman.runtime.host.auxiliary import AuxiliaryStates
from mobman.runtime.host.slot import ControllerSlot

log = logging.getLogger("mobman.host")

#: References that reach inactive controllers are discarded every this many ticks.
DISCARD_EVERY_TICKS = 100


class Tick:
    """The per-tick work of a host (mixin; :meth:`_boundary` is the host's)."""

    slots: dict[str, ControllerSlot]
    odometry: Odometry | None
    command_sink: Callable[[JointEffortCommand], None] | None
    auxiliary: AuxiliaryStates
    _answered_tick = -1
    _odom_restart = False
    _odom_pub: Publisher[BasePose] | None = None
    _wheel_index: tuple[int, int] | None = None
    _wheel_names: tuple[str, ...] | None = None
    _wheels: tuple[str, str] | None = None

    def _odometry_step(self, view: JointStateView) -> None:
        odom = self.odometry
        if odom is None or self._odom_pub is None:
            return
        if self._wheel_names is not view.names:
            right, left = self._wheels or ("", "")
            try:
                self._wheel_index = (view.names.index(right), view.names.index(left))
            except ValueError:
                self._wheel_index = None
            self._wheel_names = view.names
        if self._wheel_index is None:
            return
        ir, il = self._wheel_index
        t_s = view.stamp_ns * 1e-9
        if self._odom_restart:
            odom.reset(float(view.position[ir]), float(view.position[il]), stamp_s=t_s)
            self._odom_restart = False
        x, y, th = odom.update(
            float(view.position[ir]),
            float(view.position[il]),
            float(view.velocity[ir]),
            float(view.velocity[il]),
            t_s,
        )
        self._odom_pub.put(
            BasePose(
                robot=self.robot,
                frame="odom",
                tick=view.tick,
                stamp_ns=view.stamp_ns,
                x_m=x,
                y_m=y,
                theta_rad=th,
                v_m_s=odom.v_m_s,
                omega_rad_s=odom.omega_rad_s,
            )
        )

    def _answer(self, slot: ControllerSlot, view: JointStateView) -> None:
        c = slot.controller
        tick = view.tick
        if slot.ref_sub is not None:
            for r in slot.ref_sub.drain():
                slot.pending_reference = r.message
        due = (tick - slot.active_since_tick) % slot.divisor == 0 or slot.last_update_t_s is None
        if due:
            t_s = view.stamp_ns * 1e-9
            dt_s = (
                slot.divisor * self.period_s
                if slot.last_update_t_s is None
                else t_s - slot.last_update_t_s
            )
            reference, slot.pending_reference = slot.pending_reference, None
            n = len(c.joints)
            t0 = time.perf_counter_ns()
            if slot.controller.auxiliary_robots:
                self._hand_auxiliary(slot)
            try:
                result = c.update(tick, t_s, dt_s, view, reference)
                efforts = result.efforts
                if type(efforts) is not np.ndarray or efforts.dtype != np.float64:
                    efforts = np.asarray(efforts, dtype=np.float64)
                ok, error, status = result.ok, result.error, result.status
                reached = bool(result.goal_reached)
                # (a few values: Python's isfinite over the list beats numpy's isfinite + all)
                if efforts.shape != (n,) or not all(map(math.isfinite, efforts.tolist())):
                    efforts, ok, error = np.zeros(n), False, f"bad command {result.efforts!r}"
            except Exception as exc:
                efforts, ok, error, status = np.zeros(n), False, f"{type(exc).__name__}: {exc}", ()
                reached = False
                if slot.ok:  # the first failure of a streak, with its traceback (not one per tick)
                    log.exception(
                        "controller %s raised in update at tick %d (safe command until it recovers)",
                        slot.name,
                        tick,
                    )
            dt_ns = time.perf_counter_ns() - t0
            slot.durations_ns.append(dt_ns)
            slot.max_ns = max(slot.max_ns, dt_ns)
            if dt_ns > slot.divisor * self.period_s * 1e9:
                slot.overruns += 1
            slot.updates += 1
            slot.last_update_t_s = t_s
            slot.last_efforts = tuple(efforts.tolist())
            changed = ok != slot.ok
            if not ok:
                slot.failed += 1
                slot.last_error = error or "update failed"
            if changed:
                slot.ok = ok
                if ok:
                    slot.last_error = ""
                    self._event(
                        "controller_recovered",
                        f"controller {slot.name} updates fine again at tick {tick}",
                        (),
                        controller=slot.name,
                    )
                else:
                    self._event(
                        "controller_error",
                        f"controller {slot.name} failed at tick {tick}: {error}",
                        (self.controller_state(slot),),
                        controller=slot.name,
                        error=error,
                    )
            # a goal reached or lost, a reference taken or refused: published at once too, so a
            # client waiting for its goal (mobman control goal --wait) hears of it without the decimation
            goal = (ok and reached, c.accepted_references, c.rejected_references)
            if goal != slot.last_goal:
                slot.last_goal = goal
                changed = True
            if (
                changed
                or slot.updates % self.config.status_every_ticks == 1
                or self.config.status_every_ticks == 1
            ):
                self._publish_status(slot, view, ok, error, status, goal[0])
        assert slot.cmd_pub is not None
        command = JointEffortCommand(
            controller=slot.name,
            tick=tick,
            names=c.joints,
            effort=slot.last_efforts,
            stamp_ns=view.stamp_ns,
        )
        if self.command_sink is not None:
            self.command_sink(command)
        slot.cmd_pub.put(command)
        slot.ticks += 1
        slot.last_tick = tick

    def _hand_auxiliary(self, slot: ControllerSlot) -> None:
        """Give the controller each auxiliary robot's newest state it has not had yet."""
        c = slot.controller
        auxiliary = self.auxiliary
        for robot in c.auxiliary_robots:
            view = auxiliary.view(robot)
            if view is None or slot.auxiliary_seen.get(robot) is view:
                continue
            slot.auxiliary_seen[robot] = view
            try:
                c.accept_auxiliary_state(robot, view)
            except Exception as exc:
                slot.auxiliary_failures += 1
                if slot.auxiliary_failures <= 3:
                    log.warning(
                        "controller %s refused the state of %s at tick %d: %s",
                        slot.name,
                        robot,
                        view.tick,
                        exc,
                    )

    def _publish_status(
        self,
        slot: ControllerSlot,
        view: JointStateView,
        ok: bool,
        error: str,
        status: Sequence[float],
        goal_reached: bool,
    ) -> None:
        c = slot.controller
        names = c.status_names
        values = tuple(float(v) if math.isfinite(v) else 0.0 for v in status)
        if len(values) != len(names):
            names, values = (), ()
        assert slot.status_pub is not None
        slot.status_pub.put(
            ControllerStatus(
                controller=slot.name,
                tick=view.tick,
                stamp_ns=view.stamp_ns,
                ok=ok,
                error=error[:4000],
                names=names,
                values=values,
                goal_reached=goal_reached,
                accepted_references=c.accepted_references,
                rejected_references=c.rejected_references,
                reference_error=c.last_reference_error[:4000],
            )
        )

    def step(self, msg: JointState) -> None:
        """Handle one new joint state: boundary (requests), odometry, every active controller."""
        view = JointStateView.from_msg(msg)
        if msg.tick < self.tick:
            log.warning(
                "tick went back from %d to %d (simulator reset): odometry restarts",
                self.tick,
                msg.tick,
            )
            self._odom_restart = True
            for slot in self.slots.values():
                if slot.active_since_tick >= 0:
                    slot.active_since_tick = msg.tick
                    slot.last_update_t_s = None
            self._answered_tick = msg.tick - 1
            self.auxiliary.reset()
        self.tick, self.stamp_ns = msg.tick, msg.stamp_ns
        self._state = view
        self._boundary()
        if self.auxiliary.robots:
            self.auxiliary.advance(msg.tick)
        sweep = msg.tick % DISCARD_EVERY_TICKS == 0
        for slot in self.slots.values():
            if slot.active_since_tick >= 0 and slot.controller.state.value == "active":
                self._answer(slot, view)
            elif sweep and slot.ref_sub is not None:
                # references for an inactive controller are discarded (activation drains the
                # rest); swept now and then, not polled every tick
                slot.discarded_references += len(slot.ref_sub.drain())
        # after the commands (the simulator waits for those, not for this); a controller sharing
        # the integrator has already advanced it to this state, so this adds nothing twice
        self._odometry_step(view)
        self._answered_tick = msg.tick


__all__ = ["Tick", "DISCARD_EVERY_TICKS"]
