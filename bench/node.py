"""
Timing of the virtual_gyro node against the OS floor and a naive rclpy timer; sim-mode speed.

In one run, each measurement in its own process (this process is the subscriber), for each
load condition (quiet; busy: a CPU burner pinned to the last core) and each rate:

1. ``floor: sleep``: a bare Python loop sleeping to absolute deadlines (``time.sleep``, normal
   priority and timer slack): what the OS gives any Python program, the floor;
2. ``floor: sleep+spin``: the same loop sleeping to 150 µs before each deadline and spinning
   the rest;
3. ``virtual_gyro``: the node in wall mode, imu/data_raw subscribed here reliably (the
   node is a lazy publisher: topics nobody subscribes to are not sent): ticks published (its
   summary) and received here (distinct stamps of imu/data_raw), lateness (publish time minus
   deadline, its summary), and its process's CPU, all threads, while messages arrive (from
   /proc); then the same with a best-effort subscriber (an estimator's sensor-data QoS), with
   all three per-tick topics subscribed reliably (a recorder), with the ``consumer``
   sensor-error model (targets of the error model: every tick, CPU <= 15 % at 1 kHz), with
   the ``usb_fifo`` sensor timing (the sensor's messages in FIFO bursts at their delivery
   times, every 4 ticks, between the ticks' truth: lateness is over ticks and deliveries,
   "received" counts the messages that were not dropped), and without the CAP_SYS_NICE a
   real-time priority needs (``setpriv``, where it exists: as most users run it);
4. ``naive create_timer``: a ``create_timer(1 / rate)`` callback computing one tick with the
   core and publishing it; lateness is the callback time past the latest ideal deadline.

Lateness p50/p99/max in µs (1 µs bins, as the node's summary), CPU in % of one core, and p50
and p99 as multiples of the floor's. Targets (issue 12), checked on virtual_gyro: every tick
published, lateness p50 <= 50 µs and p99 <= 1.5 x the floor's, CPU <= 15 % at 1 kHz and
<= 35 % at 4 kHz.

Then virtual_gyro in sim mode at ``rate_multiplier 0``: ticks per second with no subscriber,
and with a recording subscriber here (reliable, KEEP_ALL, every per-tick topic; the node's
backpressure holds it back, so the recording is lossless), ``--sim-runs`` times: the median,
the range and the spread (max - min) / median, and how often the node was held back. Target
(issue 19): median >= 10,000 ticks/s, spread <= 20 %.

Run: .venv/bin/python bench/node.py [--seconds 10] [--rates 1000,4000] [--busy no|yes|both]
[--sim-runs 10] [--sim-only]
"""

import argparse
import json
import os
import re
import shutil
import statistics
import struct
import subprocess
import sys
import time
from typing import Dict, List, Optional, Sequence, Tuple

from quat_ref_node.formats.topics import TOPICS
from quat_ref_node.nodes.pacing import late_tolerance_ns, LatenessStats
from tables import table

#: The bench's ROS domain: ROS_DOMAIN_ID when set, else 48; discovery stays on this machine.
DOMAIN_ID = int(os.environ.get('ROS_DOMAIN_ID') or 48)
VIRTUAL_GYRO = os.path.join(os.path.dirname(sys.executable), 'virtual_gyro')
#: How long before a deadline the sleep+spin floor stops sleeping, ns.
FLOOR_SPIN_NS = 150_000
#: Targets of issue 12: lateness p50, p99 as a multiple of the floor's, CPU by rate.
TARGET_P50_NS = 50_000
TARGET_P99_RATIO = 1.5
CPU_BUDGETS = {1000.0: 15.0, 4000.0: 35.0}
#: Targets of issue 19 for the lossless recorder in sim mode: median ticks/s, spread.
TARGET_SIM_MEDIAN = 10_000.0
TARGET_SIM_SPREAD = 0.2
HELD = re.compile(r'held back (\d+) time\(s\), ([\d.]+) s')
SUMMARY = re.compile(r'published (\d+) ticks .* in ([\d.]+) s \((\d+) ticks/s\)'
                     r'(?:; (\d+) late, lateness p50 ([\d.]+) ms, p99 ([\d.]+) ms, '
                     r'max ([\d.]+) ms)?')
