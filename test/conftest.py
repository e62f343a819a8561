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
from statistics_bounds import DEFAULT_SEEDS, seed_offsets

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


def pytest_addoption(parser):
    """Add --statistics-seeds: how many seeds each statistical test runs with."""
    parser.addoption('--statistics-seeds', type=int, default=DEFAULT_SEEDS,
                     help='seeds per statistical test (statistics_bounds.py)')


def pytest_generate_tests(metafunc):
    """Run each test that takes ``seed_offset`` once per seed (statistics_bounds.py)."""
    if 'seed_offset' in metafunc.fixturenames:
        metafunc.parametrize('seed_offset', seed_offsets(
            metafunc.config.getoption('--statistics-seeds')), scope='module')
