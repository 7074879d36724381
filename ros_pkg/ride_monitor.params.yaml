# Example parameters of the ride-monitor node:
#   ridepsd-node --ros-args --params-file ros_pkg/ride_monitor.params.yaml
# Every parameter with its unit, range and meaning: docs/ros_node.md (from ridepsd.online.config)
ride_monitor:
  ros__parameters:
    params_file: ""            # vehicle/track TOML (one from 'ridepsd identify' brings its
                               # discrepancy and fault reference); empty: the paper's with a damped rail
    speeds_kmh: "20:80:1,82.5:150:2.5,155:400:5"   # predictor speed grid, km/h
    solver: "harmonic"         # or "period" (the paper's method)
    spectrum: "fra"            # FRA class from the track_class topic + short wave
    cache_dir: ""              # empty: ~/.cache/ridepsd
    precompute_jobs: 2
    speed_hysteresis_mps: 0.5
    max_rate_hz: 10.0
    input_timeout_s: 2.0
    standstill_mps: 0.5
    max_speed_mps: 150.0
    limit_body_acc_mps2: 0.5      # WARN above, ERROR above 1.5x (period max of the std)
    limit_wheel_force_ratio: 0.5  # WARN above, ERROR above 1.5x (std / static wheel load)
    limit_sperling_wz: 2.75       # WARN above (GB 5599 "good"), ERROR above it + 0.25
    limit_unloading_ratio: 0.6    # WARN above (expected peak dP/P0, GB/T 5599), ERROR 1.5x
    indicator_window_s: 60.0      # window of the expected unloading peak, s
    diagnostics_rate_hz: 1.0
    f_min_hz: 0.5
    f_max_hz: 2000.0
    n_frequencies: 1200
    channels: ""               # comma-separated; empty: all
    # measured accelerations (optional): the channels, each with its sensor, e.g.
    # measured_channels: "body_acc,bogie1_acc,wheel1_acc"
    # measured.body_acc.kind: "imu"            # sensor_msgs/Imu, one sample per message
    # measured.body_acc.sample_rate_hz: 256.0
    # measured.body_acc.position_m: 0.0      # ahead of the body centre (needs the pivots)
    # measured.wheel1_acc.kind: "batch"        # sensor_msgs/LaserScan batches (docs/ros_node.md)
    # measured.wheel1_acc.sample_rate_hz: 2048.0
    # measured.wheel1_acc.full_scale_mps2: 1000.0
    # measured.wheel1_acc.noise_psd: 1.0e-4    # (m/s^2)^2/Hz
    # section_length_m: 200.0
    # reference_spectrum: "fra4"
    # fault_window_sections: 5                 # 1 km; longer sees smaller changes (docs/estimation.md)
