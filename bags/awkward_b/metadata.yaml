rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data: null
  duration:
    nanoseconds: 59900000000
  files:
  - duration:
      nanoseconds: 59900000000
    message_count: 629
    path: awkward_b.mcap
    starting_time:
      nanoseconds_since_epoch: 1765000000000000000
  message_count: 629
  relative_file_paths:
  - awkward_b.mcap
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 1765000000000000000
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 567
    topic_metadata:
      name: /speed
      offered_qos_profiles: []
      serialization_format: cdr
      type: std_msgs/msg/Float64
      type_description_hash: 
        RIHS01_705ba9c3d1a09df43737eb67095534de36fd426c0587779bda2bc51fe790182a
  - message_count: 62
    topic_metadata:
      name: /track_class
      offered_qos_profiles: []
      serialization_format: cdr
      type: std_msgs/msg/UInt8
      type_description_hash: 
        RIHS01_6138bd83d8c3569cb80a667db03cfc1629f529fee79d944c39c34e352e72f010
  version: 9
