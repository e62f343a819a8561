"""
The front end's exact output and the temperature, wherever the stream goes: bags, increments.

A bag with a front end holds ``truth/imu_front_end``, the stream's ``StreamBlock.front_end``
bit for bit (a sensor without a front end: its true mean, as ``truth/imu``), stamped as
``imu/data_raw``; with a temperature ``imu/temperature``, whose readings are checked here
against scipy quadrature of the warm-up profile written in the test. Both regenerate from the
bag's two descriptions alone. ``quat_ref increments`` gives the same values as columns; with
both off nothing of either exists.
"""

import contextlib
import io
import math

import numpy
import pytest
from quat_ref_node.cli import main
from quat_ref_node.core.imu.error_model import ErrorModelDescription
from quat_ref_node.core.imu.stream import ImuStream
from quat_ref_node.formats import cdr, ros_conversion
from quat_ref_node.formats.bags import bag_topic_keys, BagReader, offered_qos, write_bag
from quat_ref_node.parameters import resolve
from rclpy.serialization import serialize_message
from scipy.integrate import quad
from sensor_msgs.msg import Temperature
import yaml

TICKS = 150
DT_NS = 10_000_000
GRAVITY = 9.80665
#: The warm-up of the test: from 25 to 40 deg C with a time constant of 0.7 s.
START_C, END_C, TAU_S = 25.0, 40.0, 0.7
#: A front end on the gyro alone, and a temperature warming up.
PARAMETERS = {'model': 'coning', 'alpha': 0.4, 'omega': 9.0, 'dt': DT_NS / 1e9,
              'gravity': GRAVITY, 'error_model': 'tactical', 'error_seed': 3,
              'front_end.gyro.output': 'sampled', 'front_end.gyro.analog': 'first_order',
              'front_end.gyro.bandwidth_hz': 6.0, 'temperature.preset': 'mems_warm_up',
              'temperature.tau': TAU_S}
#: A FIFO sensor timing with drops and copies.
TIMING = {'timing.preset': 'usb_fifo', 'timing.drop_probability': 0.05,
          'timing.duplicate_probability': 0.05, 'timing.seed': 4}
SENSOR_TOPICS = ('/imu/data_raw', '/truth/imu', '/truth/imu_front_end', '/imu/temperature')


def read_bag(path: str) -> dict:
    """Return topic -> (log times, stamps, messages) of the bag's sensor topics."""
    found = {}
    with BagReader(path) as reader:
        for topic in SENSOR_TOPICS:
            pairs = list(reader.messages(topic))
            found[topic] = ([time for time, _ in pairs],
                            [ros_conversion.ns_from_time(m.header.stamp) for _, m in pairs],
                            [m for _, m in pairs])
        model = reader.model_description('/quat_ref/model')
        errors = [ErrorModelDescription.from_json(m.data)
                  for _, m in reader.messages('/quat_ref/imu_model')]
    return {'topics': found, 'model': model, 'errors': errors[0]}


def vectors(messages: list, field: str) -> numpy.ndarray:
    """Return a Vector3 field of Imu messages, (N, 3)."""
    return numpy.array([[getattr(m, field).x, getattr(m, field).y, getattr(m, field).z]
                        for m in messages])


def warm_up_tick_mean(tick: int) -> float:
    """Return the warm-up temperature's mean over tick ``tick``, by quadrature, deg C."""
    dt = DT_NS / 1e9
    value, _ = quad(lambda t: END_C + (START_C - END_C) * math.exp(-t / TAU_S),
                    (tick - 1) * dt, tick * dt, epsabs=1e-14, epsrel=1e-14)
    return value / dt


@pytest.fixture(scope='module')
def ticks_bag(tmp_path_factory):
    """Write a bag of the ideal timing with the front end and the temperature; read it."""
    path = str(tmp_path_factory.mktemp('wiring') / 'bag')
    write_bag(resolve(PARAMETERS), path, ticks=TICKS, block_ticks=64)
    return read_bag(path)


def test_the_bag_holds_the_front_ends_output_and_the_temperature(ticks_bag):
    """truth/imu_front_end is block.front_end; imu/temperature is block.measured.temperature."""
    topics = ticks_bag['topics']
    block = next(resolve(PARAMETERS).imu_stream(0).blocks(1, TICKS, TICKS))
    stamps = block.truth.stamps_ns.tolist()
    for topic in SENSOR_TOPICS:
        assert topics[topic][0] == topics[topic][1] == stamps, topic
    front_end = topics['/truth/imu_front_end'][2]
    assert numpy.array_equal(vectors(front_end, 'angular_velocity'), block.front_end.rates)
    assert numpy.array_equal(vectors(front_end, 'linear_acceleration'),
                             block.front_end.specific_force)
    # The accelerometer has no front end: its true mean, what truth/imu carries.
    truth = topics['/truth/imu'][2]
    assert numpy.array_equal(vectors(front_end, 'linear_acceleration'),
                             vectors(truth, 'linear_acceleration'))
    assert not numpy.allclose(vectors(front_end, 'angular_velocity'),
                              vectors(truth, 'angular_velocity'), atol=1e-3)
    assert all(m.angular_velocity_covariance.tolist() == [0.0] * 9 for m in front_end)
    readings = topics['/imu/temperature'][2]
    assert numpy.array_equal([m.temperature for m in readings], block.measured.temperature)
    assert {m.variance for m in readings} == {0.0}
    assert {m.header.frame_id for m in readings + front_end} == {'imu_link'}


