# Universal Robots' UR5, from PyPI's example-robot-data (pip install example-robot-data).
name: ur5
urdf: package://example-robot-data/robots/ur_description/urdf/ur5_robot.urdf
groups:
  arm:
    kind: arm
    joints: [shoulder_pan_joint, shoulder_lift_joint, elbow_joint, wrist_1_joint, wrist_2_joint, wrist_3_joint]
    tool_frame: tool0
    initial: [0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0]
