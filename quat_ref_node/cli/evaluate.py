"""``quat_ref evaluate``: an estimator's attitude (and position) error in a bag, as a CI gate."""

import argparse
from dataclasses import dataclass, field
import json
import math
from typing import Any, Callable, Dict, List, Optional, Tuple

from . import CommandError, EXIT_STATUS
from .common import add_output_option
from ..core.algebra.timebase import ns_to_seconds, seconds_to_ns, span_seconds_to_ns
from ..core.scoring.attitude_errors import ALIGNMENTS
from ..core.scoring.feed import EstimateFeed
from ..core.scoring.lag import lag_lines, lag_summary, LagSamples, LagTruth
from ..core.scoring.tracker import (DEFAULT_HORIZON_NS, ErrorSamples, ErrorTracker,
                                    JUMP_CONFIRMATIONS, REJECTIONS, summary_lines)
from ..core.scoring.truth import (lag_truth_from_model, scored_frame,
                                  translation_truth_from_model, truth_frame_summary,
                                  TRUTH_FRAMES, truth_from_model, truth_from_samples)
from ..formats.figures import draw_estimate_errors, require_matplotlib, save_png
from ..formats.files import atomic_output, file_name

#: Estimates decoded before each vectorized evaluation.
BATCH = 10000


@dataclass
class EstimateMessages:
    """
    What was read of the estimate topic, beside the tracker's counts.

    :param read: messages read from the storage, decodable or not.
    :param first_undecodable: the log time and reason of the first undecodable one.
    :param kept: the error samples, if kept for the plot.
    :param lag: the scored estimates kept for the lag, when it is computed.
    """

    read: int = 0
    first_undecodable: Optional[Tuple[int, str]] = None
    kept: List[ErrorSamples] = field(default_factory=list)
    lag: Optional[LagSamples] = None

    def take(self, samples: ErrorSamples, keep: bool) -> None:
        """
        Keep what the plot and the lag need of one batch of scored estimates.

        :param samples: the batch.
        :param keep: keep it for the plot.
        """
        if keep:
            self.kept.append(samples)
        if self.lag is not None:
            self.lag.add(samples.stamps_ns, samples.estimates)


