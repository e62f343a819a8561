"""
The virtual_gyro node in-process, with a subscriber spun by the same executor.

Values are checked against an independent reference (mpmath quadrature of the rate obtained by
numerically differentiating the paper's quaternion, test/reference.py) for a few ticks, and
for every tick against the core's own block computation, which the core tests check
independently.
"""

import math
from typing import List, Tuple

import numpy
import pytest
from quat_ref_node.core.algebra.timebase import Timebase
from quat_ref_node.core.errors import ParameterError
from quat_ref_node.core.motion.description import ModelDescription
from quat_ref_node.core.motion.models import make_model
from quat_ref_node.formats.topics import TOPICS
from quat_ref_node.nodes.virtual_gyro import VirtualGyro
from quat_ref_node.parameters import PARAMETERS
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from reference import ThreeFrequencyReference
from ros_test_domain import domain_id
from virtual_gyro_listener import (Listener, node_ticks, overrides, record_created_publishers,
                                   record_publishes, run_to_end, spin_for, spin_until)

DOMAIN_ID = domain_id()
MODEL = {'k1': 0.3, 'k2': -0.2, 'k3': 0.5, 'eta': 0.6, 'xi': 0.8}
DT_NS = 10_000_000
TICKS = 300  # more than one of the node's blocks
T0_NS = 1_700_000_000_123_456_789
GRAVITY = 9.80665


def run_node(context, node: VirtualGyro, listener: Listener,
             ticks: int) -> List[Tuple[str, int]]:
    """
    Run ``node`` to its end with ``listener``; return what it published, in order.

    :param context: the rclpy context.
    :param node: a node in sim mode with a duration.
    :param listener: the subscriber.
    :param ticks: the expected number of ticks.
    :returns: ``(topic key, stamp)`` of every publish call, in call order.
    """
    sent = record_publishes(node)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    executor.add_node(listener)
    run_to_end(executor, node, listener, ticks)
    executor.remove_node(node)
    executor.remove_node(listener)
    return sent


@pytest.fixture(scope='module')
def sim_run(context):
    """Run a sim-mode node at full speed for TICKS ticks; yield what was sent and received."""
    node = VirtualGyro(context=context, parameter_overrides=overrides(
        **MODEL, dt=DT_NS / 1e9, duration=TICKS * DT_NS / 1e9, clock_mode='sim',
        rate_multiplier=0.0, start_time_ns=T0_NS, wait_for_subscribers=1, qos_depth=1000))
    listener = Listener(context)
    sent = run_node(context, node, listener, TICKS)
    # A subscriber that joins after the run still gets the model description.
    late = Listener(context, keys=('model',), name='late_listener')
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(late)
    assert spin_until(executor, lambda: late.count('model') == 1)
    yield node, listener, sent, late
    for each in (late, listener, node):
        each.destroy_node()


def test_publish_order_model_then_truth_of_tick_0_then_clock_imu_truth_per_tick(sim_run):
    """The node sends the model, tick 0's clock and truth, then per tick clock, imu, truth."""
    _, _, sent, _ = sim_run
    expected = [('model', -1), ('clock', T0_NS), ('orientation', T0_NS), ('pose', T0_NS)]
    for n in range(1, TICKS + 1):
        expected += [(key, T0_NS + n * DT_NS) for key in ('clock', 'imu', 'orientation', 'pose')]
    assert sent == expected


def test_every_tick_arrives_once_with_exact_stamps(sim_run):
    """Exactly TICKS IMU messages at t0 + n dt (integer ns), truth and clock also at t0."""
    _, listener, _, _ = sim_run
    stamps = [T0_NS + n * DT_NS for n in range(TICKS + 1)]
    assert listener.stamps('imu') == stamps[1:]
    assert listener.stamps('orientation') == stamps
    assert listener.stamps('pose') == stamps
    assert listener.stamps('clock') == stamps
    assert numpy.array_equal(listener.quaternions()[0], [1.0, 0.0, 0.0, 0.0])


def test_message_fields_follow_the_ros_conventions(sim_run):
    """Frames, covariances: orientation not provided, the others all zero (unknown)."""
    _, listener, _, _ = sim_run
    for message in listener.messages['imu']:
        assert message.header.frame_id == 'imu_link'
        assert list(message.orientation_covariance) == [-1.0] + [0.0] * 8
        assert list(message.angular_velocity_covariance) == [0.0] * 9
        assert list(message.linear_acceleration_covariance) == [0.0] * 9
    for key in ('orientation', 'pose'):
        assert {m.header.frame_id for m in listener.messages[key]} == {'world'}
    assert all(m.pose.position.x == m.pose.position.y == m.pose.position.z == 0.0
               for m in listener.messages['pose'])
    assert numpy.array_equal(listener.quaternions('pose'), listener.quaternions())


