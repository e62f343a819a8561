"""Formats that leave or enter the process: ROS messages, CDR bytes, bags, files, figures."""
