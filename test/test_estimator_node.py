"""
The estimator node as a process: the live used-by loop against the offline one, bad input.

* virtual_gyro (sim mode, a consumer IMU) -> estimator (vqf, and madgwick) -> truth_monitor,
  each its own process, with a recorder in this process: the orientations each estimator
  publishes are, bit for bit and stamp for stamp, those ``quat_ref estimate`` writes into a
  bag that ``quat_ref bag`` wrote for the same parameters, and truth_monitor's live score of
  the vqf output is ``quat_ref evaluate``'s on that bag.
* The three nodes started from the command lines used_by.launch.xml builds (launch_file.py)
  run the loop: truth_monitor publishes an error per estimate.
* Malformed IMU messages (NaN, another frame, stamps going backwards) and a bad model are
  skipped and counted; the node lives on and estimates the next good message. IMU messages
  sent before the model are held and estimated once it arrives.
* Started after the gyro (ticks missed), it starts at the truth of the tick before its first
  message, not at t0's.
* A missing library, bad options and a model without gravity end it with one clear line;
  Ctrl-C and SIGTERM end it with status 0 and its counts.
"""

import json
import os
import signal
import subprocess

from child_process import child_report, LineReader
from geometry_msgs.msg import QuaternionStamped
import launch_file
import numpy
import pytest
from quat_ref_node.cli import main as quat_ref
from quat_ref_node.core.motion.description import ModelDescription
from quat_ref_node.formats.ros_conversion import (ns_from_time, quaternion_from_message,
                                                  time_from_ns)
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from ros_test_domain import domain_id
from scipy.spatial.transform import Rotation
from sensor_msgs.msg import Imu
from std_msgs.msg import Float64, String
from test_extras import run_blocked
from test_library_adapters import read_topic
from virtual_gyro_listener import REPOSITORY, spin_until, TIMEOUT_S
import yaml

DOMAIN_ID = domain_id()
TICKS = 300
#: The run, for the node (a params file) and for quat_ref bag (the same file).
RUN = {'model': 'precession', 'dt': 0.01, 'duration': TICKS * 0.01, 'gravity': 9.80665,
       'error_model': 'consumer', 'error_seed': 7}
#: What only the node takes: sim mode, every tick to the three subscribers of imu/data_raw.
NODE_ONLY = ['-p', 'clock_mode:=sim', '-p', 'rate_multiplier:=2.0', '-p', 'qos_depth:=1000',
             '-p', 'wait_for_subscribers:=3', '-p', 'linger:=30.0']
#: The estimators of the loop: name -> their output topic.
OUTPUTS = {'vqf': 'estimate/vqf', 'madgwick': 'estimate/madgwick'}
RELIABLE = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: What truth_monitor and quat_ref evaluate both report of the attitude error: the same bits
#: for what each estimate gives on its own (the maximum, the final error, the counts) ...
EXACT = ('count', 'rejected', 'rejected_total', 'max_rad', 'max_stamp_ns', 'final_rad',
         'final_stamp_ns', 'first_stamp_ns', 't0_ns', 'nees', 'align', 'horizon_ns')
#: ... and within a few ulps for the sums, which the monitor adds a batch at a time as the
#: estimates arrive, evaluate in the bag's blocks (another order of the same terms).
SUMS = ('rms_rad', 'drift_rate_rad_per_s', 'tilt', 'yaw')


def start(executable, namespace, *ros_arguments, cwd=None):
    """Start a console script of this checkout in the run's domain; stderr and stdout piped."""
    environment = launch_file.checkout_environment(REPOSITORY, ROS_DOMAIN_ID=str(DOMAIN_ID),
                                                   PYTHONUNBUFFERED='1')
    return subprocess.Popen(
        launch_file.executable_command(executable, REPOSITORY)
        + ['--ros-args', '-r', f'__ns:={namespace}', *ros_arguments], env=environment,
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, cwd=cwd)


