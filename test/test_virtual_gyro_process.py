"""
The installed ``virtual_gyro`` executable in a subprocess, with a subscriber in this process.

Each node runs in its own namespace (so the namespace moves every relative topic) and in this
module's own ROS domain.
"""

import glob
import os
import re
import signal
import subprocess
import time

from child_process import child_report, LineReader
import numpy
import pytest
from quat_ref_node.core.motion.description import ModelDescription
from quat_ref_node.parameters import PARAMETERS, read_params_file, resolve
from rcl_interfaces.msg import Parameter as ParameterMessage, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from ros_test_domain import domain_id
from tf_stand_in import TF2_MSGS_INSTALLED
from virtual_gyro_listener import (Listener, node_ticks, REPOSITORY, spin_for, spin_until,
                                   start_node, take_the_rest, TIMEOUT_S, VIRTUAL_GYRO)

DOMAIN_ID = domain_id()
#: How long a node process may take to start, run and end, s.
PROCESS_TIMEOUT_S = 180.0
SUMMARY = re.compile(r'published (\d+) ticks .*; (\d+) late, lateness p50 [\d.]+ ms, '
                     r'p99 [\d.]+ ms, max [\d.]+ ms')
#: The pacing thread's log lines: the priority it was granted, real-time, given back.
PRIORITY = 'pacing thread: '
REALTIME = 'pacing thread: real-time priority'
GIVEN_BACK = 'pacing thread: normal priority again: every tick has been late'
MODEL = {'k1': 0.3, 'k2': -0.2, 'k3': 0.5, 'eta': 0.6, 'xi': 0.8}
MODEL_ARGUMENTS = [word for name, value in MODEL.items() for word in ('-p', f'{name}:={value!r}')]


def listen(executor, context, namespace: str, **options) -> Listener:
    """
    Return a spun listener in ``namespace``.

    :param executor: spins it.
    :param context: the rclpy context.
    :param namespace: the node's namespace.
    :param options: passed to :class:`Listener`.
    """
    listener = Listener(context, namespace=namespace, **options)
    executor.add_node(listener)
    return listener


def finish(executor, process: subprocess.Popen) -> tuple:
    """
    Spin while ``process`` runs; return its exit status and stderr once it has ended.

    :param executor: spins the listeners meanwhile.
    :param process: the node.
    """
    # A bound for a loaded machine, where several node processes start at once (each imports
    # rclpy, some numpy and scipy); a passing run waits only as long as the node runs.
    ended = spin_until(executor, lambda: process.poll() is not None, timeout_s=PROCESS_TIMEOUT_S)
    if not ended:
        process.kill()
    _, stderr = process.communicate()
    assert ended, f'{process.args} still running after {PROCESS_TIMEOUT_S} s: {stderr}'
    return process.returncode, stderr


def core_ticks(values: dict, t0_ns: int, ticks: int) -> dict:
    """
    Return the core's ticks 1..ticks for a configuration of the node, in the node's blocks.

    :param values: parameter values.
    :param t0_ns: the stamp of tick 0.
    :param ticks: the number of ticks.
    """
    config = resolve(values)
    description = config.description(t0_ns)
    # With navigation settings the node publishes the motion of the description.
    motion = None if description.navigation is None else description.build_motion()
    return node_ticks(description.build_model(), config.timebase(t0_ns), ticks,
                      config.modelled_gravity, motion)


def set_parameter(executor, context, node_name: str, name: str, value: float):
    """
    Call the node's SetParameters service with one double; return the result.

    :param executor: spins the client.
    :param context: the rclpy context.
    :param node_name: the node's full name.
    :param name: the parameter.
    :param value: the new value.
    """
    client_node = Listener(context, keys=(), name='parameter_client')
    executor.add_node(client_node)
    client = client_node.create_client(SetParameters, f'{node_name}/set_parameters')
    assert client.wait_for_service(timeout_sec=TIMEOUT_S)
    request = SetParameters.Request(parameters=[ParameterMessage(name=name, value=ParameterValue(
        type=ParameterType.PARAMETER_DOUBLE, double_value=value))])
    future = client.call_async(request)
    executor.spin_until_future_complete(future, timeout_sec=TIMEOUT_S)
    return future.result().results[0]


