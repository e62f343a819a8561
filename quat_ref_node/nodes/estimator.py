"""
``estimator``: a library's attitude filter (docs/estimators.md) on a live measured IMU.

Subscribes to ``quat_ref/model`` (transient local: the virtual gyro's model description) and to
the measured IMU (``input_topic``, sensor_msgs/Imu). Once the model has arrived it builds the
adapter as ``quat_ref estimate`` does
(:func:`~quat_ref_node.core.estimators.library_adapters.setup_from_description`: the filter
starts at the true attitude at t0 and runs at the model's tick; when its first IMU message is
not tick 1, as when it starts after the gyro, it starts at the true attitude of the tick before
that message) and, for each IMU message, runs one step on its rate and force and publishes a
sensor_msgs/Imu on ``output_topic``: the message's stamp, frame, rate and force, with the
estimated orientation, as imu_filter_madgwick publishes it (every covariance all zeros:
unknown, as ``quat_ref estimate`` writes it; the adapters give none). IMU messages that arrive
before the model are held (up to :data:`PENDING_LIMIT`, the oldest dropped and counted beyond)
and run, in arrival order, once it arrives.

Any node on the ROS domain can publish on its topics, so no message may stop it: an IMU
message with a non-finite rate or force, another frame than the model's, or a stamp not after
the last one used is skipped and counted by reason, with a warning at most once per kind every
:data:`WARNING_PERIOD_S`; a bad model description is ignored and counted. A new model
description (virtual_gyro restarted) starts the filter again. A filter that cannot be built
(no gravity in the model, options its library refuses) ends the node with status 2; a missing
library, with status 1 and the extra to install.
"""

from collections import Counter, deque
import importlib.metadata
import json
import sys
from typing import Any, Deque, Dict, Optional, Sequence, Tuple

import numpy
import rclpy
from rclpy.executors import SingleThreadedExecutor
import rclpy.logging
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.task import Future
from std_msgs.msg import String

from .node_support import (declare_table, LATCHED, new_model_description, parameter_help,
                           parse_node_arguments, require_topic_name, shutdown_ends_spinning,
                           ThrottledWarnings)
from ..core.errors import ExtraError, import_extra, ParameterError, quoted
from ..core.estimators.library_adapters import (ACCEL_TIMINGS, ADAPTERS, EXTRA, LibraryStep,
                                                setup_from_description)
from ..core.motion.description import ModelDescription
from ..formats import ros_conversion
from ..formats.topics import TOPICS
from ..parameters import check_value, ParameterSpec

NODE_NAME = 'estimator'
#: IMU messages held while no model description has arrived; older ones are dropped, counted.
PENDING_LIMIT = 10000
#: Seconds between two warnings of the same kind; the ones in between are counted in the next.
WARNING_PERIOD_S = 10.0
#: Why an IMU message is skipped: key -> what the warning says.
SKIPS = {
    'not_finite': 'a rate or force that is not finite',
    'frame': "another frame than the model's",
    'backwards': 'a stamp not after the last one used (backwards or repeated)',
}

OPTIONS_RULE = 'a JSON object, e.g. {"tauAcc": 1.0}'


def options_object(name: str, value: Any) -> Dict[str, Any]:
    """
    Return the filter's options given as a JSON object, or raise :class:`ParameterError`.

    :param name: the parameter's name.
    :param value: the JSON text.
    """
    try:
        options = json.loads(value) if isinstance(value, str) else None
    except ValueError:
        options = None
    if not isinstance(options, dict):
        raise ParameterError(name, value, OPTIONS_RULE)
    return options


#: The estimator's one declarative parameter table.
PARAMETERS: Tuple[ParameterSpec, ...] = (
    ParameterSpec('estimator', 'vqf', 'The library filter (docs/estimators.md): ' + ', '.join(
        f'{name} ({package})' for name, (_, package) in ADAPTERS.items()) + '.',
        choices=tuple(ADAPTERS)),
    ParameterSpec('options', '{}', "The filter's options, a JSON object: its library's keyword "
                  'parameters and accel_timing (' + ' or '.join(ACCEL_TIMINGS) + ', default '
                  'paired), as quat_ref estimate --options; on the command line quote it as a '
                  'string: -p \'options:="{\\"tauAcc\\": 1.0}"\'.', check=options_object,
                  rule=OPTIONS_RULE),
    ParameterSpec('input_topic', TOPICS['imu'][0], 'The measured IMU (sensor_msgs/Imu), one '
                  'message per tick (a relative name follows the namespace).',
                  check=require_topic_name, rule='a valid ROS topic name'),
    ParameterSpec('output_topic', 'estimate/imu', 'The estimates (sensor_msgs/Imu), one per IMU '
                  'message used.', check=require_topic_name, rule='a valid ROS topic name'),
    ParameterSpec('model_topic', TOPICS['model'][0], "The virtual gyro's model description "
                  '(transient local), which gives the tick, the initial attitude and gravity.',
                  check=require_topic_name, rule='a valid ROS topic name'),
    ParameterSpec('qos_reliability', 'reliable', 'QoS reliability of the IMU subscription and '
                  'the estimate publisher (reliable: no tick lost between the gyro and the '
                  'filter).', choices=('reliable', 'best_effort')),
    ParameterSpec('qos_depth', 1000, 'QoS history depth of the IMU subscription and the '
                  'estimate publisher.', 1, 100000),
)
SPECS: Dict[str, ParameterSpec] = {spec.name: spec for spec in PARAMETERS}


