"""The effort source of the identification scenario.

Exciting wheel torques and, on ``twil_wam``, an arm held in place.

``python -m services.ident.excitation --world twil|twil_wam [--controller excite]
[--arm-controller arm_hold] [bus options]``

* Wheels: answers every new ``twil`` JointState tick with the torques of
  :class:`mobman.ident.excitation.WheelExcitation` (profile :func:`profile_for_world`), as
  controller ``excite`` on ``<prefix>/twil/effort_command/excite``. Gains are scaled with the
  nominal K7, K8 of the URDF.
* Arm (``twil_wam`` only): answers every ``wam`` tick with ``gravity_hold`` of
  :mod:`mobman.control.gravity_hold` (Pinocchio gravity + inertia-scaled joint PD about the pose
  of the first state, i.e. the simulator's initial arm pose, natural frequency ``--arm-wn``,
  default 100 rad/s: stiff, so the arm moves with the base as the K-model assumes) as controller
  ``arm_hold``. This
  stands in for services/wam_ctrl's controller host until it exists; the library controller is
  the same.

Output depends only on the states: reproducible in lockstep.
"""

from __future__ import annotations

import logging
import threading

import typer

from mobman.bus import Bus, Keys
from mobman.ident.excitation import WheelExcitation, profile_for_world
from mobman.models.differential_drive import wheel_speeds_to_u
from mobman.models.twil import WHEEL_JOINTS
from mobman.msgs import JointEffortCommand, JointState
from mobman.resources import robots_dir
from mobman.runtime.service import (
    BusOptions,
    setup_logging,
    stop_event_on_signals,
    with_bus_options,
)

log = logging.getLogger("mobman.ident.excitation")
ROBOTS = robots_dir()
#: Natural frequency of the arm hold [rad/s]. The K-model treats the arm as rigid: a soft hold
#: (10 rad/s) let the arm lag the base's yaw (0.3 rad deviations) and K8 came out 35 % high; at
#: 100 rad/s the arm stays within ~4 mrad of its pose (1 ms period: wn T = 0.1, stable).
ARM_WN_RAD_S = 100.0


def run_source(
    bus: Bus,
    world: str,
    controller: str,
    arm_controller: str,
    stop: threading.Event,
    arm_q: list[float] | None = None,
    arm_wn_rad_s: float = ARM_WN_RAD_S,
) -> int:
    """Answer ticks until ``stop``; returns the wheel ticks answered."""
    import numpy as np

    from mobman.models.twil import twil_parameters_from_urdf, twil_urdf_name

    urdf = ROBOTS / twil_urdf_name(world)
    params = twil_parameters_from_urdf(urdf, arm_q)
    law = WheelExcitation(profile_for_world(world), params.K7, params.K8)
    keys = Keys(bus.prefix)
    base_states = bus.subscriber(keys.joint_states("twil"), JointState, mode="latest")
    base_pub = bus.publisher(keys.effort_command("twil", controller), JointEffortCommand)
    arm = None
    if world == "twil_wam":
        from mobman.control.computed_torque import make_arm_model
        from mobman.control.interface import JointStateView, create_controller

        arm = create_controller("gravity_hold", arm_controller, model=make_arm_model("pinocchio"))
        arm.configure({"natural_frequency_rad_s": arm_wn_rad_s})
        arm_states = bus.subscriber(keys.joint_states("wam"), JointState, mode="latest")
        arm_pub = bus.publisher(keys.effort_command("wam", arm_controller), JointEffortCommand)
    bus.liveliness_token(keys.alive(f"effort_player/{controller}"))
    last_base, last_arm, answered = -2, -2, 0
    index: tuple[int, int] | None = None
    while not stop.is_set():
        got = base_states.recv(0.002 if arm is not None else 0.1)
        if got is not None and got.message.tick != last_base:
            s = got.message
            last_base = s.tick
            if index is None:
                index = (s.names.index(WHEEL_JOINTS[0]), s.names.index(WHEEL_JOINTS[1]))
            v, w = wheel_speeds_to_u(
                s.velocity[index[0]], s.velocity[index[1]], params.radius_m, params.half_track_m
            )
            tr, tl = law.torques(s.stamp_ns * 1e-9, v, w)
            base_pub.put(
                JointEffortCommand(
                    controller=controller,
                    tick=s.tick,
                    names=WHEEL_JOINTS,
                    effort=(tr, tl),
                    stamp_ns=s.stamp_ns,
                )
            )
            answered += 1
        if arm is not None:
            behind = last_arm < last_base
            a = arm_states.recv(0.05) if behind else arm_states.poll()
            if a is not None and a.message.tick != last_arm:
                m = a.message
                last_arm = m.tick
                view = JointStateView.from_msg(m)
                if arm.state.value != "active":
                    arm.activate(view)
                result = arm.update(m.tick, m.stamp_ns * 1e-9, 1e-3, view)
                arm_pub.put(
                    JointEffortCommand(
                        controller=arm_controller,
                        tick=m.tick,
                        names=arm.joints,
                        effort=tuple(np.asarray(result.efforts).tolist()),
                        stamp_ns=m.stamp_ns,
                    )
                )
    return answered


@with_bus_options
def main(
    world: str = typer.Option("twil", "--world", help="twil or twil_wam."),
    controller: str = typer.Option(
        "excite", "--controller", help="Controller name of the wheel torques."
    ),
    arm_controller: str = typer.Option(
        "arm_hold", "--arm-controller", help="Controller name of the arm hold."
    ),
    arm: tuple[float, float, float, float, float, float, float] | None = typer.Option(
        None, "--arm", help="Arm pose Q1..Q7 for the nominal K7, K8 (gain scaling only)."
    ),
    arm_wn: float = typer.Option(
        ARM_WN_RAD_S, "--arm-wn", help="Arm hold natural frequency [rad/s]."
    ),
    *,
    bus_options: BusOptions,
) -> None:
    """Exciting wheel torques for identification (and an arm hold on twil_wam)."""
    setup_logging(f"excitation/{controller}")
    stop = stop_event_on_signals()
    with Bus(bus_options.config()) as bus:
        n = run_source(
            bus, world, controller, arm_controller, stop, list(arm) if arm else None, arm_wn
        )
    log.info("answered %d ticks", n)


if __name__ == "__main__":
    typer.run(main)
