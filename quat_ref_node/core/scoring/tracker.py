"""
Scoring a stream of estimates: validation, alignment, errors, statistics and the summary lines.

:class:`ErrorTracker` is shared by the live ``truth_monitor`` node and the offline
``quat_ref evaluate``, so both report the same numbers for the same samples. It rejects the
estimates it cannot use, by reason (:data:`REJECTIONS`), follows their stamps within a horizon,
and keeps the statistics of the attitude error and its tilt and yaw (:mod:`.attitude`), of the
NEES (:mod:`.consistency`) and of the position and velocity errors (:mod:`.translation`);
:func:`summary_lines` puts its summary in words.
"""

from dataclasses import dataclass
import math
from typing import Dict, List, Optional, Tuple

import numpy
from numpy.typing import ArrayLike, NDArray

from .attitude_errors import alignment_offset, ALIGNMENTS, attitude_error, MIN_NORM, tilt_and_yaw
from .consistency import COVARIANCE_NOT_PROVIDED, nees, NeesStatistics
from .error_statistics import ErrorStatistics
from .translation_errors import translation_errors, VectorErrorStatistics
from .truth import FRAME_TRUTHS, TranslationTruthFunction, TruthFunction
from ..algebra.rotation import conjugate, multiply, to_rotation_vector
from ..algebra.timebase import NS_PER_S, ns_to_seconds
from ..errors import ParameterError, require_int
from ..motion.ticks import MODEL_TIME_LIMIT_NS

Array = NDArray[numpy.float64]
Stamps = NDArray[numpy.int64]

#: Quaternions with a component this large are scaled down (exactly) first: the sum of squares
#: of components above about 1e154 overflows.
LARGE_COMPONENT = 2.0 ** 500

#: Default largest step forward between accepted stamps (the first: from t0), ns. Estimators
#: publish at 1 Hz or more; a longer step is an outage, a restart or a bad stamp.
DEFAULT_HORIZON_NS = 60 * NS_PER_S
#: Estimates in a row, each within the horizon of the one before, that confirm a step beyond
#: the horizon: a single bad stamp never moves the stream; a real jump costs the ones before.
JUMP_CONFIRMATIONS = 3

#: Estimate stamps all this far or farther after the truth's t0 (11.6 days: no regression run is
#: that long), or all before it, are not on the truth's time base: wall-clock stamps against a
#: bag whose ticks start at 0 are 1.7e9 s ahead (:meth:`ErrorTracker.time_base_mismatch`).
FAR_AHEAD_NS = 10**6 * NS_PER_S

#: Why a sample is not used: the keys of the rejection counts, and what each means. Those
#: found before there is a quaternion are counted by :class:`EstimateFeed` (no_orientation,
#: before_model) and by quat_ref evaluate reading a bag (undecodable, missing); the others by
#: :meth:`ErrorTracker.add`.
REJECTIONS = {
    'no_orientation': 'Imu message without orientation (orientation_covariance[0] = -1)',
    'not_finite': 'quaternion with NaN or infinite components',
    'zero_norm': f'quaternion of norm below {MIN_NORM!r}',
    'before_start': "stamp before the model's t0",
    'backwards': 'stamp earlier than the last accepted one',
    'duplicate': 'the same stamp as the last accepted one (already counted)',
    'beyond_horizon': 'stamp more than the horizon after the last accepted one (the first: '
                      f'after t0); such a step is taken when {JUMP_CONFIRMATIONS} estimates in a '
                      'row continue it, at the last of them',
    'no_truth': 'no truth at this stamp (no truth message with exactly this stamp, or beyond '
                'the model-time limit)',
    'before_model': 'arrived before the model description (buffer full)',
    'undecodable': 'bytes that cannot be deserialized (a damaged bag)',
    'missing': "listed in the bag's metadata but absent from its storage (a damaged bag)",
}


