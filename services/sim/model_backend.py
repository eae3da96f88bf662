"""The model backend of the simulator (``--backend model``): the project's own models.

They are integrated at a fixed step, under the same tick protocol as PyBullet
(:mod:`services.sim.backend`).

Dynamics per world (all from the URDFs the PyBullet world loads, ``mobman/data/robots``):

* ``twil``: the thesis's reduced dynamic model of the base, u = (v, ω),
  u̇ = -f(u) + G τ, τ = (τ_right, τ_left) (123), v̇ = K5 ω² + K7 (τ_r + τ_l),
  ω̇ = K6 v ω + K8 (τ_r - τ_l) (121), with K5…K8 from :func:`mobman.models.twil.
  twil_parameters_from_urdf` (castor lumped, trailing at swivel 0); the pose follows the
  configuration kinematic model q̇ = S(q) u (94): (91) integrated exactly over a step
  (:func:`mobman.models.differential_drive.integrate_pose`), the wheels φ̇ = (v ± b ω)/r (115)-(116).
* ``wam``: the fixed-base arm's rigid-body dynamics M(q) q̈ + h(q, q̇) + g(q) = τ (188) with
  Pinocchio (:class:`mobman.models.wam_pinocchio.WamPinocchioModel`).
* ``twil_wam``: base and arm coupled, H(q) u̇ + f(q, u) = G τ (86) extended to the arm
  (:class:`mobman.models.whole_body_dynamics.WholeBodyModel`), u = (v, ω, q̇_1..7),
  τ = (τ_right, τ_left, τ_1..7).

Integrator: semi-implicit (symplectic) Euler at ``physics_dt_s`` (1 ms): u_{k+1} = u_k +
Δt u̇(q_k, u_k, τ_k), then q_{k+1} from u_{k+1} (on the planar group for the base). Fixed step,
no randomness, no threads: two runs with the same commands are bit-identical.

Assumptions, and so where it differs from the PyBullet world (the tolerances of
``tests/test_sim_backend_compare.py`` come from them):

* No contact: the base is held on the floor by the nonholonomic constraints, which are exact —
  no wheel slip, no lateral skid, no lift-off, whatever the torque (PyBullet's wheels transmit
  at most μ N r ≈ 5 N·m each on Twil alone, and slip before that under high accelerations).
* The castor is lumped into the chassis, trailing at swivel angle 0; it is not simulated. Its
  joints report their initial positions and zero velocity (PyBullet's castor swivels and rolls).
  Its inertia while it swivels (0.04 kg) and its rolling contact are neglected.
* No friction: rolling and spinning friction are 0 in the PyBullet world too; URDF joint damping
  is applied (τ - d q̇), URDF joint friction (Coulomb) is not modelled (every shipped URDF has
  damping 0 and friction 0). Revolute joint limits are inelastic stops: the position is clamped
  and the velocity into the limit zeroed (PyBullet: a limit constraint), with no reaction on the
  base from the stop's impulse.
* ``twil``: the K form (121) drops the off-diagonal inertia H_vω = -m y_c of a lateral COM
  offset (:class:`mobman.models.whole_body_dynamics.BaseConstants`); ``twil_wam`` keeps it.
* Measured effort = the effort applied over the last tick (after clamping), as PyBullet's world.

Measured against PyBullet (``tests/test_sim_backend_compare.py``): see services/sim/README.md,
"The model backend".
"""

from __future__ import annotations

import math
import os
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from mobman.description import load_robot_file
from mobman.errors import ConfigError, ModelError
from mobman.models.differential_drive import integrate_pose, u_to_wheel_speeds, wrap_angle
from mobman.models.payload import Payload, urdf_with_payload
from mobman.models.twil import LEFT_WHEEL_JOINT, RIGHT_WHEEL_JOINT, twil_parameters_from_urdf
from mobman.resources import robots_dir
from services.sim.backend import (
    BaseMotion,
    JointSpec,
    copy_joint_name,
    copy_robot_name,
    store_initial_state,
)

#: world name → (URDF file, fixed base); the PyBullet world's (the packaged robot files).
MODEL_WORLDS: dict[str, tuple[str, bool]] = {
    "twil": ("twil.urdf", False),
    "wam": ("wam.urdf", True),
    "twil_wam": ("twil_wam.urdf", False),
}
ARM_JOINTS: tuple[str, ...] = tuple(f"wam_joint_{i}" for i in range(1, 8))
MOVABLE_TYPES = ("revolute", "continuous", "prismatic")