def test_help_lists_every_parameter_and_examples():
    """``virtual_gyro --help`` needs no ROS and documents the whole parameter table."""
    result = subprocess.run([VIRTUAL_GYRO, '--help'], capture_output=True, text=True,
                            timeout=TIMEOUT_S)
    assert result.returncode == 0, child_report(result)
    for spec in PARAMETERS:
        default = 'unset' if spec.default is None else repr(spec.default)  # an error term
        assert f'  {spec.name} = {default}  ({spec.allowed()}' in result.stdout
    assert 'examples:' in result.stdout and 'imu/data_raw' in result.stdout


def test_an_unreadable_params_file_is_a_usage_error_not_a_traceback(tmp_path):
    """A malformed or missing --params-file: exit status 2, the file named, no traceback."""
    malformed = tmp_path / 'malformed.yaml'
    malformed.write_text('virtual_gyro:\n  ros__parameters:\n    dt: [1\n')
    for path in (malformed, tmp_path / 'missing.yaml'):
        result = subprocess.run([VIRTUAL_GYRO, '--ros-args', '--params-file', str(path)],
                                capture_output=True, text=True, timeout=TIMEOUT_S)
        assert result.returncode == 2, child_report(result)
        assert f"parameter 'params file' = '{path}' is invalid" in result.stderr
        assert 'virtual_gyro --help' in result.stderr and 'Traceback' not in result.stderr


def test_wall_run_stamps_values_model_and_read_only_service(executor, context):
    """100 Hz for 1.5 s: 150 exact ticks, late model subscriber, SetParameters refused."""
    process = start_node(DOMAIN_ID, MODEL_ARGUMENTS + [
        '-p', 'dt:=0.01', '-p', 'duration:=1.5', '-p', 'wait_for_subscribers:=1',
        '-p', 'qos_depth:=1000', '-r', '__ns:=/wall'])
    try:
        listener = listen(executor, context, '/wall', keys=('orientation', 'pose', 'imu'))
        assert spin_until(executor, lambda: listener.count('imu') >= 20)
        late = listen(executor, context, '/wall', keys=('model',), name='late_listener')
        refused = set_parameter(executor, context, '/wall/virtual_gyro', 'k1', 0.9)
        not_sim = set_parameter(executor, context, '/wall/virtual_gyro', 'rate_multiplier', 2.0)
        assert spin_until(executor, lambda: late.count('model') == 1)
        status, stderr = finish(executor, process)
    finally:
        process.kill()
    take_the_rest(executor, listener)
    assert status == 0, child_report(process, stderr)
    assert not refused.successful and 'read-only' in refused.reason
    assert not not_sim.successful and 'clock_mode sim' in not_sim.reason
    description = ModelDescription.from_json(late.messages['model'][0].data)
    t0_ns, dt_ns = description.t0_ns, description.dt_ns
    assert abs(t0_ns - time.time_ns()) < 60 * 10**9, 'wall mode starts at the clock now'
    assert dt_ns == 10_000_000
    assert listener.stamps('imu') == [t0_ns + n * dt_ns for n in range(1, 151)]
    assert listener.stamps('orientation') == [t0_ns + n * dt_ns for n in range(151)]
    values = {**MODEL, 'dt': 0.01}
    core = core_ticks(values, t0_ns, 150)
    assert numpy.array_equal(listener.rates(), core['rates'])
    assert numpy.array_equal(listener.forces(), core['specific_force'])
    assert numpy.array_equal(listener.quaternions()[1:], core['quaternions'])
    assert numpy.array_equal(listener.quaternions('pose'), listener.quaternions())
    regenerated = description.build_model().quaternion_at_ticks(0, 151, dt_ns)
    assert numpy.array_equal(listener.quaternions(), regenerated)
    [summary] = [line for line in stderr.splitlines() if 'published' in line]
    assert SUMMARY.search(summary).group(1) == '150'


def test_wall_stamps_start_when_the_wait_for_subscribers_ends(executor, context):
    """Tick 0 is stamped with the clock when the run starts, after the wait, not before it."""
    process = start_node(DOMAIN_ID, ['-p', 'dt:=0.01', '-p', 'duration:=0.2', '-p',
                                     'wait_for_subscribers:=1', '-r', '__ns:=/waited'])
    try:
        for line in iter(process.stderr.readline, ''):
            if 'waiting for subscribers before tick 0' in line:
                break
        subscribed_ns = time.time_ns()
        listener = listen(executor, context, '/waited', keys=('orientation',))
        status, stderr = finish(executor, process)
    finally:
        process.kill()
    assert status == 0, child_report(process, stderr)
    stamps = listener.stamps('orientation')
    assert len(stamps) == 21 and stamps[0] >= subscribed_ns


