rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  duration:
    nanoseconds: 49887345000000
  starting_time:
    nanoseconds_since_epoch: 1207149941593000000
  message_count: 1564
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
    message_count: 782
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
    message_count: 782
  compression_format: ''
  compression_mode: ''
  relative_file_paths:
  - nasa_B0005_demo_0.mcap
  files:
  - path: nasa_B0005_demo_0.mcap
    starting_time:
      nanoseconds_since_epoch: 1207149941593000000
    duration:
      nanoseconds: 49887345000000
    message_count: 1564
  custom_data:
    dosoc_ros.source: NASA PCoE battery data set, cell B0005, discharge cycles 1-4
    dosoc_ros.dosoc_ros_version: 0.1.0
    dosoc_ros.git_revision: d27df78381a83bace2f06ac16f2cde4938d83a07+dirty
    dosoc_ros.created_utc: '2026-12-13T10:36:16+00:00'
    dosoc_ros.command: dosoc bag from-nasa --cell B0005 --cycles 1-4 -o bags/nasa_B0005_demo
  ros_distro: jazzy
