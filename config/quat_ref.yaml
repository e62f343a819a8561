# Default virtual gyro: the paper's three-frequency model (Fig. 3-4 parameters) at 100 Hz.
# Run: ros2 run quat_ref_node virtual_gyro --ros-args --params-file config/quat_ref.yaml
# or: ros2 launch quat_ref_node virtual_gyro.launch.xml (its default params_file is this file)
/**:
  ros__parameters:
    model: three_frequency
    k1: 0.015          # rad/s
    k2: 0.025          # rad/s
    k3: 0.03           # rad/s
    eta: 1.0           # eta^2 + xi^2 = 1
    xi: 0.0
    dt: 0.01           # s: 100 Hz
    gravity: 9.80665   # m/s^2; 0 turns the specific force off
    frame_id: imu_link
    reference_frame_id: world
    clock_mode: wall
