# A consumer MEMS IMU on a vibrating mount (docs/front_end.md, docs/vibration.md,
# docs/temperature.md): the three-frequency motion of quat_ref.yaml, turned by 10 Hz coning
# vibration (1 mrad, vibration.preset coning), seen through a 2nd-order Butterworth gyro and
# accelerometer front end (40 Hz, sampled at 200 Hz: it aliases what lies above 100 Hz), with
# consumer-grade errors and a warm-up from 25 to 40 C. truth/imu stays the exact mean;
# truth/imu_front_end is the front end's noiseless output, imu/temperature the reading.
# Run: ros2 run quat_ref_node virtual_gyro --ros-args --params-file config/mems_vibration.yaml
#      quat_ref bag --params config/mems_vibration.yaml --duration 10 --out mems_bag
/**:
  ros__parameters:
    model: three_frequency
    dt: 0.005                          # s: 200 Hz output
    gravity: 9.80665                   # m/s^2: the accelerometer too
    vibration.preset: coning
    front_end.gyro.output: sampled
    front_end.gyro.analog: butterworth
    front_end.gyro.order: 2
    front_end.gyro.bandwidth_hz: 40.0
    front_end.accel.output: sampled
    front_end.accel.analog: butterworth
    front_end.accel.order: 2
    front_end.accel.bandwidth_hz: 40.0
    error_model: consumer
    error_seed: 7
    temperature.preset: mems_warm_up
