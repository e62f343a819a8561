"""
The virtual_gyro node with a sensor timing: the sensor's messages at their delivery times.

In sim mode at full speed, what the node publishes, call by call, is compared with the plan of
the core (the clock, stamps and delivery run in the test on the same configuration) merged in
the test with the ticks in time order (ticks first at a tie): every message, its stamp and its
place among the ticks; the subscriber receives the same. The pacing figures of a FIFO preset
are bench/node.py's (a unit test does not time).
"""

from typing import List, Tuple

import pytest
from quat_ref_node.nodes.virtual_gyro import VirtualGyro
from quat_ref_node.parameters import resolve
from rclpy.executors import SingleThreadedExecutor
from virtual_gyro_listener import (Listener, overrides, record_publishes, spin_for, spin_until,
                                   stamp_ns)

DT = 0.01
TICKS = 300  # more than one of the node's blocks
T0_NS = 1_700_000_000_000_000_000
TIMING = {'timing.preset': 'usb_fifo', 'timing.drop_probability': 0.05,
          'timing.duplicate_probability': 0.05, 'timing.seed': 4,
          'timing.latency_ns': 2_000_000}
SAMPLE_KEYS = ('imu', 'imu_time')
TICK_KEYS = ('clock', 'orientation', 'pose')


def planned(values: dict) -> List[Tuple[str, int]]:
    """Return the publishes the plan asks for: ticks and deliveries merged by time, in order."""
    config = resolve(values)
    blocks = list(config.imu_stream(T0_NS).blocks(1, TICKS, 1000))
    tick_stamps = [T0_NS + n * config.dt_ns for n in range(1, TICKS + 1)]
    events = [(stamp, 0, [(key, stamp) for key in TICK_KEYS]) for stamp in tick_stamps]
    for block in blocks:
        delivered = block.delivered
        for stamp, delivery in zip(delivered.stamps_ns.tolist(), delivered.delivery_ns.tolist()):
            events.append((T0_NS + delivery, 1, [(key, T0_NS + stamp) for key in SAMPLE_KEYS]))
    events.sort(key=lambda event: (event[0], event[1]))  # stable: a burst keeps its order
    start = [('model', -1)] + [(key, T0_NS) for key in TICK_KEYS]
    return start + [sent for _, _, sents in events for sent in sents]


@pytest.fixture(scope='module')
def timed_run(context):
    """Run a sim-mode node with a FIFO timing at full speed; yield what was sent and received."""
    values = dict(dt=DT, duration=TICKS * DT, clock_mode='sim', rate_multiplier=0.0,
                  start_time_ns=T0_NS, wait_for_subscribers=1, qos_depth=1000, **TIMING)
    node = VirtualGyro(context=context, parameter_overrides=overrides(**values))
    listener = Listener(context, keys=('model', 'clock', 'orientation', 'pose', 'imu_time',
                                       'imu'))
    sent = record_publishes(node)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    executor.add_node(listener)
    expected = planned({key: value for key, value in values.items()
                        if key not in ('clock_mode', 'rate_multiplier', 'wait_for_subscribers',
                                       'qos_depth')})
    messages = sum(1 for key, _ in expected if key == 'imu')
    node.start()
    executor.spin_until_future_complete(node.finished, timeout_sec=60.0)
    assert node.finished.done() and node.finished.result() == TICKS
    assert spin_until(executor, lambda: listener.count('imu') >= messages
                      and listener.count('imu_time') >= messages
                      and listener.count('pose') > TICKS)
    spin_for(executor, 0.3)  # nothing more may arrive
    yield node, listener, sent, expected
    executor.remove_node(node)
    executor.remove_node(listener)
    for each in (listener, node):
        each.destroy_node()


def test_the_node_publishes_the_plan_in_time_order(timed_run):
    """Every tick and every delivered message, in the plan's order, with the driver's stamps."""
    _, _, sent, expected = timed_run
    assert sent == expected
    assert sum(1 for key, _ in sent if key == 'imu') not in (0, TICKS)  # drops or copies


def test_the_subscriber_receives_the_messages_with_their_truth(timed_run):
    """imu/data_raw carries the plan's stamps; truth/imu_time pairs each with its instant."""
    node, listener, _, expected = timed_run
    stamps = [stamp for key, stamp in expected if key == 'imu']
    assert listener.stamps('imu') == stamps
    assert [stamp_ns(message) for message in listener.messages['imu_time']] == stamps
    config = resolve({**TIMING, 'dt': DT})
    blocks = list(config.imu_stream(T0_NS).blocks(1, TICKS, TICKS))
    true = [T0_NS + instant for instant in blocks[0].delivered.true_instants_ns.tolist()]
    assert [message.time_ref.sec * 10**9 + message.time_ref.nanosec
            for message in listener.messages['imu_time']] == true
    assert listener.stamps('orientation') == [T0_NS + n * config.dt_ns
                                              for n in range(TICKS + 1)]
    assert 'deliveries of the sensor' in node.summary()