def register(subparsers: argparse._SubParsersAction) -> None:
    """
    Add the ``evaluate`` subcommand.

    :param subparsers: the ``quat_ref`` subparsers.
    """
    parser = subparsers.add_parser(
        'evaluate', help="an estimator's attitude error in a bag; exit 1 above a threshold",
        description="Compute an estimator's attitude error from a rosbag2 bag (MCAP or "
                    'SQLite): for each estimate message, the body-frame rotation vector of '
                    'conj(truth) * estimate at its own stamp, with truth regenerated exactly '
                    "from the bag's quat_ref/model (or, without it, taken from the truth topic "
                    'at exactly the same stamp). Prints count, RMS, max, final error and drift '
                    'rate, the same for its tilt (roll/pitch, what gravity observes) and yaw '
                    '(heading) parts, and, where the estimate carries an orientation '
                    'covariance, its NEES against chi-square(3) bounds (consistent, '
                    'overconfident or underconfident). Estimate types: sensor_msgs/Imu (with '
                    'orientation), geometry_msgs/QuaternionStamped, geometry_msgs/PoseStamped, '
                    'geometry_msgs/PoseWithCovarianceStamped, nav_msgs/Odometry, detected from '
                    'the bag. Estimates with a position (the poses and Odometry) are also '
                    "scored for it against the body point's true position in the reference "
                    'frame (RMS, max and final error norm, m, and its horizontal and vertical '
                    'parts), and Odometry for its velocity: the twist, in the body frame '
                    "(REP-105), is turned into the reference frame with the estimate's own "
                    'orientation and compared with the true velocity (error norm, m/s); this '
                    'needs the model description. With a mounted IMU (a mounting or a lever '
                    'arm) the truth is that of the frame the estimate is of: the body frame '
                    '(body attitude and point) for nav_msgs/Odometry whose child_frame_id is '
                    "the model's body frame, else the IMU frame (q o q_m, the IMU point), as "
                    'published on truth/odometry and truth/pose; --truth-frame overrides it. '
                    'Every message of the topic is '
                    'used or rejected with a reason, so the counts add up: besides bad '
                    "estimates, 'undecodable' (damaged bytes) and 'missing' (listed in the "
                    'metadata, absent from the storage). When the model description carries '
                    "a sensor timing (or with --lag), it also reports the estimate's lag: the "
                    'time offset delta at which its attitudes best match the truth at t - '
                    'delta, in the least-squares sense (docs/timing.md §10, §12), with its '
                    'standard error and bound, and the RMS error at the stamps and at the '
                    'lag.',
        epilog='Exit status: 0 when the max error is within --threshold-deg (or no threshold '
               'is given), 1 when it exceeds it and for nothing else, '
               f'{EXIT_STATUS}; input errors include no such topic, a damaged bag, no truth. '
               'Example: quat_ref evaluate run_bag --estimate /ekf/odom --align yaw '
               '--threshold-deg 0.5 --report ekf.json --plot ekf.png')
    parser.add_argument('bag', metavar='BAG', help='the bag folder (with metadata.yaml)')
    parser.add_argument('--estimate', required=True, metavar='TOPIC',
                        help="the estimator's orientation topic")
    parser.add_argument('--align', choices=ALIGNMENTS, default='none',
                        help="none: compare as is; initial: remove the first estimate's "
                             'constant offset (reference frame); yaw: remove only its heading '
                             'part (default: %(default)s)')
    parser.add_argument('--skip-s', type=float, default=0.0, metavar='S',
                        help="the warm-up, s: estimates stamped before the truth's t0 + S are "
                             'not scored, counted as skipped (default: %(default)s)')
    parser.add_argument('--align-at-s', type=float, metavar='T',
                        help='with --align: take the offset from the first accepted estimate '
                             "stamped at or after the truth's t0 + T (default: the first "
                             'scored one); the estimates scored before it are scored with it')
    parser.add_argument('--truth-frame', choices=TRUTH_FRAMES, default='auto',
                        help='the frame whose truth the estimate is scored against, when the '
                             'IMU has a mounting or lever arm (without, both are the same): '
                             'imu: attitude q o q_m and the IMU point (truth/pose); body: the '
                             "body's attitude and point (truth/odometry); auto: body for "
                             "nav_msgs/Odometry whose child_frame_id is the model's body frame "
                             '(the first message decides), imu for every other estimate; the '
                             'output says which (default: %(default)s)')
    parser.add_argument('--threshold-deg', type=float, metavar='X',
                        help='fail (exit 1) when the max error angle exceeds X degrees')
    add_output_option(parser, '--report', metavar='FILE.json', help='write the results as JSON')
    add_output_option(parser, '--plot', metavar='FILE.png',
                      help='draw the error against time as PNG (vector, angle, tilt and yaw; '
                      'NEES when the estimate carries a covariance)')
    parser.add_argument('--model-topic', default='/quat_ref/model', metavar='TOPIC',
                        help='the model description topic (default: %(default)s)')
    parser.add_argument('--truth-topic', default='/truth/orientation', metavar='TOPIC',
                        help='truth used when the bag has no model (default: %(default)s)')
    parser.add_argument('--horizon-s', type=float, default=ns_to_seconds(DEFAULT_HORIZON_NS),
                        metavar='S',
                        help='the largest step forward, s, from the last accepted estimate '
                             'stamp (the first: from t0) taken at once; a longer '
                             f'step is rejected as beyond_horizon until {JUMP_CONFIRMATIONS} '
                             'estimates in a row continue it, so that one bad stamp far ahead '
                             'cannot make every later estimate "backwards"; at most 1e6 '
                             '(default: %(default)s)')
    parser.add_argument('--lag', action=argparse.BooleanOptionalAction, default=None,
                        help="report the estimate's lag against the truth (it needs the model "
                             'description); default: when the description carries a sensor '
                             'timing (timing.*)')
    parser.add_argument('--max-lag-s', type=float, default=1.0, metavar='S',
                        help='the largest lag, s, either sign, the lag is looked for within '
                             '(default: %(default)s)')
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """
    Evaluate; return 0 (pass), 1 (max error above the threshold).

    :param args: the parsed arguments.
    """
    from ..formats import bags, ros_conversion

    if args.threshold_deg is not None and not args.threshold_deg >= 0.0:
        raise CommandError(f'--threshold-deg must be a number >= 0, not {args.threshold_deg}')
    horizon_ns = seconds_to_ns('--horizon-s', args.horizon_s)
    args.skip_ns = span_seconds_to_ns('--skip-s', args.skip_s)
    args.align_at_ns = (None if args.align_at_s is None
                        else span_seconds_to_ns('--align-at-s', args.align_at_s))
    if args.align_at_ns is not None and args.align == 'none':
        raise CommandError('--align-at-s needs --align initial or --align yaw: without an '
                           'alignment there is no offset to take')
    max_lag_ns = seconds_to_ns('--max-lag-s', args.max_lag_s)
    if args.plot:
        require_matplotlib('--plot')
    try:
        with bags.BagReader(args.bag) as reader:
            topic, estimate_type = _estimate_topic(reader, args.estimate)
            tracker, truth_source, lag_truth = _tracker(reader, args, horizon_ns, topic.name,
                                                        estimate_type)
            messages = _evaluate(reader, topic, estimate_type, tracker, keep=bool(args.plot),
                                 lag=lag_truth is not None)
    except bags.BagError as error:
        raise CommandError(str(error)) from None
    # Every message of the topic is used or rejected with a reason: the counts add up.
    found = messages.read
    if found < topic.count:
        tracker.reject('missing', topic.count - found)
    mismatch = tracker.time_base_mismatch()
    if mismatch is not None:
        raise CommandError(f'{topic.name}: {mismatch}, so they are not on the time base of the '
                           "bag's truth (stamped in wall-clock time?): run the estimator with "
                           "use_sim_time:=true on the bag's /clock (ros2 bag play --clock), or "
                           'stamp its output with the stamps of the IMU messages it used')
    summary = tracker.summary()
    notes = _notes(topic.name, messages, summary)
    if estimate_type in ros_conversion.TRANSLATION_ESTIMATES and 'position' not in summary:
        notes.append(f'position: not scored: no {args.model_topic} in the bag to regenerate the '
                     'true position from')
    if not summary['count']:
        raise CommandError(f'no usable estimate on {topic.name}: '
                           + '; '.join([summary_lines(summary)[0], *notes]))
    max_deg = math.degrees(summary['max_rad'])
    passed = args.threshold_deg is None or max_deg <= args.threshold_deg
    count = (f'{topic.count} messages' if found <= topic.count else
             f'{found} messages, {topic.count} listed in its metadata')
    print(f'bag: {args.bag}, estimate: {topic.name} ({topic.msgtype}, {count})')
    print(f'truth: {truth_source}')
    print(f'align: {args.align}')
    lag = (None if lag_truth is None else
           lag_summary(messages.lag, lag_truth, max_lag_ns, bracket='--max-lag-s'))
    for line in [*summary_lines(summary), *notes, *([] if lag is None else lag_lines(lag))]:
        print(line)
    if args.threshold_deg is not None:
        verdict = 'PASS' if passed else 'FAIL'
        relation = '<=' if passed else '>'
        print(f'threshold: {verdict}: max {max_deg:.6g} deg {relation} {args.threshold_deg:g} '
              'deg')
    if args.report:
        with atomic_output(args.report) as stream:
            json.dump({'bag': args.bag, 'estimate_topic': topic.name,
                       'estimate_type': estimate_type, 'truth': truth_source,
                       'threshold_deg': args.threshold_deg, 'passed': passed, **summary,
                       **({} if lag is None else {'lag': lag})}, stream, indent=2)
            stream.write('\n')
        print(f'report: {args.report}')
    if args.plot:
        title = f'{topic.name} in {file_name(args.bag)} (align {args.align})'
        save_png(draw_estimate_errors(messages.kept, summary['t0_ns'], title,
                                      args.threshold_deg), args.plot)
        print(f'plot: {args.plot}')
    return 0 if passed else 1


