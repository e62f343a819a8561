"""
Sensor errors in ``quat_ref bag`` and ``quat_ref increments``.

A bag with errors holds the node's error topics and description; its measurement regenerates
from the bag's two descriptions alone, and it does not depend on the block size the bag was
written in. ``quat_ref increments`` gives the measurement, bias and saturation columns; a row's
errors depend on every earlier tick, so a window equals the same rows of a run from tick 1.
Closed forms written here: the saturation rule and the fixed bias.
"""

import contextlib
import io
import json
import os

import numpy
import pytest
from quat_ref_node.cli import main
from quat_ref_node.core.imu.error_model import ErrorModelDescription
from quat_ref_node.core.imu.stream import ImuStream
from quat_ref_node.formats.bags import BagReader, BLOCK_TICKS, write_bag
from quat_ref_node.parameters import resolve
from rosbags.rosbag2 import Reader
import yaml

TICKS = 200  # --duration 2 at the default dt = 0.01 s
DT_NS = 10_000_000
DT = DT_NS / 1e9
BAG_ERRORS = ['--error-model', 'tactical', '--error-seed', '7']
#: The bag's topics: (type, message count).
BAG_TOPICS = {
    '/quat_ref/model': ('std_msgs/msg/String', 1),
    '/quat_ref/imu_model': ('std_msgs/msg/String', 1),
    '/clock': ('rosgraph_msgs/msg/Clock', TICKS + 1),
    '/imu/data_raw': ('sensor_msgs/msg/Imu', TICKS),
    '/truth/imu': ('sensor_msgs/msg/Imu', TICKS),
    '/truth/imu_bias': ('sensor_msgs/msg/Imu', TICKS),
    '/truth/orientation': ('geometry_msgs/msg/QuaternionStamped', TICKS + 1),
    '/truth/pose': ('geometry_msgs/msg/PoseStamped', TICKS + 1),
    '/tf': ('tf2_msgs/msg/TFMessage', TICKS + 1),
}
MODEL_ARGS = ['--k1', '0.3', '--k2', '-0.2', '--k3', '0.5', '--eta', '0.6', '--xi', '0.8']
AXES = ('x', 'y', 'z')
HEADER = ['n', 't', 'dtheta_x', 'dtheta_y', 'dtheta_z', 'qw', 'qx', 'qy', 'qz']
GYRO_COLUMNS = [f'{name}_{axis}' for name in ('dtheta_meas', 'gyro_bias', 'gyro_sat')
                for axis in AXES]
ACCEL_COLUMNS = [f'{name}_{axis}' for name in ('f_meas', 'accel_bias', 'accel_sat')
                 for axis in AXES]


def raw_messages(path: str) -> list:
    """Return every (topic, log time, bytes) of a bag, in the order rosbags reads them."""
    with Reader(path) as reader:
        return [(c.topic, t, bytes(d)) for c, t, d in reader.messages()]


def vectors(messages: list, field: str) -> numpy.ndarray:
    """
    Return a Vector3 field of (log time, message) pairs, (N, 3).

    :param messages: what :meth:`BagReader.messages` yields.
    :param field: ``angular_velocity`` or ``linear_acceleration``.
    """
    return numpy.array([[getattr(m, field).x, getattr(m, field).y, getattr(m, field).z]
                        for _, m in messages])


@pytest.fixture(scope='module')
def cli_bag(tmp_path_factory):
    """Write ``quat_ref bag --error-model tactical --error-seed 7 --duration 2``."""
    out = str(tmp_path_factory.mktemp('errors') / 'tactical')
    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        status = main(['bag', *BAG_ERRORS, '--duration', '2', '--out', out])
    assert status == 0, stderr.getvalue()
    assert f'{TICKS} ticks' in stdout.getvalue()
    assert '/truth/imu_bias (200)' in stdout.getvalue()
    return out