@pytest.mark.parametrize('tick', [1, 2, 137, TICKS])
def test_values_equal_independent_quadrature(sim_run, tick):
    """Rate, specific force and attitude of a tick equal 30-digit mpmath references."""
    _, listener, _, _ = sim_run
    reference = ThreeFrequencyReference(**MODEL)
    dt = DT_NS / 1e9
    rate = [float(value) / dt for value in reference.increment(tick, DT_NS)]
    force = [float(value) for value in reference.mean_specific_force(tick, DT_NS, GRAVITY)]
    attitude = [float(value) for value in reference.quaternion(tick * DT_NS / 10**9)]
    assert numpy.allclose(listener.rates()[tick - 1], rate, rtol=0.0, atol=1e-13)
    assert numpy.allclose(listener.forces()[tick - 1], force, rtol=0.0, atol=1e-12)
    assert numpy.allclose(listener.quaternions()[tick], attitude, rtol=0.0, atol=1e-14)


def test_every_value_equals_the_core_block(sim_run):
    """All ticks carry exactly the core's values, block for block (no rounding on the way)."""
    _, listener, _, _ = sim_run
    core = node_ticks(make_model('three_frequency', MODEL), Timebase(DT_NS, T0_NS), TICKS,
                      GRAVITY)
    assert numpy.array_equal(listener.rates(), core['rates'])
    assert numpy.array_equal(listener.forces(), core['specific_force'])
    assert numpy.array_equal(listener.quaternions()[1:], core['quaternions'])


def test_model_description_regenerates_the_truth(sim_run):
    """The transient-local description, received late, rebuilds every received attitude."""
    _, listener, _, late = sim_run
    assert listener.count('model') == 1
    description = ModelDescription.from_json(late.messages['model'][0].data)
    assert description.t0_ns == T0_NS and description.dt_ns == DT_NS
    assert description.gravity == GRAVITY
    ticks = [(stamp - description.t0_ns) // description.dt_ns
             for stamp in listener.stamps('orientation')]
    assert ticks == list(range(TICKS + 1))
    regenerated = description.build_model().quaternion_at_ticks(0, TICKS + 1, description.dt_ns)
    assert numpy.array_equal(listener.quaternions(), regenerated)


def test_read_only_parameters_reject_runtime_changes(sim_run):
    """Every structural parameter refuses a change; the writable rate_multiplier takes one."""
    node, _, _, _ = sim_run
    for spec in PARAMETERS:
        if not spec.read_only:
            continue
        before = node.get_parameter(spec.name).value
        [result] = node.set_parameters([Parameter(spec.name, value=spec.default)])
        assert not result.successful and 'read-only' in result.reason, spec.name
        assert node.get_parameter(spec.name).value == before
    [result] = node.set_parameters([Parameter('rate_multiplier', value=2.5)])
    assert result.successful and node.pacer.multiplier == 2.5
    [result] = node.set_parameters([Parameter('rate_multiplier', value=-1.0)])
    assert not result.successful and node.pacer.multiplier == 2.5


def test_rate_multiplier_cannot_change_in_wall_mode(context):
    """In wall mode the rate multiplier has no meaning, so a change is refused."""
    node = VirtualGyro(context=context)
    try:
        [result] = node.set_parameters([Parameter('rate_multiplier', value=2.0)])
        assert not result.successful and 'clock_mode sim' in result.reason
    finally:
        node.destroy_node()


@pytest.mark.parametrize('slow', [1e-300, 1e-6])
def test_a_rate_multiplier_change_takes_effect_at_once(context, slow):
    """
    Started at a tiny multiplier (in range), the node waits without crashing; a change wakes it.

    1e-300 overflowed the wait at start-up; after 1e-6 the pacing thread slept to the old
    deadline (hours) whatever the new value.
    """
    node = VirtualGyro(context=context, parameter_overrides=overrides(
        clock_mode='sim', rate_multiplier=slow, dt=0.01, duration=0.05, start_time_ns=0))
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        node.start()
        spin_for(executor, 0.2)
        assert not node.finished.done() and node.ticks == 0
        [result] = node.set_parameters([Parameter('rate_multiplier', value=0.0)])
        assert result.successful
        executor.spin_until_future_complete(node.finished, timeout_sec=30.0)
        assert node.finished.done() and node.finished.result() == 5
    finally:
        node.stop()
        executor.remove_node(node)
        node.destroy_node()


