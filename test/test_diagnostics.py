"""
The levels, messages and values of /diagnostics, from plain numbers, and their message.

Every combination of the conditions that set a level is tried against the rules as
docs/nodes.md and docs/evaluation.md state them; then the numbers in the values and the
message's advice are checked one by one.
"""

import itertools

from diagnostic_msgs.msg import DiagnosticStatus
import pytest
from quat_ref_node.core.diagnostics import (ERROR, gyro_statuses, GyroSettings, GyroSnapshot,
                                            monitor_status, MonitorSettings, MonitorSnapshot, OK,
                                            PHASES, WARN)
from quat_ref_node.core.scoring.tracker import REJECTIONS
from quat_ref_node.formats.ros_conversion import diagnostic_array

S = 1_000_000_000
#: 1 kHz in wall mode: late above 0.5 ms.
GYRO = GyroSettings('virtual_gyro', 'imu_link', 'wall', 1_000_000, 500_000)
MONITOR = MonitorSettings('truth_monitor', '/ekf/pose', horizon_s=60.0,
                          reasons=tuple(REJECTIONS))


def gyro_run(phase='running', late=0, behind_ns=0, held_now_s=0.0, settings=GYRO):
    """Return the pacing and delivery statuses of one second with 1000 ticks, ``late`` late."""
    before = GyroSnapshot(10 * S, 'running', ticks=5000, paced=5000, late=7, p99_ns=300_000,
                          max_ns=2_000_000, subscribers=2)
    now = GyroSnapshot(11 * S, phase, ticks=6000, paced=6000, late=7 + late, p99_ns=400_000,
                       max_ns=3_000_000, behind_ns=behind_ns, held_back_now_s=held_now_s,
                       held_back=4, held_back_s=1.25, subscribers=2)
    return gyro_statuses(settings, now, before)


@pytest.mark.parametrize('phase, late, behind_ns, held_now_s', list(itertools.product(
    PHASES, [0, 10, 11, 1000], [0, S, S + 1, 30 * S], [0.0, 0.001, 5.0, 5.001])))
def test_every_combination_of_the_gyro_conditions_gets_its_level(
        phase, late, behind_ns, held_now_s):
    """Pacing: ERROR > 1 s behind unless held back, WARN > 1 % late; delivery: ERROR > 5 s."""
    pacing, delivery = gyro_run(phase, late, behind_ns, held_now_s)
    running = phase == 'running'
    if running and held_now_s == 0.0 and behind_ns > S:
        assert pacing.level == ERROR
    elif running and late > 10:  # more than 1 % of the 1000 ticks of the second
        assert pacing.level == WARN
    else:
        assert pacing.level == OK
    assert delivery.level == (ERROR if held_now_s > 5.0 else OK)
    assert pacing.name == 'virtual_gyro: pacing' and delivery.name == 'virtual_gyro: delivery'
    assert pacing.hardware_id == delivery.hardware_id == 'imu_link'
    assert all(isinstance(k, str) and isinstance(v, str) for k, v in pacing.values)
    assert all(isinstance(k, str) and isinstance(v, str) for k, v in delivery.values)


def test_pacing_values_are_the_counters_of_the_run_and_of_the_last_second():
    """Totals, the last second's differences and the lateness figures, in their units."""
    pacing, delivery = gyro_run(late=25, behind_ns=250_000_000)
    assert pacing.value('phase') == 'running' and pacing.value('clock mode') == 'wall'
    assert pacing.value('ticks published') == '6000'
    assert pacing.value('ticks/s (last 1 s)') == '1000.0'
    assert pacing.value('late ticks') == '32'
    assert pacing.value('late ticks (last 1 s)') == '25'
    assert pacing.value('late % (last 1 s)') == '2.50'
    assert pacing.value('late threshold, ms') == '0.500'
    assert pacing.value('lateness p99, ms') == '0.400'
    assert pacing.value('lateness max, ms') == '3.000'
    assert pacing.value('behind schedule, s') == '0.250'
    assert pacing.message.startswith('25 of the last 1000 ticks (2.5 %) were late (more than '
                                     '0.500 ms after their deadline)')
    assert 'publishing 1000 ticks/s' in pacing.message
    assert dict(delivery.values) == {
        'subscriptions on imu/data_raw': '2', 'backpressure': 'false', 'held back': '4',
        'held back, s': '1.250', 'held back now, s': '0.000'}
    assert delivery.message == ('2 subscription(s) on imu/data_raw; held back 4 time(s), '
                                '1.250 s, for slow reliable subscribers')


