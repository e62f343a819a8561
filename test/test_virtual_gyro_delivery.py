"""
Delivery of the installed ``virtual_gyro``: every tick reaches a subscriber that exists first.

The node runs as a subprocess; the subscriber lives in this process and is deliberately slow
(each callback sleeps). Each case runs three times in a row: a delivery that fails one run in
five must fail here. Also: a stop by signal publishes whole ticks and counts exactly what went
out, and a burst of signals during clean-up never escapes as a traceback.
"""

import re
import signal

from child_process import child_report
import pytest
from ros_test_domain import domain_id
from virtual_gyro_listener import Listener, spin_until, start_node, take_the_rest, TIMEOUT_S

DOMAIN_ID = domain_id()
SUMMARY = re.compile(r'published (\d+) ticks .*delivery: (.*)$')
#: Waits on a slow subscriber: far more than a healthy run needs.
SLOW_TIMEOUT_S = 240.0


def run_to_end(executor, process, listener: Listener, ticks: int) -> str:
    """
    Spin until the node has exited and the listener has every message; return the summary.

    :param executor: spins the listener.
    :param process: the node.
    :param listener: the subscriber.
    :param ticks: the ticks of the run.
    """
    def complete() -> bool:
        return process.poll() is not None and all(
            listener.count(key) >= ticks + (key != 'imu') for key in listener.messages)
    try:
        spin_until(executor, complete, SLOW_TIMEOUT_S)
        running = process.poll() is None
        if running:
            process.kill()  # to read what it said, in the failure below
        _, stderr = process.communicate(timeout=TIMEOUT_S)
    finally:
        process.kill()
    assert not running, f'still running after {SLOW_TIMEOUT_S} s; ' + child_report(process, stderr)
    assert process.returncode == 0, child_report(process, stderr)
    [summary] = [line for line in stderr.splitlines() if SUMMARY.search(line)]
    return summary


def assert_every_tick(listener: Listener, t0_ns: int, ticks: int, dt_ns: int,
                      summary: str) -> None:
    """
    Assert that each topic listened to holds every tick once, in order, tick 0 and the last too.

    :param listener: the subscriber.
    :param t0_ns: the stamp of tick 0.
    :param ticks: the ticks of the run.
    :param dt_ns: the tick length.
    :param summary: the node's summary line (what it says it delivered), for a failure.
    """
    expected = [t0_ns + n * dt_ns for n in range(ticks + 1)]
    for key in listener.messages:
        assert listener.stamps(key) == expected[key == 'imu':], (
            f'{key}: {listener.count(key)} received; the node: {summary}')


def run_sim(executor, context, namespace: str, multiplier: float, dt: float, ticks: int,
            keys=('clock', 'orientation', 'pose', 'imu'), delay_s: float = 0.0005,
            stall_s: float = 0.0) -> str:
    """
    Run the node in sim mode with a slow subscriber that exists first; return the summary.

    :param executor: spins the subscriber.
    :param context: the rclpy context.
    :param namespace: the run's own namespace.
    :param multiplier: rate_multiplier.
    :param dt: the tick length, s.
    :param ticks: the ticks of the run.
    :param keys: the topics the subscriber takes.
    :param delay_s: how long each of the subscriber's IMU callbacks takes, s.
    :param stall_s: how long the subscriber's first IMU callback takes, s.
    """
    listener = Listener(context, namespace=namespace, depth=0, delay_s=delay_s, keys=keys,
                        stall_s=stall_s)
    executor.add_node(listener)
    process = start_node(DOMAIN_ID, [
        '-p', 'clock_mode:=sim', '-p', f'rate_multiplier:={multiplier!r}', '-p', f'dt:={dt!r}',
        '-p', f'duration:={ticks * dt!r}', '-p', 'wait_for_subscribers:=1',
        '-r', f'__ns:={namespace}'])
    summary = run_to_end(executor, process, listener, ticks)
    assert_every_tick(listener, 0, ticks, round(dt * 1e9), summary)
    assert SUMMARY.search(summary).group(1) == str(ticks)
    assert f'{len(keys)} reliable subscription(s) acknowledged every message' in summary
    return summary


@pytest.mark.parametrize('run', [1, 2, 3])
@pytest.mark.parametrize('multiplier, dt, ticks', [(0.0, 0.01, 3000), (50.0, 0.1, 2000)])
def test_a_slow_reliable_subscriber_receives_every_tick_in_sim_mode(
        executor, context, run, multiplier, dt, ticks):
    """
    Sim mode with backpressure: as fast as possible, and 50 x real time, to a slow consumer.

    Without backpressure 97 % of the ticks were lost at full speed; the first and last ticks
    went missing at 50 x.
    """
    run_sim(executor, context, f'/slow_{int(multiplier)}_{run}', multiplier, dt, ticks)


