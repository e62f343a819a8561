"""
What the nodes report on ``/diagnostics``, from plain numbers: levels, messages, key/values.

Once a second each node reads its counters into a snapshot; the functions here compare it with
the snapshot of a period before and decide the level (OK, WARN, ERROR), a message that says
what to do about it, and the values, as strings. No ROS here, so the rules are tested without
it; :func:`quat_ref_node.formats.ros_conversion.diagnostic_array` makes the message.

- ``NODE: pacing`` (virtual_gyro): WARN when more than :data:`LATE_WARN_FRACTION` of the ticks
  of the last period were late, and while tick 0 waits long for a clock (``clock_mode ros``
  with ``use_sim_time`` and no ``/clock`` message yet); ERROR when the next tick is overdue by
  more than :data:`BEHIND_ERROR_S` (the machine cannot keep up).
- ``NODE: delivery`` (virtual_gyro): ERROR when reliable subscribers have held the publisher
  back for more than :data:`HELD_BACK_ERROR_S` without a break (a stalled subscriber, with
  backpressure).
- ``NODE: estimate`` (truth_monitor): ERROR when no estimate arrived for longer than the
  horizon, when the estimate topic has another type, or when the error exceeds the threshold;
  WARN while no model description has arrived, and when estimates were rejected or lost in
  the last period.
"""

from dataclasses import dataclass, field
import math
from typing import List, Mapping, Optional, Sequence, Tuple

from .algebra.timebase import ns_to_seconds

#: The levels of diagnostic_msgs/DiagnosticStatus.
OK, WARN, ERROR = 0, 1, 2
#: Seconds between two diagnostics, on the steady clock.
PERIOD_S = 1.0
#: virtual_gyro: WARN when more than this share of the last period's ticks were late.
LATE_WARN_FRACTION = 0.01
#: virtual_gyro: ERROR when the next tick is overdue by more than this, s.
BEHIND_ERROR_S = 1.0
#: virtual_gyro: ERROR when a tick has waited longer than this for reliable subscribers, s.
HELD_BACK_ERROR_S = 5.0
#: The phases of a virtual_gyro run.
PHASES = ('waiting', 'running', 'ended')


@dataclass(frozen=True)
class Status:
    """
    One diagnostic status, as diagnostic_msgs/DiagnosticStatus carries it.

    :param level: :data:`OK`, :data:`WARN` or :data:`ERROR`.
    :param name: ``'node: part'``.
    :param message: what is the matter, and what to do about it.
    :param hardware_id: the frame the node's messages are about.
    :param values: ``(key, value)`` pairs, both strings.
    """

    level: int
    name: str
    message: str
    hardware_id: str
    values: Tuple[Tuple[str, str], ...]

    def value(self, key: str) -> str:
        """
        Return the value of ``key``.

        :param key: one of the keys of :attr:`values`.
        :raises KeyError: if there is none.
        """
        for name, value in self.values:
            if name == key:
                return value
        raise KeyError(key)


def _worst(findings: Sequence[Tuple[int, str]]) -> Tuple[int, str]:
    # The highest level, and its findings' messages (the lower ones' after them).
    level = max(found for found, _ in findings)
    ordered = sorted(findings, key=lambda finding: -finding[0])
    return level, '; '.join(message for _, message in ordered if message)


def _ms(nanoseconds: int) -> str:
    return f'{nanoseconds / 1e6:.3f}'