def urdf_joint_limits(xml: str) -> dict[str, tuple[float, float]]:
    """Position limits (lower, upper) [rad] of the URDF's ``revolute`` joints."""
    out = {}
    for joint in ET.fromstring(xml).iter("joint"):
        limit = joint.find("limit")
        if joint.get("type") == "revolute" and limit is not None:
            out[str(joint.get("name"))] = (
                float(limit.get("lower", -math.inf)),
                float(limit.get("upper", math.inf)),
            )
    return out


def urdf_joints(xml: str) -> list[tuple[str, float, float, float]]:
    """The movable joints of a URDF, in document order (PyBullet's joint order).

    Args:
        xml: URDF text.

    Returns:
        (name, effort limit [N·m], damping [N·m·s/rad], friction [N·m]) per movable joint.
    """
    out = []
    for joint in ET.fromstring(xml).iter("joint"):
        if joint.get("type") not in MOVABLE_TYPES:
            continue
        limit = joint.find("limit")
        dynamics = joint.find("dynamics")
        out.append(
            (
                str(joint.get("name")),
                float(limit.get("effort", 0.0)) if limit is not None else 0.0,
                float(dynamics.get("damping", 0.0)) if dynamics is not None else 0.0,
                float(dynamics.get("friction", 0.0)) if dynamics is not None else 0.0,
            )
        )
    return out


