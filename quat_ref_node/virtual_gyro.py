"""
``virtual_gyro``: the rclpy node that publishes exact IMU increments and truth at 1 / dt.

Per tick ``n >= 1``, stamped ``t0 + n dt`` exactly in integer ns, in this order: ``/clock``
(sim mode only), ``imu/data_raw``, ``truth/orientation``, ``truth/pose``. Tick 0 (stamp ``t0``)
publishes only the truth (and ``/clock``), after the model description on ``quat_ref/model``
(transient local, once). Ticks are computed block by block by the core and turned into messages
by :mod:`quat_ref_node.ros_conversion`; a dedicated thread publishes each tick at its absolute
deadline on the steady clock (:mod:`quat_ref_node.pacing`), while the executor serves the
parameter services.
"""

import argparse
import sys
import threading
from typing import Any, Iterator, List, Optional, Sequence, Tuple

import numpy
from numpy.typing import NDArray
from rcl_interfaces.msg import SetParametersResult
import rclpy
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
import rclpy.logging
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.publisher import Publisher
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.task import Future

from .core.errors import ParameterError
from .core.ticks import compute_block, TickBlock
from .core.timebase import NS_PER_S, Timebase
from .node_support import (declare_table, LATCHED, parameter_help, parse_node_arguments,
                           shutdown_ends_spinning)
from .pacing import MAX_LATE_TOLERANCE_NS, Pacer
from .parameters import check_value, PARAMETERS, resolve
from .ros_conversion import (message_class, serialized_model, serialized_ticks, TICK_TOPICS,
                             TOPICS)

NODE_NAME = 'virtual_gyro'
#: Ticks computed per core call: amortizes numpy, and stays far below one tick's time to compute.
BLOCK_TICKS = 256
#: How long a finished run waits for reliable subscribers to acknowledge the last ticks, s.
ACK_TIMEOUT_S = 5.0
HELP_WIDTH = 90


