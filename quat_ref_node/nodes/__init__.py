"""The rclpy nodes (virtual_gyro, truth_monitor) and what only they need: pacing, plumbing."""
