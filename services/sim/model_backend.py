"""The model backend of the simulator (``--backend model``): the project's own models.

They are integrated at a fixed step, under the same tick protocol as PyBullet
(:mod:`services.sim.backend`), for any robot file (:mod:`mobman.description.robot_file`): the
same URDF the PyBullet world loads (:func:`mobman.description.robot_file.simulated_urdf`: held
joints welded, bare links given their microgram), the same joints, in PyBullet's order, split
into the same groups.

Dynamics, by what the robot file's groups make of the robot:

* A fixed-base robot (its arm groups): the arms' rigid-body dynamics M(q) q̈ + h(q, q̇) + g(q) = τ
  (188) with Pinocchio (:class:`mobman.models.arm_pinocchio.ArmPinocchioModel` of every arm
  joint, gravity (0, 0, -9.81) m/s² in the root frame, the root at the world origin as in
  PyBullet). The WAM (``wam``) is the thesis's.
* A ``diff_drive`` group alone: the thesis's reduced dynamic model of the base, u = (v, ω),
  u̇ = -f(u) + G τ, τ = (τ_right, τ_left) (123), v̇ = K5 ω² + K7 (τ_r + τ_l),
  ω̇ = K6 v ω + K8 (τ_r - τ_l) (121), with K5…K8 from :func:`mobman.models.twil.
  diff_drive_parameters_from_urdf` (every other joint frozen at its initial position: a jointed
  castor trailing at swivel 0, as the Twil's); the pose follows the configuration kinematic model
  q̇ = S(q) u (94): (91) integrated exactly over a step (:func:`mobman.models.differential_drive.
  integrate_pose`), the wheels φ̇ = (v ± b ω)/r (115)-(116). The Twil (``twil``) is the thesis's.
* A ``diff_drive`` group carrying arm groups: base and arms coupled, H(q) u̇ + f(q, u) = G τ (86)
  extended to the arms, u = (v, ω, q̇_arms), τ = (τ_right, τ_left, τ_arms): Pinocchio's model of
  the URDF on a planar root joint with the wheels and the arms' joints free and the base's passive
  joints (a jointed castor) locked at their initial positions, projected on the nonholonomic
  constraints as :class:`mobman.models.whole_body_dynamics.WholeBodyModel` does for the Twil + WAM
  (``twil_wam``, which it reproduces bit for bit). A base with fixed casters (the TIAGo's) has no
  castor joints to lock.

Integrator: semi-implicit (symplectic) Euler at ``physics_dt_s`` (1 ms): u_{k+1} = u_k +
Δt u̇(q_k, u_k, τ_k), then q_{k+1} from u_{k+1} (on the planar group for the base). Fixed step,
no randomness, no threads: two runs with the same commands are bit-identical.

Assumptions, and so where it differs from the PyBullet world (the tolerances of
``tests/test_sim_backend_compare.py`` and ``tests/test_sim_model_backend_any_robot.py`` come from
them):

* No contact: the base is held on the floor by the nonholonomic constraints, which are exact —
  no wheel slip, no lateral skid, no lift-off, no tipping, whatever the torque (PyBullet's wheels
  transmit at most μ N r ≈ 5 N·m each on Twil alone, and slip before that under high
  accelerations). Casters are not simulated: a jointed castor is lumped into the chassis, trailing
  at its initial swivel angle (0), its joints report their initial positions and zero velocity
  (PyBullet's castor swivels and rolls; its 0.04 kg swivelling on the Twil is neglected); fixed
  caster links are part of the chassis, frictionless as in the PyBullet world.
* The base's ground truth is its root link's frame, as PyBullet's: on the Twil the axle centre;
  on a robot whose root is elsewhere (the TIAGo's ``base_footprint``, on the floor under the
  axle) the root's pose and the velocity of its origin, the frame at its rest height
  r − z_axle above the floor, level.
* URDF joint damping is applied to the actuated joints (τ - d q̇, with q̇ of the step's start, as
  PyBullet's explicit joint damping, so it diverges where PyBullet's does: damping · Δt above a
  joint's inertia). URDF joint friction (Coulomb) is PyBullet's: a velocity
  constraint of the actuated joints with target 0 whose impulse is bounded by friction · Δt (a
  box-constrained problem on the Delassus matrix of the joints' rates, solved by projected
  Gauss–Seidel); it holds a joint whose other torques it can balance, and brakes it otherwise.
  With friction 0 (the packaged robots) it is not computed at all. Either is 0 where the robot
  file says ``joint_damping: false`` / ``joint_friction: false``, as in the PyBullet world.
  Revolute and prismatic arm
  joint limits are inelastic stops: the position is clamped and the velocity into the limit
  zeroed (PyBullet: a limit constraint), with no reaction on the base from the stop's impulse.
* ``diff_drive`` alone: the K form (121) drops the off-diagonal inertia H_vω = -m y_c of a lateral
  COM offset (:class:`mobman.models.whole_body_dynamics.BaseConstants`); with arms it is kept.
* Measured effort = the effort applied over the last tick (after clamping), as PyBullet's world.

Measured against PyBullet (``tests/test_sim_backend_compare.py``): see services/sim/README.md,
"The model backend". Third-party robots (``tests/test_sim_model_backend_any_robot.py``): the
mean accelerations of a 50 ms torque step on pybullet_data's KUKA iiwa (URDF damping 0.5) and
example-robot-data's UR5 are PyBullet's to 2.5e-16 and 1.7e-16 (relative), the iiwa with 3 N·m
of URDF friction, sticking and slipping, ends 1.7e-5 rad from PyBullet after 0.5 s. The TIAGo
(1 N·m on each wheel for 1 s, arm under g(q)) rolls 17.4 cm (PyBullet 16.4 cm, turning 0.16 rad
where the model turns 0.002); turning on the spot (±1 N·m) it reaches 1.82 rad where PyBullet's
reaches 0.67: PyBullet's TIAGo hardly turns for its first 0.3 s (ω 0.07 rad/s), then speeds up
at about the model's rate (its contacts; not analysed).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mobman.description import RobotFile, load_robot_file
from mobman.description.robot_file import simulated_urdf
from mobman.description.urdf import UrdfInfo, UrdfJoint, read_urdf
from mobman.errors import ConfigError, ModelError
from mobman.models.differential_drive import integrate_pose, u_to_wheel_speeds, wrap_angle
from mobman.models.payload import Payload, urdf_with_payload
from mobman.models.twil import diff_drive_parameters_from_urdf
from services.sim.backend import (
    BaseMotion,
    JointSpec,
    copy_joint_name,
    copy_robot_name,
    payload_link,
    robot_joints,
    store_initial_state,
)

#: Active-set iterations per friction joint at most (:func:`coulomb_impulses`; a few suffice).
FRICTION_ITERATIONS = 20
#: A rate [rad/s or m/s] a sliding joint's impulse may push it at and still be sliding (rounding).
FRICTION_TOLERANCE = 1e-12


def pybullet_joint_order(urdf: UrdfInfo) -> list[UrdfJoint]:
    """The movable joints in PyBullet's order: depth first from the root, siblings in file order."""
    children: dict[str, list[UrdfJoint]] = {}
    for j in urdf.joints:
        children.setdefault(j.parent, []).append(j)
    out: list[UrdfJoint] = []
    stack = list(reversed(children.get(urdf.root_link, [])))
    while stack:
        j = stack.pop()
        if j.movable:
            out.append(j)
        stack.extend(reversed(children.get(j.child, [])))
    return out