@dataclass(frozen=True)
class GyroSnapshot:
    """
    virtual_gyro's counters at one instant; totals since the start unless said otherwise.

    :param steady_ns: when they were read, steady clock, ns.
    :param phase: one of :data:`PHASES`: before tick 0, publishing, after the last tick.
    :param ticks: ticks published after tick 0.
    :param paced: ticks that had a deadline (all of them but with rate_multiplier 0).
    :param late: of those, the ones published later than the tolerance after it.
    :param p99_ns: the lateness below which 99 % of the paced ticks fall, ns.
    :param max_ns: the largest lateness, ns.
    :param behind_ns: how long the next tick has been due, ns; 0 when it is not due yet or the
        ticks are unpaced.
    :param held_back_now_s: how long the tick being published has waited for reliable
        subscribers, s; 0 when it is not waiting.
    :param held_back: how many ticks had to wait for reliable subscribers.
    :param held_back_s: how long they waited in all, s (the one waiting now excluded).
    :param subscribers: the subscriptions matched on imu/data_raw.
    :param clock_wait: what tick 0 has long waited for instead of a clock reading (no message on
        /clock yet, and from whom), in words; '' when it does not.
    """

    steady_ns: int
    phase: str = 'waiting'
    ticks: int = 0
    paced: int = 0
    late: int = 0
    p99_ns: int = 0
    max_ns: int = 0
    behind_ns: int = 0
    held_back_now_s: float = 0.0
    held_back: int = 0
    held_back_s: float = 0.0
    subscribers: int = 0
    clock_wait: str = ''


@dataclass(frozen=True)
class GyroSettings:
    """
    What virtual_gyro's diagnostics need to know of its configuration.

    :param node_name: the node's name, the prefix of the statuses' names.
    :param frame_id: the IMU frame, the statuses' hardware id.
    :param clock_mode: ``'wall'`` or ``'sim'``.
    :param dt_ns: the tick length, ns.
    :param tolerance_ns: the lateness above which a tick counts as late, ns.
    :param backpressure: reliable subscribers can hold the ticks back (sim mode).
    :param wait_for_subscribers: the subscribing nodes awaited before tick 0.
    """

    node_name: str
    frame_id: str
    clock_mode: str
    dt_ns: int
    tolerance_ns: int
    backpressure: bool = False
    wait_for_subscribers: int = 0


def gyro_statuses(settings: GyroSettings, now: GyroSnapshot,
                  before: GyroSnapshot) -> Tuple[Status, Status]:
    """
    Return virtual_gyro's pacing and delivery statuses for the period from ``before`` to ``now``.

    :param settings: the node's name, frame and pacing.
    :param now: the counters now.
    :param before: the counters one period earlier (or at the start).
    """
    return _pacing(settings, now, before), _delivery(settings, now)


def _pacing(settings: GyroSettings, now: GyroSnapshot, before: GyroSnapshot) -> Status:
    period_s = max(ns_to_seconds(now.steady_ns - before.steady_ns), 1e-9)
    ticks = now.ticks - before.ticks
    paced = now.paced - before.paced
    late = now.late - before.late
    late_share = late / paced if paced else 0.0
    behind_s = ns_to_seconds(now.behind_ns)
    findings = [(OK, '')]
    if now.phase == 'waiting' and now.clock_wait:  # after the wait for subscribers
        findings.append((WARN, now.clock_wait))
    elif now.phase == 'waiting':
        findings.append((OK, f'waiting for {settings.wait_for_subscribers} subscribing node(s) '
                         'before tick 0 (wait_for_subscribers)'
                         if settings.wait_for_subscribers else 'starting'))
    elif now.phase == 'ended':
        findings.append((OK, f'finished: {now.ticks} ticks published'))
    elif now.held_back_now_s > 0.0:
        findings.append((OK, 'held back by slow reliable subscribers (see delivery)'))
    elif behind_s > BEHIND_ERROR_S:
        findings.append((ERROR, f'{behind_s:.1f} s behind schedule: this machine cannot publish '
                         f'a tick every {ns_to_seconds(settings.dt_ns):g} s'
                         + (' at this rate_multiplier' if settings.clock_mode == 'sim' else '')
                         + '; raise dt' + (' or lower rate_multiplier'
                                           if settings.clock_mode == 'sim' else '')
                         + ', or give the node a free CPU core'))
    else:
        findings.append((OK, f'publishing {ticks / period_s:.0f} ticks/s'))
    if now.phase == 'running' and late_share > LATE_WARN_FRACTION:
        findings.append((WARN, f'{late} of the last {paced} ticks ({100 * late_share:.1f} %) '
                         f'were late (more than {_ms(settings.tolerance_ns)} ms after their '
                         'deadline): the machine is busy; give the node a free CPU core or '
                         'raise dt'))
    level, message = _worst(findings)
    values = (('phase', now.phase), ('clock mode', settings.clock_mode),
              ('ticks published', str(now.ticks)),
              (f'ticks/s (last {period_s:.0f} s)', f'{ticks / period_s:.1f}'),
              ('late ticks', str(now.late)),
              (f'late ticks (last {period_s:.0f} s)', str(late)),
              (f'late % (last {period_s:.0f} s)', f'{100 * late_share:.2f}'),
              ('late threshold, ms', _ms(settings.tolerance_ns)),
              ('lateness p99, ms', _ms(now.p99_ns)), ('lateness max, ms', _ms(now.max_ns)),
              ('behind schedule, s', f'{behind_s:.3f}'))
    return Status(level, f'{settings.node_name}: pacing', message, settings.frame_id, values)


