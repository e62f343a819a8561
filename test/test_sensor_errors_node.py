"""
The virtual_gyro node with sensor errors: what it publishes regenerates offline, bit for bit.

In-process runs (sim mode, as fast as possible) with a subscriber on every topic, each run in
its own namespace and its nodes destroyed before the next (a subscriber left behind would let
the next run start before its own subscriber is matched); then one subprocess run of the
shipped config/tactical_imu.yaml. The exact values are checked against the core's blocks,
which the core tests check against independent references; the measurement against the
error model rebuilt from the published descriptions alone, in blocks of another size; with
the magnetometer on, its three fields (imu/mag, truth/mag, truth/mag_bias) too.
"""

import os
from typing import Any, Dict, List, Mapping, Sequence, Tuple

from child_process import child_report
import numpy
import pytest
from quat_ref_node.core.errors import ParameterError
from quat_ref_node.core.imu.error_model import ErrorModelDescription
from quat_ref_node.core.imu.presets import error_model_spec
from quat_ref_node.core.imu.stream import ImuStream
from quat_ref_node.core.motion.description import ModelDescription
from quat_ref_node.core.motion.ticks import iter_blocks
from quat_ref_node.formats.topics import TOPICS
from quat_ref_node.nodes.virtual_gyro import FIRST_BLOCK_TICKS, VirtualGyro
from quat_ref_node.parameters import read_params_file, resolve
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from ros_test_domain import domain_id
from virtual_gyro_listener import (Listener, node_ticks, record_created_publishers,
                                   record_publishes, REPOSITORY, run_to_end, spin_until,
                                   start_node, take_the_rest, TIMEOUT_S)

DOMAIN_ID = domain_id()
MODEL = {'k1': 0.3, 'k2': -0.2, 'k3': 0.5, 'eta': 0.6, 'xi': 0.8}
DT_NS = 10_000_000
DT = DT_NS / 1e9
TICKS = 300  # more than one of the node's blocks
T0_NS = 1_700_000_000_123_456_789
GRAVITY = 9.80665
#: Every topic but /clock: a /clock subscription left in the graph by an earlier run would
#: count as a subscriber of the next run's /clock, which is not namespaced.
KEYS = ('model', 'imu_model', 'orientation', 'pose', 'truth_imu', 'imu_bias', 'imu')
#: A preset with terms of every kind on top: deterministic, Gauss-Markov, quantized, g-sensitive.
ERRORS = {'error_model': 'tactical', 'error_seed': 11, 'gyro.bias': [1.0e-4, -2.0e-4, 3.0e-4],
          'gyro.scale_factor': 1.0e-3, 'gyro.g_sensitivity': 1.0e-4,
          'gyro.markov.sigma': [2.0e-5], 'gyro.markov.tau': [5.0],
          'accel.bias': 0.01, 'accel.noise_density': 1.0e-3}
#: A block size that is not the node's and does not divide the run.
OFFLINE_BLOCK = 37
#: The exact IMU's topics: what a run without sensor errors publishes.
EXACT_TOPICS = {'model', 'clock', 'imu', 'orientation', 'pose'}
#: The node's topics with errors in sim mode: /tf is off by default, /diagnostics apart.
WITH_ERRORS = {'model', 'imu_model', 'clock', 'imu', 'truth_imu', 'imu_bias', 'orientation',
               'pose'}


def parameters(values: Mapping[str, Any]) -> List[Parameter]:
    """
    Return parameter overrides as a params file or ``-p`` gives them (dotted names too).

    :param values: parameter values by name.
    """
    return [Parameter(name, value=value) for name, value in values.items()]


def sim_values(duration_s: float, **values: Any) -> Dict[str, Any]:
    """
    Return a sim-mode run of the test model at full speed, waiting for one subscriber.

    :param duration_s: the model time, s.
    :param values: further parameters (error terms have dots: pass a dict with **).
    """
    return {**MODEL, 'dt': DT, 'duration': duration_s, 'clock_mode': 'sim',
            'rate_multiplier': 0.0, 'start_time_ns': T0_NS, 'wait_for_subscribers': 1,
            'gravity': GRAVITY, **values}


