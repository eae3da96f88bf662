"""The Twil (v, omega) model and the generic WMR model predict PyBullet's response to torque steps.

PyBullet only here (never in mobman.models). Setup: p.DIRECT, 1 ms step, flat plane from
GEOM_PLANE, URDF_USE_INERTIA_FROM_FILE, default velocity motors off (VELOCITY_CONTROL, force 0),
linear/angular damping 0, and the simulator's own contact parameters (services.sim.world.
configure_contacts with the default ContactParams, so the test measures the world the simulator
runs). The base settles for
0.3 s, then a torque step is applied; (v, omega) of the axle centre is read every step. Over a
window after the step the measured change of u is compared with the change predicted by
integrating each model from the measured u at the start of the window.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pybullet as pb
import pytest

from mobman import ROBOTS_DIR
from mobman.description import load_robot_file
from mobman.models.twil import ARM_INITIAL_Q, ARM_JOINTS, generic_base, twil_parameters_from_urdf
from services.sim.config import ContactParams
from services.sim.world import configure_contacts

ROBOTS = ROBOTS_DIR
DT = 1e-3


def _simulate(
    urdf: Path, tau: tuple[float, float], arm_q: tuple[float, ...] | None, steps: int
) -> np.ndarray:
    """(v, omega) of the axle centre after each step of a torque step on a settled base."""
    cid = pb.connect(pb.DIRECT)
    try:
        pb.setGravity(0, 0, -9.81, physicsClientId=cid)
        pb.setTimeStep(DT, physicsClientId=cid)
        plane = pb.createMultiBody(
            0, pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=cid), physicsClientId=cid
        )
        body = pb.loadURDF(
            str(urdf), [0, 0, 0.1005], flags=pb.URDF_USE_INERTIA_FROM_FILE, physicsClientId=cid
        )
        n = pb.getNumJoints(body, physicsClientId=cid)
        names = {pb.getJointInfo(body, i, physicsClientId=cid)[1].decode(): i for i in range(n)}
        for i in range(-1, n):
            pb.changeDynamics(body, i, linearDamping=0.0, angularDamping=0.0, physicsClientId=cid)
        configure_contacts(
            body, plane, ContactParams(), load_robot_file(urdf.stem), physics_client_id=cid
        )
        for i in range(n):
            pb.setJointMotorControl2(body, i, pb.VELOCITY_CONTROL, force=0.0, physicsClientId=cid)
        if arm_q is not None:  # freeze the arm: velocity motors holding zero speed (a rigid lock)
            for name, angle in zip(ARM_JOINTS, arm_q):
                pb.resetJointState(body, names[name], angle, physicsClientId=cid)
                pb.setJointMotorControl2(
                    body,
                    names[name],
                    pb.VELOCITY_CONTROL,
                    targetVelocity=0.0,
                    force=1e4,
                    physicsClientId=cid,
                )
        wheels = [names["twil_wheel_right_joint"], names["twil_wheel_left_joint"]]
        info = pb.getDynamicsInfo(body, -1, physicsClientId=cid)
        inv_pos, inv_orn = pb.invertTransform(info[3], info[4])
        out = []
        for k in range(300 + steps):
            torque = tau if k >= 300 else (0.0, 0.0)
            pb.setJointMotorControlArray(
                body, wheels, pb.TORQUE_CONTROL, forces=torque, physicsClientId=cid
            )
            pb.stepSimulation(physicsClientId=cid)
            if k >= 299:
                com_pos, com_orn = pb.getBasePositionAndOrientation(body, physicsClientId=cid)
                pos, orn = pb.multiplyTransforms(com_pos, com_orn, inv_pos, inv_orn)
                lin, ang = pb.getBaseVelocity(body, physicsClientId=cid)
                rot = np.array(pb.getMatrixFromQuaternion(orn)).reshape(3, 3)
                v_axle = np.array(lin) + np.cross(ang, np.array(pos) - np.array(com_pos))
                out.append((rot[:, 0] @ v_axle, ang[2]))
        return np.array(out)
    finally:
        pb.disconnect(cid)


def _predict(accel, u0: np.ndarray, n: int) -> np.ndarray:
    """Integrate u_dot = accel(u) over n steps (RK4)."""
    u = u0.copy()
    for _ in range(n):
        k1 = accel(u)
        k2 = accel(u + 0.5 * DT * k1)
        k3 = accel(u + 0.5 * DT * k2)
        k4 = accel(u + DT * k3)
        u = u + DT / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return u


def _errors(
    urdf: str, tau: tuple[float, float], arm_q=None, start: int = 20, stop: int = 300
) -> dict[str, np.ndarray]:
    """Relative error of each model's predicted change of (v, omega) over the window."""
    p = twil_parameters_from_urdf(ROBOTS / urdf, arm_q)
    u = _simulate(ROBOTS / urdf, tau, arm_q, stop + 1)
    du_meas = u[stop] - u[start]
    tau_a = np.asarray(tau, dtype=float)

    def k_model(uu):
        return p.acceleration(uu, tau_a)

    du_k = _predict(k_model, u[start], stop - start) - u[start]
    scale = np.maximum(np.abs(du_meas), 1e-3 * np.max(np.abs(du_meas)))
    return {"measured": du_meas, "K": du_k, "err_K": np.abs(du_k - du_meas) / scale}