def test_a_rate_the_machine_cannot_keep_up_with_gives_up_real_time_priority():
    """
    At 500 kHz no tick is ever early: a real-time pacing thread returns to normal priority.

    The node runs until it has said so (a second after its ticks fell behind, however fast this
    machine publishes them), then stops on SIGINT. Where real-time scheduling is refused (no
    CAP_SYS_NICE), there is no priority to give back: the test checks instead that the node
    says what it was granted and how to permit SCHED_FIFO, and that it gives nothing back.
    """
    process = start_node(DOMAIN_ID, ['-p', 'dt:=0.000002', '-p', 'qos_depth:=10',
                                     '-r', '__ns:=/overloaded'])
    stderr = LineReader(process.stderr)
    try:
        assert stderr.wait_until(lambda lines: any(PRIORITY in line for line in lines),
                                 TIMEOUT_S), ''.join(stderr.lines)
        realtime = REALTIME in next(line for line in stderr.lines if PRIORITY in line)
        if realtime:
            assert stderr.wait_until(lambda lines: any(GIVEN_BACK in line for line in lines),
                                     PROCESS_TIMEOUT_S), ''.join(stderr.lines)
        process.send_signal(signal.SIGINT)
        process.wait(timeout=TIMEOUT_S)
    finally:
        process.kill()
        process.wait()
    text = stderr.text(TIMEOUT_S)
    assert process.returncode == 0, child_report(process, text)
    summary = re.search(r'published (\d+) ticks', text)
    assert summary, text
    if realtime:
        assert text.index(REALTIME) < text.index(GIVEN_BACK) and int(summary.group(1)) > 0, text
    else:
        assert 'real-time scheduling refused' in text and 'permit SCHED_FIFO' in text, text
        assert GIVEN_BACK not in text, text


def test_sim_run_publishes_clock_with_model_time(executor, context):
    """Sim mode at full speed: /clock carries t0 = 0 plus n dt for every tick, tick 0 first."""
    process = start_node(DOMAIN_ID, MODEL_ARGUMENTS + [
        '-p', 'dt:=0.005', '-p', 'duration:=1.0', '-p', 'clock_mode:=sim',
        '-p', 'rate_multiplier:=0.0', '-p', 'wait_for_subscribers:=1', '-p', 'qos_depth:=1000',
        '-p', 'gravity:=0.0', '-r', '__ns:=/sim'])
    try:
        listener = listen(executor, context, '/sim')
        status, stderr = finish(executor, process)
    finally:
        process.kill()
    take_the_rest(executor, listener)
    assert status == 0, child_report(process, stderr)
    stamps = [n * 5_000_000 for n in range(201)]
    assert listener.stamps('clock') == stamps
    assert listener.stamps('orientation') == stamps
    assert listener.stamps('imu') == stamps[1:]
    assert not listener.forces().any()
    assert numpy.array_equal(listener.rates(), core_ticks({**MODEL, 'dt': 0.005}, 0, 200)['rates'])


def test_publish_pose_false_leaves_truth_pose_out(executor, context):
    """With publish_pose false no truth/pose publisher exists; every other message goes out."""
    process = start_node(DOMAIN_ID, MODEL_ARGUMENTS + [
        '-p', 'dt:=0.005', '-p', 'duration:=0.5', '-p', 'clock_mode:=sim',
        '-p', 'rate_multiplier:=0.0', '-p', 'wait_for_subscribers:=1', '-p', 'qos_depth:=1000',
        '-p', 'publish_pose:=false', '-r', '__ns:=/no_pose'])
    try:
        listener = listen(executor, context, '/no_pose')
        assert spin_until(executor, lambda: listener.count('imu') >= 1)
        pose_publishers = listener.count_publishers('/no_pose/truth/pose')
        status, stderr = finish(executor, process)
    finally:
        process.kill()
    take_the_rest(executor, listener)
    assert status == 0, child_report(process, stderr)
    assert pose_publishers == 0 and listener.count('pose') == 0
    stamps = [n * 5_000_000 for n in range(101)]
    assert listener.stamps('clock') == listener.stamps('orientation') == stamps
    assert listener.stamps('imu') == stamps[1:]
    assert 'truth/pose' not in stderr