class ModelBackend:
    """The project's models as the simulator's hardware (module docstring for the assumptions).

    Args:
        world: ``twil``, ``wam`` or ``twil_wam``.
        physics_dt_s: Integration step [s].
        copies: Independent copies of the world (robots of copy k ≥ 2 are ``<robot>_k``).
        copy_spacing_m: Distance [m] along +y between consecutive copies' initial poses.
        payload: A point mass at the WAM's tool (None or mass 0: none), in the arm's model.
        robots_dir: Where the URDFs are (default: the package's).

    Raises:
        ConfigError: Unknown world, missing URDF, copies < 1, or a payload on a world without
            the WAM's tool.
    """

    backend = "model"

    def __init__(
        self,
        world: str,
        *,
        physics_dt_s: float = 0.001,
        copies: int = 1,
        copy_spacing_m: float = 2.0,
        payload: Payload | None = None,
        robots_dir: Path | None = None,
    ) -> None:
        if world not in MODEL_WORLDS:
            raise ConfigError("world", "one of " + ", ".join(MODEL_WORLDS), world)
        if copies < 1:
            raise ConfigError("copies", "an integer >= 1", copies)
        file_name, fixed = MODEL_WORLDS[world]
        path = (robots_dir or _robots_dir()) / file_name
        if not path.is_file():
            raise ConfigError("world", f"a world whose URDF exists ({path} is missing)", world)
        xml = path.read_text()
        self.payload = payload if payload is not None and payload.mass_kg > 0.0 else None
        if self.payload is not None:
            try:
                xml = urdf_with_payload(xml, self.payload)
            except ModelError as exc:
                raise ConfigError(
                    "payload.mass_kg",
                    f"0 on a world without the WAM's tool ({exc})",
                    self.payload.mass_kg,
                ) from None
        self.name = world
        self.fixed_base = fixed
        self.physics_dt_s = float(physics_dt_s)
        self.copy_spacing_m = float(copy_spacing_m)
        self.copies = copies

        per_copy = urdf_joints(xml)
        self.robot_file = load_robot_file(world)
        owner = self.robot_file.group_of_joint
        joints: list[JointSpec] = []
        for k in range(1, copies + 1):
            for slot, (urdf_name, limit, damping, friction) in enumerate(per_copy):
                group = owner[urdf_name]
                joints.append(
                    JointSpec(
                        copy_joint_name(urdf_name, group, k),
                        slot,
                        copy_robot_name(group, k),
                        limit,
                        damping,
                        friction,
                        k - 1,
                        urdf_name,
                    )
                )
        self.joints: tuple[JointSpec, ...] = tuple(joints)
        self.joint_names = tuple(j.name for j in joints)
        self.actuated: tuple[JointSpec, ...] = tuple(j for j in joints if j.actuated)
        self.actuated_names = tuple(j.name for j in self.actuated)
        self.effort_limits = tuple(j.effort_limit for j in self.actuated)
        self.robots: dict[str, tuple[int, ...]] = {}
        for i, j in enumerate(joints):
            self.robots.setdefault(j.robot, ())
            self.robots[j.robot] += (i,)
        self.bases: dict[str, int] = (
            {}
            if fixed
            else {
                copy_robot_name(b.name, k + 1): k
                for b in self.robot_file.bases[:1]
                for k in range(copies)
            }
        )
        self._n = len(per_copy)
        names = [n for n, *_ in per_copy]
        actuated_urdf = [n for n, limit, *_ in per_copy if limit > 0.0]
        self._damping = np.array([d for _, limit, d, _ in per_copy if limit > 0.0])
        # the model's input order → positions in one copy's actuated efforts
        if world == "wam":
            order = list(ARM_JOINTS)
        elif world == "twil":
            order = [RIGHT_WHEEL_JOINT, LEFT_WHEEL_JOINT]
        else:
            order = [RIGHT_WHEEL_JOINT, LEFT_WHEEL_JOINT, *ARM_JOINTS]
        if sorted(order) != sorted(actuated_urdf):
            raise ConfigError(
                "world", f"a URDF actuating exactly {order} (it actuates {actuated_urdf})", world
            )
        self._tau_index = np.array([actuated_urdf.index(n) for n in order])
        #: (right, left) wheel slots in a copy's joints (worlds with the base)
        self._wheel_slots: tuple[int, int] = (
            (names.index(RIGHT_WHEEL_JOINT), names.index(LEFT_WHEEL_JOINT))
            if not fixed
            else (-1, -1)
        )
        self._arm_slots = [names.index(n) for n in ARM_JOINTS] if world != "twil" else []
        self._actuated_slots = [names.index(n) for n in actuated_urdf]
        limits = urdf_joint_limits(xml)
        self._arm_lower = np.array([limits.get(n, (-math.inf, math.inf))[0] for n in ARM_JOINTS])
        self._arm_upper = np.array([limits.get(n, (-math.inf, math.inf))[1] for n in ARM_JOINTS])

        if world == "twil":
            self._twil = twil_parameters_from_urdf(path)
            self.wheel_radius_m = self._twil.radius_m
            self.half_track_m = self._twil.half_track_m
        elif world == "wam":
            from mobman.models.wam_pinocchio import WamPinocchioModel

            self._wam = WamPinocchioModel(urdf_xml=xml)
        else:
            from mobman.models.whole_body_dynamics import WholeBodyModel

            fd, tmp = tempfile.mkstemp(prefix="mobman_model_", suffix=".urdf")
            try:
                with os.fdopen(fd, "w") as f:
                    f.write(xml)
                self._body = WholeBodyModel(tmp)
            finally:
                os.unlink(tmp)
            self.wheel_radius_m = self._body.wheel_radius_m
            self.half_track_m = self._body.half_track_m

        self.initial_positions: dict[str, float] = {n: 0.0 for n in self.joint_names}
        self.initial_base: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self.applied = [0.0] * len(self.actuated)
        # per copy: joint positions and velocities (URDF order), base pose (x, y, θ) and u = (v, ω)
        self._position = np.zeros((copies, self._n))
        self._velocity = np.zeros((copies, self._n))
        self._pose = np.zeros((copies, 3))
        self._u = np.zeros((copies, 2))
        self._q_body: list[np.ndarray] = []
        self.steps = 0
        self.reset()

    # ------------------------------------------------------------------ state
    def set_initial_state(
        self,
        joint_positions: Mapping[str, float] | None = None,
        base_pose: tuple[float, float, float] | None = None,
    ) -> None:
        """Store the state :meth:`reset` returns to (and apply it now).

        ``base_pose`` (x [m], y [m], θ [rad]) is copy 1's; copy k starts ``copy_spacing_m`` ·
        (k − 1) from it along +y, same heading.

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
        x, y, theta = self.initial_base
        for k in range(self.copies):
            self._pose[k] = (x, y + self.copy_spacing_m * k, theta)
        self._q_body = []
        if self.name == "twil_wam":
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
        if self.name == "twil":
            for k in range(self.copies):
                self._advance_twil(k, self.applied[2 * k : 2 * k + 2], dt, substeps)
            self.steps += substeps
            return
        per_copy = len(self._actuated_slots)
        tau_all = np.asarray(self.applied, dtype=float).reshape(self.copies, per_copy)
        for _ in range(substeps):
            for k in range(self.copies):
                velocity = self._velocity[k, self._actuated_slots]
                tau = (tau_all[k] - self._damping * velocity)[self._tau_index]
                self._advance(k, tau, dt)
        self.steps += substeps

    def _advance_twil(self, k: int, efforts: Sequence[float], dt: float, substeps: int) -> None:
        """Twil alone, in scalars: ``efforts`` [N·m] in URDF actuated order.

        The same (121) as :meth:`mobman.models.twil.TwilParameters.acceleration`, which the
        tests compare with.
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
        for _ in range(substeps):
            tau_r = efforts[slot_r] - d_r * rate_r
            tau_l = efforts[slot_l] - d_l * rate_l
            v, w = (
                v + dt * (k5 * w * w + k7 * (tau_r + tau_l)),
                w + dt * (k6 * v * w + k8 * (tau_r - tau_l)),
            )
            pose = integrate_pose(pose, v, w, dt)
            rate_r, rate_l = u_to_wheel_speeds(v, w, r, b)
            phi_r += dt * rate_r
            phi_l += dt * rate_l
        self._pose[k] = pose
        self._u[k] = (v, w)
        position[right], position[left] = phi_r, phi_l
        velocity[right], velocity[left] = rate_r, rate_l

    def _advance(self, k: int, tau: np.ndarray, dt: float) -> None:
        position, velocity = self._position[k], self._velocity[k]
        if self.name == "wam":
            q, qd = position[self._arm_slots], velocity[self._arm_slots]
            qdd = np.linalg.solve(
                self._wam.mass_matrix(q), tau - self._wam.nonlinear_effects(q, qd)
            )
            qd = qd + dt * qdd
            q, qd = self._stop_at_limits(q + dt * qd, qd)
            position[self._arm_slots] = q
            velocity[self._arm_slots] = qd
            return
        # twil_wam (twil alone runs in _advance_twil)
        body = self._body
        u_full = np.concatenate([self._u[k], velocity[self._arm_slots]])
        u_full = u_full + dt * body.acceleration(self._q_body[k], u_full, tau)
        q = body.integrate(self._q_body[k], u_full, dt)
        qd_free = u_full[2:]
        q_arm, qd_arm = self._stop_at_limits(body.arm_positions(q), qd_free)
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

        In the order of :attr:`joint_names`; the castor's stay at their initial values, at rest.
        """
        effort = np.zeros((self.copies, self._n))
        applied = np.asarray(self.applied, dtype=float).reshape(self.copies, -1)
        effort[:, self._actuated_slots] = applied
        return (
            self._position.reshape(-1).tolist(),
            self._velocity.reshape(-1).tolist(),
            effort.reshape(-1).tolist(),
        )

    def base_pose(self, copy: int = 0) -> tuple[float, float, float, float, float]:
        """Ground truth of a copy's ``twil_base_link`` (the axle centre).

        Args:
            copy: Which copy (0-based; :attr:`bases` maps robot names to it).

        Returns:
            (x [m], y [m], θ [rad] in (-π, π], v [m/s], ω [rad/s]).
        """
        x, y, theta = (float(p) for p in self._pose[copy])
        theta = wrap_angle(theta)
        return x, y, theta, float(self._u[copy, 0]), float(self._u[copy, 1])

    def base_state(self, copy: int = 0) -> BaseMotion:
        """6-DOF ground truth of a copy's ``twil_base_link``: planar, level, at the axle's height.

        The model's base moves in the plane only (module docstring): the frame's origin (the axle
        centre) stays at the wheel radius above the floor, pitch and roll and their rates are 0,
        and the orientation is the yaw θ.
        """
        x, y, theta, v, omega = self.base_pose(copy)
        half = 0.5 * theta
        return (
            (x, y, float(self.wheel_radius_m)),
            (0.0, 0.0, math.sin(half), math.cos(half)),
            (v * math.cos(theta), v * math.sin(theta), 0.0),
            (0.0, 0.0, omega),
        )

    def close(self) -> None:
        """Nothing to release (idempotent)."""


def _robots_dir() -> Path:
    return Path(robots_dir())


__all__ = ["ModelBackend", "MODEL_WORLDS", "urdf_joint_limits", "urdf_joints"]