#: How often the receiver looks for messages, s.
POLL_S = 0.0005
PRIORITY = re.compile(r'pacing thread: ([^:\n]*)')
#: The row the targets are checked on.
NODE_ROW = 'virtual_gyro (wall)'
#: Runs a command without the privilege real-time scheduling needs, as most users run.
WITHOUT_SYS_NICE = ('setpriv', '--bounding-set', '-sys_nice', '--inh-caps', '-sys_nice')
#: The per-tick topics of a wall run, and of a sim run (with /clock), relative to the node.
WALL_TOPICS = tuple(TOPICS[key] for key in ('imu', 'orientation', 'pose'))
SIM_TOPICS = (TOPICS['clock'], *WALL_TOPICS)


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


def stats_of(lateness_ns: Sequence[int], period_ns: float) -> LatenessStats:
    """
    Return the node's statistics of some lateness values, so every row is reckoned alike.

    :param lateness_ns: the values, ns.
    :param period_ns: the time between deadlines, ns (for the late count).
    """
    stats = LatenessStats()
    tolerance = late_tolerance_ns(period_ns)
    for value in lateness_ns:
        stats.record(value, tolerance)
    return stats


def stats_json(stats: LatenessStats) -> Dict[str, int]:
    """
    Return what a child process reports of its lateness.

    :param stats: the statistics.
    """
    return {'count': stats.count, 'late': stats.late, 'p50_ns': stats.percentile_ns(50),
            'p99_ns': stats.percentile_ns(99), 'max_ns': stats.max_ns}


def microseconds(values_ns: Sequence[int]) -> str:
    """
    Return p50/p99 of ns values in µs, as ``'p50/p99'`` (``'-'`` for none).

    :param values_ns: the values.
    """
    stats = stats_of(values_ns, 1e9)
    if not stats.count:
        return '-'
    return f'{stats.percentile_ns(50) / 1e3:.0f}/{stats.percentile_ns(99) / 1e3:.0f}'


class Receiver:
    """Count the messages of some topics; record stamp and receive time on the first."""

    def __init__(self, context, topics: Sequence[Tuple[str, str]], depth: int,
                 reliable: bool = True) -> None:
        """
        Subscribe; :meth:`drain` takes the CDR bytes (no executor, no deserializing).

        :param context: the rclpy context.
        :param topics: (topic, type name) pairs; stamps are read on the first (a stamped
            message or a Clock: the time comes first in both).
        :param depth: the history depth; 0 = KEEP_ALL.
        :param reliable: reliable, else best effort (what an estimator's sensor-data QoS is).
        """
        from quat_ref_node.formats.ros_conversion import message_class
        from rclpy.node import Node
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

        self.node = Node('bench_receiver', context=context)
        self.stamps: List[int] = []
        self.received: List[int] = []
        self.counts = [0] * len(topics)
        qos = QoSProfile(depth=depth or 1, reliability=ReliabilityPolicy.RELIABLE if reliable
                         else ReliabilityPolicy.BEST_EFFORT,
                         history=HistoryPolicy.KEEP_LAST if depth else HistoryPolicy.KEEP_ALL)
        self.subscriptions = [self.node.create_subscription(
            message_class(type_name), topic, lambda data: None, qos, raw=True)
            for topic, type_name in topics]

    def drain(self) -> int:
        """Take every message waiting; return how many."""
        taken = 0
        for index, subscription in enumerate(self.subscriptions):
            while True:
                with subscription.handle:
                    message = subscription.handle.take_message(subscription.msg_type, True)
                if message is None:
                    break
                taken += 1
                self.counts[index] += 1
                if index == 0:
                    data, info = message
                    self.received.append(info['received_timestamp'])
                    sec, nanosec = struct.unpack_from('<iI', data, 4)  # after the CDR header
                    self.stamps.append(sec * 1_000_000_000 + nanosec)
        return taken


