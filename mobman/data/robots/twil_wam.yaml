# The thesis's mobile manipulator: the WAM on the Twil (robots/twil_wam.urdf, make_twil_wam_urdf.py).
name: twil_wam
urdf: twil_wam.urdf
groups:
  twil:
    kind: diff_drive
    wheels: [twil_wheel_right_joint, twil_wheel_left_joint]
    casters: [twil_castor_wheel_link]
    passive: [twil_castor_swivel_joint, twil_castor_wheel_joint]
  wam:
    kind: arm
    joints: [wam_joint_1, wam_joint_2, wam_joint_3, wam_joint_4, wam_joint_5, wam_joint_6, wam_joint_7]
    tool_frame: wam_tool
    # the arm's models are the fixed-mount WAM's (its dynamics do not depend on the chassis at rest)
    model_urdf: wam.urdf