def joint_limits(joint: UrdfJoint) -> tuple[float, float]:
    """A joint's position limits [rad or m]: ±inf for a continuous joint or one with no limits.

    PyBullet's: a revolute or prismatic joint whose ``<limit>`` gives lower <= upper is stopped.
    """
    if joint.type in ("revolute", "prismatic") and joint.has_limits and joint.lower <= joint.upper:
        return joint.lower, joint.upper
    return -math.inf, math.inf


def coulomb_impulses(
    rates: np.ndarray,
    delassus: np.ndarray,
    bounds: np.ndarray,
    start: np.ndarray | None = None,
) -> np.ndarray:
    """The friction impulses λ, |λ_i| <= bounds_i, that stop the joints' rates where they can.

    The rates after them are ``rates + delassus @ λ``: a rate is 0 where its impulse is inside
    its bound, and the impulse is at the bound, opposing the rate, elsewhere (PyBullet's velocity
    motor with target 0 and maximum force = friction). These are the optimality conditions of
    min ½ λᵀ A λ + λᵀ rates over the box, A the (symmetric positive definite) Delassus matrix:
    solved exactly by the primal active-set method (the solution is unique), from ``start``
    clipped into the box (the last step's impulses: the same joints slide, one solve) or 0
    (every joint held is the first step).
    """
    n = len(rates)
    lam = np.zeros(n) if start is None else np.clip(start, -bounds, bounds)
    at_bound = np.abs(lam) >= bounds
    for _ in range(FRICTION_ITERATIONS * (n + 1)):
        free = np.flatnonzero(~at_bound)
        fixed = np.flatnonzero(at_bound)
        target = lam.copy()
        if len(free):
            rows = delassus[free]
            target[free] = np.linalg.solve(
                rows[:, free], -(rates[free] + rows[:, fixed] @ lam[fixed])
            )
        step = target - lam
        # the longest step toward target inside the box, and the joint that blocks it
        alpha, blocking = 1.0, -1
        for i in free:
            if step[i] > 0.0 and lam[i] + step[i] > bounds[i]:
                a = (bounds[i] - lam[i]) / step[i]
            elif step[i] < 0.0 and lam[i] + step[i] < -bounds[i]:
                a = (-bounds[i] - lam[i]) / step[i]
            else:
                continue
            if a < alpha:
                alpha, blocking = a, int(i)
        if blocking >= 0:
            lam = lam + alpha * step
            lam[blocking] = bounds[blocking] if step[blocking] > 0.0 else -bounds[blocking]
            at_bound[blocking] = True
            continue
        lam = target
        if not len(fixed):
            return lam
        # a bound joint whose impulse would drive it (the gradient pushes it inward) is freed
        gradient = rates + delassus @ lam
        pull = np.where(lam[fixed] > 0.0, gradient[fixed], -gradient[fixed])
        worst = int(np.argmax(pull))
        if pull[worst] <= FRICTION_TOLERANCE:
            return lam
        at_bound[fixed[worst]] = False
    return lam