def test_a_subscriber_slower_than_both_histories_holds_the_node_back(executor, context):
    """
    A subscriber stalled for 10 s: the node fills both histories (about 10000 ticks), then waits.

    The node publishes about 2600 ticks/s here, so it reaches the full histories well within
    the stall, even on a loaded machine.
    """
    summary = run_sim(executor, context, '/held_back', 0.0, 0.01, 14000, keys=('imu',),
                      delay_s=0.0, stall_s=10.0)
    assert 'held back' in summary, summary


@pytest.mark.parametrize('run', [1, 2, 3])
def test_the_last_ticks_reach_a_subscriber_that_takes_them_after_the_node_exits(
        executor, context, run):
    """Wall mode at 200 Hz: the node exits while the slow subscriber is still behind."""
    namespace = f'/tail_{run}'
    listener = Listener(context, namespace=namespace, depth=5000, delay_s=0.004,
                        keys=('orientation', 'pose', 'imu'))
    executor.add_node(listener)
    process = start_node(DOMAIN_ID, [
        '-p', 'dt:=0.005', '-p', 'duration:=1.0', '-p', 'wait_for_subscribers:=1',
        '-r', f'__ns:={namespace}'])
    summary = run_to_end(executor, process, listener, 200)
    assert_every_tick(listener, listener.stamps('orientation')[0], 200, 5_000_000, summary)
    assert '3 reliable subscription(s) acknowledged every message' in summary


@pytest.mark.parametrize('signal_number', [signal.SIGINT, signal.SIGTERM])
def test_a_stop_by_signal_publishes_whole_ticks_and_counts_them_exactly(
        executor, context, signal_number):
    """The summary's count is the number of IMU messages sent, each with its truth."""
    namespace = f'/whole_{int(signal_number)}'
    listener = Listener(context, namespace=namespace, keys=('orientation', 'pose', 'imu'))
    executor.add_node(listener)
    process = start_node(DOMAIN_ID, ['-p', 'dt:=0.002', '-p', 'wait_for_subscribers:=1',
                                     '-r', f'__ns:={namespace}'])
    try:
        assert spin_until(executor, lambda: listener.count('imu') >= 300, SLOW_TIMEOUT_S)
        process.send_signal(signal_number)
        assert spin_until(executor, lambda: process.poll() is not None, SLOW_TIMEOUT_S)
        _, stderr = process.communicate(timeout=TIMEOUT_S)
    finally:
        process.kill()
    assert process.returncode == 0, child_report(process, stderr)
    [summary] = [line for line in stderr.splitlines() if SUMMARY.search(line)]
    ticks = int(SUMMARY.search(summary).group(1))
    take_the_rest(executor, listener)  # each topic's last message may come after the others'
    assert listener.count('imu') == ticks, summary
    assert listener.count('orientation') == listener.count('pose') == ticks + 1
    assert 'acknowledged every message' in summary and 'Traceback' not in stderr


def test_a_burst_of_signals_during_clean_up_never_escapes(executor, context):
    """Twenty SIGINTs at once: exit 0, one summary, no traceback, nothing about rosout."""
    namespace = '/burst'
    listener = Listener(context, namespace=namespace, keys=('imu',))
    executor.add_node(listener)
    process = start_node(DOMAIN_ID, ['-p', 'dt:=0.002', '-p', 'wait_for_subscribers:=1',
                                     '-r', f'__ns:={namespace}'])
    try:
        assert spin_until(executor, lambda: listener.count('imu') >= 50, SLOW_TIMEOUT_S)
        for _ in range(20):
            process.send_signal(signal.SIGINT)
        assert spin_until(executor, lambda: process.poll() is not None, SLOW_TIMEOUT_S)
        _, stderr = process.communicate(timeout=TIMEOUT_S)
    finally:
        process.kill()
    assert process.returncode == 0, child_report(process, stderr)
    assert len([line for line in stderr.splitlines() if SUMMARY.search(line)]) == 1, stderr
    assert 'Traceback' not in stderr and 'KeyboardInterrupt' not in stderr
    assert 'rosout' not in stderr


def test_wait_for_subscribers_counts_a_node_that_takes_only_the_truth(executor, context):
    """A monitor of truth/orientation alone (no imu/data_raw) is waited for, and gets tick 0."""
    namespace = '/truth_only'
    listener = Listener(context, namespace=namespace, keys=('orientation',))
    executor.add_node(listener)
    process = start_node(DOMAIN_ID, ['-p', 'dt:=0.01', '-p', 'duration:=0.5',
                                     '-p', 'wait_for_subscribers:=1', '-r', f'__ns:={namespace}'])
    summary = run_to_end(executor, process, listener, 50)
    assert_every_tick(listener, listener.stamps('orientation')[0], 50, 10_000_000, summary)
    assert '1 reliable subscription(s) acknowledged every message' in summary
