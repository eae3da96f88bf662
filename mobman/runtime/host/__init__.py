"""The controller host: runs controller instances of the registered types for one robot.

A host is the process-side half of ros2_control's controller manager (thesis §4.2.5–4.2.6: "read
→ update every active controller → write" at 1 kHz). It owns any number of controllers of the
types registered in :mod:`mobman.control` (plus ``mobman.controllers`` entry points and
``--plugin`` modules), for one robot: a group of a robot file (``--robot-file``; ``base``,
``arm``, the thesis's ``twil`` and ``wam``), and:

* **the loop** — on every new JointState of its robot (``<prefix>/<robot>/joint_states``,
  latest-value subscriber) it first applies, at this tick boundary, every lifecycle request and
  parameter change waiting; then it publishes the odometry (a base); then each active controller
  answers the tick with one JointEffortCommand on ``<prefix>/<robot>/effort_command/<name>``
  tagged with the state's tick. Every active controller answers **every** tick (the lockstep
  simulator waits for its owners). A state re-sent by the simulator (same tick) is not answered
  twice.
* **update rates** — a controller with ``update_rate`` R on a simulator of rate S (S/R an integer
  N, ``controller_manager.update_rate`` in ``controllers.yaml``) recomputes on every N-th tick
  counted from its activation tick and, on the ticks between, publishes its last command again
  (a zero-order hold), tagged with the current tick. ``update_rate: 0`` = every tick.
* **references** — on ``<prefix>/<robot>/<name>/reference``, typed by the controller type's
  ``reference_type``, kept in a queue and drained at each tick boundary; the latest one is handed
  to the controller's next update. References that arrive while the controller is not active are
  discarded (a reference is for the active controller, never a stale goal for a later activation).
* **auxiliary states** — a controller whose ``auxiliary_robots`` names other robots (the base's
  gain-scheduled controllers name the arm) gets, before each update, the newest joint state of each
  of them of a tick before the update's (:mod:`.auxiliary`: deterministic in lockstep, in either
  placement), through ``accept_auxiliary_state``; a state it refuses is counted and logged.
* **status** — ControllerStatus on ``<prefix>/<robot>/<name>/status`` every
  ``status_every_ticks`` updates, and at once whenever the update goes from ok to failed or back,
  the goal is reached or lost (``goal_reached``) or a reference is taken or refused (the counts
  ``accepted_references`` / ``rejected_references``).
* **faults** — :meth:`Controller.update` never raises by contract; should a (third-party)
  controller raise anyway or return a bad command, the host sends the safe command (zero effort
  on its joints), publishes ``ok=False`` with the error and keeps the error in
  ``ControllerState.last_error`` (cleared when it recovers); an ActivityEvent of kind
  ``controller_error`` (``controller_recovered``) marks each transition. The controller stays
  active: whether to switch to a fallback is the supervisor's decision.
* **timing** — per controller: update duration p50/p99 over a window of recent updates, the
  maximum since activation, and overruns (an update longer than the controller's period); in
  the ``get_state`` and ``list`` replies (:class:`mobman.msgs.ControllerTiming`).
* **context** — each controller is configured with a
  :class:`~mobman.control.context.ControllerContext`: the robot file, its group, the odometry,
  the period and a logger, from which it builds its models and default limits.
* **lifecycle queries** on ``<prefix>/host/<host>/<verb>``; see :mod:`mobman.msgs.host` for the
  table of verbs, request and reply types and error codes. They are the host component's loop
  queries (:mod:`mobman.runtime.component`): answered in the loop's thread at a tick boundary
  (or, when no state arrives for 50 ms — paused or absent simulator — between ticks), so every
  change happens between two ticks. ``activate`` latches the newest joint state; it waits for
  the first one if none has arrived yet (a deferred reply, up to ``query_wait_s``, then an Error
  ``no_state``).
* **placement** — isolated, the host is a process of its own (:func:`host_cli`) subscribing to
  its robot's states; colocated, it runs inside the simulator's process (``mobman sim
  --colocate``), which calls :meth:`ControllerHost.step` with each state and takes the commands
  through ``command_sink`` (:func:`parse_host_command` reads the same command line).
* **liveliness** — token ``<prefix>/alive/host/<host>``; an ActivityEvent (kind
  ``controller_state``) on ``<prefix>/activity/<host>`` on every lifecycle change.
* **odometry** (a ``diff_drive`` group) — BasePose (frame ``odom``) on ``<prefix>/<robot>/odometry``
  every tick from the group's wheel angles (:class:`mobman.control.Odometry`; r and b from the
  robot description or the robot file's URDF), whichever controller is active. Controllers get
  this integrator in their :class:`~mobman.control.context.ControllerContext` at configure
  (``nonsmooth_backstepping`` shares it), so their goals are in the published odom frame. The odom frame is the
  pose at the first state received (and again after the simulator's tick goes backwards, i.e. a
  simulator reset).

**Start-up**: the host loads and configures the controllers of its name in the configuration
(``--no-preload``: only those named with ``--activate``) and activates none of them on its own:
the supervisor's start-up list (the ``active: true`` ones) activates them with a switch, like any
other activation, so nothing is activated twice. Only a stack without a supervisor (the
scenarios' harness, benchmarks, tests) names controllers with ``--activate``; they are activated
on the first joint state.

Modules: :mod:`.config` (what a host runs, plugins), :mod:`.slot` (one controller with its
endpoints and timing), :mod:`.auxiliary` (other robots' states), :mod:`.lifecycle` (the transitions and the reports), :mod:`.tick` (one
tick: references, updates, commands, statuses, odometry), :mod:`.service` (the component: queries
and loop), :mod:`.cli` (the service command and its parser for colocation).
"""

from mobman.runtime.component import Refused
from mobman.runtime.host.cli import host_cli, parse_host_command
from mobman.runtime.host.config import HostConfig, import_plugin
from mobman.runtime.host.service import IDLE_S, VERBS, ControllerHost
from mobman.runtime.host.slot import ControllerSlot

__all__ = [
    "HostConfig",
    "ControllerHost",
    "ControllerSlot",
    "Refused",
    "VERBS",
    "IDLE_S",
    "host_cli",
    "import_plugin",
    "parse_host_command",
]
