"""
``truth_monitor``: the live attitude error of an estimator against the virtual gyro's truth.

Subscribes to ``quat_ref/model`` (transient local: the model description, from which truth is
regenerated analytically at any stamp) and to the estimator's orientation topic. For each
estimate it evaluates the truth at the estimate's own stamp (integer ns, no interpolation),
publishes the body-frame error rotation vector on ``truth_monitor/error``
(geometry_msgs/Vector3Stamped, rad, same stamp) and its angle on ``truth_monitor/error_angle``
(std_msgs/Float64, rad), and every ``summary_period`` seconds logs and publishes a summary
(std_msgs/String with JSON, on ``truth_monitor/summary``): the error angle's statistics, those
of its tilt and yaw parts, and the NEES of estimates that carry an orientation covariance
(docs/model.md §14). Estimates with a position (the pose types, Odometry) are also scored for
it against the body point's true position: the error, estimate minus truth in the reference
frame, m, on ``truth_monitor/position_error`` (geometry_msgs/Vector3Stamped, same stamp), and
Odometry for its velocity (its body-frame twist turned into the reference frame by its own
orientation), m/s, on ``truth_monitor/velocity_error``; their statistics are in the summary.
With a mounted IMU (a mounting or a lever arm) each estimate is scored against the truth of its
own frame (``truth_frame``, docs/model.md §14): the body's for an Odometry whose child frame is
the body frame, the IMU's for every other.
When the model description carries a sensor timing (or with ``lag`` on), the summary also
holds the estimate's lag against the truth (docs/timing.md §12): the least-squares time offset
of the estimates seen since the model arrived, over a decimated history of at most
:data:`LAG_CAPACITY` of them (every one until then; past it every second, fourth, ... one:
:class:`~quat_ref_node.core.scoring.lag.LagSamples`), computed at each summary.
Bad estimates are skipped and counted;
estimates that arrive before the model are held (up to :data:`PENDING_LIMIT`) and evaluated
once it arrives. At exit (Ctrl-C, SIGTERM) it writes a JSON report.

Any node on the ROS domain can publish on its topics, so no message may stop it: every bad one
is counted and warned about (at most once per kind every :data:`WARNING_PERIOD_S`). It also
counts the estimates that never reached it (sequence-number gaps) and warns when the estimate
topic is published with another type than ``estimate_type``.
"""

from collections import Counter
import json
import os
import sys
import time
from typing import Any, Callable, Dict, Optional, Sequence, Tuple

from geometry_msgs.msg import Vector3Stamped
import numpy
from numpy.typing import NDArray
import rclpy
from rclpy.executors import SingleThreadedExecutor
import rclpy.logging
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from std_msgs.msg import Float64, String

from .node_support import (create_diagnostics, declare_table, LATCHED, new_model_description,
                           parameter_help, parse_node_arguments, require_topic_name,
                           shutdown_ends_spinning, ThrottledWarnings)
from .. import __version__
from ..core.algebra.timebase import ns_to_seconds, seconds_to_ns, span_seconds_to_ns
from ..core.diagnostics import monitor_status, MonitorSettings, MonitorSnapshot
from ..core.errors import ParameterError
from ..core.motion.description import ModelDescription
from ..core.scoring.attitude_errors import ALIGNMENTS
from ..core.scoring.feed import EstimateFeed
from ..core.scoring.lag import lag_lines, lag_summary, LagSamples, LagTruth
from ..core.scoring.tracker import (DEFAULT_HORIZON_NS, ErrorSamples, ErrorTracker,
                                    JUMP_CONFIRMATIONS, REJECTIONS, summary_lines)
from ..core.scoring.truth import (frames_differ, lag_truth_from_model, scored_frame,
                                  translation_truth_from_model, TranslationTruthFunction,
                                  truth_frame_summary, TRUTH_FRAMES, truth_from_model)
from ..formats import ros_conversion, topics
from ..formats.files import atomic_output, OutputError
from ..parameters import check_value, ParameterSpec
from ..signals import StopSignals