def test_bag_topics_counts_and_error_model(cli_bag):
    """
    Exactly the node's topics with errors, with their counts; the imu model once.

    It equals the custom data, is latched like the model, and is the resolved tactical model
    of seed 7.
    """
    with BagReader(cli_bag) as reader:
        topics = reader.topics()
        assert {name: (topic.msgtype, topic.count) for name, topic in topics.items()} \
            == BAG_TOPICS
        [(stamp, message)] = list(reader.messages('/quat_ref/imu_model'))
    assert stamp == 0
    with open(os.path.join(cli_bag, 'metadata.yaml'), encoding='utf-8') as stream:
        metadata = yaml.safe_load(stream)['rosbag2_bagfile_information']
    assert metadata['custom_data']['quat_ref_node.imu_model'] == message.data
    description = ErrorModelDescription.from_json(message.data)
    assert description.spec == resolve({'error_model': 'tactical', 'error_seed': 7}).errors
    assert json.loads(message.data)['model']['seed'] == 7
    with Reader(cli_bag) as reader:
        qos = {c.topic: c.ext.offered_qos_profiles for c in reader.connections}
    for topic in ('/quat_ref/model', '/quat_ref/imu_model'):
        assert [(q.reliability.name, q.durability.name) for q in qos[topic]] == [
            ('RELIABLE', 'TRANSIENT_LOCAL')], topic
    for topic in ('/imu/data_raw', '/truth/imu', '/truth/imu_bias'):
        assert [q.durability.name for q in qos[topic]] == ['VOLATILE'], topic


def test_bag_measurement_regenerates_from_its_descriptions(cli_bag):
    """
    The measurement, truth and bias regenerate from the bag's descriptions alone.

    imu/data_raw, truth/imu and truth/imu_bias, in blocks of 37 ticks: bit-identical. The
    covariance diagonals are N**2/dt + q**2/(6 dt**2) (delta quantization).
    """
    with BagReader(cli_bag) as reader:
        description = reader.model_description('quat_ref/model')
        [(_, imu_model)] = list(reader.messages('/quat_ref/imu_model'))
        received = {topic: list(reader.messages(topic))
                    for topic in ('/imu/data_raw', '/truth/imu', '/truth/imu_bias')}
    stream = ImuStream.from_descriptions(description,
                                         ErrorModelDescription.from_json(imu_model.data))
    measured = [block.measured for block in stream.blocks(1, TICKS, block_size=37)]

    def joined(field):
        return numpy.concatenate([getattr(block, field) for block in measured])
    imu = received['/imu/data_raw']
    assert [stamp for stamp, _ in imu] == joined('stamps_ns').tolist()
    for topic, rates, forces in (
            ('/imu/data_raw', 'measured_rates', 'measured_specific_force'),
            ('/truth/imu', 'true_rates', 'true_specific_force'),
            ('/truth/imu_bias', 'gyro_bias_mean_rate', 'accel_bias_mean_force')):
        assert numpy.array_equal(vectors(received[topic], 'angular_velocity'),
                                 joined(rates)), topic
        assert numpy.array_equal(vectors(received[topic], 'linear_acceleration'),
                                 joined(forces)), topic
    assert (vectors(imu, 'angular_velocity') != joined('true_rates')).all()
    spec = stream.error_model.spec
    assert spec.gyro.quantization == spec.accel.quantization == 'delta'
    for field, sensor in (('angular_velocity_covariance', spec.gyro),
                          ('linear_acceleration_covariance', spec.accel)):
        expected = numpy.zeros(9)
        expected[[0, 4, 8]] = [n * n / DT + q * q / (6.0 * DT * DT)
                               for n, q in zip(sensor.noise_density, sensor.quantum)]
        for _, message in imu:
            numpy.testing.assert_allclose(getattr(message, field), expected, rtol=4e-16,
                                          atol=0.0)


def test_bags_in_other_blocks_hold_the_same_bytes(tmp_path, cli_bag):
    """Written 37 ticks at a time (the CLI: BLOCK_TICKS): every message's bytes the same."""
    assert BLOCK_TICKS > TICKS  # the CLI's bag is one block
    config = resolve({'error_model': 'tactical', 'error_seed': 7, 'duration': 2.0})
    expected = raw_messages(cli_bag)
    assert len(expected) == sum(count for _, count in BAG_TOPICS.values())
    out = str(tmp_path / 'blocks37')
    write_bag(config, out, block_ticks=37)
    assert raw_messages(out) == expected


def run_increments(capsys, *arguments: str):
    """
    Run ``quat_ref increments`` in-process; return the header and the rows as floats.

    :param capsys: pytest's capture fixture.
    :param arguments: the arguments after ``increments``.
    """
    status = main(['increments', *arguments])
    captured = capsys.readouterr()
    assert status == 0 and captured.err == '', captured.err
    lines = captured.out.splitlines()
    return lines[0].split(','), lines[1:], numpy.array(
        [[float(value) for value in line.split(',')] for line in lines[1:]])


