# PAL Robotics' TIAGo (no hand), from PyPI's example-robot-data (pip install example-robot-data):
# a differential-drive base with four fixed caster links, a lifting torso, a head and a 7-DOF arm.
name: tiago
urdf: package://example-robot-data/robots/tiago_description/robots/tiago_no_hand.urdf
groups:
  base:
    kind: diff_drive
    wheels: [wheel_right_joint, wheel_left_joint]
    # fixed links in the URDF: frictionless in the simulator (swivel casters it does not model)
    casters: [caster_front_right_2_link, caster_front_left_2_link, caster_back_right_2_link, caster_back_left_2_link]
  arm:
    kind: arm
    joints: [arm_1_joint, arm_2_joint, arm_3_joint, arm_4_joint, arm_5_joint, arm_6_joint, arm_7_joint]
    tool_frame: arm_tool_link
    initial: [0.2, -1.3, -0.2, 1.9, -1.57, 1.2, 0.0]
hold:
  torso_lift_joint: 0.15
  head_1_joint: 0.0
  head_2_joint: 0.0
# The URDF's joint damping (0.5-1 N·m·s/rad) and friction (1 N·m) are Gazebo's: on the wrist's
# light links PyBullet's explicit damping diverges (the arm held on a fixed base: 3.4 rad off in
# 5 s) and the friction motors let the held arm creep 2 mrad in 5 s on the free base.
joint_damping: false
joint_friction: false