class Estimator(Node):
    """The estimator node: :attr:`failed` is done when its filter cannot be built."""

    def __init__(self, **node_options: Any) -> None:
        """
        Declare and check the parameters, check the library, subscribe and advertise.

        :param node_options: passed to :class:`rclpy.node.Node`.
        :raises ParameterError: for an invalid parameter (the node is destroyed first).
        :raises ExtraError: when the filter's library is not installed (likewise).
        """
        super().__init__(NODE_NAME, **node_options)
        try:
            self.settings = {name: check_value(name, value, SPECS)
                             for name, value in declare_table(self, PARAMETERS).items()}
            self.factory, self.package = ADAPTERS[self.settings['estimator']]
            import_extra(self.package, EXTRA, f'the {self.settings["estimator"]} estimator')
        except (ParameterError, ExtraError):
            self.destroy_node()
            raise
        self.version = importlib.metadata.version(self.package)
        #: Done, with the reason, when the filter cannot be built from the model.
        self.failed: Future = Future()
        self.description: Optional[ModelDescription] = None
        self.step: Optional[LibraryStep] = None
        #: Whether the filter has taken its first IMU message (of this model).
        self.started = False
        self.last_stamp_ns: Optional[int] = None
        self.pending: Deque[object] = deque()
        self.dropped = 0
        self.estimated = 0
        self.skipped: Counter[str] = Counter()
        self.bad_models = 0
        self.model_changes = 0
        #: Messages whose handling failed unexpectedly (counted, logged, never fatal).
        self.callback_errors = 0
        self.warnings = ThrottledWarnings(self.get_logger().warning, WARNING_PERIOD_S)
        stream = QoSProfile(depth=self.settings['qos_depth'], reliability=(
            ReliabilityPolicy.RELIABLE if self.settings['qos_reliability'] == 'reliable'
            else ReliabilityPolicy.BEST_EFFORT))
        imu_class = ros_conversion.message_class(TOPICS['imu'][1])
        self.publisher = self.create_publisher(imu_class, self.settings['output_topic'], stream)
        # The IMU first: an executor takes ready messages in this order, so IMU messages that
        # came before the model are held, not estimated after it (deterministic holding).
        self.imu_subscription = self.create_subscription(
            imu_class, self.settings['input_topic'], self._on_imu, stream)
        self.model_subscription = self.create_subscription(
            String, self.settings['model_topic'], self._on_model, LATCHED)

    def _on_model(self, message: String) -> None:
        try:
            description = new_model_description(self, message.data,
                                                self.model_subscription.topic_name)
            if description is not None:
                self._use_model(description)
        except Exception as error:  # the node outlives any message: count, warn, go on
            self._callback_failed('model', error)

    def _use_model(self, description: ModelDescription) -> None:
        try:
            step = self.factory(setup_from_description(description, self.settings['options']))
        except (ParameterError, TypeError, ValueError) as error:  # TypeError: an unknown option
            if not self.failed.done():
                self.failed.set_result(f'cannot run the {self.settings["estimator"]} filter on '
                                       f'model {description.model}: {error}')
            return
        if self.description is not None:
            self.model_changes += 1
            self.get_logger().warning('the model description changed (virtual_gyro restarted?):'
                                      ' the filter starts again at its t0')
        self.description, self.step, self.last_stamp_ns = description, step, None
        self.started = False
        self.get_logger().info(f'model {description.model}, dt = {description.dt_ns} ns, t0 = '
                               f'{description.t0_ns} ns; {len(self.pending)} IMU message(s) '
                               'were waiting for it')
        while self.pending:
            self._estimate(self.pending.popleft())

    def _on_imu(self, message: object) -> None:
        try:
            if self.step is None:
                if len(self.pending) == PENDING_LIMIT:
                    self.pending.popleft()
                    self.dropped += 1
                self.pending.append(message)
                return
            self._estimate(message)
        except Exception as error:  # the node outlives any message: count, warn, go on
            self._callback_failed('imu', error)

    def _estimate(self, message: object) -> None:
        stamp_ns, frame_id, rate, force = ros_conversion.imu_reading(message)
        if not (numpy.isfinite(rate).all() and numpy.isfinite(force).all()):
            reason = 'not_finite'
        elif frame_id != self.description.frame_id:
            reason = 'frame'
        elif self.last_stamp_ns is not None and stamp_ns <= self.last_stamp_ns:
            reason = 'backwards'
        else:
            if not self.started:
                self._start_at(stamp_ns)
            quaternion = self.step.on_rates(rate[None, :], force[None, :])[0]
            # Counted before it goes out: a Ctrl-C right after the publish would skip the count.
            self.last_stamp_ns = stamp_ns
            self.estimated += 1
            self.publisher.publish(ros_conversion.serialized_imu_estimate(
                stamp_ns, quaternion, rate, force, frame_id))
            return
        self.skipped[reason] += 1
        self.warnings.warn(reason, f'skipped an IMU message on {self.imu_subscription.topic_name}'
                           f' stamped {stamp_ns} ns, frame {quoted(frame_id)}: {SKIPS[reason]}')

    def _start_at(self, stamp_ns: int) -> None:
        """Start the filter at the truth of the tick before its first IMU message."""
        self.started = True
        start_ns = stamp_ns - self.description.dt_ns
        if start_ns != self.description.t0_ns:
            # It joined late (ticks published before it subscribed): the truth at t0 would
            # be the attitude of another instant.
            self.step = self.factory(setup_from_description(
                self.description, self.settings['options'], start_ns))
            self.get_logger().info(f'the first IMU message is stamped {stamp_ns} ns, not t0 + '
                                   'dt: the filter starts at the true attitude one tick before')

    def _callback_failed(self, what: str, error: Exception) -> None:
        self.callback_errors += 1
        self.warnings.warn(f'failed {what} ({type(error).__name__})', f'could not handle a {what} '
                           f'message, skipped: {type(error).__name__}: {error}')

    def summary_text(self) -> str:
        """Return what the node did, as one log line."""
        skipped = ', '.join(f'{count} {reason}' for reason, count in sorted(self.skipped.items()))
        text = (f'{self.estimated} estimate(s) of {self.settings["estimator"]} on '
                f'{self.publisher.topic_name}; skipped: {skipped or "none"}')
        if self.description is None:
            text += (f'; no model description on {self.model_subscription.topic_name} yet, '
                     f'{len(self.pending)} IMU message(s) waiting (is virtual_gyro running?)')
        extra = {'dropped while waiting for the model': self.dropped,
                 'bad model descriptions': self.bad_models, 'model changes': self.model_changes,
                 'failed callbacks': self.callback_errors}
        return '; '.join([text] + [f'{name}: {count}' for name, count in extra.items() if count])