def test_integers_in_a_params_file_are_accepted_for_float_parameters(context, tmp_path):
    """``k3: 0`` and ``gravity: 0`` in YAML are integers; the node takes them as floats."""
    path = tmp_path / 'integers.yaml'
    path.write_text('virtual_gyro:\n  ros__parameters:\n    k3: 0\n    gravity: 0\n'
                    '    dt: 1\n    duration: 3\n    clock_mode: sim\n'
                    '    rate_multiplier: 0\n    wait_for_subscribers: 1\n')
    node = VirtualGyro(context=context, cli_args=['--ros-args', '--params-file', str(path)])
    listener = Listener(context, name='integer_listener')
    try:
        assert node.config.model_parameters['k3'] == 0.0
        assert node.config.dt_ns == 1_000_000_000 and node.config.duration_ticks == 3
        run_node(context, node, listener, 3)
        assert listener.stamps('imu') == [1_000_000_000, 2_000_000_000, 3_000_000_000]
        # gravity 0: exact positive zeros, not a computed (possibly signed) zero.
        assert all(math.copysign(1.0, value) == 1.0 and value == 0.0
                   for value in listener.forces().ravel())
    finally:
        listener.destroy_node()
        node.destroy_node()


@pytest.mark.parametrize('values, message', [
    ({'k1': 1.0e5}, "'k1' = 100000.0 is invalid; expected a finite real number in "
                    '[-10000.0, 10000.0]'),
    ({'dt': 0.0}, "'dt' = 0.0 is invalid; expected a finite real number in [1e-06, 10.0]"),
    ({'eta': 0.5}, "'eta, xi' = (0.5, 0.0) is invalid; expected eta**2 + xi**2 = 1"),
    ({'clock_mode': 'fast'}, "'clock_mode' = 'fast' is invalid; expected one of ros, sim, wall"),
    ({'qos_depth': 0}, "'qos_depth' = 0 is invalid; expected an integer in [1, 100000]"),
    ({'start_time_ns': 1.5}, "'start_time_ns' = 1.5 is invalid; expected an integer"),
    ({'frame_id': 7}, "'frame_id' = 7 is invalid; expected a tf2 frame id"),
    ({'k2': 'fast'}, "'k2' = 'fast' is invalid; expected a finite real number"),
    ({'duration': 0.001}, "'duration' = 0.001 is invalid; expected 0 (forever) or at least "
                          'one tick'),
])
def test_invalid_parameters_are_refused_before_any_publisher(context, monkeypatch, values,
                                                             message):
    """A bad value raises ParameterError naming it, its value and the allowed range."""
    created = record_created_publishers(monkeypatch)
    with pytest.raises(ParameterError) as raised:
        VirtualGyro(context=context, parameter_overrides=overrides(**values))
    assert message in str(raised.value)
    assert not set(created) & {topic for topic, _ in TOPICS.values()}


def test_a_topic_nobody_subscribes_to_is_not_sent_until_a_subscriber_comes(context):
    """
    A lazy publisher: no imu/data_raw while nobody listens, then every tick from the next look.

    The subscriber joins mid-run: the node sends imu/data_raw only after it came, and the
    subscriber gets each tick once, in order, from the first it receives on.
    """
    namespace = '/lazy'
    node = VirtualGyro(context=context, namespace=namespace, parameter_overrides=overrides(
        dt=DT_NS / 1e9, duration=600.0, clock_mode='sim', rate_multiplier=1.0, linger=0.0))
    sent = record_publishes(node)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    listener = None
    try:
        node.start()
        assert spin_until(executor, lambda: node.ticks >= 10)
        assert {'imu', 'orientation', 'pose'}.isdisjoint(key for key, _ in sent)
        joined_at = node.ticks
        listener = Listener(context, namespace=namespace, keys=('imu',), name='lazy_listener')
        executor.add_node(listener)
        assert spin_until(executor, lambda: listener.count('imu') >= 20)
        sent_imu = [stamp for key, stamp in sent if key == 'imu']
        assert sent_imu[0] > joined_at * DT_NS
        assert sent_imu == [sent_imu[0] + n * DT_NS for n in range(len(sent_imu))]
        stamps = listener.stamps('imu')
        assert stamps == sent_imu[sent_imu.index(stamps[0]):][:len(stamps)]
    finally:
        node.stop()
        for each in (node, listener):
            if each is not None:
                executor.remove_node(each)
                each.destroy_node()