@dataclass(frozen=True)
class ErrorSamples:
    """
    The accepted samples of one :meth:`ErrorTracker.add` call.

    :param stamps_ns: their stamps, int64 ns.
    :param vectors: body-frame error rotation vectors, rad, (N, 3).
    :param angles: error angles, rad, (N,).
    :param tilt: tilt errors, rad, (N,) (:func:`tilt_and_yaw`).
    :param yaw: yaw errors, rad, (N,).
    :param nees: NEES, (N,); NaN without a usable covariance.
    :param position_errors: estimated minus true position, reference frame, m, (N, 3), when
        positions are scored (NaN rows where the estimate's is not finite), else None.
    :param velocity_errors: the same for the velocity, m/s, when velocities are scored.
    :param estimates: the attitudes scored, (N, 4): the estimates as given, unnormalized,
        with the alignment offset removed.
    """

    stamps_ns: Stamps
    vectors: Array
    angles: Array
    tilt: Array
    yaw: Array
    nees: Array
    position_errors: Optional[Array] = None
    velocity_errors: Optional[Array] = None
    estimates: Optional[Array] = None


class ErrorTracker:
    """
    Validate estimates, align them, compute their errors against truth, keep statistics.

    Accepted stamps strictly increase, so no stamp is counted twice: an estimate at or before
    the last accepted stamp is rejected (``duplicate``, ``backwards``). A step forward of more
    than the horizon (the first estimate: from t0) is rejected (``beyond_horizon``) unless it
    is the :data:`JUMP_CONFIRMATIONS`-th estimate in a row continuing the step, each within
    the horizon of the one before. So one bad stamp far ahead cannot make every later estimate
    "backwards", while a stream that really jumped (a monitor started late, an estimator
    restarted) is followed after a few estimates; a bad stamp within the horizon, accepted,
    makes the estimates after it "backwards" for at most the horizon.
    """

    def __init__(self, truth: TruthFunction, t0_ns: int, align: str = 'none',
                 horizon_ns: int = DEFAULT_HORIZON_NS,
                 translation_truth: Optional[TranslationTruthFunction] = None,
                 velocity: bool = False,
                 truth_frame: Optional[Dict[str, str]] = None, skip_ns: int = 0,
                 align_at_ns: Optional[int] = None) -> None:
        """
        Start with no samples.

        :param truth: the truth at integer-ns stamps.
        :param t0_ns: the stamp of model time 0; earlier estimates are rejected.
        :param align: one of :data:`ALIGNMENTS`.
        :param horizon_ns: the largest step forward between accepted stamps taken at once, ns.
        :param translation_truth: the body point's true position and velocity, to score the
            estimates' positions (None: positions are not scored, and the summary has no
            ``position``).
        :param velocity: with ``translation_truth``, also score the estimates' velocities.
        :param truth_frame: the scored frame as :func:`truth_frame_summary` gives it, shown
            in the summary as ``truth_frame`` (None: not shown).
        :param skip_ns: the warm-up, ns: accepted estimates stamped before ``t0_ns + skip_ns``
            are not scored, counted as ``skipped``.
        :param align_at_ns: with an alignment, the offset is that of the first accepted
            estimate stamped at or after ``t0_ns + align_at_ns`` (a warm-up one too); the
            scored estimates before it are held and scored with it once it arrives (``unaligned``
            until then). None: the first scored estimate.
        :raises ParameterError: for an unknown ``align``, a horizon, skip or align_at outside
            [1 (0), :data:`~quat_ref_node.core.motion.ticks.MODEL_TIME_LIMIT_NS`], or an
            ``align_at_ns`` without an alignment.
        """
        if align not in ALIGNMENTS:
            raise ParameterError('align', align, 'one of ' + ', '.join(ALIGNMENTS))
        self.skip_ns = require_int('skip_ns', skip_ns, 0, MODEL_TIME_LIMIT_NS, 'ns')
        if align_at_ns is not None:
            if align == 'none':
                raise ParameterError('align_at_ns', align_at_ns,
                                     'None without an alignment (align initial or yaw)')
            align_at_ns = require_int('align_at_ns', align_at_ns, 0, MODEL_TIME_LIMIT_NS, 'ns')
        self.align_at_ns = align_at_ns
        self.truth = truth
        self.t0_ns = int(t0_ns)
        self.align = align
        self.horizon_ns = require_int('horizon_ns', horizon_ns, 1, MODEL_TIME_LIMIT_NS, 'ns')
        self.offset: Optional[Array] = None
        #: The stamp of the estimate the offset was taken from.
        self.alignment_stamp_ns: Optional[int] = None
        self.statistics = ErrorStatistics()
        self.tilt_statistics = ErrorStatistics()
        self.yaw_statistics = ErrorStatistics()
        self.nees_statistics = NeesStatistics()
        self.translation_truth = translation_truth
        self.truth_frame = truth_frame
        self.position_statistics = (None if translation_truth is None
                                    else VectorErrorStatistics('m', split=True))
        self.velocity_statistics = (VectorErrorStatistics('m_per_s')
                                    if translation_truth is not None and velocity else None)
        self.rejected: Dict[str, int] = dict.fromkeys(REJECTIONS, 0)
        #: Accepted estimates of the warm-up, not scored.
        self.skipped = 0
        #: Scored estimates waiting for the alignment estimate (align_at_ns), batch by batch.
        self._held: List[Dict[str, Optional[Array]]] = []
        #: The earliest and the latest stamp of the estimates with a usable quaternion.
        self._stamp_span: Optional[Tuple[int, int]] = None
        self._last_stamp_ns: Optional[int] = None
        # The estimates in a row beyond the horizon: the last one's stamp and how many.
        self._jump_stamp_ns: Optional[int] = None
        self._jump_length = 0

    def reject(self, reason: str, count: int = 1) -> None:
        """
        Count samples rejected before they reach :meth:`add`.

        :param reason: a key of :data:`REJECTIONS`.
        :param count: how many.
        """
        self.rejected[reason] += count

    def add(self, stamps_ns: ArrayLike, quaternions: ArrayLike,
            covariances: Optional[ArrayLike] = None, positions: Optional[ArrayLike] = None,
            velocities: Optional[ArrayLike] = None) -> ErrorSamples:
        """
        Process estimates in arrival order; return the errors of the accepted ones.

        Positions and velocities are scored on the estimates accepted for their attitude, when
        the tracker has a translation truth (and, for velocities, scores them).

        :param stamps_ns: their stamps, int64 ns.
        :param quaternions: the estimated attitudes, (N, 4), scalar first, any nonzero norm.
        :param covariances: the covariances of their rotation about the axes of the estimate's
            reference frame, (N, 3, 3), rad^2, as given (checked by :func:`nees`); None when
            the estimates carry none.
        :param positions: the estimated positions of the body point in the estimator's
            reference frame, (N, 3), m; None when the estimates carry none.
        :param velocities: the estimated velocities in the body frame (REP-105 twist), (N, 3),
            m/s; None when the estimates carry none.
        :raises ParameterError: for covariances, positions or velocities of another shape.
        """
        stamps = numpy.asarray(stamps_ns, dtype=numpy.int64).reshape(-1)
        q = numpy.asarray(quaternions, dtype=float).reshape(-1, 4)
        if covariances is not None:
            covariances = numpy.asarray(covariances, dtype=float)
            if covariances.shape != (len(stamps), 3, 3):
                raise ParameterError('covariances', covariances.shape,
                                     f'shape ({len(stamps)}, 3, 3): one per estimate')
        given_vectors = {}
        for name, value in (('positions', positions), ('velocities', velocities)):
            if value is not None:
                given_vectors[name] = numpy.asarray(value, dtype=float)
                if given_vectors[name].shape != (len(stamps), 3):
                    raise ParameterError(name, given_vectors[name].shape,
                                         f'shape ({len(stamps)}, 3): one per estimate')
        finite = numpy.isfinite(q).all(axis=1)
        q = _without_overflow(numpy.where(finite[:, None], q, 0.0))
        norms = numpy.linalg.norm(q, axis=1)
        nonzero = finite & (norms >= MIN_NORM)
        if nonzero.any():
            low, high = int(stamps[nonzero].min()), int(stamps[nonzero].max())
            span = self._stamp_span
            self._stamp_span = (low, high) if span is None else (min(span[0], low),
                                                                 max(span[1], high))
        started = nonzero & (stamps >= self.t0_ns)
        truth = numpy.full((len(stamps), 4), numpy.nan)
        truth[started] = self.truth(stamps[started])
        known = started & numpy.isfinite(truth).all(axis=1)
        in_order = numpy.zeros(len(stamps), dtype=bool)
        for index, stamp in zip(numpy.flatnonzero(known).tolist(), stamps[known].tolist()):
            reason = self._follow(stamp)
            if reason is None:
                in_order[index] = True
            else:
                self.rejected[reason] += 1
        for reason, count in (('not_finite', ~finite), ('zero_norm', finite & ~nonzero),
                              ('before_start', nonzero & ~started),
                              ('no_truth', started & ~known)):
            self.rejected[reason] += int(count.sum())
        scored = in_order & (stamps >= self.t0_ns + self.skip_ns)
        self.skipped += int((in_order & ~scored).sum())
        if self.offset is None:
            # The alignment estimate: the first scored one, or the first at align_at_ns.
            at = self.skip_ns if self.align_at_ns is None else self.align_at_ns
            candidates = numpy.flatnonzero(in_order & (stamps >= self.t0_ns + at))
            if len(candidates):
                first = candidates[0]
                self.offset = alignment_offset(self.align, truth[first], q[first] / norms[first])
                self.alignment_stamp_ns = int(stamps[first])
        batch = {'stamps': stamps[scored], 'truth': truth[scored], 'given': q[scored],
                 'covariances': None if covariances is None else covariances[scored]}
        for name in ('positions', 'velocities'):
            batch[name] = given_vectors[name][scored] if name in given_vectors else None
        if self.offset is None:
            if scored.any():
                self._held.append(batch)
            return _no_samples()
        if self._held:
            batch = _joined([*self._held, batch])
            self._held = []
        return self._score(batch)

    def _score(self, batch: Dict[str, Optional[Array]]) -> ErrorSamples:
        """Return the errors of accepted, aligned estimates and add them to the statistics."""
        stamps, truth, given = batch['stamps'], batch['truth'], batch['given']
        if not len(stamps):
            return _no_samples()
        # The error does not depend on the estimate's norm (attitude_error), so the estimate is
        # left as it came: an estimate equal to the truth gives exactly zero error.
        estimate = multiply(conjugate(self.offset), given)
        vectors = attitude_error(truth, estimate)
        angles = numpy.linalg.norm(vectors, axis=1)
        tilt, yaw = tilt_and_yaw(truth, estimate)
        values = numpy.full(len(stamps), numpy.nan)
        if batch['covariances'] is not None:
            # The covariance is about the axes of the estimate's own reference frame: the
            # error there is that of the estimate as given against the truth carried into it
            # by the alignment offset (docs/model.md §14).
            frame_errors = to_rotation_vector(multiply(given,
                                                       conjugate(multiply(self.offset, truth))))
            values, reasons = nees(frame_errors, batch['covariances'])
            self.nees_statistics.add(values, reasons)
        self.statistics.add(stamps, angles)
        self.tilt_statistics.add(stamps, tilt)
        self.yaw_statistics.add(stamps, yaw)
        position_errors = velocity_errors = None
        if self.translation_truth is not None and batch['positions'] is not None:
            true_positions, true_velocities = self.translation_truth(stamps)
            body_velocities = (numpy.full((len(stamps), 3), numpy.nan)
                               if batch['velocities'] is None else batch['velocities'])
            position_errors, velocity_errors = translation_errors(
                self.offset, given, batch['positions'], body_velocities, true_positions,
                true_velocities)
            self.position_statistics.add(stamps, position_errors)
            if self.velocity_statistics is None:
                velocity_errors = None
            else:
                self.velocity_statistics.add(stamps, velocity_errors)
        return ErrorSamples(stamps, vectors, angles, tilt, yaw, values, position_errors,
                            velocity_errors, estimate)

    @property
    def unaligned(self) -> int:
        """Return the scored estimates held until the alignment estimate (align_at_ns)."""
        return sum(len(batch['stamps']) for batch in self._held)

    def time_base_mismatch(self) -> Optional[str]:
        """
        Return how far the estimates' stamps are from the truth's time base, or None if near.

        They are far when every estimate with a usable quaternion is stamped before t0, or
        :data:`FAR_AHEAD_NS` or more after it: never the case of estimates stamped on the
        truth's clock, always that of wall-clock stamps against ticks from 0 (or the reverse).
        """
        if self._stamp_span is None:
            return None
        first, last = self._stamp_span
        if last < self.t0_ns:
            return (f'the estimate stamps end {ns_to_seconds(self.t0_ns - last):.6g} s before '
                    f"the truth's t0 ({self.t0_ns} ns)")
        if first - self.t0_ns >= FAR_AHEAD_NS:
            return (f'the estimate stamps start {ns_to_seconds(first - self.t0_ns):.6g} s after '
                    f"the truth's t0 ({self.t0_ns} ns), none within "
                    f'{ns_to_seconds(FAR_AHEAD_NS):g} s of it')
        return None

    def _follow(self, stamp_ns: int) -> Optional[str]:
        """Return why ``stamp_ns`` cannot follow the accepted stamps, or None: it is accepted."""
        last = self._last_stamp_ns
        if last is not None and stamp_ns <= last:
            return 'duplicate' if stamp_ns == last else 'backwards'
        if stamp_ns - (self.t0_ns if last is None else last) > self.horizon_ns:
            continues = (self._jump_stamp_ns is not None
                         and 0 < stamp_ns - self._jump_stamp_ns <= self.horizon_ns)
            self._jump_length = self._jump_length + 1 if continues else 1
            self._jump_stamp_ns = stamp_ns
            if self._jump_length < JUMP_CONFIRMATIONS:
                return 'beyond_horizon'
        self._last_stamp_ns = stamp_ns
        self._jump_stamp_ns, self._jump_length = None, 0
        return None

    def summary(self) -> Dict[str, object]:
        """
        Return the statistics, the rejection counts and the alignment (JSON-ready).

        The total error angle's statistics are at the top level; ``tilt`` and ``yaw`` hold
        those of the split (None before the first sample), ``nees`` those of the NEES (None
        while no estimate carried a covariance). With a translation truth, ``position`` holds
        those of the position error's norm (m) with its ``horizontal`` and ``vertical`` parts,
        and, when velocities are scored, ``velocity`` those of the velocity error's (m/s).
        With a truth frame, ``truth_frame`` says which frame was scored. The alignment
        offset ``alignment_offset_rad`` is always a rotation vector, rad, of the offset removed
        (yaw: (0, 0, psi)), and with an alignment ``alignment_stamp_ns`` is the stamp of the
        estimate it was taken from; with a warm-up or ``align_at_ns``, ``skipped`` and
        ``unaligned`` count the estimates not scored (they add up with ``count`` and
        ``rejected_total``).
        """
        offset = None if self.offset is None else to_rotation_vector(self.offset).tolist()
        result = {**self.statistics.summary(), 'tilt': self.tilt_statistics.split_summary(),
                  'yaw': self.yaw_statistics.split_summary(),
                  'nees': self.nees_statistics.summary(), 't0_ns': self.t0_ns,
                  'rejected': dict(self.rejected), 'rejected_total': sum(self.rejected.values()),
                  'align': self.align, 'alignment_offset_rad': offset,
                  'horizon_ns': self.horizon_ns}
        if self.skip_ns or self.align_at_ns is not None:  # keys only these options add
            result.update({'skip_ns': self.skip_ns, 'align_at_ns': self.align_at_ns,
                           'skipped': self.skipped, 'unaligned': self.unaligned})
        if self.align != 'none':
            result['alignment_stamp_ns'] = self.alignment_stamp_ns
        if self.truth_frame is not None:  # only where the IMU and body truths differ
            result['truth_frame'] = dict(self.truth_frame)
        if self.position_statistics is not None:  # keys that attitude-only outputs never had
            result['position'] = self.position_statistics.summary()
        if self.velocity_statistics is not None:
            result['velocity'] = self.velocity_statistics.summary()
        return result


