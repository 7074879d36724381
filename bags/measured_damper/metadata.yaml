rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data: null
  duration:
    nanoseconds: 65400000000
  files:
  - duration:
      nanoseconds: 65400000000
    message_count: 17791
    path: measured_damper.mcap
    starting_time:
      nanoseconds_since_epoch: 1765000000000000000
  message_count: 17791
  relative_file_paths:
  - measured_damper.mcap
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 1765000000000000000
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 655
    topic_metadata:
      name: /speed
      offered_qos_profiles: []
      serialization_format: cdr
      type: std_msgs/msg/Float64
      type_description_hash: 
        RIHS01_705ba9c3d1a09df43737eb67095534de36fd426c0587779bda2bc51fe790182a
  - message_count: 16128
    topic_metadata:
      name: /measured/body_acc
      offered_qos_profiles: []
      serialization_format: cdr
      type: sensor_msgs/msg/Imu
      type_description_hash: 
        RIHS01_7d9a00ff131080897a5ec7e26e315954b8eae3353c3f995c55faf71574000b5b
  - message_count: 504
    topic_metadata:
      name: /measured/bogie1_acc
      offered_qos_profiles: []
      serialization_format: cdr
      type: sensor_msgs/msg/LaserScan
      type_description_hash: 
        RIHS01_64c191398013af96509d518dac71d5164f9382553fce5c1f8cca5be7924bd828
  - message_count: 504
    topic_metadata:
      name: /measured/wheel1_acc
      offered_qos_profiles: []
      serialization_format: cdr
      type: sensor_msgs/msg/LaserScan
      type_description_hash: 
        RIHS01_64c191398013af96509d518dac71d5164f9382553fce5c1f8cca5be7924bd828
  version: 9