def test_shipped_params_files_load_and_publish(executor, context):
    """Every config/*.yaml starts the node, which publishes that file's model."""
    paths = sorted(glob.glob(os.path.join(REPOSITORY, 'config', '*.yaml')))
    assert len(paths) >= 5
    processes, listeners = [], []
    try:
        for index, path in enumerate(paths):
            namespace = f'/config{index}'
            listeners.append(listen(executor, context, namespace,
                                    keys=('model', 'orientation', 'imu', 'truth_imu')))
            processes.append(start_node(DOMAIN_ID, [
                '--params-file', path, '-p', 'duration:=0.3', '-p', 'wait_for_subscribers:=1',
                '-p', 'qos_depth:=1000', '-r', f'__ns:={namespace}']))
        results = [finish(executor, process) for process in processes]
    finally:
        for process in processes:
            process.kill()
    for path, process, listener, (status, stderr) in zip(paths, processes, listeners, results):
        assert status == 0, child_report(process, stderr)
        # Each topic's last messages may still be queued when the process ends.
        take_the_rest(executor, listener)
        values = read_params_file(path).values
        values['duration'] = 0.3
        ticks = resolve(values).duration_ticks
        # With sensor errors the exact values are on truth/imu (tested in
        # test_sensor_errors_node.py); imu/data_raw carries them without.
        exact = 'imu' if resolve(values).errors.is_ideal else 'truth_imu'
        assert listener.count(exact) == ticks, path
        description = ModelDescription.from_json(listener.messages['model'][0].data)
        assert description.parameters == resolve(values).model_parameters, path
        core = core_ticks(values, description.t0_ns, ticks)
        assert numpy.array_equal(listener.rates(exact), core['rates']), path
        assert numpy.array_equal(listener.quaternions()[1:], core['quaternions']), path


@pytest.mark.parametrize('arguments, message', [
    (['-p', 'dt:=0.0'], "parameter 'dt' = 0.0 is invalid; expected a finite real number in "
                        '[1e-06, 10.0]'),
    (['-p', 'clock_mode:=fast'], "parameter 'clock_mode' = 'fast' is invalid; expected one of "
                                 'ros, sim, wall'),
    (['-p', 'eta:=0.5'], "parameter 'eta, xi' = (0.5, 0.0) is invalid; expected eta**2 + xi**2"),
])
def test_invalid_parameters_exit_non_zero_and_publish_nothing(executor, context, arguments,
                                                              message):
    """The error names the parameter, its value and the range; nothing reaches a subscriber."""
    listener = listen(executor, context, '/bad')
    process = start_node(DOMAIN_ID, arguments + ['-r', '__ns:=/bad'])
    try:
        status, stderr = finish(executor, process)
    finally:
        process.kill()
    spin_for(executor, 0.5)
    assert status == 2, child_report(process, stderr)
    assert message in stderr and 'nothing was published' in stderr
    assert all(listener.count(key) == 0 for key in listener.messages)


@pytest.mark.parametrize('signal_number', [signal.SIGINT, signal.SIGTERM])
def test_signals_end_cleanly_with_a_one_line_summary(executor, context, signal_number):
    """SIGINT and SIGTERM stop a run-forever node: exit 0 and one summary line."""
    namespace = f'/signal{int(signal_number)}'
    listener = listen(executor, context, namespace, keys=('imu',))
    process = start_node(DOMAIN_ID, ['-p', 'dt:=0.005', '-p', 'wait_for_subscribers:=1',
                                     '-r', f'__ns:={namespace}'])
    try:
        assert spin_until(executor, lambda: listener.count('imu') >= 10)
        process.send_signal(signal_number)
        status, stderr = finish(executor, process)
    finally:
        process.kill()
    assert status == 0, child_report(process, stderr)
    summaries = [line for line in stderr.splitlines() if SUMMARY.search(line)]
    assert len(summaries) == 1, stderr
    assert int(SUMMARY.search(summaries[0]).group(1)) >= listener.count('imu') >= 10
    assert 'Traceback' not in stderr and 'rosout' not in stderr