def _no_samples() -> ErrorSamples:
    """Return the errors of no estimate."""
    empty = numpy.zeros(0)
    return ErrorSamples(numpy.zeros(0, dtype=numpy.int64), numpy.zeros((0, 3)), empty, empty,
                        empty, empty, estimates=numpy.zeros((0, 4)))


def _joined(batches: List[Dict[str, Optional[Array]]]) -> Dict[str, Optional[Array]]:
    """Return batches of scored estimates as one; a part some lack is filled as not given."""
    lengths = [len(batch['stamps']) for batch in batches]
    fills = {'covariances': lambda n: numpy.broadcast_to(COVARIANCE_NOT_PROVIDED, (n, 3, 3)),
             'positions': lambda n: numpy.full((n, 3), numpy.nan),
             'velocities': lambda n: numpy.full((n, 3), numpy.nan)}
    joined: Dict[str, Optional[Array]] = {}
    for name in batches[0]:
        parts = [batch[name] for batch in batches]
        if all(part is None for part in parts):
            joined[name] = None
            continue
        joined[name] = numpy.concatenate([fills[name](n) if part is None else part
                                          for part, n in zip(parts, lengths)])
    return joined


def _without_overflow(q: Array) -> Array:
    """
    Return finite quaternions with any row whose norm could overflow scaled by a power of two.

    The scaling is exact and the error does not depend on the norm; other rows are untouched.

    :param q: finite quaternions, (N, 4).
    """
    largest = numpy.max(numpy.abs(q), axis=1)
    large = largest >= LARGE_COMPONENT
    if not large.any():
        return q
    scaled = q.copy()
    scaled[large] = numpy.ldexp(q[large], -numpy.frexp(largest[large])[1][:, None])
    return scaled


