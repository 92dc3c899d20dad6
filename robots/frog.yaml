# The FROG-I quadruped (seeds/001): four legs rf, lf, rh, lh of a hip and a knee, FSR foot
# sensors, joint commands and motor currents, 500 Hz; the impedance of each step is identified
# from the leg kinematics too. Fields: docs/robot_description.md.
name: frog
simulator: frog_simulator
joint_states: /joint_states
joint_commands: /joint_commands    # the position errors of eq. (17)
joint_efforts: motor_currents     # the current features of eq. (18)
rates:
  force_hz: 500.0
  joint_states_hz: 500.0
legs:
  rf:
    force:
      topic: /rf/foot_wrench
      type: geometry_msgs/msg/WrenchStamped
      axis: z
      sign: 1
      scale_n_per_unit: 1.0
      in_air_known: true           # 0 N in the air (FSRs): no offset to learn
      in_air_reading: 0.0
      fsr: {supply_v: 5.0, half_force_n: 120.0, threshold_v: 3.0}    # eq. (16) counts volts
    joints: [rf_hip, rf_knee]
    # The impedance of each step (the seeds fused, issue 18): the vertical hip-to-shank-end
    # distance of the thigh and shank (0.39 m each, Sec. 2); FROG-I measures its knee angle
    # from the thigh backwards, so it enters the chain negated.
    penetration: {method: planar, joints: [rf_hip, rf_knee], link_lengths_m: [0.39, 0.39],
                  joint_signs: [1, -1]}
  lf:
    force:
      topic: /lf/foot_wrench
      type: geometry_msgs/msg/WrenchStamped
      axis: z
      sign: 1
      scale_n_per_unit: 1.0
      in_air_known: true
      in_air_reading: 0.0
      fsr: {supply_v: 5.0, half_force_n: 120.0, threshold_v: 3.0}
    joints: [lf_hip, lf_knee]
    penetration: {method: planar, joints: [lf_hip, lf_knee], link_lengths_m: [0.39, 0.39],
                  joint_signs: [1, -1]}
  rh:
    force:
      topic: /rh/foot_wrench
      type: geometry_msgs/msg/WrenchStamped
      axis: z
      sign: 1
      scale_n_per_unit: 1.0
      in_air_known: true
      in_air_reading: 0.0
      fsr: {supply_v: 5.0, half_force_n: 120.0, threshold_v: 3.0}
    joints: [rh_hip, rh_knee]
    penetration: {method: planar, joints: [rh_hip, rh_knee], link_lengths_m: [0.39, 0.39],
                  joint_signs: [1, -1]}
  lh:
    force:
      topic: /lh/foot_wrench
      type: geometry_msgs/msg/WrenchStamped
      axis: z
      sign: 1
      scale_n_per_unit: 1.0
      in_air_known: true
      in_air_reading: 0.0
      fsr: {supply_v: 5.0, half_force_n: 120.0, threshold_v: 3.0}
    joints: [lh_hip, lh_knee]
    penetration: {method: planar, joints: [lh_hip, lh_knee], link_lengths_m: [0.39, 0.39],
                  joint_signs: [1, -1]}
contact:
  initial_phase: auto              # FROG-I starts standing; the detector learns each foot
  init_duration_s: 0.05
  threshold_sigma: 5.0
  min_threshold_n: 10.0
  hysteresis: 0.5
  debounce_samples: 3
  settle_s: 0.05
  steady_window_s: 0.1
impedance:
  publish_provisional: false       # only FINAL estimates are read (classifier, gait adapter)
classifier:
  model: default                   # the shipped frog_terrain/data/frog_default_model.npz
gait:
  profile: frog_i                  # touchdown angles and foot lift of Sec. 4.3, ESBR..PS4
  target_total_stiffness_n_per_m: 1500.0