def _delivery(settings: GyroSettings, now: GyroSnapshot) -> Status:
    if now.held_back_now_s > HELD_BACK_ERROR_S:
        level, message = ERROR, (
            f'held back for {now.held_back_now_s:.1f} s: a reliable subscriber acknowledges '
            'nothing (stalled, or gone without unsubscribing?); the run waits for it '
            '(backpressure): stop or fix that subscriber, or set backpressure false')
    else:
        level, message = OK, f'{now.subscribers} subscription(s) on imu/data_raw'
        if now.held_back:
            message += (f'; held back {now.held_back} time(s), {now.held_back_s:.3f} s, for '
                        'slow reliable subscribers')
    values = (('subscriptions on imu/data_raw', str(now.subscribers)),
              ('backpressure', str(settings.backpressure).lower()),
              ('held back', str(now.held_back)), ('held back, s', f'{now.held_back_s:.3f}'),
              ('held back now, s', f'{now.held_back_now_s:.3f}'))
    return Status(level, f'{settings.node_name}: delivery', message, settings.frame_id, values)


@dataclass(frozen=True)
class MonitorSnapshot:
    """
    truth_monitor's counters at one instant; totals since the start unless said otherwise.

    :param steady_ns: when they were read, steady clock, ns.
    :param model: whether a model description has arrived.
    :param used: estimates scored against the truth.
    :param rejected: estimates rejected, by reason.
    :param lost: estimates that never arrived (sequence gaps), or None if unknown.
    :param waiting: estimates held until the model arrives.
    :param error_rad: the error angle of the last estimate scored, rad, or None.
    :param rms_rad: the RMS error angle, rad, or None.
    :param max_rad: the largest error angle, rad, or None.
    :param silent_s: time since the last estimate arrived (since the start if none has), s.
    :param type_mismatch: why estimates of the topic's type cannot be used, or None.
    :param time_base: how far the estimate stamps are off the truth's time base, or None.
    """

    steady_ns: int
    model: bool = False
    used: int = 0
    rejected: Mapping[str, int] = field(default_factory=dict)
    lost: Optional[int] = 0
    waiting: int = 0
    error_rad: Optional[float] = None
    rms_rad: Optional[float] = None
    max_rad: Optional[float] = None
    silent_s: float = 0.0
    type_mismatch: Optional[str] = None
    time_base: Optional[str] = None


@dataclass(frozen=True)
class MonitorSettings:
    """
    What truth_monitor's diagnostics need to know of its configuration.

    :param node_name: the node's name, the prefix of the status's name.
    :param estimate_topic: the estimate topic, fully qualified.
    :param horizon_s: ERROR when no estimate arrived for longer than this, s.
    :param threshold_deg: ERROR when the last estimate's error angle exceeds this, deg; 0 =
        no threshold.
    :param reasons: every rejection reason, in the order the values list them.
    """

    node_name: str
    estimate_topic: str
    horizon_s: float
    threshold_deg: float = 0.0
    reasons: Tuple[str, ...] = ()


