rosbag2_bagfile_information:
  version: 5
  storage_identifier: mcap
  duration:
    nanoseconds: 20000000000
  starting_time:
    nanoseconds_since_epoch: 1700000000000000000
  message_count: 63
  topics_with_message_count:
    - topic_metadata:
        name: /demo/state
        type: std_msgs/msg/String
        serialization_format: cdr
        offered_qos_profiles: ""
      message_count: 21
    - topic_metadata:
        name: /demo/action
        type: std_msgs/msg/String
        serialization_format: cdr
        offered_qos_profiles: ""
      message_count: 21
    - topic_metadata:
        name: /demo/effects
        type: lab_msgs/msg/Effects
        serialization_format: cdr
        offered_qos_profiles: ""
      message_count: 21
  compression_format: ""
  compression_mode: ""
  relative_file_paths:
    - bag_0.mcap