class Processes:
    """Child processes with their stderr read in threads; stopped, killed if need be, at exit."""

    def __init__(self) -> None:
        """Start with none."""
        self.children = {}

    def start(self, key, executable, namespace, *ros_arguments, cwd=None):
        """Start one; return its stderr reader."""
        process = start(executable, namespace, *ros_arguments, cwd=cwd)
        self.children[key] = (process, LineReader(process.stderr))
        return self.children[key][1]

    def stop(self, key):
        """SIGINT one, wait for its exit; return (process, stderr)."""
        process, reader = self.children[key]
        if process.poll() is None:
            process.send_signal(signal.SIGINT)
        process.wait(timeout=4 * TIMEOUT_S)
        return process, reader.text(TIMEOUT_S)

    def kill_all(self):
        """Kill whatever still runs (a failed test)."""
        for process, _ in self.children.values():
            if process.poll() is None:
                process.kill()
            process.wait()


@pytest.fixture
def processes():
    """Yield a :class:`Processes`; kill what is left at the end."""
    children = Processes()
    yield children
    children.kill_all()


class Recorder(Node):
    """Keep every message of the loop's topics, in arrival order."""

    def __init__(self, context, namespace, estimate_topics=tuple(OUTPUTS.values()),
                 error_angles=False) -> None:
        """Subscribe to imu/data_raw, the model and the estimates (and the monitor's angles)."""
        super().__init__('recorder', context=context, namespace=namespace)
        self.messages = {topic: [] for topic in ('imu/data_raw', *estimate_topics)}
        for topic in self.messages:
            self.create_subscription(Imu, topic, self.messages[topic].append, RELIABLE)
        self.models = []
        self.create_subscription(String, 'quat_ref/model', self.models.append, LATCHED)
        if error_angles:
            self.messages['truth_monitor/error_angle'] = []
            self.create_subscription(Float64, 'truth_monitor/error_angle',
                                     self.messages['truth_monitor/error_angle'].append, RELIABLE)

    def count(self, topic):
        """Return how many messages arrived on ``topic``."""
        return len(self.messages[topic])

    def graph(self, topic):
        """Return (publishers, subscribers) the graph shows on ``topic`` of this namespace."""
        name = self.resolve_topic_name(topic)
        return self.count_publishers(name), self.count_subscribers(name)


def orientations(messages):
    """Return the stamps and the scalar-first orientations of sensor_msgs/Imu messages."""
    return (numpy.array([ns_from_time(m.header.stamp) for m in messages]),
            numpy.array([quaternion_from_message(m.orientation) for m in messages]))


def read_estimates(bag, topic='/estimate/imu'):
    """Return the stamps and orientations of an estimate topic, read with rosbags alone."""
    stamps, messages = read_topic(bag, topic)
    return stamps, numpy.array([[m.orientation.w, m.orientation.x, m.orientation.y,
                                 m.orientation.z] for m in messages])


@pytest.fixture(scope='module')
def loop_run(context, tmp_path_factory):
    """Run the live loop once; return the recorder's messages, the monitor's report, bags."""
    folder = tmp_path_factory.mktemp('loop')
    params = folder / 'run.yaml'
    params.write_text(yaml.safe_dump({'/**': {'ros__parameters': RUN}}))
    namespace = '/estimator_loop'
    children = Processes()
    executor = SingleThreadedExecutor(context=context)
    # The monitor's error angles say when it has scored every estimate.
    recorder = Recorder(context, namespace, error_angles=True)
    executor.add_node(recorder)
    try:
        report = folder / 'monitor.json'
        children.start('truth_monitor', 'truth_monitor', namespace, '-p',
                       f'estimate_topic:={OUTPUTS["vqf"]}', '-p', 'estimate_type:=imu',
                       '-p', 'qos_reliability:=reliable', '-p', f'report:={report}')
        for name, topic in OUTPUTS.items():
            children.start(name, 'estimator', namespace, '-r', f'__node:=estimator_{name}',
                           '-p', f'estimator:={name}', '-p', f'output_topic:={topic}')
        # Every subscriber is known before the first tick: vqf's by the monitor and the
        # recorder, imu/data_raw's by both estimators and the recorder (the gyro waits for 3).
        assert spin_until(executor, lambda: recorder.graph(OUTPUTS['vqf']) == (1, 2)
                          and recorder.graph(OUTPUTS['madgwick']) == (1, 1)
                          and recorder.graph('imu/data_raw')[1] == 3, 4 * TIMEOUT_S)
        children.start('virtual_gyro', 'virtual_gyro', namespace, '--params-file', str(params),
                       *NODE_ONLY)
        gyro = children.children['virtual_gyro'][0]
        assert spin_until(executor, lambda: gyro.poll() is not None and all(
            recorder.count(topic) >= TICKS for topic in recorder.messages), 4 * TIMEOUT_S), (
            {topic: recorder.count(topic) for topic in recorder.messages})
        stopped = {key: children.stop(key) for key in list(children.children)}
        for process, output in stopped.values():
            assert process.returncode == 0, child_report(process, output)
        bag = folder / 'raw'
        assert quat_ref(['bag', '--params', str(params), '--out', str(bag)]) == 0
        bags = {}
        for name in OUTPUTS:
            bags[name] = folder / name
            assert quat_ref(['estimate', str(bag), '--estimator', name, '--out',
                             str(bags[name])]) == 0
        yield {'recorder': recorder, 'report': json.loads(report.read_text()), 'bags': bags,
               'folder': folder, 'stderr': {key: output for key, (_, output) in
                                            stopped.items()}}
    finally:
        children.kill_all()
        executor.remove_node(recorder)
        recorder.destroy_node()
        executor.shutdown()


