"""rclpy's standard QoS overrides on the virtual gyro's per-tick publishers."""

import pytest
from quat_ref_node.core.errors import ParameterError
from quat_ref_node.nodes.virtual_gyro import VirtualGyro
from rclpy.parameter import Parameter
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from virtual_gyro_listener import Listener, overrides, spin_until

TICKS = 50


def qos_override(topic: str, policy: str) -> str:
    """
    Return the name of rclpy's override parameter of a publisher's policy.

    :param topic: the full topic name.
    :param policy: reliability, history or depth.
    """
    return f'qos_overrides.{topic}.publisher.{policy}'


def profile(node: VirtualGyro, key: str) -> QoSProfile:
    """
    Return the profile a publisher of the node was created with.

    :param node: the node.
    :param key: the topic key.
    """
    return node.topic_publishers[key].qos_profile


def test_overrides_change_only_the_topics_they_name(context):
    """An override applies to its topic; the others keep qos_reliability / qos_depth."""
    node = VirtualGyro(context=context, parameter_overrides=[
        Parameter('qos_depth', value=30),
        Parameter(qos_override('/imu/data_raw', 'reliability'), value='best_effort'),
        Parameter(qos_override('/truth/pose', 'depth'), value=7)])
    try:
        assert profile(node, 'imu').reliability == ReliabilityPolicy.BEST_EFFORT
        assert profile(node, 'imu').depth == 30
        assert profile(node, 'pose').depth == 7
        assert profile(node, 'pose').reliability == ReliabilityPolicy.RELIABLE
        assert profile(node, 'orientation').depth == 30
        assert profile(node, 'model').depth == 1  # the latched description keeps its profile
        declared = node.get_parameter(qos_override('/imu/data_raw', 'reliability'))
        assert declared.value == 'best_effort'
    finally:
        node.destroy_node()


def test_lossless_only_while_every_per_tick_publisher_keeps_all(context):
    """Sim mode is lossless with backpressure; a keep_last override of one topic ends it."""
    lossless = VirtualGyro(context=context, parameter_overrides=overrides(clock_mode='sim'))
    cut = VirtualGyro(context=context, parameter_overrides=overrides(clock_mode='sim', **{
        qos_override('/truth/orientation', 'history'): 'keep_last'}))
    try:
        assert lossless.lossless and profile(lossless, 'imu').history == HistoryPolicy.KEEP_ALL
        assert 'lossless' in lossless.describe_start()
        assert profile(cut, 'orientation').history == HistoryPolicy.KEEP_LAST
        assert not cut.lossless and 'lossless' not in cut.describe_start()
    finally:
        lossless.destroy_node()
        cut.destroy_node()


def test_an_override_in_a_namespace_uses_the_full_topic_name(context):
    """Overrides name the resolved topic: /sim/imu/data_raw under the namespace /sim."""
    node = VirtualGyro(context=context, namespace='/sim', parameter_overrides=[
        Parameter(qos_override('/sim/imu/data_raw', 'reliability'), value='best_effort')])
    try:
        assert profile(node, 'imu').reliability == ReliabilityPolicy.BEST_EFFORT
    finally:
        node.destroy_node()


@pytest.mark.parametrize('policy, value, reason', [
    ('reliability', 'sometimes', 'sometimes'),
    ('history', 'keep_some', 'keep_some'),
    ('depth', 'ten', "'ten'"),
])
def test_a_bad_override_is_refused_with_its_name(context, policy, value, reason):
    """An invalid override stops the node before it publishes, naming the parameter."""
    name = qos_override('/imu/data_raw', policy)
    with pytest.raises(ParameterError) as error:
        VirtualGyro(context=context, parameter_overrides=[Parameter(name, value=value)])
    assert name in str(error.value) and reason in str(error.value)


def test_zero_depth_with_keep_last_is_refused(context):
    """A depth that stores nothing is refused with keep_last, accepted with keep_all."""
    name = qos_override('/imu/data_raw', 'depth')
    with pytest.raises(ParameterError, match=rf"'{name}' = 0 .*\[1, 100000\] with history "
                       'keep_last'):
        VirtualGyro(context=context, parameter_overrides=overrides(**{
            qos_override('/imu/data_raw', 'history'): 'keep_last', name: 0}))
    node = VirtualGyro(context=context, parameter_overrides=overrides(**{
        qos_override('/imu/data_raw', 'history'): 'keep_all', name: 0}))
    try:
        assert profile(node, 'imu').history == HistoryPolicy.KEEP_ALL
    finally:
        node.destroy_node()


@pytest.mark.parametrize('depth', [99999999999, 100001, -1])
def test_a_depth_outside_qos_depths_range_is_refused_with_it(context, depth):
    """A depth past 32 bits reached rclpy as a TypeError: now refused with the range."""
    name = qos_override('/imu/data_raw', 'depth')
    with pytest.raises(ParameterError) as error:
        VirtualGyro(context=context, parameter_overrides=overrides(**{name: depth}))
    assert str(error.value) == (f"parameter '{name}' = {depth} is invalid; expected an integer "
                                'in [0, 100000]')


def test_overrides_no_publisher_declares_are_named_with_those_it_takes(context):
    """A misspelt topic or policy, or a subscription's, changes nothing: one line says so."""
    given = {qos_override('/imu/raw', 'depth'): 5,
             qos_override('/imu/data_raw', 'durability'): 'transient_local',
             'qos_overrides./imu/data_raw.subscription.depth': 5,
             qos_override('/truth/orientation', 'depth'): 5}
    node = VirtualGyro(context=context, parameter_overrides=overrides(publish_pose=False,
                                                                      **given))
    try:
        notes = [note for note in node.ignored_parameter_notes() if 'qos_overrides' in note]
        assert notes == [
            'ignoring qos_overrides./imu/data_raw.publisher.durability, '
            'qos_overrides./imu/data_raw.subscription.depth, '
            'qos_overrides./imu/raw.publisher.depth (did you mean /imu/data_raw?): no '
            'publisher of this node declares them; it takes '
            'qos_overrides.TOPIC.publisher.{reliability,history,depth} for TOPIC in '
            '/imu/data_raw, /truth/orientation']
        assert profile(node, 'orientation').depth == 5
    finally:
        node.destroy_node()


def test_declared_overrides_give_no_note(context):
    """Every override a publisher declares is used: no note."""
    node = VirtualGyro(context=context, parameter_overrides=overrides(**{
        qos_override('/imu/data_raw', 'depth'): 5}))
    try:
        assert node.ignored_parameter_notes() == []
    finally:
        node.destroy_node()


def test_a_best_effort_override_still_reaches_a_best_effort_subscriber(context, executor):
    """The overridden publisher delivers to a subscriber of the matching QoS."""
    node = VirtualGyro(context=context, parameter_overrides=overrides(
        clock_mode='sim', rate_multiplier=0.0, duration=TICKS * 0.01, wait_for_subscribers=1,
        **{qos_override('/imu/data_raw', 'reliability'): 'best_effort',
           qos_override('/imu/data_raw', 'depth'): 1000}))
    listener = Listener(context, keys=('imu', 'orientation'), reliable=False)
    executor.add_node(node)
    executor.add_node(listener)
    node.start()
    assert spin_until(executor, lambda: node.finished.done())
    # Best effort on one machine with a deep queue: nothing is dropped at this rate.
    assert spin_until(executor, lambda: listener.count('imu') == TICKS)