def follow(process: subprocess.Popen, receiver: Receiver) -> float:
    """
    Take ``receiver``'s messages until ``process`` ends and they stop; return its CPU %.

    The CPU is the process's while messages arrived (start-up and the final wait excluded).

    :param process: the publishing process.
    :param receiver: the subscriber.
    """
    first = last = None
    quiet_since = None
    while process.poll() is None or quiet_since is None or time.monotonic() < quiet_since + 1.0:
        if receiver.drain():
            quiet_since = None
            cpu = cpu_seconds(process.pid)
            if cpu is not None:
                last = (time.monotonic(), cpu)
                first = first or last
        else:
            if process.poll() is not None and quiet_since is None:
                quiet_since = time.monotonic()
            time.sleep(POLL_S)
    receiver.node.destroy_node()
    if first is None or last is None or last[0] <= first[0]:
        return float('nan')
    return 100.0 * (last[1] - first[1]) / (last[0] - first[0])


def environment() -> Dict[str, str]:
    """Return the environment of the child processes: this bench's own ROS domain."""
    return dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN_ID), PYTHONUNBUFFERED='1',
                ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')


def child(mode: str, rate: float, seconds: float) -> subprocess.Popen:
    """
    Start this script as a child measurement (its JSON result on stdout).

    :param mode: ``sleep``, ``spin`` or ``naive``.
    :param rate: ticks per second.
    :param seconds: the run's length.
    """
    return subprocess.Popen(
        [sys.executable, os.path.abspath(__file__), '--child', mode, '--rates', repr(rate),
         '--seconds', repr(seconds)], env=environment(), stdout=subprocess.PIPE, text=True)


def run_floor(mode: str, rate: float, seconds: float) -> Dict[str, object]:
    """
    Run a floor loop in its own process and return its row.

    :param mode: ``sleep`` or ``spin``.
    :param rate: ticks per second.
    :param seconds: the run's length.
    """
    process = child(mode, rate, seconds)
    result = json.loads(process.communicate()[0])
    return dict(result, published=result['count'], received=None, receive='-')


