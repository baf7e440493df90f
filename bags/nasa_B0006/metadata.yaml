rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  duration:
    nanoseconds: 1406669937000000
  starting_time:
    nanoseconds_since_epoch: 1207149941593000000
  message_count: 7586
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
    message_count: 3793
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
    message_count: 3793
  compression_format: ''
  compression_mode: ''
  relative_file_paths:
  - nasa_B0006_0.mcap
  files:
  - path: nasa_B0006_0.mcap
    starting_time:
      nanoseconds_since_epoch: 1207149941593000000
    duration:
      nanoseconds: 1406669937000000
    message_count: 7586
  custom_data:
    dosoc_ros.source: NASA PCoE battery data set, cell B0006, discharge cycles 1-20
    dosoc_ros.dosoc_ros_version: 0.1.0
    dosoc_ros.git_revision: 7f6be28541e9387b572368e906d1755dde6883e1+dirty
    dosoc_ros.created_utc: '2026-12-13T09:12:43+00:00'
    dosoc_ros.command: dosoc bag from-nasa --cell B0006 --cycles 1-20 -o bags/nasa_B0006 --overwrite
  ros_distro: jazzy
