rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  duration:
    nanoseconds: 4818000000000
  starting_time:
    nanoseconds_since_epoch: 1529539200000000000
  message_count: 9624
  topics_with_message_count:
  - topic_metadata:
      name: /battery/measurement
      type: sensor_msgs/msg/BatteryState
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 200
        reliability: reliable
        durability: volatile
        deadline:
          sec: 0
          nsec: 0
        lifespan:
          sec: 0
          nsec: 0
        liveliness: system_default
        liveliness_lease_duration:
          sec: 0
          nsec: 0
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_4bee5dfce981c98faa6828b868307a0a73f992ed0789f374ee96c8f840e69741
    message_count: 4812
  - topic_metadata:
      name: /battery/soc_truth
      type: sensor_msgs/msg/BatteryState
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 200
        reliability: reliable
        durability: volatile
        deadline:
          sec: 0
          nsec: 0
        lifespan:
          sec: 0
          nsec: 0
        liveliness: system_default
        liveliness_lease_duration:
          sec: 0
          nsec: 0
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_4bee5dfce981c98faa6828b868307a0a73f992ed0789f374ee96c8f840e69741
    message_count: 4812
  compression_format: ''
  compression_mode: ''
  relative_file_paths:
  - panasonic_25C_US06_0.mcap
  files:
  - path: panasonic_25C_US06_0.mcap
    starting_time:
      nanoseconds_since_epoch: 1529539200000000000
    duration:
      nanoseconds: 4818000000000
    message_count: 9624
  custom_data:
    dosoc_ros.source: Panasonic 18650PF (Kollmeyer, Mendeley Data), pan18650pf_25C_US06, full start
    dosoc_ros.dosoc_ros_version: 0.1.0
    dosoc_ros.git_revision: e5c34b8771e6f386fb29399a35d8ff6d86b5e349+dirty
    dosoc_ros.created_utc: '2026-12-16T20:47:42+00:00'
    dosoc_ros.command: dosoc bag from-panasonic --files pan18650pf_25C_US06 -o bags/panasonic_25C_US06
  ros_distro: jazzy