def flat(summary, prefix=''):
    """Return the numbers of a nested summary by their dotted keys."""
    found = {}
    for key, value in summary.items():
        if isinstance(value, dict):
            found.update(flat(value, f'{prefix}{key}.'))
        else:
            found[prefix + key] = value
    return found


@pytest.mark.parametrize('name', list(OUTPUTS))
def test_the_live_estimates_are_quat_ref_estimates_on_the_same_run(loop_run, name):
    """Every tick, both filters: the same stamps and, bit for bit, the same orientations."""
    recorder = loop_run['recorder']
    live_stamps, live = orientations(recorder.messages[OUTPUTS[name]])
    stamps, offline = read_estimates(loop_run['bags'][name])
    assert len(stamps) == TICKS
    assert numpy.array_equal(live_stamps, stamps)
    assert numpy.array_equal(live, offline)
    # Its input is the gyro's: the IMU messages it echoes are those the recorder received.
    imu = recorder.messages['imu/data_raw']
    for estimate, measured in zip(recorder.messages[OUTPUTS[name]], imu):
        assert estimate.header == measured.header
        assert estimate.angular_velocity == measured.angular_velocity
        assert estimate.linear_acceleration == measured.linear_acceleration
        assert list(estimate.orientation_covariance) == [0.0] * 9  # unknown
    assert f'{TICKS} estimate(s) of {name} on /estimator_loop/{OUTPUTS[name]}; skipped: none' \
        in loop_run['stderr'][name]


def test_the_monitors_live_score_is_quat_ref_evaluate_on_the_bag(loop_run):
    """truth_monitor on the live vqf output reports what quat_ref evaluate does on the bag."""
    evaluated = loop_run['folder'] / 'evaluated.json'
    assert quat_ref(['evaluate', str(loop_run['bags']['vqf']), '--estimate', '/estimate/imu',
                     '--report', str(evaluated)]) == 0
    offline = json.loads(evaluated.read_text())
    live = loop_run['report']
    assert live['count'] == TICKS and live['lost'] == 0
    assert {key: live[key] for key in EXACT} == {key: offline[key] for key in EXACT}
    assert flat({key: live[key] for key in SUMS}) == pytest.approx(
        flat({key: offline[key] for key in SUMS}), rel=1e-13, abs=0.0)
    assert 0.0 < live['rms_rad'] < 0.5  # a consumer IMU through VQF: a real, bounded error


