"""
pytest set-up of every test: ROS discovery stays on this machine, in a ROS domain of this run.

A ``ROS_DOMAIN_ID`` already set is honoured. Otherwise the run claims the first domain in
1 ... 100 that no other run on this machine holds (an exclusive lock file per domain, kept
until the run ends), so test runs side by side never see each other's nodes. Subprocesses
inherit both variables; in-process contexts use it through the ``context`` fixture.
"""

import os

import pytest
from rclpy.executors import SingleThreadedExecutor
import ros_test_domain

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ['ROS_DOMAIN_ID'] = str(ros_test_domain.claim())


@pytest.fixture(scope='module')
def context():
    """Yield an rclpy context in this run's ROS domain, one per test module."""
    from virtual_gyro_listener import init_context

    context = init_context(ros_test_domain.domain_id())
    yield context
    context.try_shutdown()


@pytest.fixture
def executor(context):
    """Yield an executor for the test's nodes; destroy them afterwards."""
    executor = SingleThreadedExecutor(context=context)
    yield executor
    for node in executor.get_nodes():
        node.destroy_node()
    executor.shutdown()