NODE_NAME = 'truth_monitor'
#: Estimates held while no model description has arrived; older ones are counted and dropped.
PENDING_LIMIT = 10000
#: The estimates kept for the lag: a decimated history of the run past it (0.8 MB).
LAG_CAPACITY = 2**14
#: Seconds between two warnings of the same kind; the ones in between are counted in the next.
WARNING_PERIOD_S = 10.0
#: Seconds between two looks at the types the estimate topic is published with.
GRAPH_CHECK_PERIOD_S = 1.0
#: Published topics: key -> (relative name, ROS type).
OUTPUTS = {
    'error': ('truth_monitor/error', 'geometry_msgs/msg/Vector3Stamped'),
    'error_angle': ('truth_monitor/error_angle', 'std_msgs/msg/Float64'),
    'position_error': ('truth_monitor/position_error', 'geometry_msgs/msg/Vector3Stamped'),
    'velocity_error': ('truth_monitor/velocity_error', 'geometry_msgs/msg/Vector3Stamped'),
    'summary': ('truth_monitor/summary', 'std_msgs/msg/String'),
    'diagnostics': topics.TOPICS['diagnostics'],
}

#: truth_monitor's one declarative parameter table (the virtual gyro's is
#: :data:`quat_ref_node.parameters.PARAMETERS`).
PARAMETERS: Tuple[ParameterSpec, ...] = (
    ParameterSpec('estimate_topic', 'estimate', "The estimator's orientation topic (a relative "
                  'name follows the namespace; remapping it works too).'),
    ParameterSpec('estimate_type', 'quaternion_stamped', 'Message type of the estimate topic.',
                  choices=tuple(ros_conversion.ESTIMATE_TYPES)),
    ParameterSpec('align', 'none', "none: compare as is; initial: remove the first estimate's "
                  'constant offset (reference frame); yaw: remove only its heading part, for '
                  'estimators whose heading is arbitrary.', choices=ALIGNMENTS),
    ParameterSpec('skip_s', 0.0, "The warm-up, s: estimates stamped before the model's t0 + "
                  'skip_s are not scored, counted as skipped.', 0.0, 1.0e6),
    ParameterSpec('align_at_s', -1.0, 'With align initial or yaw: take the offset from the '
                  "first accepted estimate stamped at or after the model's t0 + align_at_s "
                  '(the estimates scored before it wait for it, counted as unaligned); -1 = '
                  'the first scored estimate.', -1.0, 1.0e6),
    ParameterSpec('truth_frame', 'auto', 'The frame whose truth estimates are scored against '
                  'when the IMU has a mounting or lever arm (without, both are the same): imu: '
                  'attitude q o q_m and the IMU point (truth/pose); body: the body attitude and '
                  'point (truth/odometry); auto: body for an odometry estimate whose '
                  "child_frame_id is the model's body frame (the first estimate decides), imu "
                  'for every other; the summary says which.', choices=TRUTH_FRAMES),
    ParameterSpec('summary_period', 5.0, 'Seconds between summaries (log line and '
                  'truth_monitor/summary), node clock; 0 = only at exit.', 0.0, 86400.0),
    ParameterSpec('report', 'truth_monitor_report.json', 'JSON report written at exit; its '
                  'folder must exist.'),
    ParameterSpec('qos_reliability', 'best_effort', 'QoS reliability of the estimate '
                  'subscription (best_effort also receives from reliable publishers).',
                  choices=('best_effort', 'reliable')),
    ParameterSpec('qos_depth', 1000, 'QoS history depth of the estimate subscription.', 1,
                  100000),
    ParameterSpec('horizon', ns_to_seconds(DEFAULT_HORIZON_NS), 'Largest step forward, s, from '
                  'the last accepted stamp (the first estimate: from t0) taken at once; a '
                  f'longer step is taken when {JUMP_CONFIRMATIONS} estimates in a row continue '
                  'it (the ones before the last are rejected as beyond_horizon), so that one '
                  'bad stamp far ahead cannot make every later estimate "backwards". No '
                  'estimate for longer than this is an ERROR on /diagnostics.', 1.0e-6, 1.0e6),
    ParameterSpec('threshold_deg', 0.0, 'Error angle, deg, above which /diagnostics reports '
                  'ERROR (the last estimate scored); 0 = no threshold.', 0.0, 180.0),
    ParameterSpec('lag', 'auto', "Report the estimate's lag against the truth in the summary "
                  '(within +-1 s): auto: when the model description carries a sensor timing; '
                  'on; off.', choices=('auto', 'on', 'off')),
)
SPECS: Dict[str, ParameterSpec] = {spec.name: spec for spec in PARAMETERS}