def test_the_nodes_the_used_by_launch_builds_run_the_loop(context, tmp_path, processes):
    """virtual_gyro, estimator and truth_monitor from used_by.launch.xml: errors per estimate."""
    namespace = 'used_by_loop'
    commands = launch_file.node_commands(
        launch_file.parse(os.path.join(REPOSITORY, 'launch', 'used_by.launch.xml')),
        {'namespace': namespace, 'clock_mode': 'sim'}, REPOSITORY, str(tmp_path))
    executor = SingleThreadedExecutor(context=context)
    recorder = Recorder(context, '/' + namespace, ('estimate/imu',), error_angles=True)
    executor.add_node(recorder)
    try:
        for _, executable, arguments in commands:
            environment = launch_file.checkout_environment(
                REPOSITORY, ROS_DOMAIN_ID=str(DOMAIN_ID), PYTHONUNBUFFERED='1')
            process = subprocess.Popen(launch_file.executable_command(executable, REPOSITORY)
                                       + arguments, env=environment, cwd=tmp_path,
                                       stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                       text=True)
            processes.children[executable] = (process, LineReader(process.stderr))
        wanted = 100
        assert spin_until(executor, lambda: recorder.count('truth_monitor/error_angle') >= wanted,
                          4 * TIMEOUT_S), {key: recorder.count(key) for key in recorder.messages}
        stopped = {key: processes.stop(key) for key in list(processes.children)}
    finally:
        executor.remove_node(recorder)
        recorder.destroy_node()
        executor.shutdown()
    for process, output in stopped.values():
        assert process.returncode == 0, child_report(process, output)
        assert 'WARN' not in output and 'ERROR' not in output, output
    # Exact data (the default params file): VQF stays within a milliradian of the truth.
    angles = [message.data for message in recorder.messages['truth_monitor/error_angle']]
    assert 0.0 <= max(angles) < 1e-3, max(angles)
    report = json.loads((tmp_path / 'truth_monitor_report.json').read_text())
    assert report['estimate_topic'] == f'/{namespace}/estimate/imu' and report['count'] >= wanted


def imu_message(stamp_ns, frame_id='imu_link', rate=(0.1, -0.2, 0.3), force=(0.0, 0.0, 9.8)):
    """Return a measured sensor_msgs/Imu."""
    message = Imu()
    message.header.stamp = time_from_ns(stamp_ns)
    message.header.frame_id = frame_id
    message.angular_velocity.x, message.angular_velocity.y, message.angular_velocity.z = rate
    (message.linear_acceleration.x, message.linear_acceleration.y,
     message.linear_acceleration.z) = force
    message.orientation_covariance[0] = -1.0
    return message


MODEL = ModelDescription(model='precession', parameters={'omega_p': 0.1, 'omega_s': 1.0,
                                                         'theta': 0.5},
                         dt_ns=10_000_000, t0_ns=0, gravity=9.80665)


def test_the_test_model_is_a_valid_description():
    """What the tests below publish is read back as it is."""
    assert ModelDescription.from_json(MODEL.to_json()) == MODEL


def test_malformed_messages_are_skipped_counted_and_the_node_lives_on(context, processes):
    """Held before the model, then NaN, another frame, backwards and repeated stamps: skipped."""
    namespace = '/estimator_bad'
    executor = SingleThreadedExecutor(context=context)
    node = Node('sender', context=context, namespace=namespace)
    executor.add_node(node)
    received = []
    imu = node.create_publisher(Imu, 'imu/data_raw', RELIABLE)
    model = node.create_publisher(String, 'quat_ref/model', LATCHED)
    node.create_subscription(Imu, 'estimate/imu', received.append, RELIABLE)
    try:
        stderr = processes.start('estimator', 'estimator', namespace, '-p',
                                 'estimator:=mahony')
        assert spin_until(executor, lambda: imu.get_subscription_count() == 1
                          and node.count_publishers(f'{namespace}/estimate/imu') == 1,
                          4 * TIMEOUT_S)
        imu.publish(imu_message(10_000_000))  # before the model: held
        assert imu.wait_for_all_acked(Duration(seconds=TIMEOUT_S))
        model.publish(String(data='{"not": "a model"'))
        # A latched topic of depth 1 keeps the last message only: the next after this one.
        assert stderr.wait_until(lambda lines: any('bad model description' in line
                                                   for line in lines), 4 * TIMEOUT_S)
        model.publish(String(data=MODEL.to_json()))
        assert stderr.wait_until(lambda lines: any('model precession' in line
                                                   for line in lines), 4 * TIMEOUT_S)
        bad = [imu_message(20_000_000, rate=(float('nan'), 0.0, 0.0)),
               imu_message(20_000_000, force=(0.0, float('inf'), 9.8)),
               imu_message(20_000_000, frame_id='other_link'),
               imu_message(20_000_000), imu_message(20_000_000),   # the second: repeated
               imu_message(15_000_000),                             # backwards
               imu_message(30_000_000)]
        for message in bad:
            imu.publish(message)
        assert spin_until(executor, lambda: len(received) == 3, 4 * TIMEOUT_S), len(received)
        process, output = processes.stop('estimator')
    finally:
        executor.remove_node(node)
        node.destroy_node()
        executor.shutdown()
    assert process.returncode == 0, child_report(process, output)
    assert [ns_from_time(m.header.stamp) for m in received] == [10_000_000, 20_000_000,
                                                                30_000_000]
    assert all(numpy.isfinite(quaternion_from_message(m.orientation)).all() for m in received)
    assert '1 IMU message(s) were waiting for it' in output, output
    assert ('3 estimate(s) of mahony on /estimator_bad/estimate/imu; skipped: 2 backwards, '
            '1 frame, 2 not_finite; bad model descriptions: 1') in output, output
    warnings = [line for line in output.splitlines() if '[WARN]' in line]
    # One warning per kind (throttled): the bad model, NaN, frame, backwards.
    assert len(warnings) == 4, warnings
    assert 'Traceback' not in output


