rosbag2_bagfile_information:
  version: 8
  storage_identifier: mcap
  duration:
    nanoseconds: 5533000000
  starting_time:
    nanoseconds_since_epoch: 0
  message_count: 174
  topics_with_message_count:
    - topic_metadata:
        name: "/ductile/gripper"
        type: "ductile_msgs/msg/GripperState"
        serialization_format: cdr
        offered_qos_profiles: "- history: 1\n  depth: 10\n  reliability: 1\n  durability: 2\n  deadline:\n    sec: 9223372036\n    nsec: 854775807\n  lifespan:\n    sec: 9223372036\n    nsec: 854775807\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 9223372036\n    nsec: 854775807\n  avoid_ros_namespace_conventions: false"
        type_description_hash: ""
      message_count: 4
    - topic_metadata:
        name: "/ductile/contacts"
        type: "ductile_msgs/msg/ContactState"
        serialization_format: cdr
        offered_qos_profiles: "- history: 1\n  depth: 10\n  reliability: 1\n  durability: 2\n  deadline:\n    sec: 9223372036\n    nsec: 854775807\n  lifespan:\n    sec: 9223372036\n    nsec: 854775807\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 9223372036\n    nsec: 854775807\n  avoid_ros_namespace_conventions: false"
        type_description_hash: ""
      message_count: 170
  compression_format: ""
  compression_mode: ""
  relative_file_paths:
    - "grasp_demo_0.mcap"
  files:
    - path: "grasp_demo_0.mcap"
      starting_time:
        nanoseconds_since_epoch: 0
      duration:
        nanoseconds: 5533000000
      message_count: 174
  custom_data: ~
  ros_distro: jazzy