def no_truth(stamps_ns: NDArray[numpy.int64]) -> NDArray[numpy.float64]:
    """
    Return NaN truth (no model yet).

    :param stamps_ns: the stamps.
    """
    return numpy.full((len(stamps_ns), 4), numpy.nan)


def no_translation_truth(
        stamps_ns: NDArray[numpy.int64]) -> Tuple[NDArray[numpy.float64], NDArray[numpy.float64]]:
    """
    Return NaN positions and velocities (no model yet).

    :param stamps_ns: the stamps.
    """
    return numpy.full((len(stamps_ns), 3), numpy.nan), numpy.full((len(stamps_ns), 3), numpy.nan)


class PublicationGaps:
    """
    Count the messages a subscription never received, from their publication sequence numbers.

    A publisher numbers its messages 1, 2, 3, ...; a gap between two that arrive is messages
    lost on the way: in the publisher's history, the network or the subscription's own queue
    (in a flood). Counting starts at the first message that arrives. rclpy (Jazzy) gives a
    message's number but not its publisher, so gaps are counted only while a single publisher
    is matched; a number not above the last one then means a restarted publisher. Messages
    that arrive while several publishers are matched are not counted (:attr:`exact` becomes
    False), and counting starts again once one is left.
    """

    def __init__(self) -> None:
        """Start with nothing received."""
        #: Messages that never arrived; None if the middleware gives no sequence numbers.
        self.lost: Optional[int] = 0
        #: False once messages arrived while several publishers were matched.
        self.exact = True
        #: The sequence number of the last message received.
        self.last: Optional[int] = None
        self._single = True  # whether a single publisher was matched at the last message

    def add(self, sequence_number: Optional[int], publishers: int) -> None:
        """
        Account for one received message.

        :param sequence_number: its publication sequence number (None if unknown).
        :param publishers: the number of publishers the subscription matches now.
        """
        if sequence_number is None or self.lost is None:
            self.lost = None
            return
        single = publishers <= 1
        if single and self._single and self.last is not None and sequence_number > self.last:
            self.lost += sequence_number - self.last - 1
        self.exact = self.exact and single
        self._single = single
        self.last = sequence_number


