# The Barrett WAM 7-DOF arm of the thesis on a fixed mount (robots/wam.urdf, make_wam_urdf.py).
name: wam
urdf: wam.urdf
groups:
  wam:
    kind: arm
    joints: [wam_joint_1, wam_joint_2, wam_joint_3, wam_joint_4, wam_joint_5, wam_joint_6, wam_joint_7]
    tool_frame: wam_tool
