"""
A run of an in-process virtual_gyro to its end, with the raw bytes of every message it sent.

Imported by the tests that compare the node's bytes with bags and recorded digests; not a test
module itself. The node runs with tf2_msgs or its stand-in (tf_stand_in.py).
"""

import contextlib
from typing import Dict, Iterator, List, Mapping, Sequence, Tuple

from quat_ref_node.formats.ros_conversion import message_class
from quat_ref_node.formats.topics import TOPICS
from quat_ref_node.nodes.virtual_gyro import VirtualGyro
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from ros_test_domain import domain_id
from tf_stand_in import tf2_msgs
from virtual_gyro_listener import init_context, spin_until

#: The latched topics: published once, kept for late subscribers.
LATCHED_KEYS = ('model', 'imu_model', 'tf_static')


class RawListener(Node):
    """Keep the serialized bytes of every message of the given topic keys, per key."""

    def __init__(self, context: Context, keys: Sequence[str]) -> None:
        """
        Subscribe with raw=True to each topic; the latched ones transient local.

        :param context: the rclpy context.
        :param keys: the topic keys of :data:`TOPICS`.
        """
        super().__init__('raw_listener', context=context)
        self.received: Dict[str, List[bytes]] = {key: [] for key in keys}
        stream = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        for key in keys:
            name, kind = TOPICS[key]
            self.create_subscription(message_class(kind), name, self.received[key].append,
                                     latched if key in LATCHED_KEYS else stream, raw=True)


@contextlib.contextmanager
def raw_run(values: Mapping[str, object], keys: Sequence[str], expected: Mapping[str, int]
            ) -> Iterator[Tuple[VirtualGyro, RawListener]]:
    """
    Run the node with ``values`` until it ends and ``expected`` messages arrived on each key.

    :param values: the node's parameters (a finite sim-mode run).
    :param keys: the topics to listen to.
    :param expected: the least number of messages per key to wait for.
    :returns: the node and the listener, alive inside the ``with`` block.
    """
    with tf2_msgs():
        context = init_context(domain_id())
        gyro = VirtualGyro(context=context, parameter_overrides=[
            Parameter(name, value=value) for name, value in values.items()])
        listener = RawListener(context, keys)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(gyro)
        executor.add_node(listener)
        try:
            assert spin_until(executor, lambda: all(
                publisher.get_subscription_count()
                for publisher in gyro.topic_publishers.values()))
            gyro.start()
            assert spin_until(executor, lambda: gyro.finished.done() and all(
                len(listener.received[key]) >= count for key, count in expected.items()))
            yield gyro, listener
        finally:
            gyro.stop()
            executor.shutdown()
            gyro.destroy_node()
            listener.destroy_node()
            rclpy.try_shutdown(context=context)
