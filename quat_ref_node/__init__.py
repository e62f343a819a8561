"""quat_ref_node: an exact analytic virtual gyro for ROS 2."""

__version__ = '0.1.0'
