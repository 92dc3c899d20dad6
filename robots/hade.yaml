# The HADE leg of Arevalo et al. 2015 (seeds/000): one leg on a vertical rail, a series elastic
# actuator and an ankle spring, 2 kHz control loop. Fields: docs/robot_description.md.
name: hade
simulator: hade_simulator          # legged-terrain demo, --source simulator
joint_states: /joint_states
joint_commands: none               # the estimator needs no commands
joint_efforts: motor_currents     # effort = SEA motor current, A
rates:
  force_hz: 2000.0
  joint_states_hz: 2000.0
legs:
  hade:
    force:
      topic: /hade/foot_wrench
      type: geometry_msgs/msg/WrenchStamped
      axis: z
      sign: 1
      scale_n_per_unit: 1.0        # the driver publishes newtons (ankle spring, 0.69 N/count)
      in_air_known: false          # the offset is learned each time the leg leaves the ground
    joints: [hade_rail, hade_hip, hade_knee]
    penetration:                   # delta = z_foot - z_ankle (Sec. 4.1), a linear map of joints
      method: linear
      joints: [hade_rail, hade_hip, hade_knee]
      gains_m_per_unit: [-1.0, 0.5, 0.5]
contact:                           # the contact detector's defaults (docs/hade_impedance.md)
  initial_phase: contact           # HADE starts resting on the ground (incremental encoders)
  initial_load_n: 98.1             # its weight on the foot at start (10 kg), N
  init_duration_s: 0.05
  threshold_sigma: 5.0
  min_threshold_n: 2.0
  hysteresis: 0.5
  debounce_samples: 3
  settle_s: 0.02
  steady_window_s: 0.05
classifier:
  model: none                      # no substrate classifier: the impedance drives the gait
gait:
  profile: none                    # one leg on a rail: no gait, only the leg stiffness set-point
  target_total_stiffness_n_per_m: 1500.0     # springs in series, HADE eq. (19)
  identified_leg_stiffness_n_per_m: 3113.0   # K_s, the leg stiffness while identified
  leg_stiffness_range_n_per_m: [300.0, 10000.0]
