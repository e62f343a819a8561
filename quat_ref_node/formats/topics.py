"""
The topics a run publishes: their keys, default names, ROS types and publishing order.

Plain data, imported by the message conversion, the bags, the nodes and the commands (the
``quat_ref`` parser reads the default topic names from here without loading any ROS module).
"""

#: Every topic the virtual gyro publishes: key -> (default name, ROS type). Names are relative,
#: so a namespace or a remapping moves them.
TOPICS = {
    'imu': ('imu/data_raw', 'sensor_msgs/msg/Imu'),
    'mag': ('imu/mag', 'sensor_msgs/msg/MagneticField'),
    'truth_mag': ('truth/mag', 'sensor_msgs/msg/MagneticField'),
    'mag_bias': ('truth/mag_bias', 'sensor_msgs/msg/MagneticField'),
    'truth_imu': ('truth/imu', 'sensor_msgs/msg/Imu'),
    'imu_bias': ('truth/imu_bias', 'sensor_msgs/msg/Imu'),
    'imu_time': ('truth/imu_time', 'sensor_msgs/msg/TimeReference'),
    'front_end': ('truth/imu_front_end', 'sensor_msgs/msg/Imu'),
    'temperature': ('imu/temperature', 'sensor_msgs/msg/Temperature'),
    'orientation': ('truth/orientation', 'geometry_msgs/msg/QuaternionStamped'),
    'pose': ('truth/pose', 'geometry_msgs/msg/PoseStamped'),
    'odometry': ('truth/odometry', 'nav_msgs/msg/Odometry'),
    'model': ('quat_ref/model', 'std_msgs/msg/String'),
    'imu_model': ('quat_ref/imu_model', 'std_msgs/msg/String'),
    'clock': ('/clock', 'rosgraph_msgs/msg/Clock'),
    'tf': ('/tf', 'tf2_msgs/msg/TFMessage'),
    'tf_static': ('/tf_static', 'tf2_msgs/msg/TFMessage'),
    'diagnostics': ('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray'),
}

#: The per-tick topics, in the order the virtual gyro publishes them: /clock in sim mode only,
#: imu/mag with magnetometer, truth/mag and truth/mag_bias with both magnetometer and sensor
#: errors, truth/imu and truth/imu_bias only with sensor errors, truth/imu_time only with a
#: sensor timing, truth/imu_front_end only with a front end, imu/temperature only with a
#: temperature, truth/odometry with publish_odometry, /tf in bags and with publish_tf.
TICK_TOPICS = ('clock', 'imu', 'mag', 'truth_mag', 'mag_bias', 'truth_imu', 'imu_bias',
               'imu_time', 'front_end', 'temperature', 'orientation', 'pose', 'odometry', 'tf')
#: With a sensor timing, the topics of the sensor's messages, which go out at their delivery
#: times with the driver's stamps (truth/imu_time: each one's true instant); the other
#: per-tick topics stay on the tick grid, on true time.
SAMPLE_TOPICS = ('imu', 'mag', 'truth_mag', 'mag_bias', 'truth_imu', 'imu_bias', 'imu_time',
                 'front_end', 'temperature')
#: The latched descriptions, published once before tick 0: the model, and the error model
#: (only with sensor errors).
DESCRIPTION_TOPICS = ('model', 'imu_model')
#: Published once before tick 0, after the descriptions, latched: the fixed body -> IMU
#: transform (with /tf, when the IMU has a lever arm or a mounting).
STATIC_TOPICS = ('tf_static',)
#: The topics that exist only with sensor errors.
ERROR_ONLY_TOPICS = ('imu_model', 'truth_imu', 'imu_bias', 'truth_mag', 'mag_bias',
                     'temperature')
#: The topics that exist only with the magnetometer.
MAGNETOMETER_TOPICS = ('mag', 'truth_mag', 'mag_bias')


def absolute_name(key: str) -> str:
    """
    Return the fully qualified name of topic ``key``: as a bag stores it, in the root namespace.

    :param key: the topic key.
    """
    name = TOPICS[key][0]
    return name if name.startswith('/') else '/' + name
