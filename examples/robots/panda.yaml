# Franka Emika's Panda with its hand, from PyPI's example-robot-data (pip install example-robot-data):
# the two finger joints are held open.
name: panda
urdf: package://example-robot-data/robots/panda_description/urdf/panda.urdf
groups:
  arm:
    kind: arm
    joints: [panda_joint1, panda_joint2, panda_joint3, panda_joint4, panda_joint5, panda_joint6, panda_joint7]
    tool_frame: panda_hand_tcp
    initial: [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
hold:
  panda_finger_joint1: 0.02
  panda_finger_joint2: 0.02
