"""
Test helpers for the virtual_gyro tests: a recording subscriber, spinning, subprocess runs.

Imported by ``test_virtual_gyro*.py``; not a test module itself.
"""

import os
import subprocess
import sys
import time
from typing import Any, Callable, Dict, List, Sequence, Tuple

import numpy
from quat_ref_node.core.algebra.timebase import Timebase
from quat_ref_node.core.motion.models import ReferenceModel
from quat_ref_node.core.motion.ticks import iter_blocks
from quat_ref_node.formats.ros_conversion import (message_class, ns_from_time,
                                                  quaternion_from_message)
from quat_ref_node.formats.topics import DESCRIPTION_TOPICS, TOPICS
from quat_ref_node.nodes.virtual_gyro import BLOCK_TICKS, FIRST_BLOCK_TICKS
import rclpy
from rclpy.context import Context
from rclpy.executors import Executor, TimeoutException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rclpy.signals import SignalHandlerOptions

#: The console script installed in the venv beside this interpreter.
VIRTUAL_GYRO = os.path.join(os.path.dirname(sys.executable), 'virtual_gyro')
#: The repository, whose config/ holds the shipped params files.
REPOSITORY = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
#: Upper bound for any wait: only reached when something is broken.
TIMEOUT_S = 30.0


def node_ticks(model: ReferenceModel, timebase: Timebase, ticks: int,
               gravity, motion=None) -> Dict[str, numpy.ndarray]:
    """
    Return the core's values of ticks 1..ticks in the node's own blocks, joined.

    :param model: the model.
    :param timebase: the node's timing.
    :param ticks: the number of ticks.
    :param gravity: g, or None.
    :param motion: the navigation-grade motion around the model, or None.
    :returns: ``rates``, ``specific_force``, ``quaternions`` arrays.
    """
    first = min(ticks, FIRST_BLOCK_TICKS)
    blocks = [*iter_blocks(model, timebase, 1, first, gravity, block_size=FIRST_BLOCK_TICKS,
                           motion=motion),
              *iter_blocks(model, timebase, first + 1, ticks - first, gravity,
                           block_size=BLOCK_TICKS, motion=motion)]
    return {field: numpy.concatenate([getattr(block, field) for block in blocks])
            for field in ('rates', 'specific_force', 'quaternions')}


def stamp_ns(message) -> int:
    """
    Return the header stamp (or the Clock's clock) of a message, integer ns.

    :param message: a stamped message or a rosgraph_msgs/Clock.
    """
    return ns_from_time(message.clock if hasattr(message, 'clock') else message.header.stamp)