def run(context, namespace: str, values: Mapping[str, Any], ticks: int,
        keys: Sequence[str] = KEYS) -> Tuple[Listener, List[Tuple[str, int]], List[str],
                                             Listener]:
    """
    Run a node to its end with a listener in ``namespace``; destroy both; return what went out.

    :param context: the rclpy context.
    :param namespace: the run's namespace.
    :param values: the node's parameters.
    :param ticks: the expected number of ticks.
    :param keys: the listener's topic keys.
    :returns: the listener (its messages stay readable), every publish call as ``(topic key,
        stamp)`` (-1 for the descriptions), the keys of the node's publishers, and a listener
        of the latched descriptions created after the run.
    """
    node = VirtualGyro(context=context, namespace=namespace,
                       parameter_overrides=parameters(values))
    listener = Listener(context, namespace=namespace, keys=keys)
    sent = record_publishes(node)
    publishers = list(node.topic_publishers)
    executor = SingleThreadedExecutor(context=context)
    late = Listener(context, namespace=namespace, name='late_listener',
                    keys=[key for key in ('model', 'imu_model') if key in keys])
    try:
        executor.add_node(node)
        executor.add_node(listener)
        run_to_end(executor, node, listener, ticks)
        # A subscriber that joins after the run still gets the descriptions.
        executor.add_node(late)
        described = [key for key in ('model', 'imu_model') if key in publishers]
        spin_until(executor, lambda: all(late.count(key) for key in late.messages
                                         if key in described), TIMEOUT_S)
    finally:
        node.stop()
        executor.shutdown()
        for each in (late, listener, node):
            each.destroy_node()
    return listener, sent, publishers, late


@pytest.fixture(scope='module')
def error_run(context):
    """Run with the tactical preset and more terms for TICKS ticks."""
    return run(context, '/errors', sim_values(TICKS * DT, **ERRORS), TICKS)


def covariances(listener: Listener, key: str, field: str) -> numpy.ndarray:
    """
    Return a covariance field of every received message of ``key``, (N, 9).

    :param listener: the listener.
    :param key: the topic key.
    :param field: e.g. ``angular_velocity_covariance``.
    """
    return numpy.array([list(getattr(m, field)) for m in listener.messages[key]])