def test_parameters_that_change_nothing_are_named_at_start(executor, context, tmp_path):
    """A typo, another model's parameter and a params file with no section: three warnings."""
    other = tmp_path / 'madgwick.yaml'
    other.write_text('madgwick:\n  ros__parameters:\n    gain: 0.1\n', encoding='utf-8')
    listen(executor, context, '/ignored', keys=('imu',))
    process = start_node(DOMAIN_ID, [
        '-p', 'dtt:=0.01', '-p', 'model:=coning', '-p', 'k1:=5.0', '--params-file', str(other),
        '-p', 'duration:=0.05', '-p', 'wait_for_subscribers:=1', '-r', '__ns:=/ignored'])
    try:
        status, stderr = finish(executor, process)
    finally:
        process.kill()
    assert status == 0, child_report(process, stderr)
    assert (f"{other} has no section for node 'virtual_gyro' (its sections: madgwick)"
            in stderr)
    assert ('ignoring dtt (not a parameter of virtual_gyro; did you mean dt?); k1 (a parameter '
            'of model three_frequency, not of coning)') in stderr
    assert stderr.count('[WARN]') == 2


def test_publish_tf_without_tf2_msgs_is_one_warning_and_the_run_goes_on(executor, context):
    """publish_tf with tf2_msgs missing (as in the venv): one line naming the package, no /tf."""
    listener = listen(executor, context, '/tf_run', keys=('orientation', 'imu'))
    process = start_node(DOMAIN_ID, [
        '-p', 'publish_tf:=true', '-p', 'dt:=0.01', '-p', 'duration:=0.3',
        '-p', 'wait_for_subscribers:=1', '-r', '__ns:=/tf_run'])
    try:
        status, stderr = finish(executor, process)
    finally:
        process.kill()
    assert spin_until(executor, lambda: listener.count('imu') == 30)
    assert status == 0, child_report(process, stderr)
    [start] = [line for line in stderr.splitlines() if 'publishing' in line]
    warnings = [line for line in stderr.splitlines() if '[WARN]' in line]
    if TF2_MSGS_INSTALLED:  # a sourced ROS 2 install: the real thing
        assert '/tf' in start.split('publishing')[1].split(', ') and not warnings
    else:
        assert len(warnings) == 1, stderr
        assert 'publish_tf is true, but tf2_msgs is not installed' in warnings[0]
        assert 'sudo apt install ros-jazzy-tf2-msgs' in warnings[0]
        assert '/tf' not in start.split('publishing')[1].split(', ')
    assert SUMMARY.search(stderr).group(1) == '30'
    assert listener.count('orientation') == 31


@pytest.mark.parametrize('data', [
    b'virtual_gyro:\n  ros__parameters:\n    frame_id: \xff\xfe\n',
    b'virtual_gyro:\n  ros__parameters:\n    k1: ' + b'[' * 100000 + b']' * 100000 + b'\n',
])
def test_a_binary_or_deeply_nested_params_file_is_a_usage_error(tmp_path, data):
    """The node's --params-file is read by rcl: a bad file is exit status 2, never a crash."""
    path = tmp_path / 'hostile.yaml'
    path.write_bytes(data)
    result = subprocess.run([VIRTUAL_GYRO, '--ros-args', '--params-file', str(path)],
                            capture_output=True, text=True, timeout=TIMEOUT_S)
    assert result.returncode == 2, child_report(result)
    assert str(path) in result.stderr and 'Traceback' not in result.stderr


def test_a_start_time_past_the_int32_stamps_is_refused(executor, context):
    """builtin_interfaces/Time.sec is int32: a run whose stamps would wrap does not start."""
    listener = listen(executor, context, '/far', keys=('orientation',))
    process = start_node(DOMAIN_ID, ['-p', 'start_time_ns:=4611686018427387904',
                                     '-p', 'clock_mode:=sim', '-r', '__ns:=/far'])
    try:
        status, stderr = finish(executor, process)
    finally:
        process.kill()
    assert status == 2, child_report(process, stderr)
    assert "parameter 'start_time_ns' = 4611686018427387904 is invalid" in stderr
    assert 'nothing was published' in stderr and listener.count('orientation') == 0
