"""
pytest set-up of every test: ROS discovery stays on this machine, in a ROS domain of this run.

A ``ROS_DOMAIN_ID`` already set is honoured. Otherwise the run claims the first domain in
1 ... 100 that no other run on this machine holds (an exclusive lock file per domain, kept
until the run ends), so test runs side by side never see each other's nodes. Subprocesses
inherit both variables; in-process contexts read :data:`DOMAIN_ID` from ``ros_test_domain``.
"""

import os

import ros_test_domain

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ['ROS_DOMAIN_ID'] = str(ros_test_domain.claim())