def regenerate(model_json: str, imu_model_json: str, ticks: int, block_size: int) -> dict:
    """
    Return ticks 1..ticks rebuilt from the two descriptions alone, in blocks of block_size.

    :param model_json: the text of quat_ref/model.
    :param imu_model_json: the text of quat_ref/imu_model.
    :param ticks: the number of ticks.
    :param block_size: the ticks per block.
    :returns: the fields of the joined :class:`MeasuredBlock` by name.
    """
    description = ModelDescription.from_json(model_json)
    stream = ImuStream.from_descriptions(description,
                                         ErrorModelDescription.from_json(imu_model_json))
    measured = [block.measured for block in stream.blocks(1, ticks, block_size)]
    assert len(measured) == -(-ticks // block_size)
    fields = ('stamps_ns', 'measured_rates', 'measured_specific_force', 'true_rates',
              'true_specific_force', 'gyro_bias_mean_rate', 'accel_bias_mean_force')
    return {field: numpy.concatenate([getattr(block, field) for block in measured])
            for field in fields}


def test_publish_order_with_errors(error_run):
    """
    The descriptions, tick 0's truth, then per tick imu, truth/imu, truth/imu_bias and truth.

    Nothing here subscribes to /clock: the node, a lazy publisher, never sends it.
    """
    _, sent, publishers, _ = error_run
    assert set(publishers) == WITH_ERRORS
    expected = [('model', -1), ('imu_model', -1), ('orientation', T0_NS), ('pose', T0_NS)]
    for n in range(1, TICKS + 1):
        expected += [(key, T0_NS + n * DT_NS) for key in
                     ('imu', 'truth_imu', 'imu_bias', 'orientation', 'pose')]
    assert sent == expected


def test_every_tick_of_every_topic_arrives_once(error_run):
    """Each per-tick topic: ticks 1..TICKS at t0 + n dt; the descriptions once."""
    listener, _, _, late = error_run
    stamps = [T0_NS + n * DT_NS for n in range(TICKS + 1)]
    for key in ('imu', 'truth_imu', 'imu_bias'):
        assert listener.stamps(key) == stamps[1:], key
        assert {m.header.frame_id for m in listener.messages[key]} == {'imu_link'}, key
    assert listener.stamps('orientation') == stamps
    assert listener.count('model') == listener.count('imu_model') == 1
    assert late.count('model') == late.count('imu_model') == 1
    assert late.messages['imu_model'][0].data == listener.messages['imu_model'][0].data


def test_imu_model_is_the_configured_error_model(error_run):
    """quat_ref/imu_model holds the resolved spec and the constants its seed draws."""
    listener, _, _, _ = error_run
    text = listener.messages['imu_model'][0].data
    description = ErrorModelDescription.from_json(text)
    config = resolve(sim_values(TICKS * DT, **ERRORS))
    assert description.spec == config.errors
    assert description.dt_ns == DT_NS
    assert description.spec.gyro.markov[0].tau == (5.0, 5.0, 5.0)
    assert text == config.error_model().description().to_json()


def test_regenerated_offline_bit_identical_in_other_blocks(error_run):
    """
    Rebuilt from the two descriptions alone, in blocks of 37 ticks: what was received.

    imu/data_raw, truth/imu and truth/imu_bias, bit for bit.
    """
    listener, _, _, _ = error_run
    assert TICKS % OFFLINE_BLOCK and TICKS > FIRST_BLOCK_TICKS  # the node's blocks are others
    offline = regenerate(listener.messages['model'][0].data,
                         listener.messages['imu_model'][0].data, TICKS, OFFLINE_BLOCK)
    assert offline['stamps_ns'].tolist() == listener.stamps('imu')
    pairs = [('imu', 'measured_rates', 'measured_specific_force'),
             ('truth_imu', 'true_rates', 'true_specific_force'),
             ('imu_bias', 'gyro_bias_mean_rate', 'accel_bias_mean_force')]
    for key, rates, forces in pairs:
        assert numpy.array_equal(listener.rates(key), offline[rates]), key
        assert numpy.array_equal(listener.forces(key), offline[forces]), key
    # The errors are there: the measurement is not the truth, the bias not zero.
    assert not numpy.array_equal(listener.rates('imu'), listener.rates('truth_imu'))
    assert (listener.rates('imu') != listener.rates('truth_imu')).all()
    assert (listener.forces('imu') != listener.forces('truth_imu')).all()
    assert (listener.rates('imu_bias') != 0.0).all()


def test_truth_imu_is_the_exact_core_values(error_run):
    """truth/imu carries what imu/data_raw carries without errors: the core's exact ticks."""
    listener, _, _, _ = error_run
    core = node_ticks(resolve(sim_values(TICKS * DT)).model, resolve(
        sim_values(TICKS * DT)).timebase(T0_NS), TICKS, GRAVITY)
    assert numpy.array_equal(listener.rates('truth_imu'), core['rates'])
    assert numpy.array_equal(listener.forces('truth_imu'), core['specific_force'])
    assert numpy.array_equal(listener.quaternions()[1:], core['quaternions'])
    for key in ('truth_imu', 'imu_bias'):
        for field in ('angular_velocity_covariance', 'linear_acceleration_covariance'):
            assert not covariances(listener, key, field).any(), (key, field)
        assert (covariances(listener, key, 'orientation_covariance')
                == [-1.0] + [0.0] * 8).all(), key


@pytest.mark.parametrize('gravity', [GRAVITY, 0.0])
def test_covariance_diagonals_are_the_white_noise_variances(context, gravity):
    """
    Only noise densities N: the diagonals are N**2 / dt, zeros elsewhere.

    The orientation is not provided. Without gravity only the gyro is simulated: the force is
    zero, its covariance unknown.
    """
    gyro_density = [1.0e-4, 2.0e-4, 3.0e-4]
    accel_density = [1.0e-3, 2.0e-3, 5.0e-3]
    ticks = 30
    listener, _, _, _ = run(context, f'/noise{int(gravity)}', sim_values(
        ticks * DT, gravity=gravity, error_model='custom', error_seed=3,
        **{'gyro.noise_density': gyro_density, 'accel.noise_density': accel_density}), ticks)
    for field, density in (('angular_velocity_covariance', gyro_density),
                           ('linear_acceleration_covariance', accel_density)):
        received = covariances(listener, 'imu', field)
        assert received.shape == (ticks, 9)
        if field.startswith('linear') and gravity == 0.0:
            assert not received.any()
            continue
        expected = numpy.zeros(9)
        expected[[0, 4, 8]] = [n * n / DT for n in density]  # σ of a mean over dt: N / √dt
        assert (received[:, [1, 2, 3, 5, 6, 7]] == 0.0).all()
        for row in received:
            numpy.testing.assert_allclose(row, expected, rtol=2e-16, atol=0.0)
    assert (covariances(listener, 'imu', 'orientation_covariance') == [-1.0] + [0.0] * 8).all()
    if gravity == 0.0:
        assert not listener.forces('imu').any() and not listener.forces('truth_imu').any()
    else:
        assert (listener.forces('imu') != listener.forces('truth_imu')).all()
    assert (listener.rates('imu') != listener.rates('truth_imu')).all()


def test_error_model_none_publishes_the_exact_imu_only(context):
    """error_model none (a seed set): the exact gyro's topics, exact values, covariances 0."""
    listener, sent, publishers, late = run(
        context, '/none', sim_values(TICKS * DT, error_model='none', error_seed=12345), TICKS)
    assert set(publishers) == EXACT_TOPICS
    assert {key for key, _ in sent} == EXACT_TOPICS - {'clock'}  # nobody here hears /clock
    assert listener.count('truth_imu') == listener.count('imu_bias') == 0
    assert listener.count('imu_model') == late.count('imu_model') == 0
    assert listener.count('imu') == TICKS and late.count('model') == 1
    config = resolve(sim_values(TICKS * DT))
    core = node_ticks(config.model, config.timebase(T0_NS), TICKS, GRAVITY)
    assert numpy.array_equal(listener.rates(), core['rates'])
    assert numpy.array_equal(listener.forces(), core['specific_force'])
    for field in ('angular_velocity_covariance', 'linear_acceleration_covariance'):
        assert not covariances(listener, 'imu', field).any()


def test_custom_with_every_term_off_still_publishes_the_error_topics(context):
    """
    error_model custom with its terms at 0 publishes the error topics, as --help says.

    virtual_gyro --help marks truth/imu, truth/imu_bias and quat_ref/imu_model "only with
    sensor errors, error_model other than none"; the zero point of a sweep (custom,
    gyro.noise_density 0.0) must not lose the topics its scorer subscribes to.
    """
    node = VirtualGyro(context=context, namespace='/zero', parameter_overrides=parameters(
        sim_values(0.1, error_model='custom', **{'gyro.noise_density': 0.0})))
    try:
        assert node.config.errors.error_model == 'custom'
        assert set(node.topic_publishers) == WITH_ERRORS
    finally:
        node.destroy_node()


def test_a_params_file_sets_the_same_spec_in_the_node(context, tmp_path):
    """Nested sections in a params file, read by rcl: the spec of the same terms."""
    path = tmp_path / 'errors.yaml'
    path.write_text('/**:\n  ros__parameters:\n    error_model: custom\n    error_seed: 5\n'
                    '    gyro:\n      noise_density: [1.0e-5, 2.0e-5, 3.0e-5]\n'
                    '      misalignment: [0.0, 1.0e-3, 0.0, 0.0, 0.0, 2.0e-3, 0.0, 0.0, 0.0]\n'
                    '      range: 3\n'
                    '      quantization: delta\n      quantum: 1.0e-7\n'
                    '      markov:\n        sigma: [1.0e-5, 2.0e-5]\n'
                    '        tau: [10.0, 300.0]\n'
                    '    accel:\n      bias: 0.01\n', encoding='utf-8')
    node = VirtualGyro(context=context, namespace='/file',
                       cli_args=['--ros-args', '--params-file', str(path)])
    try:
        assert node.config.errors == error_model_spec('custom', 5, gyro={
            'noise_density': [1.0e-5, 2.0e-5, 3.0e-5],
            'misalignment': [[0.0, 1.0e-3, 0.0], [0.0, 0.0, 2.0e-3], [0.0, 0.0, 0.0]],
            'range': 3.0, 'quantization': 'delta', 'quantum': 1.0e-7,
            'markov': [(1.0e-5, 10.0), (2.0e-5, 300.0)]}, accel={'bias': 0.01})
        assert set(node.topic_publishers) == WITH_ERRORS - {'clock'}  # wall mode
    finally:
        node.destroy_node()


@pytest.mark.parametrize('values, name, quoted', [
    ({'error_model': 'custom', 'gyro.noise_density': -1.0e-5}, 'gyro.noise_density', '-1e-05'),
    ({'error_model': 'custom', 'gyro.bias': [1.0e-3, 2.0e-3]}, 'gyro.bias', '[0.001, 0.002]'),
    ({'error_model': 'custom', 'gyro.markov.sigma': [1.0e-5]}, 'gyro.markov.tau', 'None'),
    ({'error_model': 'custom', 'gyro.markov.sigma': [1.0e-5], 'gyro.markov.tau': [0.0]},
     'gyro.markov[0].tau', '0.0'),
    ({'error_model': 'custom', 'accel.quantization': 'delta'}, 'accel.quantum', '0.0'),
    ({'error_model': 'custom', 'gyro.quantization': 'round'}, 'gyro.quantization', "'round'"),
    ({'error_model': 'custom', 'gyro.range': 'wide'}, 'gyro.range', "'wide'"),
    ({'error_model': 'none', 'gyro.bias': 1.0e-3}, 'error_model', "'none'"),
    ({'error_model': 'military'}, 'error_model', "'military'"),
    ({'error_model': 'custom', 'error_seed': -1}, 'error_seed', '-1'),
])
def test_a_bad_term_is_refused_before_any_publisher(context, monkeypatch, values, name,
                                                    quoted):
    """A bad error parameter: ParameterError naming it and quoting the value; no publisher."""
    created = record_created_publishers(monkeypatch)
    with pytest.raises(ParameterError) as raised:
        VirtualGyro(context=context, namespace='/bad', parameter_overrides=parameters(
            sim_values(0.1, **values)))
    assert raised.value.name == name
    text = str(raised.value)
    assert f'parameter {name!r} = ' in text and 'expected' in text
    # rclpy gives arrays as array.array: the message quotes them as a list.
    assert quoted in text.split(' is invalid')[0], text
    assert not set(created) & {topic for topic, _ in TOPICS.values()}


def test_tactical_params_file_in_a_process(executor, context):
    """
    The shipped config/tactical_imu.yaml in a subprocess: a measurement and the exact truth.

    imu/data_raw is the measurement (not the truth), truth/imu the core's exact values, and
    the measurement and bias regenerate from the descriptions in a new process.
    """
    path = os.path.join(REPOSITORY, 'config', 'tactical_imu.yaml')
    namespace = '/tactical'
    listener = Listener(context, namespace=namespace, keys=KEYS)
    executor.add_node(listener)
    process = start_node(DOMAIN_ID, ['--params-file', path, '-p', 'duration:=0.5',
                                     '-p', 'wait_for_subscribers:=1', '-p', 'qos_depth:=1000',
                                     '-r', f'__ns:={namespace}'])
    try:
        spin_until(executor, lambda: process.poll() is not None)
        _, stderr = process.communicate(timeout=5.0)
    finally:
        process.kill()
    values = {**read_params_file(path).values, 'duration': 0.5}
    config = resolve(values)
    ticks = config.duration_ticks
    assert ticks == 100
    take_the_rest(executor, listener)
    assert process.returncode == 0, child_report(process, stderr)
    assert 'sensor errors tactical (seed 7)' in stderr
    description = ModelDescription.from_json(listener.messages['model'][0].data)
    assert listener.stamps('imu') == [description.t0_ns + n * config.dt_ns
                                      for n in range(1, ticks + 1)]
    core = node_ticks(description.build_model(), description.timebase(), ticks,
                      config.modelled_gravity)
    assert numpy.array_equal(listener.rates('truth_imu'), core['rates'])
    assert numpy.array_equal(listener.forces('truth_imu'), core['specific_force'])
    assert (listener.rates('imu') != listener.rates('truth_imu')).all()
    assert (listener.forces('imu') != listener.forces('truth_imu')).all()
    imu_model = listener.messages['imu_model'][0].data
    assert ErrorModelDescription.from_json(imu_model).spec == config.errors
    offline = regenerate(listener.messages['model'][0].data, imu_model, ticks, OFFLINE_BLOCK)
    assert numpy.array_equal(listener.rates('imu'), offline['measured_rates'])
    assert numpy.array_equal(listener.forces('imu'), offline['measured_specific_force'])
    assert numpy.array_equal(listener.rates('imu_bias'), offline['gyro_bias_mean_rate'])
    assert numpy.array_equal(listener.forces('imu_bias'), offline['accel_bias_mean_force'])


#: The magnetometer on with its errors: a noise density, an offset that drifts, a soft iron.
MAG_DENSITY = [3.0e-8, 4.0e-8, 5.0e-8]
MAG_ERRORS = {**ERRORS, 'error_model': 'custom', 'magnetometer': True,
              'mag.noise_density': MAG_DENSITY, 'mag.hard_iron': [2.0e-6, -1.0e-6, 5.0e-7],
              'mag.hard_iron_sigma': 1.0e-7, 'mag.soft_iron': 1.01,
              'mag.markov.sigma': [1.0e-7], 'mag.markov.tau': [2.0]}
MAG_KEYS = KEYS + ('mag', 'truth_mag', 'mag_bias')


def fields(listener: Listener, key: str) -> numpy.ndarray:
    """
    Return the magnetic_field of every received MagneticField of ``key``, (N, 3).

    :param listener: the listener.
    :param key: the topic key.
    """
    return numpy.array([[m.magnetic_field.x, m.magnetic_field.y, m.magnetic_field.z]
                        for m in listener.messages[key]])


@pytest.fixture(scope='module')
def mag_run(context):
    """Run with the magnetometer and its errors for TICKS ticks."""
    return run(context, '/mag_errors', sim_values(TICKS * DT, **MAG_ERRORS), TICKS, MAG_KEYS)


def test_magnetometer_errors_publish_order(mag_run):
    """Per tick imu/data_raw, imu/mag, truth/mag, truth/mag_bias, then the others as before."""
    listener, sent, publishers, _ = mag_run
    assert set(publishers) == WITH_ERRORS | {'mag', 'truth_mag', 'mag_bias'}
    expected = [('model', -1), ('imu_model', -1), ('orientation', T0_NS), ('pose', T0_NS)]
    for n in range(1, TICKS + 1):
        expected += [(key, T0_NS + n * DT_NS) for key in
                     ('imu', 'mag', 'truth_mag', 'mag_bias', 'truth_imu', 'imu_bias',
                      'orientation', 'pose')]
    assert sent == expected
    stamps = [T0_NS + n * DT_NS for n in range(1, TICKS + 1)]
    for key in ('mag', 'truth_mag', 'mag_bias'):
        assert listener.stamps(key) == stamps, key
        assert {m.header.frame_id for m in listener.messages[key]} == {'imu_link'}, key


def test_magnetometer_regenerated_offline_bit_identical_in_other_blocks(mag_run):
    """
    Rebuilt from the two descriptions alone, in blocks of 37 ticks: the three fields received.

    The exact field is the core's navigation block, as without errors; imu/mag carries
    N**2 / dt on its covariance diagonal, the two truths an unknown covariance.
    """
    listener, _, _, _ = mag_run
    description = ModelDescription.from_json(listener.messages['model'][0].data)
    errors = ErrorModelDescription.from_json(listener.messages['imu_model'][0].data)
    measured = [block.measured for block in ImuStream.from_descriptions(
        description, errors, magnetometer=True).blocks(1, TICKS, OFFLINE_BLOCK)]
    for key, name in (('mag', 'measured_magnetic_field'), ('truth_mag', 'true_magnetic_field'),
                      ('mag_bias', 'mag_bias_mean_field')):
        offline = numpy.concatenate([getattr(block, name) for block in measured])
        assert numpy.array_equal(fields(listener, key), offline), key
    config = resolve(sim_values(TICKS * DT, magnetometer=True))
    exact = numpy.concatenate([block.navigation.mean_magnetic_field for block in iter_blocks(
        config.model, config.timebase(T0_NS), 1, TICKS, config.modelled_gravity,
        motion=config.motion)])
    assert numpy.array_equal(fields(listener, 'truth_mag'), exact)
    assert (fields(listener, 'mag') != exact).all()
    assert (fields(listener, 'mag_bias') != 0.0).all()
    expected = numpy.zeros(9)
    expected[[0, 4, 8]] = [n * n / DT for n in MAG_DENSITY]
    for row in covariances(listener, 'mag', 'magnetic_field_covariance'):
        numpy.testing.assert_allclose(row, expected, rtol=2e-16, atol=0.0)
    for key in ('truth_mag', 'mag_bias'):
        assert not covariances(listener, key, 'magnetic_field_covariance').any(), key
    # The gyro's and accelerometer's topics are what the same errors give without a field.
    inertial = [block.measured for block in ImuStream.from_descriptions(
        description, errors).blocks(1, TICKS, OFFLINE_BLOCK)]
    assert numpy.array_equal(listener.rates('imu'), numpy.concatenate(
        [block.measured_rates for block in inertial]))
    assert numpy.array_equal(listener.forces('imu'), numpy.concatenate(
        [block.measured_specific_force for block in inertial]))


def test_errors_without_the_magnetometer_publish_no_magnetometer_topic(context):
    """Sensor errors with mag terms but the magnetometer off: no imu/mag, truth/mag, bias."""
    node = VirtualGyro(context=context, namespace='/no_mag', parameter_overrides=parameters(
        sim_values(0.1, **{**MAG_ERRORS, 'magnetometer': False})))
    try:
        assert set(node.topic_publishers) == WITH_ERRORS
    finally:
        node.destroy_node()