class Listener(Node):
    """Record every message on the virtual gyro's topics, per topic, in arrival order."""

    def __init__(self, context: Context, namespace: str = '/', depth: int = 5000,
                 keys: Sequence[str] = ('model', 'clock', 'orientation', 'pose', 'imu'),
                 name: str = 'listener', delay_s: float = 0.0, stall_s: float = 0.0,
                 reliable: bool = True) -> None:
        """
        Subscribe to the topics of ``keys`` (imu last: the node waits for an imu subscriber).

        :param context: the rclpy context.
        :param namespace: the virtual gyro's namespace.
        :param depth: the QoS depth, larger than any run; 0 = KEEP_ALL (the middleware's
            resource limits bound it).
        :param keys: keys of :data:`quat_ref_node.formats.topics.TOPICS`.
        :param name: the node name.
        :param delay_s: time each imu/data_raw callback takes (a deliberately slow subscriber,
            such as an estimator), s.
        :param stall_s: time the first imu/data_raw callback takes (a subscriber that stalls,
            such as a recorder waiting for its disk), s.
        :param reliable: subscribe to the per-tick topics reliably, else best effort.
        """
        super().__init__(name, context=context, namespace=namespace)
        self.messages: Dict[str, List] = {key: [] for key in keys}
        stream = QoSProfile(depth=max(depth, 1), reliability=ReliabilityPolicy.RELIABLE
                            if reliable else ReliabilityPolicy.BEST_EFFORT,
                            history=HistoryPolicy.KEEP_ALL if depth == 0
                            else HistoryPolicy.KEEP_LAST)
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)

        def receive(message, key: str) -> None:
            self.messages[key].append(message)
            if key == 'imu':
                time.sleep(stall_s if len(self.messages[key]) == 1 else delay_s)
        for key in keys:
            topic, type_name = TOPICS[key]
            self.create_subscription(message_class(type_name), topic,
                                     lambda message, key=key: receive(message, key),
                                     latched if key in DESCRIPTION_TOPICS else stream)

    def count(self, key: str) -> int:
        """
        Return how many messages arrived on the topic of ``key``.

        :param key: a topic key.
        """
        return len(self.messages[key])

    def stamps(self, key: str) -> List[int]:
        """
        Return the stamps received on the topic of ``key``, ns.

        :param key: a topic key.
        """
        return [stamp_ns(message) for message in self.messages[key]]

    def rates(self, key: str = 'imu') -> numpy.ndarray:
        """
        Return the received angular velocities, (N, 3).

        :param key: ``'imu'``, ``'truth_imu'`` or ``'imu_bias'``.
        """
        return numpy.array([[m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z]
                            for m in self.messages[key]])

    def forces(self, key: str = 'imu') -> numpy.ndarray:
        """
        Return the received linear accelerations, (N, 3).

        :param key: ``'imu'``, ``'truth_imu'`` or ``'imu_bias'``.
        """
        return numpy.array([[m.linear_acceleration.x, m.linear_acceleration.y,
                             m.linear_acceleration.z] for m in self.messages[key]])

    def quaternions(self, key: str = 'orientation') -> numpy.ndarray:
        """
        Return the received true attitudes, scalar first, (N, 4).

        :param key: ``'orientation'`` or ``'pose'``.
        """
        return numpy.array([quaternion_from_message(
            m.quaternion if key == 'orientation' else m.pose.orientation)
            for m in self.messages[key]])


class DiagnosticsListener(Node):
    """Keep every diagnostic_msgs/DiagnosticArray published on /diagnostics."""

    def __init__(self, context: Context) -> None:
        """
        Subscribe to /diagnostics (reliable).

        :param context: the rclpy context.
        """
        super().__init__('diagnostics_listener', context=context)
        self.arrays: List = []
        name, type_name = TOPICS['diagnostics']
        self.create_subscription(message_class(type_name), name, self.arrays.append,
                                 QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))

    def statuses(self, name: str) -> List:
        """
        Return the statuses called ``name`` received so far, in order.

        :param name: e.g. ``'virtual_gyro: pacing'``.
        """
        return [status for array in self.arrays for status in array.status
                if status.name == name]


def status_values(status) -> Dict[str, str]:
    """
    Return the key/values of a diagnostic_msgs/DiagnosticStatus as a dict.

    :param status: the status.
    """
    return {pair.key: pair.value for pair in status.values}


def spin_until(executor: Executor, done: Callable[[], bool], timeout_s: float = TIMEOUT_S,
               ) -> bool:
    """
    Spin until ``done()`` or the timeout; return ``done()``.

    :param executor: spins the test's nodes.
    :param done: the condition.
    :param timeout_s: the bound, s.
    """
    end = time.monotonic() + timeout_s
    while not done() and time.monotonic() < end:
        executor.spin_once(timeout_sec=0.05)
    return done()


def spin_for(executor: Executor, seconds: float) -> None:
    """
    Spin for ``seconds`` (to see that no further message arrives).

    :param executor: spins the test's nodes.
    :param seconds: how long.
    """
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.05)