class TruthMonitor(Node):
    """The truth monitor node; :meth:`summary` and :meth:`write_report` give its results."""

    def __init__(self, **node_options: Any) -> None:
        """
        Declare and check the parameters, subscribe and advertise.

        :param node_options: passed to :class:`rclpy.node.Node`.
        :raises ParameterError: for an invalid parameter (the node is destroyed first).
        """
        super().__init__(NODE_NAME, **node_options)
        try:
            self.settings = self._declare_parameters()
        except ParameterError:
            self.destroy_node()
            raise
        self.estimate_type = self.settings['estimate_type']
        #: (position path, velocity path or None) when the estimates carry a position.
        self.translation = ros_conversion.TRANSLATION_ESTIMATES.get(self.estimate_type)
        self.horizon_ns = seconds_to_ns('horizon', self.settings['horizon'])
        self.skip_ns = span_seconds_to_ns('skip_s', self.settings['skip_s'])
        self.align_at_ns = (None if self.settings['align_at_s'] < 0.0 else
                            span_seconds_to_ns('align_at_s', self.settings['align_at_s']))
        #: Why the estimate stamps are off the truth's time base, once they are found so.
        self.time_base: Optional[str] = None
        self.description: Optional[ModelDescription] = None
        #: The frame scored ('imu' or 'body'), once the model is known and, where the first
        #: estimate's child frame decides it, that estimate has arrived.
        self.scored_frame: Optional[str] = None
        #: The estimates kept for the lag and its truth, when the lag is reported.
        self.lag_samples: Optional[LagSamples] = None
        self._lag_truth: Optional[LagTruth] = None
        #: The child frame of the first estimate (Odometry), for truth_frame auto.
        self._first_child_frame: Optional[str] = None
        self._estimates_seen = False
        self.model_changes = 0
        self.bad_models = 0
        #: Messages whose handling failed unexpectedly (counted, logged, never fatal).
        self.callback_errors = 0
        self.warnings = ThrottledWarnings(self.get_logger().warning, WARNING_PERIOD_S)
        self.gaps = PublicationGaps()
        self.publisher_types: Dict[str, int] = {}
        self.type_mismatch: Optional[str] = None
        # Until the model arrives there is no truth: estimates are held, rejections counted.
        self.feed = EstimateFeed(self._new_tracker(no_truth, no_translation_truth, 0),
                                 on_errors=self._publish_errors, hold_limit=PENDING_LIMIT)
        reliability = (ReliabilityPolicy.RELIABLE if self.settings['qos_reliability'] ==
                       'reliable' else ReliabilityPolicy.BEST_EFFORT)
        self.create_subscription(String, topics.TOPICS['model'][0], self._on_model,
                                 LATCHED)
        estimate_class = ros_conversion.message_class(
            ros_conversion.ESTIMATE_TYPES[self.estimate_type][0])
        self.estimate_subscription = self.create_subscription(
            estimate_class, self.settings['estimate_topic'], self._on_estimate,
            QoSProfile(depth=self.settings['qos_depth'], reliability=reliability))
        self.error_publisher = self.create_publisher(Vector3Stamped, OUTPUTS['error'][0], 100)
        self.angle_publisher = self.create_publisher(Float64, OUTPUTS['error_angle'][0], 100)
        # Only for the estimate types that carry a position (and a velocity).
        self.position_publisher = None if self.translation is None else self.create_publisher(
            Vector3Stamped, OUTPUTS['position_error'][0], 100)
        self.velocity_publisher = (None if self.translation is None or self.translation[1] is None
                                   else self.create_publisher(Vector3Stamped,
                                                              OUTPUTS['velocity_error'][0], 100))
        self.summary_publisher = self.create_publisher(String, OUTPUTS['summary'][0], 10)
        if self.settings['summary_period'] > 0.0:
            self.create_timer(self.settings['summary_period'], self.publish_summary)
        self.check_publishers()
        self.create_timer(GRAPH_CHECK_PERIOD_S, self.check_publishers)
        #: When the monitor started and when the last estimate arrived, steady clock, ns.
        self._started_ns = time.monotonic_ns()
        self._last_estimate_ns: Optional[int] = None
        self._diagnosed = MonitorSnapshot(self._started_ns)
        self.diagnostics_publisher = create_diagnostics(self, self.publish_diagnostics)

    def _declare_parameters(self) -> Dict[str, Any]:
        values = {name: check_value(name, value, SPECS)
                  for name, value in declare_table(self, PARAMETERS).items()}
        folder = os.path.dirname(os.path.abspath(values['report']))
        if not os.path.isdir(folder):
            raise ParameterError('report', values['report'],
                                 f'a file in an existing folder ({folder} does not exist)')
        if os.path.isdir(values['report']):
            raise ParameterError('report', values['report'], 'a file name, not a folder')
        if values['align_at_s'] >= 0.0 and values['align'] == 'none':
            raise ParameterError('align_at_s', values['align_at_s'],
                                 '-1 without an alignment (align:=initial or align:=yaw)')
        if -1.0 < values['align_at_s'] < 0.0:
            raise ParameterError('align_at_s', values['align_at_s'], '-1, or 0 to 1e6 s')
        require_topic_name('estimate_topic', values['estimate_topic'])
        return values

    def _new_tracker(self, truth: Callable[[NDArray[numpy.int64]], NDArray[numpy.float64]],
                     translation_truth: TranslationTruthFunction, t0_ns: int,
                     truth_frame: Optional[Dict[str, str]] = None) -> ErrorTracker:
        return ErrorTracker(truth, t0_ns, self.settings['align'], horizon_ns=self.horizon_ns,
                            skip_ns=self.skip_ns, align_at_ns=self.align_at_ns,
                            translation_truth=None if self.translation is None
                            else translation_truth,
                            velocity=self.translation is not None
                            and self.translation[1] is not None, truth_frame=truth_frame)

    def _frame_pending(self, description: ModelDescription) -> bool:
        """Return whether the scored frame waits for the first estimate's child frame."""
        return (self.settings['truth_frame'] == 'auto' and self.estimate_type == 'odometry'
                and not self._estimates_seen and frames_differ(description))

    def _start_scoring(self, description: ModelDescription) -> None:
        """Score against the truth of the frame the settings and the first estimate give."""
        requested = self.settings['truth_frame']
        frame = scored_frame(description, requested, self._first_child_frame)
        self.scored_frame = frame
        lag = self.settings['lag']
        if lag == 'on' or (lag == 'auto' and description.timing is not None):
            self.lag_samples = LagSamples(LAG_CAPACITY)
            self._lag_truth = lag_truth_from_model(description, frame)
        else:
            self.lag_samples = self._lag_truth = None
        self.feed.start(self._new_tracker(truth_from_model(description, frame),
                                          translation_truth_from_model(description, frame),
                                          description.t0_ns,
                                          truth_frame_summary(description, frame, requested)))

    def _on_model(self, message: String) -> None:
        try:
            description = new_model_description(self, message.data, topics.TOPICS['model'][0])
            if description is not None:
                self._use_model(description)
        except Exception as error:  # a monitor outlives any message: count, warn, go on
            self._callback_failed('model', error)

    def _use_model(self, description: ModelDescription) -> None:
        if self.description is not None:
            self.model_changes += 1
            self.get_logger().warning('the model description changed (virtual_gyro restarted?):'
                                      ' the statistics start again')
        self.description = description
        self.get_logger().info(f'model {description.model} {description.parameters}, t0 = '
                               f'{description.t0_ns} ns; {self.feed.held} estimate(s) '
                               'were waiting for it')
        self.scored_frame = None
        if self.feed.holding and self._frame_pending(description):
            return  # started by the first estimate, whose child frame decides the frame
        self._start_scoring(description)

    def _on_estimate(self, message: object, info: Dict[str, Any]) -> None:
        self._last_estimate_ns = time.monotonic_ns()
        try:
            self.gaps.add(info.get('publication_sequence_number'),
                          self.estimate_subscription.get_publisher_count())
            if not self._estimates_seen:
                self._estimates_seen = True
                self._first_child_frame = ros_conversion.estimate_child_frame(
                    self.estimate_type, message)
                if self.description is not None and self.scored_frame is None:
                    self._start_scoring(self.description)
            self.feed.add(ros_conversion.estimate_sample(self.estimate_type, message),
                          ros_conversion.estimate_translation(self.estimate_type, message))
            self._check_time_base()
        except Exception as error:  # a monitor outlives any message: count, warn, go on
            self._callback_failed('estimate', error)

    def _check_time_base(self) -> None:
        """Warn, throttled, while the estimate stamps are off the truth's time base."""
        if self.feed.holding:
            return  # no t0 yet
        self.time_base = self.feed.tracker.time_base_mismatch()
        if self.time_base is not None:
            self.warnings.warn('time base', f'{self.estimate_subscription.topic_name}: '
                               f"{self.time_base}, so they are not on the truth's time base "
                               '(stamped in wall-clock time against a sim-mode virtual_gyro, or '
                               'the reverse?): run the estimator with use_sim_time:=true, or '
                               'stamp its output with the stamps of the IMU messages it used')

    def _callback_failed(self, what: str, error: Exception) -> None:
        self.callback_errors += 1
        self.warnings.warn(f'failed {what} ({type(error).__name__})', f'could not handle a {what} '
                           f'message, skipped: {type(error).__name__}: {error}')

    def _publish_errors(self, samples: ErrorSamples) -> None:
        if self.lag_samples is not None:
            self.lag_samples.add(samples.stamps_ns, samples.estimates)
        # The error vector is in the scored frame (the IMU's, or the body's).
        frame_id = (self.description.body_frame_id if self.scored_frame == 'body'
                    else self.description.frame_id)
        for stamp, vector, angle in zip(samples.stamps_ns.tolist(), samples.vectors.tolist(),
                                        samples.angles.tolist()):
            self.error_publisher.publish(ros_conversion.error_message(stamp, vector, frame_id))
            self.angle_publisher.publish(Float64(data=angle))
        reference_frame_id = self.description.reference_frame_id
        for publisher, errors in ((self.position_publisher, samples.position_errors),
                                  (self.velocity_publisher, samples.velocity_errors)):
            if publisher is not None and errors is not None:
                for stamp, vector in zip(samples.stamps_ns.tolist(), errors.tolist()):
                    publisher.publish(ros_conversion.error_message(stamp, vector,
                                                                   reference_frame_id))

    def check_publishers(self) -> None:
        """Compare the types the estimate topic is published with and warn of another one."""
        topic = self.estimate_subscription.topic_name
        types = Counter(info.topic_type for info in self.get_publishers_info_by_topic(topic))
        self.publisher_types = dict(sorted(types.items()))
        expected = ros_conversion.ESTIMATE_TYPES[self.estimate_type][0]
        mismatches = []
        for kind, count in self.publisher_types.items():
            if kind != expected:
                mismatches.append(self._type_mismatch(topic, kind, count))
                if not self.warnings.logged[f'estimate type {kind}']:  # once per type
                    self.warnings.warn(f'estimate type {kind}', mismatches[-1])
        self.type_mismatch = '; '.join(mismatches) or None

    def _type_mismatch(self, topic: str, kind: str, count: int) -> str:
        expected = ros_conversion.ESTIMATE_TYPES[self.estimate_type][0]
        text = (f'estimate_topic {topic} is published as {kind} by {count} publisher(s), but '
                f'estimate_type is {self.estimate_type} ({expected}): ')
        key = ros_conversion.estimate_type_of(kind)
        if key is not None:
            return text + f'set -p estimate_type:={key}'
        return text + f'{kind} carries no orientation estimate; supported: ' + ', '.join(
            f'{key} ({name})' for key, (name, _) in ros_conversion.ESTIMATE_TYPES.items())

    def summary(self) -> Dict[str, Any]:
        """Return the results so far (JSON-ready): statistics, rejections, losses, the model."""
        results = self.feed.tracker.summary()
        if self.feed.holding:
            results['t0_ns'] = None
        if self.lag_samples is not None:  # a key that outputs without the lag never had
            results['lag'] = lag_summary(self.lag_samples, self._lag_truth)
        if self.time_base is not None:  # only for stamps off the truth's time base
            results['time_base'] = self.time_base
        return {'node': self.get_fully_qualified_name(), 'version': __version__,
                'estimate_topic': self.estimate_subscription.topic_name,
                'estimate_type': self.estimate_type,
                'estimate_publishers': self.publisher_types, 'type_mismatch': self.type_mismatch,
                'model': None if self.description is None else json.loads(
                    self.description.to_json()),
                'waiting_for_model': self.feed.held, 'model_changes': self.model_changes,
                'bad_model_messages': self.bad_models, 'callback_errors': self.callback_errors,
                'lost': self.gaps.lost, 'lost_exact': self.gaps.exact, **results}

    def summary_text(self) -> str:
        """Return the summary as one log line."""
        if self.description is None:
            lines = [f'no model description on {topics.TOPICS["model"][0]} yet; '
                     f'{self.feed.held} estimate(s) waiting (is virtual_gyro running?)']
        else:
            summary = self.summary()
            lines = [*summary_lines(summary),
                     *(lag_lines(summary['lag']) if 'lag' in summary else [])]
        extra = [text for text in (self.type_mismatch, self.time_base) if text]
        return '; '.join(lines + extra)

    def publish_summary(self) -> None:
        """Log the summary and publish it as JSON on ``truth_monitor/summary``."""
        self.check_publishers()
        self.get_logger().info(self.summary_text())
        self.summary_publisher.publish(String(data=json.dumps(self.summary())))

    def publish_diagnostics(self) -> None:
        """Publish the estimate status on /diagnostics (a timer, once a second)."""
        now = time.monotonic_ns()
        tracker = self.feed.tracker
        statistics = tracker.statistics.summary()
        snapshot = MonitorSnapshot(
            now, self.description is not None, statistics['count'], dict(tracker.rejected),
            self.gaps.lost, self.feed.held, statistics['final_rad'], statistics['rms_rad'],
            statistics['max_rad'],
            ns_to_seconds(now - (self._last_estimate_ns or self._started_ns)), self.type_mismatch,
            self.time_base)
        settings = MonitorSettings(self.get_name(), self.estimate_subscription.topic_name,
                                   ns_to_seconds(self.horizon_ns), self.settings['threshold_deg'],
                                   tuple(REJECTIONS))
        status = monitor_status(settings, '' if self.description is None
                                else self.description.frame_id, snapshot, self._diagnosed)
        self._diagnosed = snapshot
        self.diagnostics_publisher.publish(ros_conversion.diagnostic_array(
            self.get_clock().now().nanoseconds, [status]))

    def write_report(self) -> str:
        """Write the JSON report atomically; return its path."""
        path = self.settings['report']
        with atomic_output(path) as stream:
            json.dump(self.summary(), stream, indent=2)
            stream.write('\n')
        return path


