# Device configuration for uniexo-pi (copy to the Pi as ~/uniexo/device.yaml, or pass --device-config to
# `uniexo deploy`). Addresses are per device; keep real ones out of the repo.
loop:
  rate_hz: 100
  realtime_priority: 80        # SCHED_FIFO for the control thread (the systemd unit grants LimitRTPRIO)
  cpu: 3                       # pin the control thread to one core of the Pi 5
imu:
  backend: ble
  characteristic: "00000000-0000-0000-0000-000000000000"   # the LPMS-B2 data characteristic (see its manual)
  timestamp_lsb_s: 0.002
  gyro_in_degrees: false
  flexion_axis: [0.0, -1.0, 0.0]
  one_euro: {mincutoff: 3.0, beta: 1.0, dcutoff: 1.0}
  pelvis:  {address: "00:00:00:00:00:01", sensor_id: 1}
  thigh_l: {address: "00:00:00:00:00:02", sensor_id: 2}
  thigh_r: {address: "00:00:00:00:00:03", sensor_id: 3}
motors:
  interface: socketcan
  bitrate: 1000000
  kt_nm_per_a: 3.13            # X8-25 rated values; calibrate on the device
  iq_limit_a: 8.0
  reply_timeout_s: 0.002
  comm_timeout_ms: 100
  status_every: 10
  send_retries: 3              # a transient CAN send error (ENOBUFS) is retried this often ...
  send_retry_s: 0.001          # ... within this time per frame; then it is a motor fault (exit 3)
  l: {channel: can0, motor_id: 1, direction: 1}
  r: {channel: can1, motor_id: 1, direction: -1}
safety:
  imu_max_age_s: 0.05
  rate_limit_nm_per_s: 400
  soft_start_s: 2.0
  soft_stop_s: 1.0
  angle_min_rad: -0.6
  angle_max_rad: 1.75
  vel_limit_rad_s: 12.0
  max_temp_c: 70
  max_missed_replies: 5
  imu_max_identical: 10        # bit-identical IMU readings in a row: a frozen unit, torque zero
  max_gap_s: 0.05              # a loop stall / clock jump longer than this: torque zero, soft start again
  tau_max_nm: 15.0             # this device's own torque limit: a bundle asking for more is refused (exit 2)
log:
  dir: ~/uniexo/logs
  format: parquet