class VirtualGyro(Node):
    """The virtual gyro node; :meth:`start` begins publishing, :attr:`finished` tells the end."""

    def __init__(self, **node_options: Any) -> None:
        """
        Declare and validate the parameters, then create the publishers (nothing is sent yet).

        :param node_options: passed to :class:`rclpy.node.Node` (context, parameter_overrides,
            namespace, ...).
        :raises ParameterError: for an invalid parameter (the node is destroyed first).
        """
        super().__init__(NODE_NAME, **node_options)
        try:
            self.config = resolve(declare_table(self, PARAMETERS))
        except ParameterError:
            self.destroy_node()
            raise
        config = self.config
        sim = config.clock_mode == 'sim'
        self.model = config.description(0).build_model()
        self.pacer = Pacer(config.dt_ns, config.rate_multiplier if sim else 1.0)
        reliable = config.qos_reliability == 'reliable'
        qos = QoSProfile(depth=config.qos_depth, reliability=ReliabilityPolicy.RELIABLE
                         if reliable else ReliabilityPolicy.BEST_EFFORT)
        keys = [key for key in TICK_TOPICS if sim or key != 'clock'] + ['model']
        self.topic_publishers = {
            key: self.create_publisher(message_class(TOPICS[key][1]), TOPICS[key][0],
                                       LATCHED if key == 'model' else qos)
            for key in keys}
        #: The last tick published (0 = only the truth at t0), and the stamp of tick 0.
        self.ticks = 0
        self.t0_ns: Optional[int] = None
        #: Set with the number of ticks when the run ends by itself (duration reached).
        self.finished = Future()
        self._stop = threading.Event()
        self._started_ns: Optional[int] = None
        self._stopped_ns: Optional[int] = None
        self._thread = threading.Thread(target=self._run, name='virtual_gyro ticks', daemon=True)
        self.add_on_set_parameters_callback(self._check_change)
        self.add_post_set_parameters_callback(self._apply_change)

    def _check_change(self, parameters: List[Parameter]) -> SetParametersResult:
        # rclpy has already refused read-only parameters; check the writable ones here.
        for parameter in parameters:
            if parameter.name == 'rate_multiplier' and self.config.clock_mode != 'sim':
                return SetParametersResult(
                    successful=False, reason='rate_multiplier applies only with clock_mode sim')
            try:
                check_value(parameter.name, parameter.value)
            except ParameterError as error:
                return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)

    def _apply_change(self, parameters: List[Parameter]) -> None:
        for parameter in parameters:
            if parameter.name == 'rate_multiplier':
                self.pacer.set_multiplier(check_value(parameter.name, parameter.value))
                self.get_logger().info(f'rate_multiplier is now {parameter.value!r}')

    def start(self) -> None:
        """Start publishing in the pacing thread."""
        self._thread.start()

    def stop(self) -> None:
        """Stop publishing and wait for the pacing thread to end."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join()

    def summary(self) -> str:
        """Return the one-line summary: ticks, late ticks, lateness."""
        stats = self.pacer.stats
        elapsed_s = 0.0
        if self._started_ns is not None:
            elapsed_s = ((self._stopped_ns or self.pacer.clock()) - self._started_ns) / NS_PER_S
        rate = self.ticks / elapsed_s if elapsed_s > 0.0 else 0.0
        text = (f'published {self.ticks} ticks ({self.ticks * self.config.dt_ns / NS_PER_S:g} s '
                f'of model time) in {elapsed_s:.3f} s ({rate:.0f} ticks/s)')
        if stats.count:
            tolerance_ms = MAX_LATE_TOLERANCE_NS / 1e6
            text += f'; {stats.summary()} (late: > min(dt/2, {tolerance_ms:g} ms))'
        return text

    def describe_start(self) -> str:
        """Return what the node publishes and how it paces, for the start-up log line."""
        config = self.config
        names = ', '.join(publisher.topic_name for publisher in self.topic_publishers.values())
        model = ', '.join(f'{k}={v!r}' for k, v in config.model_parameters.items())
        if config.clock_mode == 'wall':
            pacing = 'wall clock'
        elif config.rate_multiplier == 0.0:
            pacing = 'sim time on /clock, as fast as possible'
        else:
            pacing = f'sim time on /clock at {config.rate_multiplier:g} x real time'
        length = (f'{config.duration_ticks} ticks' if config.duration_ticks
                  else 'until Ctrl-C')
        return (f'{config.model_name}({model}) at {NS_PER_S / config.dt_ns:g} Hz '
                f'(dt = {config.dt_ns} ns), {pacing}, {length}; publishing {names}')

    def _run(self) -> None:
        try:
            self._publish_ticks()
        except Exception as error:
            if self.context.ok() and not self._stop.is_set():
                self.finished.set_exception(error)
                return
            # Publishing raced with a shutdown (Ctrl-C): that is the normal end.
        finally:
            if self._stopped_ns is None:
                self._stopped_ns = self.pacer.clock()
        if not self.finished.done():
            self.finished.set_result(self.ticks)

    def _publish_ticks(self) -> None:
        config = self.config
        if not self._wait_for_subscribers():
            return
        t0_ns = self._start_time_ns()
        self._started_ns = self.pacer.start(0)  # tick n is due n dt after t0 was read
        self.t0_ns = t0_ns
        timebase = config.timebase(t0_ns)
        self.topic_publishers['model'].publish(serialized_model(config.description(t0_ns)))
        first = self._rows(timebase.stamps_ns(0, 1), self.model.quaternion_at_ticks(
            0, 1, config.dt_ns), None)
        for publisher, rows in first:
            publisher.publish(rows[0].tobytes())
        for tick, messages in self._ticks(timebase):
            if not self.pacer.wait_for(tick, self._stop) or not self.context.ok():
                return
            for publisher, data in messages:
                publisher.publish(data)
            self.ticks = tick
        self._stopped_ns = self.pacer.clock()
        # Reliable subscribers may still need a resend; the rmw confirms within a heartbeat.
        for publisher in self.topic_publishers.values():
            publisher.wait_for_all_acked(Duration(seconds=ACK_TIMEOUT_S))

    def _ticks(self, timebase: Timebase) -> Iterator[Tuple[int, List[Tuple[Publisher, bytes]]]]:
        # Ticks 1, 2, ... with their (publisher, CDR bytes) in publishing order. Blocks are
        # computed and serialized at once; each tick's bytes are cut out only when it is next.
        config = self.config
        last = config.duration_ticks or None
        first = 1
        while last is None or first <= last:
            count = BLOCK_TICKS if last is None else min(BLOCK_TICKS, last - first + 1)
            block = compute_block(self.model, timebase, first, count, config.modelled_gravity)
            columns = self._rows(block.stamps_ns, block.quaternions, block)
            for index in range(count):
                yield first + index, [(publisher, rows[index].tobytes())
                                      for publisher, rows in columns]
            first += count

    def _rows(self, stamps_ns: NDArray[numpy.int64], quaternions: NDArray[numpy.float64],
              block: Optional[TickBlock]) -> List[Tuple[Publisher, NDArray[numpy.uint8]]]:
        # Serialized messages of many ticks, one row per tick, per publisher in publishing
        # order; block is None for tick 0 (truth only).
        config = self.config
        return [(self.topic_publishers[key], rows) for key, rows in serialized_ticks(
            stamps_ns, quaternions, block, config.frame_id, config.reference_frame_id,
            'clock' in self.topic_publishers)]

    def _wait_for_subscribers(self) -> bool:
        wanted = self.config.wait_for_subscribers
        imu = self.topic_publishers['imu']
        if wanted and imu.get_subscription_count() < wanted:
            self.get_logger().info(f'waiting for {wanted} subscriber(s) on {imu.topic_name}')
        while imu.get_subscription_count() < wanted:
            if self._stop.wait(0.01) or not self.context.ok():
                return False
        return True

    def _start_time_ns(self) -> int:
        if self.config.start_time_ns >= 0:
            return self.config.start_time_ns
        if self.config.clock_mode == 'sim':
            return 0
        return self.get_clock().now().nanoseconds


def help_text() -> str:
    """Return the parameter list and examples shown by ``virtual_gyro --help``."""
    lines = parameter_help(PARAMETERS)
    lines += ['', 'topics (relative names: a namespace or -r OLD:=NEW remapping moves them):']
    lines += [f'  {name:<20} {kind}' for name, kind in TOPICS.values()]
    lines += [
        '', 'examples:',
        '  virtual_gyro --ros-args --params-file config/quat_ref.yaml',
        '  virtual_gyro --ros-args -p dt:=0.001 -p duration:=10.0',
        '  virtual_gyro --ros-args --params-file config/paper_fig5_6.yaml \\',
        '      -p clock_mode:=sim -p rate_multiplier:=0.0',
        '  virtual_gyro --ros-args -r imu/data_raw:=/estimator/imu -r __ns:=/sim',
        'On a ROS 2 install the same with "ros2 run quat_ref_node virtual_gyro --ros-args ..."; '
        'the',
        'config files are in $(ros2 pkg prefix quat_ref_node)/share/quat_ref_node/config.',
        'Stop with Ctrl-C (or SIGTERM): it prints one summary line (ticks, late ticks, '
        'lateness).']
    return '\n'.join(lines)


def parse_arguments(argv: Sequence[str]) -> argparse.Namespace:
    """
    Parse the non-ROS arguments (``--help``, ``--version``); exit on a bad one.

    :param argv: the full command line, program name first.
    """
    return parse_node_arguments(
        argv, NODE_NAME,
        'Publish an exact analytic virtual IMU at 1 / dt: per tick the exact mean body rate '
        'and specific force (sensor_msgs/Imu) and the true attitude of a continuous '
        'reference model of rotation.', help_text())


def main(argv: Optional[Sequence[str]] = None) -> int:
    """
    Run the node until its duration ends, Ctrl-C or SIGTERM; return the exit status.

    :param argv: the command line, program name first (default: ``sys.argv``).
    """
    argv = list(sys.argv if argv is None else argv)
    parse_arguments(argv)
    rclpy.init(args=argv)
    logger = rclpy.logging.get_logger(NODE_NAME)
    node: Optional[VirtualGyro] = None
    status = 0
    try:
        with shutdown_ends_spinning():
            node = VirtualGyro()
            logger = rclpy.logging.get_logger(node.get_logger().name)
            logger.info(node.describe_start())
            executor = SingleThreadedExecutor()
            executor.add_node(node)
            node.start()
            executor.spin_until_future_complete(node.finished)
            if node.finished.done() and node.finished.exception() is not None:
                raise node.finished.exception()
    except ParameterError as error:
        logger.error(f'{error}; nothing was published. See "virtual_gyro --help".')
        status = 2
    finally:
        if node is not None:
            node.stop()
            summary = node.summary()
            # Log after destroy_node: its logger would try /rosout, already gone after Ctrl-C.
            node.destroy_node()
            logger.info(summary)
        rclpy.try_shutdown()
    return status
