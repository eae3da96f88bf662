# Controllers of the stack, in the spirit of ros2_control's controller YAML.
# Loaded and validated by mobman.control.config.load_controllers_config.
#   type: a registered controller type (mobman.control.controller_types())
#   robot / host: which robot's joints it commands, which controller host runs it
#   joints: joints it claims (<joint>/effort); empty = the type's default
#   params: the type's parameters (see each type's *Params dataclass)
#   update_rate: Hz, divides controller_manager.update_rate (0 = every tick)
#   fallback_controllers: activated if it fails
#   active: start active (at most one active owner per joint)
controller_manager:
  update_rate: 1000

twil_effort:
  type: effort_forward
  robot: twil
  host: twil_ctrl
  joints: [twil_wheel_right_joint, twil_wheel_left_joint]
  params:
    command_timeout_s: 0.5
    effort_limits: 20.0
  active: true

twil_linearizing:
  type: linearizing
  robot: twil
  host: twil_ctrl
  joints: [twil_wheel_right_joint, twil_wheel_left_joint]
  params:
    # wheel_radius_m, half_track_m, k5..k8 default to values computed from the host's robot
    # description (--robot-description: the world's URDF under mobman up and compose, so on twil_wam
    # the base with the arm), else from robots/twil.urdf; `urdf: FILE` here would fix it
    effort_limits: 20.0
    # gain scheduling (issue 18, an extension): with the arm in the URDF (twil_wam), K5..K8 and the
    # coupling H_vw follow the arm's joint states (wam/joint_states), recomputed every 10 ms of sim
    # time: K's held that long stay within 0.7 % of K(q_arm(t)) on the mobile_manipulator scenario's
    # arm motion (1.4 % at 20 ms, 3.6 % at 50 ms; measured, k_hold_error_max_relative). Not on a
    # base-only URDF (twil), nor for K's given explicitly (k5..k8 set, as the adaptive scenario does)
    gain_schedule: true
    schedule_period_s: 0.01
    schedule_coupling: true
  fallback_controllers: [twil_effort]

twil_backstepping:
  type: nonsmooth_backstepping
  robot: twil
  host: twil_ctrl
  joints: [twil_wheel_right_joint, twil_wheel_left_joint]
  params:
    # model: as twil_linearizing (the host's robot description, else robots/twil.urdf), and scheduled
    # on the arm as there
    effort_limits: 20.0
    gain_schedule: true
    schedule_period_s: 0.01
    schedule_coupling: true
    # time-scaled gains (mobman/control/backstepping.py docstring): accelerations the wheels can transmit
    gamma1: 0.15
    gamma2: 0.75
    gamma4: 1.2
    gamma5: 1.2
    lambda1: 0.09
    lambda2: 0.09
    lambda3: 0.5625
    lambda4: 1.0
    lambda5: 1.0
    singular_radius_m: 0.005
    goal_tolerance_m: 0.005
    goal_tolerance_rad: 0.005
    # the single rear castor unloads below v_dot = -g d / h = -1.04 m/s^2 (measured lift-off ~ -0.9):
    # a bound with margin (mobman/control/backstepping.py, BacksteppingParams)
    min_linear_acceleration_m_s2: -0.5
    # goal_reached in the status (mobman control goal --wait): within these on the odometry for
    # settle_time_s of sim time; a quarter inside 2 cm / 2 deg for the odometry's drift
    reached_tolerance_m: 0.015
    reached_tolerance_rad: 0.02618  # 1.5 deg
    reached_speed_m_s: 0.02
    reached_rate_rad_s: 0.05
    settle_time_s: 0.25
  fallback_controllers: [twil_effort]

wam_effort:
  type: effort_forward
  robot: wam
  host: wam_ctrl
  joints: [wam_joint_1, wam_joint_2, wam_joint_3, wam_joint_4, wam_joint_5, wam_joint_6, wam_joint_7]
  params:
    command_timeout_s: 0.5
    effort_limits: [77.3, 160.6, 95.6, 29.4, 11.6, 11.6, 2.7]

wam_computed_torque:
  type: computed_torque
  robot: wam
  host: wam_ctrl
  params:
    model: pinocchio
    kp: 25.0
    kd: 10.0
  fallback_controllers: [wam_gravity_hold]

wam_trajectory:
  type: joint_trajectory
  robot: wam
  host: wam_ctrl
  params:
    model: pinocchio
    kp: 25.0
    kd: 10.0
    max_velocity: [1.57, 1.05, 2.09, 2.09, 4.19, 4.19, 1.05]
    max_acceleration: [2.0, 2.0, 4.0, 4.0, 8.0, 8.0, 4.0]
    max_jerk: [20.0, 20.0, 40.0, 40.0, 80.0, 80.0, 40.0]
    # goal_reached: every joint within reached_tolerance_rad of the trajectory's end, slower
    # than reached_velocity_rad_s, for settle_time_s of sim time
    reached_tolerance_rad: 0.01
    reached_velocity_rad_s: 0.05
    settle_time_s: 0.25
  fallback_controllers: [wam_gravity_hold]

wam_cartesian:
  type: cartesian_goal
  robot: wam
  host: wam_ctrl
  params:
    model: pinocchio
    d7_m: 0.06
  fallback_controllers: [wam_gravity_hold]

wam_gravity_hold:
  type: gravity_hold
  robot: wam
  host: wam_ctrl
  params:
    model: pinocchio
    natural_frequency_rad_s: 10.0
    damping_ratio: 1.0
  active: true

# whole-body reach (issue 18, an extension): the tool to a world point, base and arm together on
# the whole-body Jacobian (mobman/control/whole_body_reach.py). One law, two halves (a host runs
# one robot's controllers): switch both in together, give both the same point_in_world_m
twil_reach:
  type: whole_body_reach_base
  robot: twil
  host: twil_ctrl
  joints: [twil_wheel_right_joint, twil_wheel_left_joint]
  params:
    urdf: twil_wam.urdf
    effort_limits: 20.0
    gain_schedule: true
    schedule_period_s: 0.01
    schedule_coupling: true
  fallback_controllers: [twil_effort]

wam_reach:
  type: whole_body_reach_arm
  robot: wam
  host: wam_ctrl
  params:
    model: pinocchio
    urdf: twil_wam.urdf
    kp: 400.0
    kd: 40.0
  fallback_controllers: [wam_gravity_hold]
