# A generic 12-joint quadruped (Unitree-class): legs FR, FL, RR, RL of an abduction, a thigh and
# a calf joint; foot force sensors that publish raw counts (0.1 N per count) with a non-zero
# in-air reading that differs per foot and drifts; no joint commands, no motor currents; 500 Hz.
# Copy this file to describe your own robot: docs/adding_a_robot.md, every field in
# docs/robot_description.md.
name: generic_quadruped
joint_states: /joint_states
joint_commands: none               # no commands in the logs: no position-error features
joint_efforts: none                # no motor currents in the logs
rates:
  force_hz: 500.0
  joint_states_hz: 500.0
legs:
  FR:
    force:
      topic: /FR/foot_wrench
      type: geometry_msgs/msg/WrenchStamped
      axis: z
      sign: 1
      scale_n_per_unit: 0.1        # raw counts, 0.1 N per count
      in_air_known: false          # each foot reads its own, drifting level in the air
    joints: [FR_hip_joint, FR_thigh_joint, FR_calf_joint]
    penetration:                   # the sagittal thigh-calf chain, hip abduction ignored
      method: planar
      joints: [FR_thigh_joint, FR_calf_joint]
      link_lengths_m: [0.213, 0.213]
  FL:
    force:
      topic: /FL/foot_wrench
      type: geometry_msgs/msg/WrenchStamped
      axis: z
      sign: 1
      scale_n_per_unit: 0.1
      in_air_known: false
    joints: [FL_hip_joint, FL_thigh_joint, FL_calf_joint]
    penetration:
      method: planar
      joints: [FL_thigh_joint, FL_calf_joint]
      link_lengths_m: [0.213, 0.213]
  RR:
    force:
      topic: /RR/foot_wrench
      type: geometry_msgs/msg/WrenchStamped
      axis: z
      sign: 1
      scale_n_per_unit: 0.1
      in_air_known: false
    joints: [RR_hip_joint, RR_thigh_joint, RR_calf_joint]
    penetration:
      method: planar
      joints: [RR_thigh_joint, RR_calf_joint]
      link_lengths_m: [0.213, 0.213]
  RL:
    force:
      topic: /RL/foot_wrench
      type: geometry_msgs/msg/WrenchStamped
      axis: z
      sign: 1
      scale_n_per_unit: 0.1
      in_air_known: false
    joints: [RL_hip_joint, RL_thigh_joint, RL_calf_joint]
    penetration:
      method: planar
      joints: [RL_thigh_joint, RL_calf_joint]
      link_lengths_m: [0.213, 0.213]
contact:                           # the contact detector's defaults for an unknown in-air level
  initial_phase: auto
  mode: adaptive                   # in-air level and thresholds learned from the force itself
impedance:
  publish_provisional: false       # FINAL estimates only (the gait adapter reads no other); true
                                   # adds about 100 provisional estimates a second per leg
  offset_regressor: true           # delta = 0 is known only within the 20 ms hold of the
                                   # sensors while the feet land at speed (robot_description.md)
classifier:
  model: none                      # none shipped: train one (docs/adding_a_robot.md)
  window: stance                   # a step's features end at its lift-off (trot stances)
gait:
  profile: none                    # the planner owns the gait: only the leg stiffness set-point
  target_total_stiffness_n_per_m: 1500.0