def run_estimator(tmp_path, blocked, *ros_arguments):
    """Run the estimator node's main with ``blocked`` modules unimportable; return it."""
    code = ('import sys; from quat_ref_node.nodes.estimator import main; '
            'sys.exit(main(["estimator", "--ros-args", *sys.argv[1:]]))')
    return run_blocked(tmp_path, blocked, '-c', code, *ros_arguments)


def test_a_missing_library_is_one_line_naming_the_extra(tmp_path, monkeypatch):
    """With ahrs blocked: exit 1, one ERROR line with the extra and how to install it."""
    monkeypatch.setenv('PYTHONPATH', REPOSITORY)
    monkeypatch.setenv('ROS_DOMAIN_ID', str(DOMAIN_ID))
    result = run_estimator(tmp_path, ['ahrs'], '-p', 'estimator:=madgwick')
    assert result.returncode == 1, result.stderr
    errors = [line for line in result.stderr.splitlines() if 'ERROR' in line]
    assert len(errors) == 1 and errors[0].endswith(
        "the madgwick estimator needs the 'estimators' extra (ahrs cannot be imported): pip "
        "install 'quat_ref_node[estimators]', or in a checkout: make extras"), result.stderr
    assert 'Traceback' not in result.stderr


@pytest.mark.parametrize('arguments, message', [
    (['-p', 'estimator:=kalman'], "parameter 'estimator' = 'kalman' is invalid; expected one "
     'of vqf, fusion, madgwick, mahony, ekf, gtsam. See "estimator --help".'),
    (['-p', 'options:="[1, 2]"'], "parameter 'options' = '[1, 2]' is invalid; expected a JSON "
     'object, e.g. {"tauAcc": 1.0}. See "estimator --help".'),
    (['-p', 'output_topic:=bad topic'], "parameter 'output_topic' = 'bad topic' is invalid; "
     'expected a valid ROS topic name')])
def test_bad_parameters_are_one_line_and_status_2(tmp_path, monkeypatch, arguments, message):
    """An unknown filter, options that are no JSON object, a bad topic name."""
    monkeypatch.setenv('PYTHONPATH', REPOSITORY)
    monkeypatch.setenv('ROS_DOMAIN_ID', str(DOMAIN_ID))
    result = run_estimator(tmp_path, [], *arguments)
    assert result.returncode == 2, result.stderr
    errors = [line for line in result.stderr.splitlines() if 'ERROR' in line]
    assert len(errors) == 1 and message in errors[0], result.stderr


@pytest.mark.parametrize('options, model, message', [
    ('{"no_such_gain": 1.0}', MODEL, "unexpected keyword argument 'no_such_gain'"),
    ('{}', ModelDescription(model='precession', parameters=MODEL.parameters,
                            dt_ns=10_000_000, t0_ns=0),
     'corrects its tilt with the accelerometer')])
def test_a_filter_that_cannot_be_built_ends_the_node(context, processes, options, model,
                                                     message):
    """An option the library refuses, a model without gravity: one ERROR line, status 2."""
    namespace = '/estimator_unbuildable'
    executor = SingleThreadedExecutor(context=context)
    node = Node('model_sender', context=context, namespace=namespace)
    executor.add_node(node)
    try:
        node.create_publisher(String, 'quat_ref/model', LATCHED).publish(
            String(data=model.to_json()))
        processes.start('estimator', 'estimator', namespace, '-p', 'estimator:=vqf',
                        '-p', f"options:='{options}'")
        process = processes.children['estimator'][0]
        assert spin_until(executor, lambda: process.poll() is not None, 4 * TIMEOUT_S)
        output = processes.children['estimator'][1].text(TIMEOUT_S)
    finally:
        executor.remove_node(node)
        node.destroy_node()
        executor.shutdown()
    assert process.returncode == 2, child_report(process, output)
    errors = [line for line in output.splitlines() if 'ERROR' in line]
    assert len(errors) == 1 and 'cannot run the vqf filter on model precession' in errors[0] \
        and message in errors[0], output


