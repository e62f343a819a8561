"""
Timing of the virtual_gyro node at 1 kHz against a naive rclpy timer loop, and sim-mode speed.

In one run, each in its own process, with this process as the subscriber:

1. ``virtual_gyro`` in wall mode at ``--rate`` Hz for ``--seconds`` s: ticks missed (expected
   minus distinct stamps received), duplicates, late ticks and lateness (publish time minus
   deadline, from the node's own summary), receive time minus stamp at the subscriber, and the
   node process's CPU use in % of one core (from /proc, while ticking).
2. A naive loop: ``create_timer(1 / rate)`` whose callback computes one tick with the core and
   publishes it; lateness is the callback time past the latest ideal deadline.
3. ``virtual_gyro`` in sim mode at ``rate_multiplier 0``: ticks per second.

``--busy`` starts a CPU burner pinned to the last core for the wall-clock runs.
Targets (issue 3): 0 missed at 1 kHz with <= 15 % of one core; sim mode >= 5000 ticks/s.

Run: .venv/bin/python bench/node.py [--seconds 20] [--busy]
"""

import argparse
import json
import os
import re
import subprocess
import sys
import time
from typing import Dict, List, Optional

import numpy

#: The bench's ROS domain: ROS_DOMAIN_ID when set, else 48; discovery stays on this machine.
DOMAIN_ID = int(os.environ.get('ROS_DOMAIN_ID') or 48)
VIRTUAL_GYRO = os.path.join(os.path.dirname(sys.executable), 'virtual_gyro')
LATE_NS = 500_000  # the node's late tolerance at 1 kHz: min(dt / 2, 1 ms)
SUMMARY = re.compile(r'published (\d+) ticks .* in ([\d.]+) s \((\d+) ticks/s\)'
                     r'(?:; (\d+) late, lateness p50 ([\d.]+) ms, p99 ([\d.]+) ms, '
                     r'max ([\d.]+) ms)?')


def cpu_seconds(pid: int) -> Optional[float]:
    """
    Return the user + system CPU time of a process so far, s (None once it has ended).

    :param pid: the process.
    """
    try:
        with open(f'/proc/{pid}/stat', encoding='ascii') as stream:
            fields = stream.read().rsplit(')', 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def percentiles_ms(values_ns: List[int]) -> str:
    """
    Return ``p50/p99/max`` of ns values, in ms.

    :param values_ns: the values.
    """
    if not values_ns:
        return '-'
    values = numpy.asarray(values_ns) / 1e6
    return '/'.join(f'{v:.3f}' for v in (*numpy.percentile(values, [50, 99]), values.max()))


class Receiver:
    """Record the stamp and receive time of every Imu message on one topic."""

    def __init__(self, context, topic: str) -> None:
        """
        Subscribe to ``topic``.

        :param context: the rclpy context.
        :param topic: the absolute topic name.
        """
        from quat_ref_node.formats.ros_conversion import ns_from_time
        from rclpy.node import Node
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import Imu

        self.node = Node('bench_receiver', context=context)
        self.stamps: List[int] = []
        self.received: List[int] = []

        def record(message: Imu) -> None:
            self.received.append(time.time_ns())
            self.stamps.append(ns_from_time(message.header.stamp))

        self.node.create_subscription(Imu, topic, record, QoSProfile(
            depth=1000, reliability=ReliabilityPolicy.RELIABLE))


def follow(context, process: subprocess.Popen, receiver: Receiver) -> Dict[str, float]:
    """
    Spin ``receiver`` until ``process`` ends; sample its CPU while messages arrive.

    :param context: the rclpy context.
    :param process: the publishing process.
    :param receiver: the subscriber.
    :returns: ``cpu_percent`` over the ticking time.
    """
    from rclpy.executors import SingleThreadedExecutor

    executor = SingleThreadedExecutor(context=context)
    executor.add_node(receiver.node)
    first = last = None
    count = 0
    while process.poll() is None:
        executor.spin_once(timeout_sec=0.05)
        cpu = cpu_seconds(process.pid)
        if len(receiver.stamps) > count and cpu is not None:
            # From the first to the last message: start-up and the final ack wait excluded.
            count = len(receiver.stamps)
            last = (time.monotonic(), cpu)
            first = first or last
    end = time.monotonic() + 1.0
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.05)
    executor.remove_node(receiver.node)
    receiver.node.destroy_node()
    if first is None or last is None or last[0] <= first[0]:
        return {'cpu_percent': float('nan')}
    return {'cpu_percent': 100.0 * (last[1] - first[1]) / (last[0] - first[0])}


