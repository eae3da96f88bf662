"""The PyBullet world of the simulator: any robot file's URDF on a flat floor.

One robot body (or ``copies`` of it), its joints split into the robot file's groups, efforts in,
joint states and the base's ground-truth pose out.

Modelling choices (they make the simulated robot the one the models in ``mobman.models``
describe; change them only on purpose):

* Gravity 9.81 m/s² along -z; a static plane at z = 0; physics step ``physics_dt_s`` (1 ms).
* The URDF loaded is the robot file's, prepared (:func:`mobman.description.robot_file.simulated_urdf`:
  ``package://`` meshes resolved through the package path, held joints welded where they are
  held). It is loaded with ``URDF_USE_INERTIA_FROM_FILE`` (PyBullet otherwise recomputes inertias
  from the collision shapes). A ``fixed_base`` robot (an arm) has its root at the world origin; a
  robot with a ``diff_drive`` group is a free body whose root link (the Twil's ``twil_base_link``,
  the axle centre) is placed so that the lowest collision point touches the floor.
* PyBullet's default linear and angular damping (0.04) is set to 0 on every link
  (``changeDynamics``): the thesis's models have no such damping. Joint damping is set to the
  URDF's ``<dynamics damping>``; the URDF's ``<dynamics friction>`` is realised as PyBullet's
  velocity motor with target velocity 0 and maximum force = friction (Coulomb-like), 0 = motor
  disabled, which is the default ``VELOCITY_CONTROL`` with force 0 that torque control needs.
* The groups decide the interfaces: a group's actuated joints (an arm's joints, a base's wheels)
  get an ``<joint>/effort`` command interface, limited by the robot file's effort limit (the
  URDF's unless overridden); a base's passive joints (a jointed caster's swivel and wheel) have
  state interfaces only. Commands are clamped to ±limit.
* Torques go in with ``setJointMotorControlArray(TORQUE_CONTROL)``, re-applied before every
  physics step (PyBullet forgets them after each step).
* Measured effort = the effort applied to the joint over the last tick (after clamping) for
  actuated joints, 0 for passive ones (PyBullet reports 0 motor torque under TORQUE_CONTROL; with
  zero joint damping/friction nothing else acts on a joint).
* Contacts (:func:`configure_contacts`, values from :class:`services.sim.config.ContactParams`,
  ``[sim.contacts]``): Bullet multiplies the two bodies' coefficients, so floor 1.0 × drive
  wheels 1.0 = an effective 1.0 (rubber on a floor); a rolling (jointed) caster link 1.0; a fixed
  caster link 0, frictionless (it stands for a swivel caster the URDF welds to the chassis); other
  links PyBullet's 0.5; rolling and spinning friction 0 (the models have none); restitution 0;
  Bullet's rigid contact. PyBullet's defaults (0.5 × 0.5 = 0.25) let the wheels slip under the
  controllers' accelerations. Friction is Bullet's pyramid, not its cone
  (``enableConeFriction=0``): the cone lets slowly rolling wheels creep sideways with no friction
  force, a heading drift the odometry cannot see (``ContactParams.cone_friction``).
* ``copies`` > 1 loads that many bodies of the same URDF (N robots in one world, for scaling).
  Copy 1 is the world as above; copy k ≥ 2 stands ``copy_spacing_m`` · (k − 1) further along
  +y, its groups are named ``<group>_k`` (``base_2``, ``arm_2``) and its joints are qualified
  ``<group>_k/<URDF joint>`` inside the simulator (interfaces ``base_2/wheel_left_joint/effort``),
  while its JointState carries the plain URDF names, so a controller of ``base`` runs unchanged
  on ``base_2``.
* ``payload`` (robots whose URDF has the WAM's massless ``wam_tool`` link): a point mass at the
  tool, written into that link's ``<inertial>`` (the mass at the centre of mass given in the tool
  frame, :func:`mobman.models.payload.urdf_with_payload`) before loading, so PyBullet lumps it
  into the last arm link as it does any fixed link, and Pinocchio's model of that URDF (or
  :func:`mobman.models.payload.add_payload`) is the same robot. The controllers are not told.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import tempfile
from collections.abc import Mapping, Sequence

import pybullet as pb

from mobman.description import RobotFile, load_robot_file
from mobman.description.robot_file import simulated_urdf
from mobman.errors import ConfigError, ModelError
from mobman.models.payload import Payload, urdf_with_payload
from services.sim.backend import (
    BaseMotion,
    JointSpec,
    copy_joint_name,
    copy_robot_name,
    payload_link,
    robot_joints,
    store_initial_state,
)
from services.sim.config import ContactParams

GRAVITY_M_S2 = 9.81
log = logging.getLogger("mobman.sim")
#: Gap [m] between the shapes and the floor above which a spawn height from bounding boxes is
#: lowered onto the floor (PyBulletBackend._lowest_point_below_base).
SPAWN_GAP_M = 1e-3


def contact_links(robot: RobotFile) -> tuple[frozenset[str], frozenset[str], frozenset[str]]:
    """(drive wheel links, rolling caster links, fixed caster links) of a robot file's bases.

    A caster link carried by a movable joint rolls (``castor_lateral_friction``); one the URDF
    welds to the chassis stands for a swivel caster it does not model, so it gets no friction.
    """
    urdf = robot.urdf
    wheels = frozenset(urdf.joint[w].child for b in robot.bases for w in b.wheels)
    rolling: set[str] = set()
    fixed: set[str] = set()
    for b in robot.bases:
        for link in b.casters:
            parent = urdf.parent_joint.get(link)
            (rolling if parent is not None and parent.movable else fixed).add(link)
    return wheels, frozenset(rolling), frozenset(fixed)


def _yaw_of(q: Sequence[float]) -> float:
    x, y, z, w = q
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def configure_contacts(
    body: int,
    floor: int | None,
    contacts: ContactParams,
    robot: RobotFile | None = None,
    *,
    physics_client_id: int = 0,
) -> dict[int, float]:
    """Set the contact parameters of ``body``'s links and of the ``floor`` (``changeDynamics``).

    Drive wheels get ``wheel_lateral_friction``, rolling caster links ``castor_lateral_friction``,
    fixed caster links 0 (:func:`contact_links`, from ``robot``'s groups; None: no wheels or
    casters), every other link ``body_lateral_friction``; every
    link and the floor get the rolling/spinning friction, restitution and (when enabled) contact
    stiffness/damping; the engine gets the friction model (cone or pyramid). The simulator and ``tests/test_models_twil_pybullet.py`` both call this,
    so the model tests measure the world the simulator runs.

    Args:
        body: PyBullet body id.
        floor: Body id of the floor plane (None: leave it alone).
        contacts: The parameters.
        robot: The robot file whose base groups name the wheels and casters.
        physics_client_id: PyBullet client.

    Returns:
        Link index (-1 = root) → the lateral friction set on it.
    """
    cid = physics_client_id
    # an engine-wide setting, set with the contacts it shapes (ContactParams.cone_friction)
    pb.setPhysicsEngineParameter(
        enableConeFriction=int(contacts.cone_friction), physicsClientId=cid
    )
    common: dict[str, float] = {
        "rollingFriction": contacts.rolling_friction,
        "spinningFriction": contacts.spinning_friction,
        "restitution": contacts.restitution,
    }
    if contacts.contact_stiffness_n_m > 0.0:
        common["contactStiffness"] = contacts.contact_stiffness_n_m
        common["contactDamping"] = contacts.contact_damping_n_s_m
    if floor is not None:
        pb.changeDynamics(
            floor,
            -1,
            lateralFriction=contacts.floor_lateral_friction,
            physicsClientId=cid,
            **common,
        )
    wheels, rolling, fixed = contact_links(robot) if robot is not None else ((),) * 3
    set_on: dict[int, float] = {}
    for link in range(-1, pb.getNumJoints(body, physicsClientId=cid)):
        name = pb.getJointInfo(body, link, physicsClientId=cid)[12].decode() if link >= 0 else ""
        if name in wheels:
            mu = contacts.wheel_lateral_friction
        elif name in rolling:
            mu = contacts.castor_lateral_friction
        elif name in fixed:
            mu = 0.0
        else:
            mu = contacts.body_lateral_friction
        pb.changeDynamics(body, link, lateralFriction=mu, physicsClientId=cid, **common)
        set_on[link] = mu
    return set_on


class PyBulletBackend:
    """One PyBullet physics client with the world's robot body (or ``copies`` of it).

    The simulator's default :class:`services.sim.backend.Backend` (``--backend pybullet``).

    Args:
        world: A robot file (:func:`mobman.description.load_robot_file`: a packaged robot's name,
            ``twil``, ``wam``, ``twil_wam``, or a YAML file's path), or a loaded one.
        physics_dt_s: Physics step [s].
        gui: Open the PyBullet GUI instead of the headless DIRECT client.
        contacts: Contact parameters (:func:`configure_contacts`); None: ``ContactParams()``.
        copies: Bodies of the world's URDF to load (robots of copy k ≥ 2 are ``<robot>_k``).
        copy_spacing_m: Distance [m] along +y between consecutive copies.
        payload: A point mass at the WAM's tool (None or mass 0: none; module docstring).

    Raises:
        ConfigError: An unknown or bad robot file, copies < 1, or a payload on a world without
            the WAM's tool.
    """

    backend = "pybullet"

    def __init__(
        self,
        world: str | RobotFile,
        *,
        physics_dt_s: float = 0.001,
        gui: bool = False,
        contacts: ContactParams | None = None,
        copies: int = 1,
        copy_spacing_m: float = 2.0,
        payload: Payload | None = None,
    ) -> None:
        robot = world if isinstance(world, RobotFile) else load_robot_file(world)
        if copies < 1:
            raise ConfigError("copies", "an integer >= 1", copies)
        try:
            path = simulated_urdf(robot)
        except ModelError as exc:
            raise ConfigError(
                "world", f"a robot whose URDF loads ({exc.message})", str(world)
            ) from None
        fixed = robot.fixed_base
        self.robot_file = robot
        self.payload = payload if payload is not None and payload.mass_kg > 0.0 else None
        if self.payload is not None:
            try:
                payload_xml = urdf_with_payload(path.read_text(), self.payload, payload_link(robot))
            except ModelError as exc:
                raise ConfigError(
                    "payload.mass_kg",
                    f"0 on a robot without a massless tool link ({exc})",
                    self.payload.mass_kg,
                ) from None
        self.name = robot.name
        self.fixed_base = fixed
        self.physics_dt_s = physics_dt_s
        self.copy_spacing_m = float(copy_spacing_m)
        self.cid = pb.connect(pb.GUI if gui else pb.DIRECT)
        cid = self.cid
        pb.resetSimulation(physicsClientId=cid)
        pb.setGravity(0.0, 0.0, -GRAVITY_M_S2, physicsClientId=cid)
        pb.setTimeStep(physics_dt_s, physicsClientId=cid)
        plane = pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=cid)
        self.floor = pb.createMultiBody(0.0, plane, physicsClientId=cid)
        load_path = str(path)
        if self.payload is not None:
            fd, load_path = tempfile.mkstemp(prefix="mobman_payload_", suffix=".urdf")
            with os.fdopen(fd, "w") as f:
                f.write(payload_xml)
        try:
            self.bodies: tuple[int, ...] = tuple(
                pb.loadURDF(
                    load_path,
                    [0.0, self.copy_spacing_m * k, 0.0],
                    useFixedBase=fixed,
                    flags=pb.URDF_USE_INERTIA_FROM_FILE | pb.URDF_USE_IMPLICIT_CYLINDER,
                    physicsClientId=cid,
                )
                for k in range(copies)
            )
        finally:
            if self.payload is not None:
                os.unlink(load_path)
        self.body = self.bodies[0]
        self.base_link = pb.getBodyInfo(self.body, physicsClientId=cid)[0].decode()

        joints: list[JointSpec] = []
        movable = [
            info[1].decode()
            for j in range(pb.getNumJoints(self.body, physicsClientId=cid))
            if (info := pb.getJointInfo(self.body, j, physicsClientId=cid))[2] != pb.JOINT_FIXED
        ]
        try:
            owner = robot_joints(robot, movable)
        except ModelError as exc:
            raise ConfigError("world", exc.message, str(world)) from None
        for k, body in enumerate(self.bodies, start=1):
            for j in range(pb.getNumJoints(body, physicsClientId=cid)):
                info = pb.getJointInfo(body, j, physicsClientId=cid)
                if info[2] == pb.JOINT_FIXED:
                    continue
                urdf_name = info[1].decode()
                group = owner[urdf_name]
                joints.append(
                    JointSpec(
                        copy_joint_name(urdf_name, group, k),
                        j,
                        copy_robot_name(group, k),
                        robot.effort_limits.get(urdf_name, 0.0),
                        float(info[6]) if robot.joint_damping else 0.0,
                        float(info[7]) if robot.joint_friction else 0.0,
                        body,
                        urdf_name,
                    )
                )
        self.joints: tuple[JointSpec, ...] = tuple(joints)
        self.joint_names = tuple(j.name for j in joints)
        self.actuated: tuple[JointSpec, ...] = tuple(j for j in joints if j.actuated)
        self.actuated_names = tuple(j.name for j in self.actuated)
        self.effort_limits = tuple(j.effort_limit for j in self.actuated)
        #: position of each actuated joint in the all-joints arrays
        self._actuated_slot = [self.joint_names.index(n) for n in self.actuated_names]
        # per body: (body, its joint indices, its actuated joint indices, its actuated slice)
        self._groups: list[tuple[int, list[int], list[int], slice]] = []
        start = 0
        for body in self.bodies:
            act = [j.index for j in self.actuated if j.body == body]
            self._groups.append(
                (
                    body,
                    [j.index for j in joints if j.body == body],
                    act,
                    slice(start, start + len(act)),
                )
            )
            start += len(act)
        #: PyBullet indices of copy 1's joints / actuated joints (every copy has the same ones)
        self.joint_indices = self._groups[0][1]
        self.actuated_indices = self._groups[0][2]
        self.robots: dict[str, tuple[int, ...]] = {}
        for i, spec in enumerate(joints):
            self.robots.setdefault(spec.robot, ())
            self.robots[spec.robot] += (i,)
        #: free-base copies: the base group's name (``base``, ``base_2`` …) → copy index (0-based)
        self.bases: dict[str, int] = {
            copy_robot_name(b.name, k + 1): k for b in robot.bases[:1] for k in range(copies)
        }

        self.contacts = contacts if contacts is not None else ContactParams()
        for k, body in enumerate(self.bodies):
            for link in range(-1, pb.getNumJoints(body, physicsClientId=cid)):
                pb.changeDynamics(
                    body, link, linearDamping=0.0, angularDamping=0.0, physicsClientId=cid
                )
            for spec in joints:
                if spec.body == body:
                    pb.changeDynamics(
                        body, spec.index, jointDamping=spec.damping, physicsClientId=cid
                    )
            # the floor once; every copy's links get the same values (one URDF), kept from copy 1
            friction = configure_contacts(
                body, self.floor if k == 0 else None, self.contacts, robot, physics_client_id=cid
            )
            if k == 0:
                self.lateral_friction = friction
            mine = [j for j in joints if j.body == body]
            pb.setJointMotorControlArray(
                body,
                [j.index for j in mine],
                pb.VELOCITY_CONTROL,
                targetVelocities=[0.0] * len(mine),
                forces=[j.friction for j in mine],
                physicsClientId=cid,
            )
        dyn = pb.getDynamicsInfo(self.body, -1, physicsClientId=cid)
        self._inertial_in_link = (tuple(dyn[3]), tuple(dyn[4]))
        self._link_in_inertial = pb.invertTransform(dyn[3], dyn[4])
        self.spawn_height_m = 0.0 if fixed else self._lowest_point_below_base()
        self.applied = [0.0] * len(self.actuated)
        rest = robot.rest_positions()  # the robot file's initial poses (0 where it gives none)
        self.initial_positions: dict[str, float] = {
            j.name: rest.get(j.urdf_name, 0.0) for j in self.joints
        }
        self.initial_base: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self.reset()
        self.stiff_damping = self._check_damping()

    # ------------------------------------------------------------------ set-up helpers
    def _check_damping(self) -> tuple[str, ...]:
        """The joints whose URDF damping PyBullet's explicit step cannot take (warned once).

        A joint of damping c [N·m·s/rad] and effective inertia I [kg·m²] (the mass matrix's
        diagonal at the initial pose) has c·dt/I > 1 when the damping would stop it within one
        step: PyBullet then overshoots (the TIAGo's wrist on its Gazebo URDF, c = 1 on
        I ≈ 1e-5, drifted 3.4 rad in 5 s).
        """
        cid = self.cid
        mine = [j for j in self.joints if j.body == self.body]
        if not any(j.damping > 0.0 for j in mine):
            return ()
        positions = [self.initial_positions[j.name] for j in mine]
        mass = pb.calculateMassMatrix(self.body, positions, physicsClientId=cid)
        offset = len(mass) - len(mine)  # a free base's six coordinates come first
        stiff = tuple(
            j.urdf_name
            for i, j in enumerate(mine)
            if j.damping > 0.0 and j.damping * self.physics_dt_s > mass[offset + i][offset + i]
        )
        if stiff:
            log.warning(
                "%s: the URDF damping of %s exceeds what PyBullet's explicit %g s step can take "
                "(damping * dt > inertia): they may oscillate and drift; set joint_damping: false "
                "in the robot file to simulate them without it",
                self.name,
                ", ".join(stiff),
                self.physics_dt_s,
            )
        return stiff

    def _lowest_point_below_base(self) -> float:
        """Height [m] of the root link frame with the robot at rest on the floor, all joints at 0.

        The lowest point of the links' bounding boxes, which is the contact point for a sphere or
        upright cylinder (the Twil's wheels); a mesh's or a rotated cylinder's box can reach lower
        than the shape, so when the shapes then stand more than :data:`SPAWN_GAP_M` above the
        floor (PyBullet's closest points), the robot is lowered by that gap.
        """
        cid = self.cid
        pb.resetBasePositionAndOrientation(self.body, [0, 0, 0], [0, 0, 0, 1], physicsClientId=cid)
        for idx in self.joint_indices:
            pb.resetJointState(self.body, idx, 0.0, 0.0, physicsClientId=cid)
        self._set_base_frame(self.body, 0.0, 0.0, 0.0, 0.0)
        low = min(
            pb.getAABB(self.body, link, physicsClientId=cid)[0][2]
            for link in range(-1, pb.getNumJoints(self.body, physicsClientId=cid))
        )
        height = -low
        self._set_base_frame(self.body, 0.0, 0.0, height, 0.0)
        points = pb.getClosestPoints(self.body, self.floor, 1.0, physicsClientId=cid)
        gap = min((p[8] for p in points), default=0.0)
        return height - gap if gap > SPAWN_GAP_M else height

    def _set_base_frame(self, body: int, x: float, y: float, z: float, theta: float) -> None:
        """Place ``body``'s root link frame (not its centre of mass) at (x, y, z) with yaw theta."""
        orn = (0.0, 0.0, math.sin(theta / 2.0), math.cos(theta / 2.0))
        pos, quat = pb.multiplyTransforms(
            (x, y, z), orn, *self._inertial_in_link, physicsClientId=self.cid
        )
        pb.resetBasePositionAndOrientation(body, pos, quat, physicsClientId=self.cid)
        pb.resetBaseVelocity(body, [0, 0, 0], [0, 0, 0], physicsClientId=self.cid)

    # ------------------------------------------------------------------ state
    def set_initial_state(
        self,
        joint_positions: Mapping[str, float] | None = None,
        base_pose: tuple[float, float, float] | None = None,
    ) -> None:
        """Store the state :meth:`reset` returns to (and apply it now).

        ``base_pose`` is copy 1's; copy k stands ``copy_spacing_m`` · (k − 1) from it along +y, same
        heading.

        Raises:
            ConfigError: A joint name the world does not have.
        """
        store_initial_state(self, joint_positions, base_pose)
        self.reset()

    def reset(self) -> None:
        """Back to the initial state, at rest, with zero applied efforts."""
        cid = self.cid
        for spec in self.joints:
            pb.resetJointState(
                spec.body, spec.index, self.initial_positions[spec.name], 0.0, physicsClientId=cid
            )
        x, y, theta = self.initial_base
        for k, body in enumerate(self.bodies):
            if self.fixed_base:
                pb.resetBasePositionAndOrientation(
                    body, [0.0, self.copy_spacing_m * k, 0.0], [0, 0, 0, 1], physicsClientId=cid
                )
            else:
                self._set_base_frame(
                    body, x, y + self.copy_spacing_m * k, self.spawn_height_m, theta
                )
        for i in range(len(self.applied)):
            self.applied[i] = 0.0

    def step(self, efforts: Sequence[float], substeps: int = 1) -> None:
        """Apply ``efforts`` (already clamped, one per actuated joint) for ``substeps`` physics steps, re-applying them before each."""
        cid = self.cid
        forces = list(efforts)
        self.applied[:] = forces
        groups = self._groups
        if len(groups) == 1:
            body, indices = self.body, self.actuated_indices
            for _ in range(substeps):
                pb.setJointMotorControlArray(
                    body, indices, pb.TORQUE_CONTROL, forces=forces, physicsClientId=cid
                )
                pb.stepSimulation(physicsClientId=cid)
            return
        per_body = [(body, act, forces[part]) for body, _, act, part in groups]
        for _ in range(substeps):
            for body, act, f in per_body:
                pb.setJointMotorControlArray(
                    body, act, pb.TORQUE_CONTROL, forces=f, physicsClientId=cid
                )
            pb.stepSimulation(physicsClientId=cid)

    def read_joints(self) -> tuple[list[float], list[float], list[float]]:
        """Positions [rad], velocities [rad/s] and measured efforts [N·m] of every movable joint.

        Order of :attr:`joint_names`.
        """
        cid = self.cid
        if len(self._groups) == 1:
            states = pb.getJointStates(self.body, self.joint_indices, physicsClientId=cid)
        else:
            states = [
                s
                for body, indices, _, _ in self._groups
                for s in pb.getJointStates(body, indices, physicsClientId=cid)
            ]
        position = [s[0] for s in states]
        velocity = [s[1] for s in states]
        effort = [0.0] * len(states)
        for slot, value in zip(self._actuated_slot, self.applied):
            effort[slot] = value
        return position, velocity, effort

    def base_pose(self, copy: int = 0) -> tuple[float, float, float, float, float]:
        """Ground truth of a copy's root link frame (the Twil's: ``twil_base_link``, the axle centre).

        Args:
            copy: Which copy (0-based; :attr:`bases` maps robot names to it).

        Returns:
            (x [m], y [m], θ [rad], v [m/s] forward speed of the frame origin, ω [rad/s] yaw rate).
        """
        pos, orn, (vx, vy, _), ang = self.base_state(copy)
        theta = _yaw_of(orn)
        v = vx * math.cos(theta) + vy * math.sin(theta)
        return pos[0], pos[1], theta, v, ang[2]

    def base_state(self, copy: int = 0) -> BaseMotion:
        """6-DOF ground truth of a copy's root link frame , world axes.

        PyBullet's base pose and velocity are its centre of mass's; the origin's velocity is
        v_com + ω × (p_origin − p_com), as :meth:`base_pose`.
        """
        cid = self.cid
        body = self.bodies[copy]
        com_pos, com_orn = pb.getBasePositionAndOrientation(body, physicsClientId=cid)
        lin, ang = pb.getBaseVelocity(body, physicsClientId=cid)
        pos, orn = pb.multiplyTransforms(
            com_pos, com_orn, *self._link_in_inertial, physicsClientId=cid
        )
        rx, ry, rz = pos[0] - com_pos[0], pos[1] - com_pos[1], pos[2] - com_pos[2]
        velocity = (
            lin[0] + ang[1] * rz - ang[2] * ry,
            lin[1] + ang[2] * rx - ang[0] * rz,
            lin[2] + ang[0] * ry - ang[1] * rx,
        )
        return (
            (pos[0], pos[1], pos[2]),
            (orn[0], orn[1], orn[2], orn[3]),
            velocity,
            (ang[0], ang[1], ang[2]),
        )

    def close(self) -> None:
        """Disconnect the physics client (idempotent)."""
        with contextlib.suppress(pb.error):
            pb.disconnect(physicsClientId=self.cid)


#: The name this class had before the backend seam (the tests and the model checks use it).
World = PyBulletBackend


__all__ = [
    "PyBulletBackend",
    "World",
    "JointSpec",
    "copy_robot_name",
    "copy_joint_name",
    "configure_contacts",
    "contact_links",
    "GRAVITY_M_S2",
]