def test_the_temperature_readings_are_the_warm_ups_tick_means(ticks_bag):
    """Each reading is the quadrature of T(t) over its tick (scipy), to 1e-12 deg C."""
    readings = [m.temperature for m in ticks_bag['topics']['/imu/temperature'][2]]
    expected = [warm_up_tick_mean(tick) for tick in range(1, TICKS + 1)]
    assert numpy.max(numpy.abs(numpy.subtract(readings, expected))) < 1e-12
    assert readings[-1] - readings[0] > 10.0  # it warmed up


def test_the_bags_descriptions_regenerate_both_bit_for_bit(ticks_bag):
    """ImuStream.from_descriptions of the bag's model and error model gives the same bits."""
    topics = ticks_bag['topics']
    stream = ImuStream.from_descriptions(ticks_bag['model'], ticks_bag['errors'])
    blocks = list(stream.blocks(1, TICKS, 37))

    def stacked(part):
        return numpy.concatenate([part(block) for block in blocks])
    assert numpy.array_equal(vectors(topics['/truth/imu_front_end'][2], 'angular_velocity'),
                             stacked(lambda block: block.front_end.rates))
    assert numpy.array_equal([m.temperature for m in topics['/imu/temperature'][2]],
                             stacked(lambda block: block.measured.temperature))
    assert numpy.array_equal(vectors(topics['/imu/data_raw'][2], 'angular_velocity'),
                             stacked(lambda block: block.measured.measured_rates))


def test_with_a_sensor_timing_both_go_with_each_delivered_message(tmp_path):
    """The messages' stamps, delivery times and samples are imu/data_raw's."""
    values = {**PARAMETERS, **TIMING}
    path = str(tmp_path / 'bag')
    write_bag(resolve(values), path, ticks=TICKS, block_ticks=64)
    topics = read_bag(path)['topics']
    block = next(resolve(values).imu_stream(0).blocks(1, TICKS, TICKS))
    delivered = block.delivered
    assert delivered.messages not in (0, TICKS)  # drops or copies
    for topic in SENSOR_TOPICS:
        assert topics[topic][0] == topics['/imu/data_raw'][0], topic
        assert topics[topic][1] == delivered.stamps_ns.tolist(), topic
    assert topics['/imu/data_raw'][0] == delivered.delivery_ns.tolist()
    rows = delivered.rows
    assert numpy.array_equal(vectors(topics['/truth/imu_front_end'][2], 'angular_velocity'),
                             block.front_end.rates[rows])
    assert numpy.array_equal(vectors(topics['/truth/imu_front_end'][2], 'linear_acceleration'),
                             block.front_end.specific_force[rows])
    assert numpy.array_equal([m.temperature for m in topics['/imu/temperature'][2]],
                             block.measured.temperature[rows])


def test_the_topics_exist_only_when_on():
    """Off: no key; a temperature only the accelerometer has, without gravity: no reading."""
    keys = bag_topic_keys(errors=True)
    assert 'front_end' not in keys and 'temperature' not in keys
    assert ros_conversion.sensor_topics(resolve({'error_model': 'tactical'})) == {
        'timing': False, 'front_end': False, 'temperature': False}
    assert ros_conversion.sensor_topics(resolve(PARAMETERS)) == {
        'timing': False, 'front_end': True, 'temperature': True}
    accel_only = {'error_model': 'custom', 'temperature.profile': 'constant',
                  'temperature.start': 30.0, 'temperature.accel_bias_k1': 1e-3}
    assert ros_conversion.sensor_topics(resolve(accel_only))['temperature']
    assert not ros_conversion.sensor_topics(resolve({**accel_only, 'gravity': 0.0}))[
        'temperature']
    assert next(resolve({**accel_only, 'gravity': 0.0}).imu_stream().blocks(
        1, 3)).measured.temperature is None
    qos = offered_qos(resolve(PARAMETERS))
    assert qos['front_end'] == qos['temperature'] == qos['truth_imu']