def _estimate_topic(reader: Any, name: str) -> Tuple[Any, str]:
    from ..formats import ros_conversion

    topic = reader.find_topic(name)
    topics = reader.topics()
    listing = ', '.join(f'{t.name} ({t.msgtype})' for t in topics.values()) or 'none'
    if topic is None:
        raise CommandError(f'{reader.path} has no topic {name}; its topics: {listing}')
    estimate_type = ros_conversion.estimate_type_of(topic.msgtype)
    if estimate_type is None:
        supported = ', '.join(kind for kind, _ in ros_conversion.ESTIMATE_TYPES.values())
        raise CommandError(f'{topic.name} is {topic.msgtype}, which carries no orientation '
                           f'estimate; supported: {supported}')
    return topic, estimate_type


def _first_child_frame(reader: Any, topic: str, estimate_type: str) -> Optional[str]:
    """Return the child frame of the topic's first decodable Odometry, else None."""
    from ..formats import ros_conversion

    if estimate_type != 'odometry':
        return None
    for _, message in reader.messages(topic, undecodable=lambda timestamp, reason: None):
        return ros_conversion.estimate_child_frame(estimate_type, message)
    return None


def _tracker(reader: Any, args: argparse.Namespace, horizon_ns: int, topic: str,
             estimate_type: str) -> Tuple[ErrorTracker, str, Optional[LagTruth]]:
    """Return the tracker, what its truth is and, when the lag is reported, its truth."""
    from ..formats import ros_conversion

    description = reader.model_description(args.model_topic)
    if description is None and args.lag:
        raise CommandError(f'--lag needs {args.model_topic} in the bag: the lag compares the '
                           'estimate with the exact truth and its body rate at any instant, '
                           'which a truth topic does not give; record '
                           f'{args.model_topic} with the estimate, or leave out --lag')
    if description is not None:
        parameters = ', '.join(f'{k}={v!r}' for k, v in description.parameters.items())
        translation = ros_conversion.TRANSLATION_ESTIMATES.get(estimate_type)
        frame = scored_frame(description, args.truth_frame,
                             _first_child_frame(reader, topic, estimate_type))
        lag = description.timing is not None if args.lag is None else args.lag
        return (ErrorTracker(truth_from_model(description, frame), description.t0_ns,
                             args.align, horizon_ns=horizon_ns, skip_ns=args.skip_ns,
                             align_at_ns=args.align_at_ns,
                             translation_truth=None if translation is None
                             else translation_truth_from_model(description, frame),
                             velocity=translation is not None and translation[1] is not None,
                             truth_frame=truth_frame_summary(description, frame,
                                                             args.truth_frame)),
                f'regenerated from {args.model_topic}: {description.model}({parameters}), '
                f't0 = {description.t0_ns} ns',
                lag_truth_from_model(description, frame) if lag else None)
    if args.truth_frame == 'body':
        raise CommandError(f'--truth-frame body needs {args.model_topic} in the bag: the truth '
                           f'topic {args.truth_topic} is that of the IMU frame; record '
                           f'{args.model_topic} with the estimate, or leave --truth-frame auto')
    truth = reader.find_topic(args.truth_topic)
    if truth is None:
        raise CommandError(
            f'{reader.path} has neither {args.model_topic} nor {args.truth_topic}, so there is '
            'no truth to compare with; record /quat_ref/model (or the truth topic) together '
            'with the estimate')
    truth_type = ros_conversion.estimate_type_of(truth.msgtype)
    if truth_type is None:
        raise CommandError(f'{truth.name} is {truth.msgtype}, which carries no orientation')
    stamps, quaternions = [], []
    for sample, _ in _estimates(reader, truth, truth_type):
        if sample is not None:  # an Imu without orientation has no truth to give
            stamps.append(sample[0])
            quaternions.append(sample[1])
    if not stamps:
        what = ('carries no orientation: its sensor_msgs/Imu messages say "orientation not '
                'provided" (orientation_covariance[0] = -1), as a raw IMU topic does'
                if truth.count else 'has no messages')
        raise CommandError(f'{truth.name} {what}, so there is no truth to compare with; give a '
                           'topic with the true orientation with --truth-topic (default '
                           f'/truth/orientation), or record {args.model_topic} with the '
                           'estimate')
    return (ErrorTracker(truth_from_samples(stamps, quaternions), min(stamps), args.align,
                         horizon_ns=horizon_ns, skip_ns=args.skip_ns,
                         align_at_ns=args.align_at_ns),
            f'{truth.name} ({len(stamps)} messages, matched by exact stamp; no '
            f'{args.model_topic} in the bag)', None)