def run_node(context, rate: float, seconds: float, parameters: Sequence[str] = (),
             prefix: Sequence[str] = (), topics: Sequence[Tuple[str, str]] = WALL_TOPICS[:1],
             reliable: bool = True) -> Dict[str, object]:
    """
    Run virtual_gyro in wall mode and measure it from this process.

    :param context: the rclpy context.
    :param rate: ticks per second.
    :param seconds: the run's length.
    :param parameters: more ``NAME:=VALUE`` parameters.
    :param prefix: a command that runs the node (e.g. one that drops a privilege).
    :param topics: the per-tick topics subscribed to here, imu/data_raw first (the node is a
        lazy publisher: it does not send the others).
    :param reliable: subscribe reliably, else best effort.
    """
    receiver = Receiver(context, [(f'/bench_node/{topic}', kind) for topic, kind in topics],
                        1000, reliable)
    process = subprocess.Popen(
        [*prefix, VIRTUAL_GYRO, '--ros-args', '-p', f'dt:={1.0 / rate!r}', '-p',
         f'duration:={seconds!r}', '-p', 'wait_for_subscribers:=1', '-p', 'qos_depth:=1000',
         *[word for parameter in parameters for word in ('-p', parameter)],
         '-r', '__ns:=/bench_node'],
        env=environment(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    cpu = follow(process, receiver)
    log = process.stderr.read()
    summary = SUMMARY.search(log)
    if process.returncode != 0 or summary is None or summary.group(4) is None:
        raise SystemExit(f'virtual_gyro failed (exit {process.returncode}):\n{log}')
    priority = PRIORITY.search(log)

    def ns(group: int) -> int:
        return round(float(summary.group(group)) * 1e6)
    return {'published': int(summary.group(1)), 'received': len(set(receiver.stamps)),
            'late': int(summary.group(4)), 'p50_ns': ns(5), 'p99_ns': ns(6), 'max_ns': ns(7),
            'cpu_percent': cpu, 'priority': priority.group(1) if priority else '?',
            'receive': microseconds([r - s for r, s in zip(receiver.received,
                                                           receiver.stamps)])}


def run_naive(context, rate: float, seconds: float) -> Dict[str, object]:
    """
    Run the naive timer loop in its own process and measure it from this one.

    :param context: the rclpy context.
    :param rate: ticks per second.
    :param seconds: the run's length.
    """
    receiver = Receiver(context, [('/bench_naive/imu/data_raw', 'sensor_msgs/msg/Imu')], 1000)
    process = child('naive', rate, seconds)
    cpu = follow(process, receiver)
    result = json.loads(process.stdout.read())
    return dict(result, published=result['count'], received=len(set(receiver.stamps)),
                cpu_percent=cpu, receive=microseconds(
                    [r - s for r, s in zip(receiver.received, receiver.stamps)]))


def floor_child(rate: float, seconds: float, spin_ns: int) -> None:
    """
    Sleep to absolute deadlines (the last ``spin_ns`` spun); print lateness and CPU as JSON.

    :param rate: ticks per second.
    :param seconds: the run's length.
    :param spin_ns: how long before each deadline the sleep ends, ns.
    """
    period_ns = round(1e9 / rate)
    lateness = []
    cpu_start = time.process_time()
    start = time.monotonic_ns() + period_ns
    for tick in range(round(seconds * rate)):
        deadline = start + tick * period_ns
        now = time.monotonic_ns()
        if deadline - spin_ns > now:
            time.sleep((deadline - spin_ns - now) / 1e9)
        now = time.monotonic_ns()
        while now < deadline:
            now = time.monotonic_ns()
        lateness.append(now - deadline)
    cpu = 100.0 * (time.process_time() - cpu_start) / ((time.monotonic_ns() - start) / 1e9)
    print(json.dumps(dict(stats_json(stats_of(lateness, period_ns)), cpu_percent=cpu)))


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

    from quat_ref_node.core.motion.ticks import compute_block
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
    # Against the latest ideal deadline of the timer's own grid.
    stats = stats_of([(call - start_ns) % period_ns for call in calls], period_ns)
    print(json.dumps(stats_json(stats)))
    node.destroy_node()
    rclpy.try_shutdown()


def run_sim(context, ticks: int, record: bool) -> Dict[str, object]:
    """
    Run virtual_gyro in sim mode at rate_multiplier 0; return ticks/s and what arrived here.

    :param context: the rclpy context.
    :param ticks: the number of ticks to publish (1 ms each).
    :param record: subscribe here to every per-tick topic (reliable, KEEP_ALL).
    """
    command = [VIRTUAL_GYRO, '--ros-args', '-p', 'dt:=0.001', '-p',
               f'duration:={ticks / 1000.0!r}', '-p', 'clock_mode:=sim', '-p',
               'rate_multiplier:=0.0', '-r', '__ns:=/bench_sim']
    messages = None
    if record:
        receiver = Receiver(context, [(topic if topic.startswith('/') else f'/bench_sim/{topic}',
                                       kind) for topic, kind in SIM_TOPICS], 0)
        process = subprocess.Popen(command + ['-p', 'wait_for_subscribers:=1'],
                                   env=environment(), stdout=subprocess.DEVNULL,
                                   stderr=subprocess.PIPE, text=True)
        follow(process, receiver)
        log = process.stderr.read()
        messages = sum(receiver.counts)
    else:
        log = subprocess.run(command, env=environment(), capture_output=True, text=True).stderr
    summary = SUMMARY.search(log)
    if summary is None or int(summary.group(1)) != ticks:
        raise SystemExit('virtual_gyro sim run failed:\n' + log)
    held = HELD.search(log)
    # Tick 0 carries the truth and /clock only.
    return {'rate': ticks / float(summary.group(2)), 'messages': messages,
            'expected': 4 * ticks + 3, 'held': int(held.group(1)) if held else 0,
            'held_s': float(held.group(2)) if held else 0.0}


def report_recorder(ticks: int, runs: List[Dict[str, object]]) -> str:
    """
    Return the lines of the recorder's sim runs: each run, then median, range, spread, targets.

    :param ticks: the ticks of each run.
    :param runs: the runs' results.
    """
    rates = sorted(run['rate'] for run in runs)
    median = statistics.median(rates)
    spread = (rates[-1] - rates[0]) / median
    lines = [f'sim mode, rate_multiplier 0, a recording subscriber here (reliable, KEEP_ALL, '
             f'lossless), {len(runs)} runs of {ticks} ticks:']
    lines += [f'  {run["rate"]:.0f} ticks/s, received {run["messages"]} of {run["expected"]} '
              f'messages, held back {run["held"]} time(s), {run["held_s"]:.3f} s'
              for run in runs]
    checks = [(f'median >= {TARGET_SIM_MEDIAN:,.0f} ticks/s', median >= TARGET_SIM_MEDIAN),
              (f'spread <= {TARGET_SIM_SPREAD:.0%}', spread <= TARGET_SIM_SPREAD),
              ('every message received', all(run['messages'] == run['expected']
                                             for run in runs))]
    lines.append(f'  median {median:.0f} ticks/s, min {rates[0]:.0f}, max {rates[-1]:.0f}, '
                 f'spread (max - min) / median {spread:.0%}; targets: ' + ', '.join(
                     f'{text}: {"met" if ok else "MISSED"}' for text, ok in checks))
    return '\n'.join(lines)


def start_burner() -> subprocess.Popen:
    """Start a busy loop pinned to the last core; return its process."""
    burner = subprocess.Popen([sys.executable, '-c', 'while True: pass'])
    cores = sorted(os.sched_getaffinity(0))
    os.sched_setaffinity(burner.pid, {cores[-1]})
    return burner


def measure(context, rate: float, seconds: float) -> List[Tuple[str, Dict[str, object]]]:
    """
    Return the rows of one rate, measured one after the other: floors, node, naive loop.

    :param context: the rclpy context.
    :param rate: ticks per second.
    :param seconds: the length of each run.
    """
    rows = [('floor: sleep', run_floor('sleep', rate, seconds)),
            (f'floor: sleep+spin {FLOOR_SPIN_NS // 1000} us', run_floor('spin', rate, seconds)),
            (NODE_ROW, run_node(context, rate, seconds)),
            ('virtual_gyro, best-effort subscriber',
             run_node(context, rate, seconds, reliable=False)),
            ('virtual_gyro, every topic subscribed',
             run_node(context, rate, seconds, topics=WALL_TOPICS)),
            ('virtual_gyro, consumer errors',
             run_node(context, rate, seconds, ['error_model:=consumer'])),
            ('virtual_gyro, usb_fifo timing',
             run_node(context, rate, seconds, ['timing.preset:=usb_fifo']))]
    if shutil.which(WITHOUT_SYS_NICE[0]):
        rows.append(('virtual_gyro, no CAP_SYS_NICE',
                     run_node(context, rate, seconds, prefix=WITHOUT_SYS_NICE)))
    return rows + [('naive create_timer', run_naive(context, rate, seconds))]


def report(rate: float, seconds: float, rows: List[Tuple[str, Dict[str, object]]]) -> str:
    """
    Return the table of one rate and condition, and the targets line.

    :param rate: ticks per second.
    :param seconds: the length of each run.
    :param rows: the measured rows, the floor first.
    """
    floor = rows[0][1]
    cells = [('', 'ticks', 'received', 'late', 'p50 us', 'p99 us', 'max us', 'CPU %',
              'p50/floor', 'p99/floor', 'recv-stamp p50/p99 us')]
    for name, row in rows:
        received = '-' if row['received'] is None else str(row['received'])
        cells.append((name, str(row['published']), received, str(row['late']),
                      f'{row["p50_ns"] / 1e3:.0f}', f'{row["p99_ns"] / 1e3:.0f}',
                      f'{row["max_ns"] / 1e3:.0f}', f'{row["cpu_percent"]:.1f}',
                      f'{row["p50_ns"] / max(floor["p50_ns"], 1):.2f}',
                      f'{row["p99_ns"] / max(floor["p99_ns"], 1):.2f}', row['receive']))
    node = dict(rows)[NODE_ROW]
    budget = CPU_BUDGETS.get(rate)
    expected = round(seconds * rate)
    checks = [(f'every tick published ({node["published"]} of {expected})',
               node['published'] == expected),
              (f'p50 <= {TARGET_P50_NS // 1000} us', node['p50_ns'] <= TARGET_P50_NS),
              (f'p99 <= {TARGET_P99_RATIO:g} x floor', node['p99_ns']
               <= TARGET_P99_RATIO * floor['p99_ns'])]
    if budget is not None:
        checks.append((f'CPU <= {budget:g} %', node['cpu_percent'] <= budget))
    priorities = [f'{name}: {row["priority"]}' for name, row in rows if 'priority' in row]
    return '\n'.join([table(cells), 'pacing thread: ' + '; '.join(priorities),
                      f'targets ({NODE_ROW}): ' + ', '.join(
                          f'{text}: {"met" if ok else "MISSED"}' for text, ok in checks)])


def main() -> int:
    """Run the measurements and print the figures; return the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0].strip())
    parser.add_argument('--seconds', type=float, default=10.0,
                        help='length of each wall-clock run, s (default: %(default)s)')
    parser.add_argument('--rates', default='1000,4000',
                        help='tick rates of the wall-clock runs, Hz (default: %(default)s)')
    parser.add_argument('--busy', nargs='?', const='yes', default='both',
                        choices=('no', 'yes', 'both'),
                        help='keep the last core busy with a CPU burner during the wall runs: '
                        'no, yes (the default of a bare --busy) or both, quiet first '
                        '(default: %(default)s)')
    parser.add_argument('--sim-ticks', type=int, default=100_000,
                        help='ticks of each sim-mode run (default: %(default)s; runs of 1 s '
                             'vary more by their start)')
    parser.add_argument('--sim-runs', type=int, default=10,
                        help='sim-mode runs with the recording subscriber (default: %(default)s)')
    parser.add_argument('--sim-only', action='store_true',
                        help='only the sim-mode runs, not the wall-clock ones')
    parser.add_argument('--child', choices=('sleep', 'spin', 'naive'), help=argparse.SUPPRESS)
    args = parser.parse_args()
    rates = [float(rate) for rate in args.rates.split(',')]
    if args.child == 'naive':
        naive_child(rates[0], args.seconds)
        return 0
    if args.child is not None:
        floor_child(rates[0], args.seconds, FLOOR_SPIN_NS if args.child == 'spin' else 0)
        return 0

    import rclpy
    from rclpy.context import Context

    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    context = Context()
    rclpy.init(context=context, domain_id=DOMAIN_ID)
    print(f'bench/node.py: {args.seconds:g} s per run, {os.cpu_count()} cores, load average '
          + ' '.join(f'{load:.2f}' for load in os.getloadavg()))
    conditions = {'no': [False], 'yes': [True], 'both': [False, True]}[args.busy]
    for busy in [] if args.sim_only else conditions:
        for rate in rates:
            burner = start_burner() if busy else None
            try:
                rows = measure(context, rate, args.seconds)
            finally:
                if burner is not None:
                    burner.kill()
                    burner.wait()
            condition = 'busy (a CPU burner on the last core)' if busy else 'quiet'
            print(f'\n{rate:g} Hz, {condition}:')
            print(report(rate, args.seconds, rows))
    print()
    sim = run_sim(context, args.sim_ticks, False)
    print(f'sim mode, rate_multiplier 0, no subscriber: {args.sim_ticks} ticks at '
          f'{sim["rate"]:.0f} ticks/s')
    print(report_recorder(args.sim_ticks, [run_sim(context, args.sim_ticks, True)
                                           for _ in range(args.sim_runs)]))
    print('load average ' + ' '.join(f'{load:.2f}' for load in os.getloadavg()))
    rclpy.try_shutdown(context=context)
    return 0


if __name__ == '__main__':
    sys.exit(main())