def test_the_messages_say_what_to_do():
    """Each non-OK message names the cause and the setting or action that helps."""
    behind, _ = gyro_run(behind_ns=3 * S)
    assert behind.message.startswith('3.0 s behind schedule: this machine cannot publish a '
                                     'tick every 0.001 s; raise dt, or give the node a free')
    sim = GyroSettings('virtual_gyro', 'imu_link', 'sim', 1_000_000, 50_000, backpressure=True)
    behind_sim, _ = gyro_run(behind_ns=3 * S, settings=sim)
    assert 'every 0.001 s at this rate_multiplier; raise dt or lower rate_multiplier' in (
        behind_sim.message)
    held, stalled = gyro_run(held_now_s=7.25)
    assert held.level == OK and held.message == ('held back by slow reliable subscribers (see '
                                                 'delivery)')
    assert stalled.message.startswith('held back for 7.2 s: a reliable subscriber '
                                      'acknowledges nothing')
    assert 'set backpressure false' in stalled.message


def test_waiting_and_ended_runs_are_ok_and_say_so():
    """Before tick 0 (waiting for subscribers or starting) and after the last tick: OK."""
    waiting = GyroSettings('gyro2', 'imu', 'wall', 10_000_000, 1_000_000,
                           wait_for_subscribers=3)
    start = GyroSnapshot(0)
    pacing, _ = gyro_statuses(waiting, GyroSnapshot(S), start)
    assert pacing.level == OK and pacing.name == 'gyro2: pacing'
    assert pacing.message == ('waiting for 3 subscribing node(s) before tick 0 '
                              '(wait_for_subscribers)')
    assert pacing.value('ticks/s (last 1 s)') == '0.0'
    pacing, _ = gyro_statuses(GYRO, GyroSnapshot(S), start)
    assert pacing.message == 'starting'
    ended, _ = gyro_run('ended', late=1000, behind_ns=30 * S)
    assert ended.level == OK and ended.message == 'finished: 6000 ticks published'


def test_a_long_wait_for_the_clock_is_a_warning_that_says_what_is_missing():
    """Tick 0 waiting for a first /clock message: WARN with the node's words, then OK again."""
    ros = GyroSettings('gyro', 'imu', 'ros', 10_000_000, 1_000_000, wait_for_subscribers=1)
    missing = 'no publisher on /clock yet'
    pacing, delivery = gyro_statuses(ros, GyroSnapshot(S, clock_wait=missing), GyroSnapshot(0))
    assert pacing.level == WARN and pacing.message == missing
    assert delivery.level == OK
    running = GyroSnapshot(2 * S, 'running', ticks=100, clock_wait=missing)
    pacing, _ = gyro_statuses(ros, running, GyroSnapshot(S))
    assert pacing.level == OK and missing not in pacing.message


def test_unpaced_ticks_are_never_late():
    """rate_multiplier 0: no tick has a deadline, so none is late and the run is OK."""
    before = GyroSnapshot(S, 'running', ticks=10)
    now = GyroSnapshot(3 * S, 'running', ticks=130_010)
    pacing, _ = gyro_statuses(GYRO, now, before)
    assert pacing.level == OK and pacing.message == 'publishing 65000 ticks/s'
    assert pacing.value('late % (last 2 s)') == '0.00'


def monitor_run(settings=MONITOR, model=True, rejected_now=None, lost_now=3, error_rad=0.01,
                silent_s=0.02, mismatch=None, lost_before=3):
    """Return the monitor's status after a second with 100 estimates used."""
    before = MonitorSnapshot(20 * S, True, used=400, rejected={'backwards': 2}, lost=lost_before)
    now = MonitorSnapshot(21 * S, model, used=500,
                          rejected=rejected_now or {'backwards': 2}, lost=lost_now,
                          waiting=0 if model else 17, error_rad=error_rad, rms_rad=0.005,
                          max_rad=0.02, silent_s=silent_s, type_mismatch=mismatch)
    return monitor_status(settings, 'imu_link', now, before)


@pytest.mark.parametrize('mismatch, silent_s, above, model, rejected, lost', list(
    itertools.product([None, 'wrong type'], [59.9, 60.0, 60.1], [False, True], [True, False],
                      [False, True], [False, True])))
def test_every_combination_of_the_monitor_conditions_gets_its_level(
        mismatch, silent_s, above, model, rejected, lost):
    """ERROR: mismatch, silence > horizon, error > threshold; WARN: no model, rejected, lost."""
    settings = MonitorSettings('truth_monitor', '/ekf/pose', 60.0, threshold_deg=1.0,
                               reasons=tuple(REJECTIONS))
    status = monitor_run(settings, model=model, silent_s=silent_s,
                         error_rad=0.0175 if above else 0.0174,  # 1 deg = 0.017453 rad
                         rejected_now={'backwards': 2, 'not_finite': 3 if rejected else 0},
                         lost_now=5 if lost else 3, mismatch=mismatch)
    if mismatch or silent_s > 60.0 or above:
        assert status.level == ERROR
    elif not model or rejected or lost:
        assert status.level == WARN
    else:
        assert status.level == OK
    assert status.name == 'truth_monitor: estimate' and status.hardware_id == 'imu_link'