def help_text() -> str:
    """Return the parameter and topic list shown by ``truth_monitor --help``."""
    lines = parameter_help(PARAMETERS)
    lines += ['', 'estimate types:']
    lines += [f'  {key:<20} {kind}' for key, (kind, _) in ros_conversion.ESTIMATE_TYPES.items()]
    lines += ['', 'topics: subscribes quat_ref/model (transient local) and estimate_topic; '
              'publishes']
    lines += [f'  {name:<30} {kind}' for name, kind in OUTPUTS.values()]
    lines += ['position_error and velocity_error only for estimate types with a position '
              '(pose_stamped, pose_with_covariance_stamped, odometry) and a velocity '
              "(odometry: its body-frame twist turned into the reference frame by the estimate's "
              'own orientation), estimate minus truth, in the reference frame.']
    lines += ['', 'example: the error of an EKF publishing nav_msgs/Odometry on /ekf/odom:',
              '  truth_monitor --ros-args -p estimate_type:=odometry -r estimate:=/ekf/odom \\',
              '      -p align:=yaw -p report:=/tmp/ekf_report.json',
              'Stop with Ctrl-C (or SIGTERM): it logs the summary and writes the report.']
    return '\n'.join(lines)


def main(argv: Optional[Sequence[str]] = None) -> int:
    """
    Run the monitor until Ctrl-C or SIGTERM, then write the report; return the exit status.

    :param argv: the command line, program name first (default: ``sys.argv``).
    """
    argv = list(sys.argv if argv is None else argv)
    parse_node_arguments(
        argv, NODE_NAME, "Compare an attitude estimator's orientation, message by message, "
        "with the exact truth of the virtual gyro's model at the estimate's own stamp; publish "
        'the error and periodic summaries, write a JSON report at exit.', help_text())
    logger = rclpy.logging.get_logger(NODE_NAME)
    node: Optional[TruthMonitor] = None
    status = 0
    # Ctrl-C and SIGTERM end the spinning; a second signal cannot interrupt the report.
    with StopSignals(on_first=lambda: None) as signals:
        rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
        try:
            with shutdown_ends_spinning():
                node = TruthMonitor()
                logger = rclpy.logging.get_logger(node.get_logger().name)
                executor = SingleThreadedExecutor()
                executor.add_node(node)
                logger.info(f'comparing {node.estimate_subscription.topic_name} '
                            f'({node.estimate_type}, align {node.settings["align"]}) with the '
                            f'truth of {topics.TOPICS["model"][0]}')
                # Short spins: the signal handlers run between them.
                while signals.number is None:
                    executor.spin_once(timeout_sec=0.1)
        except ParameterError as error:
            logger.error(f'{error}. See "truth_monitor --help".')
            status = 2
        finally:
            if node is not None:
                text = node.summary_text()
                try:
                    text += f'; report: {node.write_report()}'
                except (OutputError, OSError) as error:  # e.g. its folder was removed
                    text += f'; could not write the report {node.settings["report"]}: {error}'
                    status = 1
                node.destroy_node()
                # Log after destroy_node: its logger would try /rosout, gone after a shutdown.
                logger.info(text)
            rclpy.try_shutdown()
    return status
