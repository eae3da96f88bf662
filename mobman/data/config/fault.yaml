# Controllers of `mobman scenario fault`: the WAM's trajectory controller runs on wam_ctrl, its
# fallback on a second host (wam_backup), so it can take over when wam_ctrl dies.
controller_manager:
  update_rate: 1000

wam_trajectory:
  type: joint_trajectory
  robot: wam
  host: wam_ctrl
  params:
    model: pinocchio
    kp: 25.0
    kd: 10.0
  fallback_controllers: [wam_backup_hold]

wam_backup_hold:
  type: gravity_hold
  robot: wam
  host: wam_backup
  params:
    model: pinocchio
    natural_frequency_rad_s: 10.0
    damping_ratio: 1.0