def test_monitor_values_list_every_reason_and_the_errors_in_degrees():
    """Counts by reason (all of them), losses, the error angles in deg, the silence."""
    status = monitor_run(rejected_now={'backwards': 2, 'duplicate': 4}, error_rad=0.5,
                         silent_s=1.5)
    values = dict(status.values)
    assert [key for key in values if key.startswith('rejected: ')] == [
        f'rejected: {reason}' for reason in REJECTIONS]
    assert values['rejected'] == '6' and values['rejected: duplicate'] == '4'
    assert values['rejected: backwards'] == '2' and values['rejected: no_truth'] == '0'
    assert values['used'] == '500' and values['used (last 1 s)'] == '100'
    assert values['lost'] == '3' and values['model'] == 'true'
    assert values['error angle, deg'] == '28.6479'  # 0.5 rad
    assert values['RMS error angle, deg'] == '0.286479'
    assert values['max error angle, deg'] == '1.14592'
    assert values['since the last estimate, s'] == '1.500'
    assert values['threshold, deg'] == 'none' and values['estimate topic'] == '/ekf/pose'
    assert status.level == WARN
    assert status.message.startswith('4 estimate(s) rejected in the last 1 s (4 duplicate)')


def test_the_monitor_messages_say_what_to_do():
    """Silence, rejections, losses, no model and the threshold: each message says what next."""
    silent = monitor_run(silent_s=61.0, mismatch='set -p estimate_type:=pose_stamped')
    assert silent.message.startswith('set -p estimate_type:=pose_stamped; no estimate on '
                                     '/ekf/pose for 61 s (more than the horizon, 60 s): is the '
                                     'estimator running and publishing there?')
    lost = monitor_run(lost_now=10)
    assert lost.message.startswith('7 estimate(s) lost in the last 1 s (publication sequence '
                                   'gaps): raise qos_depth')
    no_model = monitor_run(model=False)
    assert no_model.message.startswith('no model description on quat_ref/model yet, 17 '
                                       'estimate(s) waiting: is virtual_gyro running?')
    thresholded = monitor_run(MonitorSettings('m', '/e', 60.0, threshold_deg=0.5),
                              error_rad=0.01)
    assert thresholded.level == ERROR
    assert thresholded.message.startswith('error 0.572958 deg is above threshold_deg 0.5')
    assert thresholded.value('threshold, deg') == '0.5'
    healthy = monitor_run()
    assert healthy.level == OK
    assert healthy.message == ('100 estimate(s) scored in the last 1 s; error 0.572958 deg, '
                               'RMS 0.286479 deg')


def test_before_any_estimate_and_after_a_restart_of_the_statistics():
    """No estimate yet: OK until the horizon; totals that go down (a new model) are no rates."""
    start = MonitorSnapshot(0)
    waiting = monitor_status(MONITOR, '', MonitorSnapshot(S, True, silent_s=1.0), start)
    assert waiting.level == OK and waiting.message == 'waiting for estimates on /ekf/pose'
    assert waiting.value('error angle, deg') == 'none'
    restarted = monitor_status(MONITOR, 'imu_link', MonitorSnapshot(
        2 * S, True, used=3, rejected={'backwards': 0}, lost=0, error_rad=0.0, rms_rad=0.0,
        max_rad=0.0), MonitorSnapshot(S, True, used=900, rejected={'backwards': 5}, lost=4))
    assert restarted.level == OK and restarted.value('used (last 1 s)') == '0'
    unknown = monitor_run(lost_now=None)
    assert unknown.level == OK and unknown.value('lost') == 'unknown'


def test_a_status_becomes_a_diagnostic_array_message():
    """diagnostic_array: the header stamp from integer ns, each status field, level as a byte."""
    statuses = gyro_run(behind_ns=3 * S)
    message = diagnostic_array(1_700_000_000_123_456_789, statuses)
    stamp = message.header.stamp
    assert (stamp.sec, stamp.nanosec) == (1_700_000_000, 123_456_789)
    assert [status.level for status in message.status] == [DiagnosticStatus.ERROR,
                                                           DiagnosticStatus.OK]
    for sent, status in zip(message.status, statuses):
        assert (sent.name, sent.message, sent.hardware_id) == (status.name, status.message,
                                                               status.hardware_id)
        assert [(pair.key, pair.value) for pair in sent.values] == list(status.values)