def test_saturation_flags_exactly_the_ticks_beyond_the_range(capsys):
    """
    A range below the peak rate: gyro_sat_* is 1 exactly where |dtheta / dt| > range.

    The measurement there is +-range dt; elsewhere it is the truth.
    """
    limits = numpy.array([1.0, 0.6, 0.7])
    header, _, rows = run_increments(
        capsys, *MODEL_ARGS, '--dt', '0.01', '--count', '300', '--error-model', 'custom',
        '--gyro-range', ','.join(map(repr, limits.tolist())))
    column = {name: index for index, name in enumerate(header)}
    true = rows[:, [column[f'dtheta_{axis}'] for axis in AXES]]
    measured = rows[:, [column[f'dtheta_meas_{axis}'] for axis in AXES]]
    flags = rows[:, [column[f'gyro_sat_{axis}'] for axis in AXES]]
    rate = numpy.abs(true) / DT
    # No tick so near the range that rounding could decide; each axis both ways.
    assert (numpy.abs(rate - limits) > 1e-9).all()
    beyond = rate > limits
    assert beyond.any(axis=0).all() and (~beyond).any(axis=0).all()
    assert set(numpy.unique(flags)) <= {0.0, 1.0}
    assert numpy.array_equal(flags == 1.0, beyond)
    assert numpy.array_equal(measured[beyond], (numpy.sign(true) * limits * DT)[beyond])
    assert numpy.array_equal(measured[~beyond], true[~beyond])
    assert not rows[:, [column[f'gyro_bias_{axis}'] for axis in AXES]].any()


@pytest.mark.parametrize('gravity', [True, False])
def test_error_columns_are_named_and_a_window_equals_the_run_from_tick_1(capsys, gravity):
    """
    Columns as documented; a window equals the same rows of the run from tick 1.

    --start N0 --count M gives rows N0..N0+M-1 of the run from tick 1, character for
    character (the errors carry state from every earlier tick).
    """
    extra = ['--gravity', '9.80665'] if gravity else []
    common = [*MODEL_ARGS, '--dt', '0.01', *BAG_ERRORS, *extra]
    header, lines, rows = run_increments(capsys, *common, '--count', '250')
    expected_header = (HEADER + (['f_x', 'f_y', 'f_z'] if gravity else []) + GYRO_COLUMNS
                       + (ACCEL_COLUMNS if gravity else []))
    assert header == expected_header
    assert rows[:, 0].tolist() == list(range(1, 251))
    window_header, window, _ = run_increments(capsys, *common, '--start', '150', '--count',
                                              '60')
    assert window_header == header
    assert window == lines[149:209]
    column = {name: index for index, name in enumerate(header)}
    measured = rows[:, [column[f'dtheta_meas_{axis}'] for axis in AXES]]
    true = rows[:, [column[f'dtheta_{axis}'] for axis in AXES]]
    assert (measured != true).all()
    if gravity:
        force = rows[:, [column[f'f_{axis}'] for axis in AXES]]
        assert (rows[:, [column[f'f_meas_{axis}'] for axis in AXES]] != force).all()


def test_a_fixed_gyro_bias_adds_b_dt_to_each_increment(capsys):
    """
    A custom model with only a fixed bias b: measured - true = b dt.

    To an ulp of the increment; gyro_bias_* = b to an ulp of b; no tick saturated.
    """
    bias = numpy.array([1.0e-3, -2.0e-3, 5.0e-4])
    header, _, rows = run_increments(
        capsys, *MODEL_ARGS, '--dt', '0.01', '--count', '300', '--error-model', 'custom',
        '--gyro-bias=' + ','.join(map(repr, bias.tolist())))
    column = {name: index for index, name in enumerate(header)}
    true = rows[:, [column[f'dtheta_{axis}'] for axis in AXES]]
    measured = rows[:, [column[f'dtheta_meas_{axis}'] for axis in AXES]]
    # y = u + b dt, rounded once to the increment's ulp; b dt itself to its own half ulp.
    error = numpy.abs((measured - true) - bias * DT)
    assert (error <= numpy.spacing(numpy.abs(measured)) + numpy.spacing(bias * DT)).all()
    assert (measured != true).all()
    reported = rows[:, [column[f'gyro_bias_{axis}'] for axis in AXES]]
    assert (numpy.abs(reported - bias) <= 2.0 * numpy.spacing(numpy.abs(bias))).all()
    assert not rows[:, [column[f'gyro_sat_{axis}'] for axis in AXES]].any()