def take_the_rest(executor: Executor, listener: Listener) -> None:
    """
    Wait until no publisher of the listener's topics is left; then take every message queued.

    Once the publishers are gone no message can arrive any more (the middleware drops what an
    unknown writer sends), so what the listener holds afterwards is all it will ever get, a
    late duplicate too, however fast or slow this machine is: no window of a fixed length.

    :param executor: spins the listener.
    :param listener: its node has ended (its process has exited) or destroyed its publishers.
    """
    topics = [listener.resolve_topic_name(TOPICS[key][0]) for key in listener.messages]
    assert spin_until(executor, lambda: not any(listener.count_publishers(topic)
                                                for topic in topics)), topics
    # Each wait without a timeout yields what was ready then, and ends in TimeoutException:
    # everything is taken once a wait finds nothing ready.
    while True:
        taken = 0
        try:
            while True:
                handler, _, _ = executor.wait_for_ready_callbacks(timeout_sec=0.0)
                handler()
                taken += 1
        except TimeoutException:
            if not taken:
                return


def start_node(domain_id: int, ros_arguments: Sequence[str]) -> subprocess.Popen:
    """
    Start ``virtual_gyro --ros-args ...`` in a subprocess, in its own ROS domain.

    :param domain_id: the ROS_DOMAIN_ID of the test module.
    :param ros_arguments: what follows ``--ros-args``.
    """
    environment = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), PYTHONUNBUFFERED='1')
    return subprocess.Popen([VIRTUAL_GYRO, '--ros-args', *ros_arguments], env=environment,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def init_context(domain_id: int) -> Context:
    """
    Return a fresh rclpy context in ``domain_id``, without signal handlers (pytest keeps ^C).

    :param domain_id: the ROS domain of the test module.
    """
    context = Context()
    rclpy.init(context=context, domain_id=domain_id,
               signal_handler_options=SignalHandlerOptions.NO)
    return context


def overrides(**values: Any) -> List[Parameter]:
    """
    Return parameter overrides as a params file or ``-p`` would give them.

    :param values: parameter values by name (dotted names through ``**{...}``).
    """
    return [Parameter(name, value=value) for name, value in values.items()]


def record_created_publishers(monkeypatch: Any) -> List[str]:
    """
    Record the topic of every publisher any VirtualGyro creates from now on (in this test).

    :param monkeypatch: pytest's fixture, which undoes the recording after the test.
    :returns: the list the topics are appended to.
    """
    from quat_ref_node.nodes.virtual_gyro import VirtualGyro

    created: List[str] = []
    create_publisher = VirtualGyro.create_publisher

    def recording(self, message_type, topic, *args, **kwargs):
        created.append(topic)
        return create_publisher(self, message_type, topic, *args, **kwargs)

    monkeypatch.setattr(VirtualGyro, 'create_publisher', recording)
    return created


def record_publishes(node: Node) -> List[Tuple[str, int]]:
    """
    Record every publish call of a virtual gyro's topic publishers, in call order.

    :param node: the virtual gyro, before it starts.
    :returns: the list of ``(topic key, stamp ns)`` appended to (-1 for the descriptions).
    """
    sent: List[Tuple[str, int]] = []
    keys = {publisher: key for key, publisher in node.topic_publishers.items()}

    def recorder(publisher, publish):
        def record(data):
            key = keys[publisher]
            message = deserialize_message(data, publisher.msg_type)
            sent.append((key, -1 if key in DESCRIPTION_TOPICS else stamp_ns(message)))
            publish(data)
        return record
    for publisher in node.topic_publishers.values():
        publisher.publish = recorder(publisher, publisher.publish)
    middleware_publish = node._middleware_publish
    node._middleware_publish = lambda publisher: recorder(publisher,
                                                          middleware_publish(publisher))
    return sent


def run_to_end(executor: Executor, node: Node, listener: Listener, ticks: int) -> None:
    """
    Start a sim-mode node with a duration and spin until it ended and ``listener`` has all.

    :param executor: an executor with both nodes added.
    :param node: the virtual gyro.
    :param listener: its subscriber (imu and pose topics among its keys).
    :param ticks: the expected number of ticks.
    """
    node.start()
    executor.spin_until_future_complete(node.finished, timeout_sec=60.0)
    assert node.finished.done() and node.finished.result() == ticks
    assert spin_until(executor, lambda: listener.count('imu') >= ticks
                      and listener.count('pose') > ticks)
    spin_for(executor, 0.3)  # nothing more may arrive
