rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  duration:
    nanoseconds: 0
  starting_time:
    nanoseconds_since_epoch: 0
  message_count: 0
  topics_with_message_count: []
  compression_format: ''
  compression_mode: ''
  relative_file_paths:
  - rosbag2_2026_12_25-03_08_15_0.mcap
  files:
  - path: rosbag2_2026_12_25-03_08_15_0.mcap
    starting_time:
      nanoseconds_since_epoch: 0
    duration:
      nanoseconds: 0
    message_count: 0
  custom_data: {}
  ros_distro: jazzy