def environment() -> Dict[str, str]:
    """Return the environment of the child processes: this bench's own ROS domain."""
    return dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN_ID), PYTHONUNBUFFERED='1',
                ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')


def run_node(context, rate: float, seconds: float) -> Dict[str, object]:
    """
    Run virtual_gyro in wall mode and measure it from another process.

    :param context: the rclpy context.
    :param rate: ticks per second.
    :param seconds: the run's length.
    """
    receiver = Receiver(context, '/bench_node/imu/data_raw')
    process = subprocess.Popen(
        [VIRTUAL_GYRO, '--ros-args', '-p', f'dt:={1.0 / rate!r}', '-p', f'duration:={seconds!r}',
         '-p', 'wait_for_subscribers:=1', '-p', 'qos_depth:=1000', '-r', '__ns:=/bench_node'],
        env=environment(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    result = follow(context, process, receiver)
    summary = SUMMARY.search(process.stderr.read())
    if process.returncode != 0 or summary is None:
        raise SystemExit(f'virtual_gyro failed (exit {process.returncode})')
    expected = round(seconds * rate)
    result.update({
        'expected': expected, 'received': len(receiver.stamps),
        'missed': expected - len(set(receiver.stamps)),
        'duplicates': len(receiver.stamps) - len(set(receiver.stamps)),
        'late': int(summary.group(4)),
        'lateness': '/'.join(summary.group(i) for i in (5, 6, 7)),
        'receive': percentiles_ms([r - s for r, s in zip(receiver.received, receiver.stamps)]),
    })
    return result


def run_naive(context, rate: float, seconds: float) -> Dict[str, object]:
    """
    Run the naive timer loop (this script with --naive-child) and measure it.

    :param context: the rclpy context.
    :param rate: ticks per second.
    :param seconds: the run's length.
    """
    receiver = Receiver(context, '/bench_naive/imu/data_raw')
    process = subprocess.Popen(
        [sys.executable, os.path.abspath(__file__), '--naive-child', '--rate', repr(rate),
         '--seconds', repr(seconds)],
        env=environment(), stdout=subprocess.PIPE, text=True)
    result = follow(context, process, receiver)
    child = json.loads(process.stdout.read())
    expected = round(seconds * rate)
    result.update({
        'expected': expected, 'received': len(receiver.stamps),
        'missed': expected - child['callbacks'], 'duplicates': 0, 'late': child['late'],
        'lateness': child['lateness'],
        'receive': percentiles_ms([r - s for r, s in zip(receiver.received, receiver.stamps)]),
    })
    return result


def naive_child(rate: float, seconds: float) -> None:
    """
    Publish one core-computed Imu per create_timer callback for ``seconds``; print JSON stats.

    :param rate: the timer's rate, Hz.
    :param seconds: how long to run after the subscriber appears.
    """
    import rclpy
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import Imu

    from quat_ref_node.core.ticks import compute_block
    from quat_ref_node.formats.ros_conversion import serialized_imu
    from quat_ref_node.parameters import resolve

    rclpy.init()
    node = Node('naive_timer', namespace='/bench_naive')
    publisher = node.create_publisher(Imu, 'imu/data_raw', QoSProfile(
        depth=1000, reliability=ReliabilityPolicy.RELIABLE))
    while publisher.get_subscription_count() < 1:
        rclpy.spin_once(node, timeout_sec=0.01)
    config = resolve({'dt': 1.0 / rate})
    model = config.model
    timebase = config.timebase(node.get_clock().now().nanoseconds)
    calls: List[int] = []

    def tick() -> None:
        calls.append(time.monotonic_ns())
        block = compute_block(model, timebase, len(calls), 1, config.modelled_gravity)
        # The naive loop builds a message object per tick, as a hand-written node would.
        message = deserialize_message(serialized_imu(block, config.frame_id)[0].tobytes(), Imu)
        message.header.stamp = node.get_clock().now().to_msg()  # naive: stamp = now
        publisher.publish(message)

    period_ns = round(1e9 / rate)
    start_ns = time.monotonic_ns()
    node.create_timer(1.0 / rate, tick)
    while time.monotonic_ns() < start_ns + seconds * 1e9:
        rclpy.spin_once(node, timeout_sec=0.1)
    phases = [(c - start_ns) % period_ns for c in calls]
    print(json.dumps({'callbacks': len(calls), 'late': sum(p > LATE_NS for p in phases),
                      'lateness': percentiles_ms(phases)}))
    node.destroy_node()
    rclpy.try_shutdown()


def run_sim(ticks: int) -> float:
    """
    Return the ticks per second of virtual_gyro in sim mode at rate_multiplier 0.

    :param ticks: the number of ticks to publish (1 ms each).
    """
    result = subprocess.run(
        [VIRTUAL_GYRO, '--ros-args', '-p', 'dt:=0.001', '-p', f'duration:={ticks / 1000.0!r}',
         '-p', 'clock_mode:=sim', '-p', 'rate_multiplier:=0.0', '-r', '__ns:=/bench_sim'],
        env=environment(), capture_output=True, text=True, check=True)
    summary = SUMMARY.search(result.stderr)
    if summary is None or int(summary.group(1)) != ticks:
        raise SystemExit('virtual_gyro sim run failed:\n' + result.stderr)
    return int(summary.group(1)) / float(summary.group(2))


def start_burner() -> subprocess.Popen:
    """Start a busy loop pinned to the last core; return its process."""
    burner = subprocess.Popen([sys.executable, '-c', 'while True: pass'])
    cores = sorted(os.sched_getaffinity(0))
    os.sched_setaffinity(burner.pid, {cores[-1]})
    return burner


def main() -> int:
    """Run the three measurements and print the figures; return the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0].strip())
    parser.add_argument('--seconds', type=float, default=20.0,
                        help='length of each wall-clock run, s (default: %(default)s)')
    parser.add_argument('--rate', type=float, default=1000.0,
                        help='tick rate of the wall-clock runs, Hz (default: %(default)s)')
    parser.add_argument('--sim-ticks', type=int, default=50_000,
                        help='ticks of the sim-mode run (default: %(default)s)')
    parser.add_argument('--busy', action='store_true',
                        help='keep the last core busy with a CPU burner during the wall runs')
    parser.add_argument('--naive-child', action='store_true', help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.naive_child:
        naive_child(args.rate, args.seconds)
        return 0

    import rclpy
    from rclpy.context import Context

    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    context = Context()
    rclpy.init(context=context, domain_id=DOMAIN_ID)
    burner = start_burner() if args.busy else None
    try:
        print(f'bench/node.py: {args.rate:g} Hz for {args.seconds:g} s per run, '
              f'{os.cpu_count()} cores, other core busy: {"yes" if burner else "no"}')
        rows = [('virtual_gyro (wall)', run_node(context, args.rate, args.seconds)),
                ('naive create_timer', run_naive(context, args.rate, args.seconds))]
    finally:
        if burner is not None:
            burner.kill()
            burner.wait()
    print(f'{"":20} {"expected":>8} {"received":>8} {"missed":>7} {"dup":>4} {"late":>5} '
          f'{"lateness p50/p99/max ms":>24} {"receive-stamp p50/p99/max":>26} {"CPU %":>6}')
    for name, row in rows:
        print(f'{name:20} {row["expected"]:8d} {row["received"]:8d} {row["missed"]:7d} '
              f'{row["duplicates"]:4d} {row["late"]:5d} {row["lateness"]:>24} '
              f'{row["receive"]:>26} {row["cpu_percent"]:6.1f}')
    node, naive = rows[0][1], rows[1][1]
    print(f'missed ticks: virtual_gyro {node["missed"]}, naive {naive["missed"]} '
          f'({100.0 * naive["missed"] / naive["expected"]:.1f} % of the naive loop\'s ticks)')
    sim_rate = run_sim(args.sim_ticks)
    print(f'sim mode, rate_multiplier 0: {args.sim_ticks} ticks at {sim_rate:.0f} ticks/s')
    checks = [('0 missed and 0 duplicated', node['missed'] == 0 and node['duplicates'] == 0),
              ('<= 15 % of one core', node['cpu_percent'] <= 15.0),
              ('sim >= 5000 ticks/s', sim_rate >= 5000.0)]
    print('targets: ' + ', '.join(f'{text}: {"met" if ok else "MISSED"}' for text, ok in checks))
    rclpy.try_shutdown(context=context)
    return 0


if __name__ == '__main__':
    sys.exit(main())