def summary_lines(summary: Dict[str, object]) -> Tuple[str, ...]:
    """
    Return a short human-readable form of :meth:`ErrorTracker.summary`, angles in degrees.

    :param summary: the summary, with ``lost`` (messages that never arrived) if known.
    """
    rejected = ', '.join(f'{count} {reason}' for reason, count in summary['rejected'].items()
                         if count)
    lost = summary.get('lost')  # only a live monitor knows what never reached it
    t0 = summary['t0_ns']
    warm_up = ''
    if 'skipped' in summary:  # with a warm-up or a later alignment
        warm_up = (f', {summary["skipped"]} skipped (warm-up, before t = '
                   f'{ns_to_seconds(summary["skip_ns"]):g} s)')
        if summary['unaligned']:
            warm_up += (f', {summary["unaligned"]} unaligned (no estimate at or after t = '
                        f'{ns_to_seconds(summary["align_at_ns"]):g} s to align with yet)')
    lines = [f'samples: {summary["count"]} used, {summary["rejected_total"]} rejected'
             + (f' ({rejected})' if rejected else '') + warm_up
             + (f', {lost} lost' if lost else '')]
    offset = summary['alignment_offset_rad']
    if summary['align'] != 'none' and offset is not None and t0 is not None:
        stamp = summary.get('alignment_stamp_ns')
        when = '' if stamp is None else f' at t = {ns_to_seconds(stamp - t0):.6g} s'
        lines.append(f'alignment offset ({summary["align"]}{when}): rotation vector '
                     f'({", ".join(f"{value:.6g}" for value in offset)}) rad')
    frame = summary.get('truth_frame')
    if frame is not None:
        lines.append(f'truth frame: {frame["frame"]} ({frame["frame_id"]}: '
                     + FRAME_TRUTHS[frame['frame']] + f'; truth_frame {frame["requested"]})')
    if summary['count']:
        drift = summary['drift_rate_rad_per_s']
        for name, part, largest in (('error angle', summary, 'max'),
                                    ('tilt', summary['tilt'], 'max'),
                                    ('yaw', summary['yaw'], 'max |yaw|')):
            lines.append(
                f'{name}: RMS {math.degrees(part["rms_rad"]):.6g} deg, {largest} '
                f'{math.degrees(part["max_rad"]):.6g} deg at t = '
                f'{ns_to_seconds(part["max_stamp_ns"] - t0):.6g} s, final '
                f'{math.degrees(part["final_rad"]):.6g} deg')
        lines.append('drift rate: ' + ('n/a (one stamp)' if drift is None else
                                       f'{math.degrees(drift) * 3600.0:.6g} deg/h'))
    if summary.get('nees') is not None:
        lines.append(_nees_line(summary['nees']))
    for name, key, unit in (('position error', 'position', 'm'),
                            ('velocity error', 'velocity', 'm_per_s')):
        if key in summary:
            lines.extend(_translation_lines(name, summary[key], unit, summary['t0_ns']))
    return tuple(lines)


