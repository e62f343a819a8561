"""clock_mode ros (following another node's /clock), and contradictory clock settings."""

from typing import List, Tuple

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticStatus
import pytest
from quat_ref_node.core.errors import ParameterError
from quat_ref_node.nodes.virtual_gyro import VirtualGyro
from rcl_interfaces.msg import Log
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from virtual_gyro_listener import (DiagnosticsListener, Listener, overrides, spin_until,
                                   status_values)

DT_NS = 2_000_000
TICKS = 40
#: The simulated clock's first reading and its step: coarser than dt and off its grid.
FIRST_NS = 7_000_000_300
STEP_NS = 5_000_000


class ClockSource(Node):
    """Publish /clock when told to, as a simulator or ``ros2 bag play --clock`` would."""

    def __init__(self, context) -> None:
        """
        Create the publisher.

        :param context: the rclpy context.
        """
        super().__init__('clock_source', context=context)
        self.publisher = self.create_publisher(
            Clock, '/clock', QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
        self.now_ns = FIRST_NS

    def publish_at(self, stamp_ns: int) -> None:
        """
        Publish the clock at ``stamp_ns``.

        :param stamp_ns: the time, ns.
        """
        self.now_ns = stamp_ns
        self.publisher.publish(Clock(clock=Time(sec=stamp_ns // 10**9,
                                                nanosec=stamp_ns % 10**9)))


def record_publish_times(node: VirtualGyro) -> List[Tuple[int, int]]:
    """
    Record, for each imu/data_raw message, (its stamp, the node's ROS clock when it went out).

    :param node: the virtual gyro.
    """
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import Imu

    sent: List[Tuple[int, int]] = []
    imu = node.topic_publishers['imu']
    middleware_publish = node._middleware_publish

    def recorder(publisher):
        publish = middleware_publish(publisher)
        if publisher is not imu:
            return publish

        def record(data):
            stamp = deserialize_message(data, Imu).header.stamp
            sent.append((stamp.sec * 10**9 + stamp.nanosec, node.get_clock().now().nanoseconds))
            publish(data)
        return record
    node._middleware_publish = recorder
    return sent


def drive(executor, source: ClockSource, until) -> None:
    """
    Step the clock by STEP_NS each time the node has caught up, until ``until()``.

    :param executor: spins the nodes.
    :param source: the clock source.
    :param until: the condition to stop at.
    """
    for _ in range(10_000):
        if until():
            return
        source.publish_at(source.now_ns + STEP_NS)
        spin_until(executor, lambda: False, timeout_s=0.01)
    raise AssertionError('the virtual gyro did not finish on the simulated clock')


def test_ros_mode_ticks_on_the_dt_grid_of_another_nodes_clock(context, executor):
    """t0 is the grid point after the clock's first reading; no tick goes out before its time."""
    source = ClockSource(context)
    node = VirtualGyro(context=context, parameter_overrides=overrides(
        clock_mode='ros', use_sim_time=True, dt=DT_NS / 1e9, duration=TICKS * DT_NS / 1e9,
        wait_for_subscribers=1, linger=5.0))
    listener = Listener(context, keys=('model', 'orientation', 'imu'))
    for each in (source, node, listener):
        executor.add_node(each)
    sent = record_publish_times(node)
    assert 'the ROS clock: sim time from /clock' in node.describe_start()
    # The node waits for its subscriber, then reads the clock: hold it at its first reading.
    source.publish_at(FIRST_NS)
    assert spin_until(executor, lambda: node.get_clock().now().nanoseconds == FIRST_NS)
    node.start()
    assert spin_until(executor, lambda: node.pacer.t0_ns is not None)
    drive(executor, source, lambda: node.finished.done())
    assert node.finished.result() == TICKS
    t0_ns = -(-FIRST_NS // DT_NS) * DT_NS
    assert node.t0_ns == t0_ns
    assert [stamp for stamp, _ in sent] == [t0_ns + n * DT_NS for n in range(1, TICKS + 1)]
    assert all(clock_ns >= stamp for stamp, clock_ns in sent), sent
    assert spin_until(executor, lambda: listener.count('imu') == TICKS)
    assert listener.stamps('orientation')[0] == t0_ns


def test_a_clock_that_goes_back_ends_the_run(context, executor):
    """Ticks cannot go back: the run ends at the jump with the ticks published so far."""
    source = ClockSource(context)
    node = VirtualGyro(context=context, parameter_overrides=overrides(
        clock_mode='ros', use_sim_time=True, dt=DT_NS / 1e9, duration=100.0, linger=0.0))
    for each in (source, node):
        executor.add_node(each)
    # The node's clock has its first reading before the run starts.
    source.publish_at(FIRST_NS)
    assert spin_until(executor, lambda: node.get_clock().now().nanoseconds == FIRST_NS)
    node.start()
    drive(executor, source, lambda: node.ticks >= 10)
    source.publish_at(FIRST_NS)  # a bag played again
    assert spin_until(executor, lambda: node.finished.done())
    ticks = node.finished.result()
    assert 10 <= ticks < 100.0 / (DT_NS / 1e9)
    assert node.pacer.jumped_back is not None and node.pacer.jumped_back[1] == FIRST_NS


def test_use_sim_time_is_refused_in_wall_mode(context):
    """use_sim_time with wall mode would stamp from a clock the node does not pace by."""
    with pytest.raises(ParameterError, match='use_sim_time.*clock_mode ros'):
        VirtualGyro(context=context, parameter_overrides=overrides(use_sim_time=True))


def test_use_sim_time_is_accepted_in_sim_mode(context):
    """A launch that sets use_sim_time for every node may run the gyro in sim mode."""
    node = VirtualGyro(context=context, parameter_overrides=overrides(
        clock_mode='sim', use_sim_time=True))
    node.destroy_node()


def test_sim_mode_warns_of_another_clock_publisher(context, executor):
    """A second /clock source is named once, whatever how often it is seen."""
    source = ClockSource(context)
    node = VirtualGyro(context=context, parameter_overrides=overrides(clock_mode='sim'))
    for each in (source, node):
        executor.add_node(each)
    assert spin_until(executor, lambda: len(node.get_publishers_info_by_topic('/clock')) == 2)
    node.check_other_clocks()
    node.check_other_clocks()
    assert node._other_clocks == {('/', 'clock_source')}


class RosoutListener(Node):
    """Keep the virtual gyro's log messages, as /rosout carries them."""

    def __init__(self, context) -> None:
        """
        Subscribe to /rosout.

        :param context: the rclpy context.
        """
        super().__init__('rosout_listener', context=context)
        self.messages: List[str] = []
        self.create_subscription(Log, '/rosout', self.keep, QoSProfile(
            depth=100, reliability=ReliabilityPolicy.RELIABLE))

    def keep(self, log: Log) -> None:
        """
        Keep a log message of the virtual gyro.

        :param log: a message of /rosout.
        """
        if log.name == 'virtual_gyro':
            self.messages.append(log.msg)


def clock_warnings(listener: DiagnosticsListener) -> List[str]:
    """
    Return the messages of the WARN pacing statuses received so far.

    :param listener: the diagnostics listener.
    """
    return [status.message for status in listener.statuses('virtual_gyro: pacing')
            if status.level == DiagnosticStatus.WARN]


@pytest.mark.parametrize('with_source', [False, True])
def test_a_wait_for_clock_is_said_once_and_on_diagnostics_while_it_lasts(
        context, executor, with_source):
    """No /clock message a few seconds in: one warning naming who publishes /clock, and WARNs."""
    sources = [ClockSource(context)] if with_source else []
    node = VirtualGyro(context=context, parameter_overrides=overrides(
        clock_mode='ros', use_sim_time=True, dt=DT_NS / 1e9, duration=TICKS * DT_NS / 1e9,
        linger=0.0))
    logs, diagnostics = RosoutListener(context), DiagnosticsListener(context)
    for each in (*sources, node, logs, diagnostics):
        executor.add_node(each)
    expected = ('/clock_source publishes /clock, but no message has arrived' if with_source
                else 'no publisher on /clock yet')
    try:
        assert spin_until(executor, lambda: node.diagnostics_publisher.get_subscription_count()
                          and node.get_publishers_info_by_topic('/clock') or not with_source)
        node.start()
        assert spin_until(executor, lambda: len(clock_warnings(diagnostics)) >= 3)
        assert all(expected in message and message.startswith(
            'tick 0 waits for a first message on /clock') for message in clock_warnings(
                diagnostics))
        said = [message for message in logs.messages if 'tick 0 waits' in message]
        assert len(said) == 1 and expected in said[0]
        assert not node.finished.done() and node.t0_ns is None
        if with_source:  # the clock arrives: the run starts, and the pacing is OK again
            sources[0].publish_at(FIRST_NS)
            assert spin_until(executor, lambda: node.pacer.t0_ns is not None)
            drive(executor, sources[0], lambda: node.finished.done())
            assert spin_until(executor, lambda: status_values(diagnostics.statuses(
                'virtual_gyro: pacing')[-1])['phase'] == 'ended')
            assert diagnostics.statuses('virtual_gyro: pacing')[-1].level == DiagnosticStatus.OK
            assert len([message for message in logs.messages if 'tick 0 waits' in message]) == 1
    finally:
        node.stop()
