rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data: null
  duration:
    nanoseconds: 0
  files:
  - duration:
      nanoseconds: 0
    message_count: 0
    path: legged_terrain_20261222_073230.mcap
    starting_time:
      nanoseconds_since_epoch: 9223372036854775807
  message_count: 0
  relative_file_paths:
  - legged_terrain_20261222_073230.mcap
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 9223372036854775807
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 0
    topic_metadata:
      name: /gait/parameters
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 0
          sec: 0
        depth: 1
        durability: transient_local
        history: keep_last
        lifespan:
          nsec: 0
          sec: 0
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 0
          sec: 0
        reliability: reliable
      serialization_format: cdr
      type: legged_terrain_msgs/msg/GaitParameters
      type_description_hash: RIHS01_9fac72bfa1af1451c47aa59aecd0a8a22c5a1c560ad78e1138aea37711e19727
  - message_count: 0
    topic_metadata:
      name: /hade/contact
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 0
          sec: 0
        depth: 1
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 0
          sec: 0
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 0
          sec: 0
        reliability: reliable
      serialization_format: cdr
      type: legged_terrain_msgs/msg/ContactState
      type_description_hash: RIHS01_6df5563948ba77f0ec5417a8a750d86eaa837855b9f7596e6cefaff4acdb5452
  - message_count: 0
    topic_metadata:
      name: /hade/impedance
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 0
          sec: 0
        depth: 1
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 0
          sec: 0
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 0
          sec: 0
        reliability: reliable
      serialization_format: cdr
      type: legged_terrain_msgs/msg/ImpedanceEstimate
      type_description_hash: RIHS01_8f7b7037779967804b1b05d447c4c2b8383a0fc48e1920dc5130bc96434f3ea0
  version: 9