def test_help_lists_the_parameters():
    """The --help of estimator: the table, the topics and the launch file."""
    result = subprocess.run(launch_file.executable_command('estimator', REPOSITORY)
                            + ['--help'], capture_output=True, text=True, timeout=TIMEOUT_S,
                            env=launch_file.checkout_environment(REPOSITORY))
    assert result.returncode == 0, result.stderr
    for name in ('estimator', 'options', 'input_topic', 'output_topic', 'model_topic',
                 'used_by.launch.xml'):
        assert name in result.stdout


@pytest.mark.parametrize('number', [signal.SIGINT, signal.SIGTERM])
def test_a_signal_ends_it_with_its_counts(processes, number):
    """Ctrl-C or SIGTERM while it waits for the model: status 0, the summary line, no trace."""
    stderr = processes.start('estimator', 'estimator', f'/estimator_signal_{int(number)}')
    assert stderr.wait_until(lambda lines: any('waiting for the model' in line
                                               for line in lines), 4 * TIMEOUT_S)
    process = processes.children['estimator'][0]
    process.send_signal(number)
    process.wait(timeout=4 * TIMEOUT_S)
    output = stderr.text(TIMEOUT_S)
    assert process.returncode == 0, child_report(process, output)
    assert '0 estimate(s) of vqf' in output and 'no model description' in output, output
    assert 'Traceback' not in output and 'KeyboardInterrupt' not in output, output


def test_an_estimator_started_after_the_gyro_starts_at_the_truth_of_its_first_tick(
        context, processes):
    """Ticks 1..100 missed: it starts one tick before its first message, not at t0's attitude."""
    namespace = '/estimator_late'
    executor = SingleThreadedExecutor(context=context)
    recorder = Recorder(context, namespace, ('estimate/imu',))
    truth = {}
    recorder.create_subscription(
        QuaternionStamped, 'truth/orientation',
        lambda m: truth.__setitem__(ns_from_time(m.header.stamp), m.quaternion), RELIABLE)
    executor.add_node(recorder)
    try:
        processes.start('virtual_gyro', 'virtual_gyro', namespace, '--params-file',
                        os.path.join(REPOSITORY, 'config', 'quat_ref.yaml'), '-p',
                        'clock_mode:=sim', '-p', 'linger:=0.0')
        assert spin_until(executor, lambda: recorder.count('imu/data_raw') >= 100,
                          4 * TIMEOUT_S)
        processes.start('estimator', 'estimator', namespace)

        def scored():
            stamps = orientations(recorder.messages['estimate/imu'])[0].tolist()
            return len(stamps) >= 100 and all(stamp in truth for stamp in stamps)
        assert spin_until(executor, scored, 4 * TIMEOUT_S)
        stopped = {key: processes.stop(key) for key in ('estimator', 'virtual_gyro')}
    finally:
        executor.remove_node(recorder)
        recorder.destroy_node()
        executor.shutdown()
    process, output = stopped['estimator']
    assert process.returncode == 0, child_report(process, output)
    assert 'the filter starts at the true attitude one tick before' in output, output
    stamps, estimates = orientations(recorder.messages['estimate/imu'][:100])
    assert stamps[0] > 100 * 10_000_000  # t0 = 0 in sim mode: it joined after tick 100

    def rotation(stamp):
        return Rotation.from_quat([truth[stamp].x, truth[stamp].y, truth[stamp].z,
                                   truth[stamp].w])
    angles = numpy.array([(rotation(stamp).inv() * Rotation.from_quat(q[[1, 2, 3, 0]]))
                          .magnitude() for stamp, q in zip(stamps, estimates)])
    # Exact data: VQF's start-up transient only (its accelerometer filter settling), well
    # below the offset a start at an earlier tick's attitude would carry.
    missed = (rotation(min(truth)).inv() * rotation(stamps[0] - 10_000_000)).magnitude()
    assert missed > 5e-3 and angles.max() < 1e-3, (missed, angles.max())