def _deg(angle_rad: Optional[float]) -> str:
    return 'none' if angle_rad is None else f'{math.degrees(angle_rad):.6g}'


def monitor_status(settings: MonitorSettings, hardware_id: str, now: MonitorSnapshot,
                   before: MonitorSnapshot) -> Status:
    """
    Return truth_monitor's status for the period from ``before`` to ``now``.

    :param settings: the node's name, topic, horizon and threshold.
    :param hardware_id: the body frame of the model (empty before it arrives).
    :param now: the counters now.
    :param before: the counters one period earlier (or at the start).
    """
    period_s = max(ns_to_seconds(now.steady_ns - before.steady_ns), 1e-9)
    # Differences of totals; a new model restarts the statistics, so a total can go down.
    used = max(0, now.used - before.used)
    rejected = {reason: count - before.rejected.get(reason, 0)
                for reason, count in now.rejected.items()
                if count > before.rejected.get(reason, 0)}
    lost = (now.lost - before.lost if now.lost is not None and before.lost is not None
            else 0)
    findings: List[Tuple[int, str]] = [(OK, '')]
    if now.type_mismatch:
        findings.append((ERROR, now.type_mismatch))
    if now.silent_s > settings.horizon_s:
        findings.append((ERROR, f'no estimate on {settings.estimate_topic} for '
                         f'{now.silent_s:.0f} s (more than the horizon, '
                         f'{settings.horizon_s:g} s): is the estimator running and publishing '
                         'there?'))
    threshold_rad = math.radians(settings.threshold_deg)
    if settings.threshold_deg > 0.0 and now.error_rad is not None and (
            now.error_rad > threshold_rad):
        findings.append((ERROR, f'error {_deg(now.error_rad)} deg is above threshold_deg '
                         f'{settings.threshold_deg:g}'))
    if now.time_base:
        findings.append((WARN, f"{now.time_base}: not the truth's time base (wall-clock "
                         'stamps? use_sim_time:=true on the estimator)'))
    if not now.model:
        findings.append((WARN, f'no model description on quat_ref/model yet, {now.waiting} '
                         'estimate(s) waiting: is virtual_gyro running?'))
    if rejected:
        reasons = ', '.join(f'{count} {reason}' for reason, count in rejected.items())
        findings.append((WARN, f'{sum(rejected.values())} estimate(s) rejected in the last '
                         f'{period_s:.0f} s ({reasons}): see the rejection reasons of '
                         'truth_monitor in docs/evaluation.md'))
    if lost > 0:
        findings.append((WARN, f'{lost} estimate(s) lost in the last {period_s:.0f} s '
                         '(publication sequence gaps): raise qos_depth, or publish and '
                         'subscribe reliable'))
    if now.used == 0:
        findings.append((OK, f'waiting for estimates on {settings.estimate_topic}'))
    else:
        findings.append((OK, f'{used} estimate(s) scored in the last {period_s:.0f} s; error '
                         f'{_deg(now.error_rad)} deg, RMS {_deg(now.rms_rad)} deg'))
    level, message = _worst(findings)
    values = [('estimate topic', settings.estimate_topic), ('model', str(now.model).lower()),
              ('used', str(now.used)), (f'used (last {period_s:.0f} s)', str(used)),
              ('rejected', str(sum(now.rejected.values())))]
    values += [(f'rejected: {reason}', str(now.rejected.get(reason, 0)))
               for reason in settings.reasons]
    values += [('lost', 'unknown' if now.lost is None else str(now.lost)),
               ('waiting for the model', str(now.waiting)),
               ('error angle, deg', _deg(now.error_rad)),
               ('RMS error angle, deg', _deg(now.rms_rad)),
               ('max error angle, deg', _deg(now.max_rad)),
               ('since the last estimate, s', f'{now.silent_s:.3f}'),
               ('threshold, deg', f'{settings.threshold_deg:g}' if settings.threshold_deg
                else 'none')]
    return Status(level, f'{settings.node_name}: estimate', message, hardware_id, tuple(values))