class _MobileBody:
    """Pinocchio's model of a differential-drive robot and its arms under the base's constraints.

    :class:`mobman.models.whole_body_dynamics.WholeBodyModel` for any URDF, names from the robot
    file: the planar root joint (x, y, θ of the root link), the two drive wheels and the arms'
    joints free, every other movable joint locked at ``locked``. u = (v, ω, q̇_arms) with (v, ω)
    the axle centre's, ν = S_ν u, H = S_νᵀ M S_ν, f = S_νᵀ (C ν + g), G = S_νᵀ B. When the root
    is not over the axle centre (c = (c_x, c_y) in the root frame), the root origin's body-frame
    velocity is (v + c_y ω, -c_x ω).
    """

    def __init__(
        self,
        xml: str,
        wheels: tuple[str, str],
        arm_joints: Sequence[str],
        locked: Mapping[str, float],
        radius_m: float,
        half_track_m: float,
    ) -> None:
        import pinocchio as pin

        self._pin = pin
        full = pin.buildModelFromXML(xml, pin.JointModelPlanar())
        from mobman.models.arm_pinocchio import reduced_model

        model = reduced_model(full, {*wheels, *arm_joints}, locked, first=2)
        self.model = model
        self.data = model.createData()
        self.wheel_radius_m = float(radius_m)
        self.half_track_m = float(half_track_m)

        def joint(name: str) -> tuple[int, int, int]:
            j = model.joints[model.getJointId(name)]
            return j.idx_q, j.idx_v, j.nq

        self._right = joint(wheels[0])
        self._left = joint(wheels[1])
        self._arm = [joint(n) for n in arm_joints]
        n_arm = len(self._arm)
        self._v_arm = np.array([a[1] for a in self._arm], dtype=int)
        #: arm joints whose Pinocchio configuration is one angle (revolute, prismatic)
        self._single = [i for i, a in enumerate(self._arm) if a[2] == 1]
        self._q_single = np.array([self._arm[i][0] for i in self._single], dtype=int)
        self._template = pin.neutral(model)
        pin.forwardKinematics(model, self.data, self._template)
        mid = 0.5 * (
            np.array(self.data.oMi[model.getJointId(wheels[0])].translation)
            + np.array(self.data.oMi[model.getJointId(wheels[1])].translation)
        )
        #: the axle centre in the root frame (x, y, z) [m]
        self.axle_in_root_m = (float(mid[0]), float(mid[1]), float(mid[2]))
        r, b = self.wheel_radius_m, self.half_track_m
        s_nu = np.zeros((model.nv, 2 + n_arm))
        s_nu[0, 0] = 1.0  # body-frame forward speed of the root = v (+ c_y ω)
        s_nu[2, 1] = 1.0  # yaw rate; lateral speed 0 (- c_x ω): the sliding constraint (17)
        if mid[1] != 0.0:
            s_nu[0, 1] = float(mid[1])
        if mid[0] != 0.0:
            s_nu[1, 1] = -float(mid[0])
        s_nu[self._right[1], :2] = (1.0 / r, b / r)  # rolling constraints (16), (115)-(116)
        s_nu[self._left[1], :2] = (1.0 / r, -b / r)
        s_nu[self._v_arm, 2:] = np.eye(n_arm)
        self._s_nu = s_nu
        selection = np.zeros((model.nv, 2 + n_arm))
        selection[self._right[1], 0] = 1.0
        selection[self._left[1], 1] = 1.0
        selection[self._v_arm, 2:] = np.eye(n_arm)
        self.input_matrix = s_nu.T @ selection
        self._lower = np.tril_indices(model.nv, -1)

    def configuration(
        self, pose: Sequence[float], q_arm: ArrayLike, wheel_angles_rad: Sequence[float]
    ) -> NDArray[np.float64]:
        """Pinocchio configuration of a root pose (x, y, θ), arm positions and (φ_r, φ_l)."""
        q = self._template.copy()
        x, y, theta = (float(p) for p in pose)
        q[:4] = (x, y, math.cos(theta), math.sin(theta))
        for (iq, _, _), angle in zip((self._right, self._left), wheel_angles_rad):
            q[iq : iq + 2] = (math.cos(float(angle)), math.sin(float(angle)))
        values = np.asarray(q_arm, dtype=float)
        q[self._q_single] = values[self._single]
        for (iq, _, nq), value in zip(self._arm, values):
            if nq == 2:
                q[iq : iq + 2] = (math.cos(float(value)), math.sin(float(value)))
        return q

    def base_pose(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        """(x [m], y [m], θ [rad]) of the root link in the world."""
        return np.array([q[0], q[1], math.atan2(q[3], q[2])])

    def arm_positions(
        self, q: NDArray[np.float64], previous: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """The arms' positions: read from ``q``; a continuous joint's from ``previous`` (unwrapped).

        ``previous`` holds the continuous joints' positions already advanced by the step.
        """
        out = np.array(previous, dtype=float)
        out[self._single] = q[self._q_single]
        return out

    def wheel_angles(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        """(φ_r, φ_l) [rad] in (-π, π]."""
        (ir, _, _), (il, _, _) = self._right, self._left
        return np.array([math.atan2(q[ir + 1], q[ir]), math.atan2(q[il + 1], q[il])])

    def integrate(
        self, q: NDArray[np.float64], u: NDArray[np.float64], dt_s: float
    ) -> NDArray[np.float64]:
        """Configuration after moving with constant u for ``dt_s`` [s] (exact on the planar group)."""
        return cast(
            "NDArray[np.float64]", self._pin.integrate(self.model, q, self._s_nu @ u * dt_s)
        )

    def mass_matrix(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        """H(q) = S_νᵀ M(q) S_ν."""
        m = self._pin.crba(self.model, self.data, q)
        m[self._lower] = m.T[self._lower]  # CRBA fills the upper triangle
        return cast("NDArray[np.float64]", self._s_nu.T @ m @ self._s_nu)

    def velocity_terms(self, q: NDArray[np.float64], u: NDArray[np.float64]) -> NDArray[np.float64]:
        """f(q, u) = S_νᵀ (C(q, ν) ν + g(q)), ν = S_ν u."""
        nu = self._s_nu @ u
        return cast(
            "NDArray[np.float64]",
            self._s_nu.T @ self._pin.nonLinearEffects(self.model, self.data, q, nu),
        )


class ModelBackend:
    """The project's models as the simulator's hardware (module docstring for the assumptions).

    Args:
        world: A robot file (:func:`mobman.description.load_robot_file`: a packaged robot's name,
            ``twil``, ``wam``, ``twil_wam``, or a YAML file's path), or a loaded one.
        physics_dt_s: Integration step [s].
        copies: Independent copies of the world (robots of copy k ≥ 2 are ``<robot>_k``).
        copy_spacing_m: Distance [m] along +y between consecutive copies' initial poses.
        payload: A point mass at the WAM's tool (None or mass 0: none), in the arm's model.

    Raises:
        ConfigError: An unknown or bad robot file, a robot the models do not cover (a free base
            without a ``diff_drive`` group, more than one ``diff_drive`` group, wheels the
            differential-drive model refuses), copies < 1, or a payload on a world without the
            WAM's tool.
    """

    backend = "model"

    def __init__(
        self,
        world: str | RobotFile,
        *,
        physics_dt_s: float = 0.001,
        copies: int = 1,
        copy_spacing_m: float = 2.0,
        payload: Payload | None = None,
    ) -> None:
        robot = world if isinstance(world, RobotFile) else load_robot_file(world)
        if copies < 1:
            raise ConfigError("copies", "an integer >= 1", copies)
        try:
            path = simulated_urdf(robot)
            urdf = read_urdf(path)
        except ModelError as exc:
            raise ConfigError(
                "world", f"a robot whose URDF loads ({exc.message})", robot.name
            ) from None
        fixed = robot.fixed_base
        bases = robot.bases
        if not fixed and len(bases) != 1:
            raise ConfigError(
                "world",
                "a fixed-base robot or one with a single diff_drive group (the model backend "
                f"has no free body on contacts; {robot.name} has {len(bases)})",
                robot.name,
            )
        xml = path.read_text()
        self.payload = payload if payload is not None and payload.mass_kg > 0.0 else None
        if self.payload is not None:
            try:
                xml = urdf_with_payload(xml, self.payload, payload_link(robot))
            except ModelError as exc:
                raise ConfigError(
                    "payload.mass_kg",
                    f"0 on a robot without a massless tool link ({exc})",
                    self.payload.mass_kg,
                ) from None
        self.robot_file = robot
        self.name = robot.name
        self.fixed_base = fixed
        self.physics_dt_s = float(physics_dt_s)
        self.copy_spacing_m = float(copy_spacing_m)
        self.copies = copies

        per_copy = pybullet_joint_order(urdf)
        names = [j.name for j in per_copy]
        try:
            owner = robot_joints(robot, names)
        except ModelError as exc:
            raise ConfigError("world", exc.message, robot.name) from None
        joints: list[JointSpec] = []
        for k in range(1, copies + 1):
            for slot, j in enumerate(per_copy):
                group = owner[j.name]
                joints.append(
                    JointSpec(
                        copy_joint_name(j.name, group, k),
                        slot,
                        copy_robot_name(group, k),
                        robot.effort_limits.get(j.name, 0.0),
                        j.damping if robot.joint_damping else 0.0,
                        j.friction if robot.joint_friction else 0.0,
                        k - 1,
                        j.name,
                    )
                )
        self.joints: tuple[JointSpec, ...] = tuple(joints)
        self.joint_names = tuple(j.name for j in joints)
        self.actuated: tuple[JointSpec, ...] = tuple(j for j in joints if j.actuated)
        self.actuated_names = tuple(j.name for j in self.actuated)
        self.effort_limits = tuple(j.effort_limit for j in self.actuated)
        self.robots: dict[str, tuple[int, ...]] = {}
        for i, spec in enumerate(joints):
            self.robots.setdefault(spec.robot, ())
            self.robots[spec.robot] += (i,)
        self.bases: dict[str, int] = {
            copy_robot_name(b.name, k + 1): k for b in bases[:1] for k in range(copies)
        }
        self._n = len(per_copy)
        one_copy = joints[: self._n]
        actuated_urdf = [s.urdf_name for s in one_copy if s.actuated]
        self._damping = np.array([s.damping for s in one_copy if s.actuated])
        friction = np.array([s.friction for s in one_copy if s.actuated])

        # the model's input order: (right wheel, left wheel) of the base, then every arm joint
        wheels: tuple[str, str] | None = bases[0].wheels if bases else None
        arm_joints = [j for g in robot.arms for j in g.joints]
        order = [*(wheels or ()), *arm_joints]
        if sorted(order) != sorted(actuated_urdf):
            raise ConfigError(
                "world",
                f"a URDF actuating exactly {order} (it actuates {actuated_urdf})",
                robot.name,
            )
        self._kind = "arm" if fixed else ("body" if arm_joints else "base")
        # the model's input order → positions in one copy's actuated efforts
        self._tau_index = np.array([actuated_urdf.index(n) for n in order])
        #: friction [N·m] in the model's input order, and which inputs have some
        self._friction = friction[self._tau_index]
        self._rubbing = np.flatnonzero(self._friction > 0.0)
        #: (right, left) wheel slots in a copy's joints (worlds with the base)
        self._wheel_slots: tuple[int, int] = (
            (names.index(wheels[0]), names.index(wheels[1])) if wheels else (-1, -1)
        )
        self._arm_slots = [names.index(n) for n in arm_joints]
        self._actuated_slots = [names.index(n) for n in actuated_urdf]
        limits = [joint_limits(urdf.joint[n]) for n in arm_joints]
        self._arm_lower = np.array([lo for lo, _ in limits])
        self._arm_upper = np.array([hi for _, hi in limits])

        rest = robot.rest_positions()  # the robot file's initial poses (0 where it gives none)
        at_rest = {n: rest.get(n, 0.0) for n in names}
        #: the axle centre in the root frame [m] (bases; PyBullet's ground truth is the root's)
        self._axle: tuple[float, float, float] = (0.0, 0.0, 0.0)
        try:
            if self._kind == "arm":
                from mobman.models.arm_pinocchio import ArmPinocchioModel

                self._arm = ArmPinocchioModel(
                    path, arm_joints, robot.arms[0].tool_frame, at_rest, urdf_xml=xml
                )
            else:
                assert wheels is not None
                params = diff_drive_parameters_from_urdf(path, wheels, at_rest)
                self.wheel_radius_m = params.radius_m
                self.half_track_m = params.half_track_m
                if self._kind == "base":
                    #: the base's K5…K8 (:class:`mobman.models.twil.DiffDriveParameters`)
                    self._twil = params
                    self._axle = _axle_centre(xml, wheels, at_rest)
                else:
                    self._body = _MobileBody(
                        xml, wheels, arm_joints, at_rest, params.radius_m, params.half_track_m
                    )
                    self._axle = self._body.axle_in_root_m
        except ModelError as exc:
            raise ConfigError(
                "world", f"a robot the models cover ({exc.message})", robot.name
            ) from None
        self._offset = self._axle[0] != 0.0 or self._axle[1] != 0.0

        self.initial_positions: dict[str, float] = {
            j.name: at_rest[j.urdf_name] for j in self.joints
        }
        self.initial_base: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self.applied = [0.0] * len(self.actuated)
        # per copy: joint positions and velocities (URDF order), the base pose (x, y, θ: the axle
        # centre's for a base alone, the root's with arms) and u = (v, ω) of the axle centre
        self._position = np.zeros((copies, self._n))
        self._velocity = np.zeros((copies, self._n))
        self._pose = np.zeros((copies, 3))
        self._u = np.zeros((copies, 2))
        self._q_body: list[np.ndarray] = []
        #: per copy: the last step's friction impulses (the next step's start)
        self._impulse = np.zeros((copies, len(self._rubbing)))
        self.steps = 0
        self.reset()

    # ------------------------------------------------------------------ state
    def set_initial_state(
        self,
        joint_positions: Mapping[str, float] | None = None,
        base_pose: tuple[float, float, float] | None = None,
    ) -> None:
        """Store the state :meth:`reset` returns to (and apply it now).

        ``base_pose`` (x [m], y [m], θ [rad]) is copy 1's root link's; copy k starts
        ``copy_spacing_m`` · (k − 1) from it along +y, same heading.

        Raises:
            ConfigError: A joint name the world does not have.
        """
        store_initial_state(self, joint_positions, base_pose)
        self.reset()

    def reset(self) -> None:
        """Back to the initial state, at rest, with zero applied efforts."""
        for i, spec in enumerate(self.joints):
            self._position[i // self._n, i % self._n] = self.initial_positions[spec.name]
        self._velocity[:] = 0.0
        self._u[:] = 0.0
        self._impulse[:] = 0.0
        x, y, theta = self.initial_base
        for k in range(self.copies):
            self._pose[k] = (x, y + self.copy_spacing_m * k, theta)
            if self._kind == "base" and self._offset:  # the root's pose → the axle centre's
                cx, cy, _ = self._axle
                c, s = math.cos(theta), math.sin(theta)
                self._pose[k, 0] += c * cx - s * cy
                self._pose[k, 1] += s * cx + c * cy
        self._q_body = []
        if self._kind == "body":
            for k in range(self.copies):
                self._q_body.append(
                    self._body.configuration(
                        self._pose[k].tolist(),
                        self._position[k, self._arm_slots],
                        self._position[k, list(self._wheel_slots)].tolist(),
                    )
                )
        for i in range(len(self.applied)):
            self.applied[i] = 0.0

    def step(self, efforts: Sequence[float], substeps: int = 1) -> None:
        """Apply ``efforts`` [N·m] (clamped, one per actuated joint) for ``substeps`` steps.

        Each step is ``physics_dt_s`` of semi-implicit Euler (module docstring).
        """
        self.applied[:] = [float(e) for e in efforts]
        dt = self.physics_dt_s
        if self._kind == "base":
            for k in range(self.copies):
                self._advance_base(k, self.applied[2 * k : 2 * k + 2], dt, substeps)
            self.steps += substeps
            return
        per_copy = len(self._actuated_slots)
        tau_all = np.asarray(self.applied, dtype=float).reshape(self.copies, per_copy)
        for _ in range(substeps):
            for k in range(self.copies):
                velocity = self._velocity[k, self._actuated_slots]
                tau = (tau_all[k] - self._damping * velocity)[self._tau_index]
                if self._kind == "arm":
                    self._advance_arm(k, tau, dt)
                else:
                    self._advance_body(k, tau, dt)
        self.steps += substeps

    def _advance_base(self, k: int, efforts: Sequence[float], dt: float, substeps: int) -> None:
        """A base alone, in scalars: ``efforts`` [N·m] in URDF actuated order.

        The same (121) as :meth:`mobman.models.twil.TwilParameters.acceleration`, which the
        tests compare with; wheel friction (none on the Twil) after it.
        """
        p = self._twil
        k5, k6, k7, k8 = p.K5, p.K6, p.K7, p.K8
        r, b = self.wheel_radius_m, self.half_track_m
        right, left = self._wheel_slots
        slot_r, slot_l = self._tau_index
        d_r, d_l = float(self._damping[slot_r]), float(self._damping[slot_l])
        position, velocity = self._position[k], self._velocity[k]
        v, w = float(self._u[k, 0]), float(self._u[k, 1])
        pose = self._pose[k]
        phi_r, phi_l = float(position[right]), float(position[left])
        rate_r, rate_l = float(velocity[right]), float(velocity[left])
        rubbing = len(self._rubbing) > 0
        for _ in range(substeps):
            tau_r = efforts[slot_r] - d_r * rate_r
            tau_l = efforts[slot_l] - d_l * rate_l
            v, w = (
                v + dt * (k5 * w * w + k7 * (tau_r + tau_l)),
                w + dt * (k6 * v * w + k8 * (tau_r - tau_l)),
            )
            if rubbing:
                v, w = self._base_friction(k, v, w, dt)
            pose = integrate_pose(pose, v, w, dt)
            rate_r, rate_l = u_to_wheel_speeds(v, w, r, b)
            phi_r += dt * rate_r
            phi_l += dt * rate_l
        self._pose[k] = pose
        self._u[k] = (v, w)
        position[right], position[left] = phi_r, phi_l
        velocity[right], velocity[left] = rate_r, rate_l

    def _base_friction(self, k: int, v: float, w: float, dt: float) -> tuple[float, float]:
        """(v, ω) after the wheels' Coulomb friction (module docstring), in the K form."""
        p, r, b = self._twil, self.wheel_radius_m, self.half_track_m
        gain = np.array([[p.K7, p.K7], [p.K8, -p.K8]])  # u̇ per wheel torque
        rates = np.array([(v + b * w) / r, (v - b * w) / r])
        rows = np.array([[1.0 / r, b / r], [1.0 / r, -b / r]])  # wheel rates per u
        fr = self._rubbing
        lam = coulomb_impulses(
            rates[fr], (rows @ gain)[np.ix_(fr, fr)], self._friction[fr] * dt, self._impulse[k]
        )
        self._impulse[k] = lam
        du = gain[:, fr] @ lam
        return v + float(du[0]), w + float(du[1])

    def _advance_arm(self, k: int, tau: np.ndarray, dt: float) -> None:
        position, velocity = self._position[k], self._velocity[k]
        model = self._arm
        q, qd = position[self._arm_slots], velocity[self._arm_slots]
        mass = model.mass_matrix(q)
        qd = qd + dt * np.linalg.solve(mass, tau - model.nonlinear_effects(q, qd))
        if len(self._rubbing):
            fr = self._rubbing
            inverse = np.linalg.inv(mass)[:, fr]  # q̇ per unit joint impulse
            lam = coulomb_impulses(qd[fr], inverse[fr], self._friction[fr] * dt, self._impulse[k])
            self._impulse[k] = lam
            qd = qd + inverse @ lam
        q, qd = self._stop_at_limits(q + dt * qd, qd)
        position[self._arm_slots] = q
        velocity[self._arm_slots] = qd

    def _advance_body(self, k: int, tau: np.ndarray, dt: float) -> None:
        position, velocity = self._position[k], self._velocity[k]
        body = self._body
        q_body = self._q_body[k]
        u_full = np.concatenate([self._u[k], velocity[self._arm_slots]])
        h = body.mass_matrix(q_body)
        g = body.input_matrix
        u_full = u_full + dt * np.linalg.solve(h, g @ tau - body.velocity_terms(q_body, u_full))
        if len(self._rubbing):
            fr = self._rubbing
            gain = np.linalg.solve(h, g[:, fr])  # u per unit joint impulse
            rates = g[:, fr].T @ u_full
            lam = coulomb_impulses(
                rates, g[:, fr].T @ gain, self._friction[fr] * dt, self._impulse[k]
            )
            self._impulse[k] = lam
            u_full = u_full + gain @ lam
        q = body.integrate(q_body, u_full, dt)
        qd_free = u_full[2:]
        advanced = position[self._arm_slots] + dt * qd_free  # continuous joints, unwrapped
        q_arm, qd_arm = self._stop_at_limits(body.arm_positions(q, advanced), qd_free)
        if qd_arm is not qd_free:  # a stop: the configuration takes the clamped arm
            q = body.configuration(body.base_pose(q).tolist(), q_arm, body.wheel_angles(q).tolist())
        self._q_body[k] = q
        self._pose[k] = body.base_pose(q)
        position[self._arm_slots] = q_arm
        velocity[self._arm_slots] = qd_arm
        u = u_full[:2]
        self._u[k] = u
        r, b = self.wheel_radius_m, self.half_track_m
        right, left = self._wheel_slots
        v, w = float(u[0]), float(u[1])
        velocity[right], velocity[left] = u_to_wheel_speeds(v, w, r, b)
        position[right] += dt * velocity[right]
        position[left] += dt * velocity[left]

    def _stop_at_limits(self, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Arm positions clamped to the URDF limits, the velocity into a limit zeroed.

        An inelastic stop (PyBullet: a limit constraint). Returns ``qd`` itself when no joint is
        out.
        """
        low, high = q < self._arm_lower, q > self._arm_upper
        if not (low.any() or high.any()):
            return q, qd
        q = np.clip(q, self._arm_lower, self._arm_upper)
        qd = qd.copy()
        qd[low & (qd < 0.0)] = 0.0
        qd[high & (qd > 0.0)] = 0.0
        return q, qd

    def read_joints(self) -> tuple[list[float], list[float], list[float]]:
        """Positions [rad], velocities [rad/s] and measured efforts [N·m] of every movable joint.

        In the order of :attr:`joint_names`; a base's passive joints stay at their initial
        values, at rest.
        """
        effort = np.zeros((self.copies, self._n))
        applied = np.asarray(self.applied, dtype=float).reshape(self.copies, -1)
        effort[:, self._actuated_slots] = applied
        return (
            self._position.reshape(-1).tolist(),
            self._velocity.reshape(-1).tolist(),
            effort.reshape(-1).tolist(),
        )

    def _root(self, copy: int) -> tuple[float, float, float, float, float, float]:
        """(x, y, θ) of a copy's root link and its origin's body-frame velocity (forward, lateral), ω."""
        x, y, theta = (float(p) for p in self._pose[copy])
        v, omega = float(self._u[copy, 0]), float(self._u[copy, 1])
        if not self._offset:
            return x, y, theta, v, 0.0, omega
        cx, cy, _ = self._axle
        if self._kind == "base":  # the pose is the axle centre's
            c, s = math.cos(theta), math.sin(theta)
            x, y = x - c * cx + s * cy, y - s * cx - c * cy
        return x, y, theta, v + cy * omega, -cx * omega, omega

    def base_pose(self, copy: int = 0) -> tuple[float, float, float, float, float]:
        """Ground truth of a copy's root link (the Twil's ``twil_base_link``, the axle centre).

        Args:
            copy: Which copy (0-based; :attr:`bases` maps robot names to it).

        Returns:
            (x [m], y [m], θ [rad] in (-π, π], v [m/s] forward speed of the root's origin,
            ω [rad/s]).
        """
        x, y, theta, v, _, omega = self._root(copy)
        return x, y, wrap_angle(theta), v, omega

    def base_state(self, copy: int = 0) -> BaseMotion:
        """6-DOF ground truth of a copy's root link: planar, level, at its rest height.

        The model's base moves in the plane only (module docstring): the root's origin stays at
        r − z_axle above the floor (the Twil's, the axle centre, at the wheel radius), pitch and
        roll and their rates are 0, and the orientation is the yaw θ.
        """
        x, y, theta, v, lateral, omega = self._root(copy)
        theta = wrap_angle(theta)
        half = 0.5 * theta
        c, s = math.cos(theta), math.sin(theta)
        if lateral == 0.0 and not self._offset:
            velocity = (v * c, v * s, 0.0)
        else:
            velocity = (v * c - lateral * s, v * s + lateral * c, 0.0)
        height = (
            float(self.wheel_radius_m) - self._axle[2]
            if self._axle[2]
            else float(self.wheel_radius_m)
        )
        return (
            (x, y, height),
            (0.0, 0.0, math.sin(half), math.cos(half)),
            velocity,
            (0.0, 0.0, omega),
        )

    def close(self) -> None:
        """Nothing to release (idempotent)."""


def _axle_centre(
    xml: str, wheels: tuple[str, str], positions: Mapping[str, float]
) -> tuple[float, float, float]:
    """The midpoint of the two wheel joints' origins in the root frame [m], joints at ``positions``."""
    import pinocchio as pin

    model = pin.buildModelFromXML(xml)
    data = model.createData()
    from mobman.models.arm_pinocchio import configuration

    q = configuration(model, positions)
    pin.forwardKinematics(model, data, q)
    mid = 0.5 * (
        np.array(data.oMi[model.getJointId(wheels[0])].translation)
        + np.array(data.oMi[model.getJointId(wheels[1])].translation)
    )
    return float(mid[0]), float(mid[1]), float(mid[2])


__all__ = ["ModelBackend", "coulomb_impulses", "joint_limits", "pybullet_joint_order"]
