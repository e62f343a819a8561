"""
The virtual_gyro node with a front end and a temperature: truth/imu_front_end, imu/temperature.

In-process runs (sim mode, as fast as possible), each in its own namespace, with a subscriber
on the sensor's topics: what the node publishes is compared with the core's stream of the same
configuration (whose front end and temperature test/test_front_end_stream.py and
test/test_temperature.py check against scipy and mpmath), in publishing order, with the ideal
timing and with a FIFO timing (each message at its delivery, with imu/data_raw's stamp).
"""

from typing import Any, Dict, List, Mapping, Tuple

import numpy
import pytest
from quat_ref_node.nodes.virtual_gyro import VirtualGyro
from quat_ref_node.parameters import resolve
from rclpy.executors import SingleThreadedExecutor
from virtual_gyro_listener import (Listener, overrides, record_publishes, spin_for, spin_until,
                                   stamp_ns)

DT = 0.01
TICKS = 300  # more than one of the node's blocks
T0_NS = 1_700_000_000_000_000_000
#: A front end on the gyro alone (the accelerometer's field keeps the true mean), and a
#: temperature warming up.
SENSOR = {'model': 'coning', 'alpha': 0.4, 'omega': 9.0, 'gravity': 9.80665,
          'error_model': 'tactical', 'error_seed': 5, 'front_end.gyro.output': 'integrating',
          'front_end.gyro.analog': 'butterworth', 'front_end.gyro.bandwidth_hz': 7.0,
          'temperature.preset': 'mems_warm_up', 'temperature.tau': 1.5}
TIMING = {'timing.preset': 'usb_fifo', 'timing.drop_probability': 0.05,
          'timing.duplicate_probability': 0.05, 'timing.seed': 4}
KEYS = ('model', 'truth_imu', 'imu_bias', 'imu_time', 'front_end', 'temperature', 'orientation',
        'pose', 'imu')
#: The per-sample topics in publishing order.
SAMPLE_ORDER = ['imu', 'truth_imu', 'imu_bias', 'front_end', 'temperature']


def run(context, namespace: str, values: Mapping[str, Any],
        messages: int) -> Tuple[Listener, List[Tuple[str, int]], List[str]]:
    """
    Run a node to its end with a listener in ``namespace``; destroy both; return what went out.

    :param context: the rclpy context.
    :param namespace: the run's namespace.
    :param values: the node's parameters.
    :param messages: the imu/data_raw messages the run publishes.
    :returns: the listener, every publish call as ``(topic key, stamp)``, the publishers' keys.
    """
    node = VirtualGyro(context=context, namespace=namespace,
                       parameter_overrides=overrides(**values))
    listener = Listener(context, namespace=namespace, keys=KEYS)
    sent = record_publishes(node)
    publishers = list(node.topic_publishers)
    executor = SingleThreadedExecutor(context=context)
    try:
        executor.add_node(node)
        executor.add_node(listener)
        node.start()
        executor.spin_until_future_complete(node.finished, timeout_sec=60.0)
        assert node.finished.done() and node.finished.result() == TICKS
        assert spin_until(executor, lambda: all(listener.count(key) >= messages for key in (
            'imu', 'front_end', 'temperature')) and listener.count('pose') > TICKS)
        spin_for(executor, 0.3)  # nothing more may arrive
    finally:
        node.stop()
        executor.shutdown()
        for each in (listener, node):
            each.destroy_node()
    return listener, sent, publishers


def sim_values(**values: Any) -> Dict[str, Any]:
    """Return a sim-mode run of SENSOR at full speed, waiting for one subscriber."""
    return {**SENSOR, 'dt': DT, 'duration': TICKS * DT, 'clock_mode': 'sim',
            'rate_multiplier': 0.0, 'start_time_ns': T0_NS, 'wait_for_subscribers': 1,
            'qos_depth': 1000, **values}


def stream_block(values: Mapping[str, Any]):
    """Return the core's one block of the run's TICKS ticks."""
    stream = resolve({**SENSOR, 'dt': DT, **values}).imu_stream(T0_NS)
    return next(stream.blocks(1, TICKS, TICKS))


@pytest.fixture(scope='module')
def ticks_run(context):
    """Run with the ideal timing."""
    return run(context, '/front_end_ticks', sim_values(), TICKS)


@pytest.fixture(scope='module')
def timed_run(context):
    """Run with a FIFO timing: drops and copies."""
    messages = stream_block(TIMING).delivered.messages
    return run(context, '/front_end_timed', sim_values(**TIMING), messages) + (messages,)


def test_the_node_publishes_the_front_ends_output_and_the_temperature(ticks_run):
    """Both topics carry the stream's values of each tick, at imu/data_raw's stamps."""
    listener, sent, publishers = ticks_run
    assert {'front_end', 'temperature'} <= set(publishers)
    block = stream_block({})
    stamps = block.truth.stamps_ns.tolist()
    for key in ('imu', 'front_end', 'temperature', 'truth_imu'):
        assert listener.stamps(key) == stamps, key
    assert numpy.array_equal(listener.rates('front_end'), block.front_end.rates)
    assert numpy.array_equal(listener.forces('front_end'), block.front_end.specific_force)
    assert numpy.array_equal(listener.forces('front_end'), listener.forces('truth_imu'))
    assert numpy.array_equal([m.temperature for m in listener.messages['temperature']],
                             block.measured.temperature)
    assert numpy.array_equal(listener.rates('imu'), block.measured.measured_rates)
    first_tick = [key for key, stamp in sent if stamp == stamps[0]]
    assert [key for key in first_tick if key in SAMPLE_ORDER] == SAMPLE_ORDER


def test_with_a_sensor_timing_each_delivered_message_has_both(timed_run):
    """The two topics go with each message the driver hands over, with its stamp and sample."""
    listener, sent, _, messages = timed_run
    delivered_block = stream_block(TIMING)
    delivered = delivered_block.delivered
    assert messages not in (0, TICKS)  # drops or copies
    stamps = (delivered.stamps_ns + T0_NS).tolist()
    for key in ('imu', 'front_end', 'temperature'):
        assert listener.stamps(key) == stamps, key
        assert [stamp for each, stamp in sent if each == key] == stamps, key
    rows = delivered.rows
    assert numpy.array_equal(listener.rates('front_end'), delivered_block.front_end.rates[rows])
    assert numpy.array_equal([m.temperature for m in listener.messages['temperature']],
                             delivered_block.measured.temperature[rows])
    sample_calls = [key for key, _ in sent if key in SAMPLE_ORDER + ['imu_time']]
    assert sample_calls[:6] == SAMPLE_ORDER[:3] + ['imu_time', 'front_end', 'temperature']
    readings = listener.messages['temperature']
    assert all(stamp_ns(m) == stamp for m, stamp in zip(readings, stamps))


@pytest.mark.parametrize('values, named', [
    ({}, ()),
    ({'error_model': 'tactical'}, ()),
    ({**SENSOR, 'vibration.preset': 'coning'},
     ('with an angular vibration of 2 tones', 'front end (gyro output = integrating',
      ', a temperature (docs/temperature.md)')),
])
def test_the_start_line_names_what_is_on_and_nothing_else(context, values, named):
    """Vibration, front end and temperature appear in the start-up line only when they are on."""
    node = VirtualGyro(context=context, namespace='/start_line',
                       parameter_overrides=overrides(**values))
    try:
        line = node.describe_start()
    finally:
        node.destroy_node()
    for words in ('angular vibration', 'front end', 'temperature'):
        assert (words in line) == any(words in phrase for phrase in named), line
    for phrase in named:
        assert phrase in line, line