def help_text() -> str:
    """Return the parameter and topic list shown by ``estimator --help``."""
    lines = parameter_help(PARAMETERS)
    lines += ['', 'topics: subscribes model_topic (transient local) and input_topic '
              '(sensor_msgs/Imu); publishes output_topic (sensor_msgs/Imu).']
    lines += ['', 'example: VQF on the virtual gyro, scored by truth_monitor:',
              '  virtual_gyro --ros-args -p error_model:=consumer',
              '  estimator --ros-args -p estimator:=vqf',
              '  truth_monitor --ros-args -p estimate_topic:=estimate/imu -p estimate_type:=imu',
              'or all three at once: ros2 launch quat_ref_node used_by.launch.xml']
    return '\n'.join(lines)


def main(argv: Optional[Sequence[str]] = None) -> int:
    """
    Run the filter until Ctrl-C or SIGTERM; return the exit status.

    :param argv: the command line, program name first (default: ``sys.argv``).
    """
    argv = list(sys.argv if argv is None else argv)
    parse_node_arguments(
        argv, NODE_NAME, "Run one of the libraries' attitude filters (" + ', '.join(ADAPTERS)
        + ') on the measured IMU of the virtual gyro, as quat_ref estimate does on a bag: it '
        "starts at the true attitude at t0, runs at the model's tick, and publishes a "
        'sensor_msgs/Imu with the estimated orientation per IMU message.', help_text())
    rclpy.init(args=argv)
    logger = rclpy.logging.get_logger(NODE_NAME)
    node: Optional[Estimator] = None
    status = 0
    try:
        # Ctrl-C and SIGTERM (rclpy's handlers) end the spinning with KeyboardInterrupt or
        # ExternalShutdownException, at any point from here: shutdown_ends_spinning takes both.
        with shutdown_ends_spinning():
            node = Estimator()
            logger = rclpy.logging.get_logger(node.get_logger().name)
            executor = SingleThreadedExecutor()
            executor.add_node(node)
            logger.info(f'{node.settings["estimator"]} ({node.package} {node.version}) on '
                        f'{node.imu_subscription.topic_name} -> {node.publisher.topic_name}; '
                        f'waiting for the model on {node.model_subscription.topic_name}')
            executor.spin_until_future_complete(node.failed)
            if node.failed.done():
                logger.error(node.failed.result())
                status = 2
    except ParameterError as error:
        logger.error(f'{error}. See "estimator --help".')
        status = 2
    except ExtraError as error:
        logger.error(str(error))
        status = 1
    finally:
        if node is not None:
            text = node.summary_text()
            node.destroy_node()
            logger.info(text)  # after destroy_node: /rosout may be gone after a shutdown
        rclpy.try_shutdown()
    return status


if __name__ == '__main__':
    sys.exit(main())