def _evaluate(reader: Any, topic: Any, estimate_type: str, tracker: ErrorTracker,
              keep: bool, lag: bool) -> EstimateMessages:
    messages = EstimateMessages(lag=LagSamples() if lag else None)
    feed = EstimateFeed(tracker, BATCH,
                        on_errors=(lambda samples: messages.take(samples, keep))
                        if keep or lag else None)

    def skip(timestamp: int, reason: str) -> None:
        messages.read += 1
        feed.reject('undecodable')
        if messages.first_undecodable is None:
            messages.first_undecodable = (timestamp, reason)
    for sample, translation in _estimates(reader, topic, estimate_type, skip):
        messages.read += 1
        feed.add(sample, translation)
    feed.flush()
    return messages


def _estimates(reader: Any, topic: Any, estimate_type: str,
               undecodable: Optional[Callable[[int, str], None]] = None) -> List[Any]:
    """Return the sample and the translation of each message of an estimate topic."""
    from ..formats import ros_conversion

    columns = reader.columns(topic, ros_conversion.estimate_paths(estimate_type), undecodable)
    return ros_conversion.estimate_rows(estimate_type, columns.stamps_ns, columns.values)


def _notes(topic: str, messages: EstimateMessages, summary: Dict[str, Any]) -> List[str]:
    """Return a line on each rejection that a damaged bag or the horizon explains."""
    rejected = summary['rejected']
    notes = []
    if messages.first_undecodable is not None:
        stamp, reason = messages.first_undecodable
        notes.append(f'undecodable: {rejected["undecodable"]} message(s) of {topic}: '
                     f'{REJECTIONS["undecodable"]}; the first, logged at {stamp} ns: {reason}')
    if rejected['missing']:
        notes.append(f'missing: {rejected["missing"]} message(s) of {topic}: '
                     f'{REJECTIONS["missing"]}')
    if rejected['beyond_horizon']:
        horizon_s = ns_to_seconds(summary['horizon_ns'])
        notes.append(f'beyond_horizon: {rejected["beyond_horizon"]} estimate(s) stamped more '
                     f'than {horizon_s:g} s after the last accepted one '
                     '(the first: after t0); --horizon-s sets it')
    return notes