def _translation_lines(name: str, part: Dict[str, object], unit: str,
                       t0_ns: Optional[int]) -> List[str]:
    """Return the lines of a position or velocity error summary, with its split if any."""
    shown = unit.replace('_per_', '/')
    skipped = f' ({part["not_finite"]} not finite, not scored)' if part['not_finite'] else ''
    if not part['count']:
        return [f'{name}: no estimate scored' + skipped]

    def statistics(label: str, values: Dict[str, object], largest: str) -> str:
        when = ('' if t0_ns is None else
                f' at t = {ns_to_seconds(values["max_stamp_ns"] - t0_ns):.6g} s')
        return (f'{label}: RMS {values[f"rms_{unit}"]:.6g} {shown}, {largest} '
                f'{values[f"max_{unit}"]:.6g} {shown}{when}, final '
                f'{values[f"final_{unit}"]:.6g} {shown}')
    lines = [statistics(name, part, 'max') + skipped]
    if 'horizontal' in part:
        lines.append(statistics(f'{name}, horizontal', part['horizontal'], 'max'))
        lines.append(statistics(f'{name}, vertical (up)', part['vertical'], 'max |vertical|'))
    return lines


def _nees_line(nees: Dict[str, object]) -> str:
    """Return the line of a NEES summary: count, mean against its bounds, verdict, exclusions."""
    excluded = ', '.join(f'{count} {reason}' for reason, count in nees['excluded'].items()
                         if count)
    tail = f'; {nees["excluded_total"]} excluded ({excluded})' if excluded else ''
    if not nees['count']:
        return 'NEES: no estimate with a usable covariance' + tail
    low, high = nees['mean_bounds']
    sample_low, sample_high = nees['sample_bounds']
    level = f'{100.0 * nees["confidence"]:g} %'
    return (f'NEES: {nees["count"]} samples, mean {nees["mean"]:.4g} '
            f'({level} bounds [{low:.4g}, {high:.4g}]): {nees["verdict"]}; '
            f'{100.0 * nees["fraction_inside"]:.4g} % of samples within '
            f'[{sample_low:.4g}, {sample_high:.4g}]' + tail)