@pytest.mark.parametrize(
    ("case", "tau"), [("straight", (1.0, 1.0)), ("turning", (1.0, -1.0)), ("combined", (1.5, 0.5))]
)
def test_k_model_predicts_pybullet_twil(case: str, tau: tuple[float, float]) -> None:
    """On twil.urdf, the K-model's change of (v, omega) after a torque step is within 5 % of PyBullet's."""
    res = _errors("twil.urdf", tau)
    driven = np.abs(res["measured"]) > 0.05 * np.max(
        np.abs(res["measured"])
    )  # components the step drives
    print(case, res)
    assert np.all(res["err_K"][driven] < 0.05)


def _castor_model_change(
    urdf: str, tau: tuple[float, float], arm_q, u0: np.ndarray, n: int
) -> np.ndarray:
    """Change of u over n steps by the generic model with castor dynamics (castor trailing at start)."""
    base = generic_base(twil_parameters_from_urdf(ROBOTS / urdf, arm_q), castor_dynamics=True)
    q = np.zeros(base.n_q)
    q[3] = np.pi / 2
    u = u0.copy()
    for _ in range(n):
        ud = base.configuration_dynamics(q, u).acceleration(np.r_[tau, 0.0])
        q = q + DT * base.configuration_model(q) @ u
        u = u + DT * ud
    return u - u0


def test_models_predict_pybullet_twil_wam_arm_forward() -> None:
    """On twil_wam.urdf (arm frozen at the initial pose), turning from rest.

    The K-model's omega is within 5 %, and the COM-offset effect K5 omega^2 on v is within 5 % both
    with the castor's swivel dynamics (generic model) and with the (now light) castor lumped
    (K-model).
    """
    urdf, tau, n = "twil_wam.urdf", (3.0, -3.0), 400
    p = twil_parameters_from_urdf(ROBOTS / urdf, ARM_INITIAL_Q)
    u = _simulate(ROBOTS / urdf, tau, ARM_INITIAL_Q, n + 1)
    du_meas = u[n] - u[0]
    du_k = _predict(lambda x: p.acceleration(x, np.asarray(tau)), u[0], n) - u[0]
    du_castor = _castor_model_change(urdf, tau, ARM_INITIAL_Q, u[0], n)
    print("measured", du_meas, "K", du_k, "castor", du_castor)
    assert abs(du_meas[0]) > 0.01  # the K5 omega^2 effect is measurable
    assert abs(du_k[1] - du_meas[1]) < 0.05 * abs(du_meas[1])
    assert abs(du_castor[0] - du_meas[0]) < 0.05 * abs(du_meas[0])
    assert abs(du_k[0] - du_meas[0]) < 0.05 * abs(du_meas[0])


def test_castor_dynamics_measured_effect() -> None:
    """Turning from rest, the generic model with castor dynamics is at least as close to PyBullet as the K-model (which lumps the castor rigidly) over the first 50 ms."""
    p = twil_parameters_from_urdf(ROBOTS / "twil.urdf")
    base = generic_base(p, castor_dynamics=True)
    tau = np.array([1.0, -1.0])
    u = _simulate(ROBOTS / "twil.urdf", tuple(tau), None, 60)
    start, stop = 5, 55
    q = np.zeros(base.n_q)
    q[3] = np.pi / 2  # castor trailing (swivel 0)
    # Integrate the generic model in (q, u) to follow the castor's swivel.
    uu, qq = u[start].copy(), q.copy()
    for _ in range(stop - start):
        ud = base.configuration_dynamics(qq, uu).acceleration(np.r_[tau, 0.0])
        qq = qq + DT * base.configuration_model(qq) @ uu
        uu = uu + DT * ud
    du_meas = (u[stop] - u[start])[1]
    du_castor = uu[1] - u[start][1]
    du_k = (_predict(lambda x: p.acceleration(x, tau), u[start], stop - start) - u[start])[1]
    print("omega change: measured", du_meas, "castor model", du_castor, "K model", du_k)
    assert abs(du_castor - du_meas) <= abs(du_k - du_meas) + 1e-3 * abs(du_meas)