def test_the_temperature_layout_matches_rclpy_serializer():
    """The sensor_msgs/Temperature rows are rclpy's bytes (alignment bytes aside)."""
    for frame_id in ('imu_link', 'imu', 'a_longer_frame'):
        layout = cdr.temperature_layout(frame_id)
        row = layout.encode(1, {'stamp_sec': 12, 'stamp_nanosec': 345, 'temperature': 31.25,
                                'variance': 0.0})[0]
        message = Temperature(temperature=31.25, variance=0.0)
        message.header.stamp.sec, message.header.stamp.nanosec = 12, 345
        message.header.frame_id = frame_id
        expected = bytearray(serialize_message(message))
        for position in layout.padding:
            expected[position] = 0
        assert bytes(expected) == bytes(row), frame_id


def increments(tmp_path, values: dict, *argv: str) -> tuple:
    """Run ``quat_ref increments`` on a params file of ``values``; return (header, rows)."""
    path = tmp_path / 'params.yaml'
    path.write_text(yaml.safe_dump({'virtual_gyro': {'ros__parameters': values}}))
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(['increments', '--params', str(path), *argv]) == 0
    lines = out.getvalue().splitlines()
    return lines[0].split(','), numpy.array([[float(v) for v in line.split(',')]
                                             for line in lines[1:]])


def test_increments_has_the_front_end_and_temperature_columns(tmp_path):
    """dtheta_front_end_*, f_front_end_*, temperature_c and the scales: the stream's values."""
    header, rows = increments(tmp_path, PARAMETERS, '--count', '40')
    axes = ('x', 'y', 'z')
    block = next(resolve(PARAMETERS).imu_stream(0).blocks(1, 40))

    def columns(names):
        return rows[:, [header.index(name) for name in names]]
    assert numpy.array_equal(columns([f'dtheta_front_end_{a}' for a in axes]),
                             block.front_end.increments)
    assert numpy.array_equal(columns([f'f_front_end_{a}' for a in axes]),
                             block.front_end.specific_force)
    assert numpy.array_equal(columns(['temperature_c'])[:, 0], block.measured.temperature)
    for sensor in ('gyro', 'accel'):
        assert numpy.array_equal(columns([f'{sensor}_temperature_scale_{a}' for a in axes]),
                                 getattr(block.measured, f'{sensor}_temperature_scale'))
    assert numpy.max(numpy.abs(columns(['temperature_c'])[:, 0] - [
        warm_up_tick_mean(tick) for tick in range(1, 41)])) < 1e-12
    assert header.index('f_front_end_z') < header.index('temperature_c')


def test_increments_without_them_has_no_such_column(tmp_path):
    """Errors alone: no front-end or temperature column; without the force, the gyro's alone."""
    header, _ = increments(tmp_path, {'error_model': 'tactical', 'gravity': GRAVITY},
                           '--count', '3')
    assert not [name for name in header if 'front_end' in name or 'temperature' in name]
    without_force = {key: value for key, value in PARAMETERS.items() if key != 'gravity'}
    header, _ = increments(tmp_path, without_force, '--count', '3')
    assert [name for name in header if 'front_end' in name or 'temperature' in name] == [
        'dtheta_front_end_x', 'dtheta_front_end_y', 'dtheta_front_end_z', 'temperature_c',
        'gyro_temperature_scale_x', 'gyro_temperature_scale_y', 'gyro_temperature_scale_z']


def test_the_front_end_options_are_the_parameters(tmp_path, capsys):
    """--front-end-* set the rows of the same names: the same rows as a params file."""
    params = tmp_path / 'same.yaml'
    params.write_text('virtual_gyro:\n  ros__parameters:\n    error_model: custom\n'
                      '    front_end.gyro.output: sampled\n'
                      '    front_end.gyro.analog: butterworth\n    front_end.gyro.order: 3\n'
                      '    front_end.gyro.bandwidth_hz: [20.0, 30.0, 40.0]\n'
                      '    front_end.gyro.digital: cic\n'
                      '    front_end.gyro.sample_rate_hz: 800.0\n')
    assert main(['increments', '--params', str(params), '--count', '20']) == 0
    from_file = capsys.readouterr().out
    assert main(['increments', '--count', '20', '--error-model', 'custom',
                 '--front-end-gyro-output', 'sampled', '--front-end-gyro-analog', 'butterworth',
                 '--front-end-gyro-order', '3', '--front-end-gyro-bandwidth-hz', '20,30,40',
                 '--front-end-gyro-digital', 'cic',
                 '--front-end-gyro-sample-rate-hz', '800']) == 0
    assert capsys.readouterr().out == from_file
    assert ',dtheta_front_end_x,' in from_file.splitlines()[0]
    assert main(['increments', '--count', '20', '--error-model', 'custom',
                 '--front-end-gyro-output', 'sampled', '--front-end-gyro-analog', 'butterworth',
                 '--front-end-gyro-order', '3.5', '--front-end-gyro-bandwidth-hz', '20']) == 2
    assert capsys.readouterr().err.splitlines()[0] == (
        "quat_ref increments: error: parameter 'front_end.gyro.order' = 3.5 is invalid; "
        'expected an integer 1 .. 8')
