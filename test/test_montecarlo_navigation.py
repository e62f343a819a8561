"""
Campaigns take every motion the node takes: navigation-grade, Δv, magnetometer, vibration.

A campaign motion read from config/navigation.yaml keeps its Earth rate, circle, lever arm,
mounting and magnetometer; a user's estimator receives the same measured increments, velocity
increments and field as ``quat_ref increments`` prints for that motion and seed (another
consumer of the measured-IMU stream, read back from its CSV); the shipped navigation campaign
(examples/navigation_campaign.yaml, shortened) gives the same runs table on one and on two
Dask workers.
"""

import csv
import os

import numpy
import pytest
from quat_ref_node.cli import main
from quat_ref_node.core.campaign.campaign_file import parse_campaign
from quat_ref_node.core.campaign.computation import compute_run
from quat_ref_node.parameters import (NAVIGATION_PARAMETERS, read_params_file, resolve,
                                      VIBRATION_PARAMETERS)
import yaml

REPOSITORY = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
EXAMPLES = os.path.join(REPOSITORY, 'examples')
NAVIGATION = os.path.join(REPOSITORY, 'config', 'navigation.yaml')
TESTS = os.path.dirname(os.path.abspath(__file__))
#: What the recording estimator was handed, per run seed.
RECEIVED = {}


def recording_estimator(setup):
    """Return a step that records its inputs and holds the initial attitude (for the test)."""
    received = RECEIVED.setdefault(setup['seed'], {'setup': setup, 'dtheta': [], 'dv': [],
                                                   'mag': []})

    def step(stamps_ns, dtheta, dv, mag):
        received['dtheta'].append(dtheta.copy())
        received['dv'].append(None if dv is None else dv.copy())
        received['mag'].append(None if mag is None else mag.copy())
        return numpy.tile(setup['initial_attitude'], (len(stamps_ns), 1))

    return step


def parse(document):
    """Return the runs of a campaign document, read as ``quat_ref montecarlo`` reads one."""
    return parse_campaign(document, REPOSITORY,
                          lambda path, node: read_params_file(path, node).values, resolve,
                          [row.name for row in NAVIGATION_PARAMETERS + VIBRATION_PARAMETERS]
                          ).runs


def test_a_navigation_motion_keeps_every_part_of_the_params_file():
    """Earth rate, translation, lever arm, mounting and magnetometer reach the run."""
    spec = parse({'motions': [{'params_file': 'config/navigation.yaml'}], 'errors': ['none'],
                  'seeds': [0], 'durations': [1.0], 'estimators': ['rotvec2']})[0]
    values = dict(spec.motion_values)
    file_values = read_params_file(NAVIGATION).values
    for name in ('earth_rate', 'latitude', 'translation', 'translation.radius',
                 'translation.speed', 'lever_arm', 'mounting_rpy', 'magnetometer',
                 'mag.intensity', 'mag.inclination'):
        assert values[name] == file_values[name], name
    config = resolve(values)
    assert config.motion is not None and config.magnetometer


def increments_columns(tmp_path, seed, ticks):
    """Return the columns of ``quat_ref increments`` for the navigation file with errors."""
    out = tmp_path / f'increments_{seed}.csv'
    assert main(['increments', '--params', NAVIGATION, '--error-model', 'consumer',
                 '--error-seed', str(seed), '--count', str(ticks), '--out', str(out)]) == 0
    with open(out, newline='') as stream:
        rows = list(csv.DictReader(stream))
    return {name: numpy.array([float(row[name]) for row in rows]) for name in rows[0]}


def test_a_user_estimator_receives_the_measured_increments_velocity_and_field(tmp_path):
    """dtheta, dv and mag equal what quat_ref increments prints for the same motion and seed."""
    RECEIVED.clear()
    document = {'motions': [{'params_file': 'config/navigation.yaml'}], 'errors': ['consumer'],
                'seeds': [3], 'durations': [3.0], 'block_size': 128,
                'estimators': [{'name': 'recorder', 'path': TESTS,
                                'entry_point': 'test_montecarlo_navigation:recording_estimator'}]}
    spec = parse(document)[0]
    result = compute_run(spec, resolve)
    assert result.ok, result.row['message']
    received = RECEIVED[3]
    setup = received['setup']
    assert setup['navigation']['earth_rate'] is True
    assert setup['navigation']['magnetic_field']['intensity'] == 4.8e-5
    ticks = result.row['ticks']
    assert ticks == 300
    columns = increments_columns(tmp_path, 3, ticks)
    dt = setup['dt']
    dtheta = numpy.concatenate(received['dtheta'])
    dv = numpy.concatenate(received['dv'])
    mag = numpy.concatenate(received['mag'])
    for axis, name in enumerate('xyz'):
        assert numpy.array_equal(dtheta[:, axis], columns[f'dtheta_meas_{name}'])
        numpy.testing.assert_allclose(dv[:, axis] / dt, columns[f'f_meas_{name}'],
                                      rtol=4e-16, atol=0.0)
        assert numpy.array_equal(mag[:, axis], columns[f'm_meas_{name}'])
    # Scored against the IMU's own attitude (mounted 90 deg about z), not the body's.
    truth = numpy.stack([columns[name] for name in ('qw', 'qx', 'qy', 'qz')], axis=1)
    initial = numpy.asarray(setup['initial_attitude'])
    angles = 2.0 * numpy.arccos(numpy.clip(numpy.abs(truth @ initial), 0.0, 1.0))
    assert result.row['max_rad'] == pytest.approx(angles.max(), rel=1e-6)


def test_a_vibrated_motion_reaches_the_estimator_as_quat_ref_increments_prints_it(tmp_path):
    """vibration.* of a params file and of an entry reach the run: the increments of its model."""
    params = tmp_path / 'vibrated.yaml'
    params.write_text('virtual_gyro:\n  ros__parameters:\n    model: coning\n    alpha: 0.02\n'
                      '    omega: 12.0\n    dt: 0.002\n'
                      '    vibration.tones: [0.0, 0.001, 37.0, 0.3, 2.0, 0.0005, 81.0, 0.0]\n')
    RECEIVED.clear()
    recorder = {'name': 'recorder', 'path': TESTS,
                'entry_point': 'test_montecarlo_navigation:recording_estimator'}
    spec = parse({'motions': [{'params_file': str(params)}], 'errors': ['none'], 'seeds': [5],
                  'durations': [1.0], 'estimators': [recorder]})[0]
    assert dict(spec.motion_values)['vibration.tones'] == [0.0, 0.001, 37.0, 0.3, 2.0, 0.0005,
                                                           81.0, 0.0]
    assert compute_run(spec, resolve).ok
    out = tmp_path / 'increments.csv'
    assert main(['increments', '--params', str(params), '--count', '500', '--out',
                 str(out)]) == 0
    with open(out, newline='') as stream:
        rows = list(csv.DictReader(stream))
    printed = numpy.array([[float(row[f'dtheta_{axis}']) for axis in 'xyz'] for row in rows])
    assert numpy.array_equal(numpy.concatenate(RECEIVED[5]['dtheta']), printed)
    inline = parse({'motions': [{'model': 'coning', 'alpha': 0.02, 'omega': 12.0, 'dt': 0.002,
                                 'vibration.preset': 'coning'}], 'errors': ['none'],
                    'seeds': [5], 'durations': [1.0], 'estimators': ['rotvec2']})[0]
    assert dict(inline.motion_values)['vibration.preset'] == 'coning'
    plain = parse({'motions': [{'model': 'coning', 'alpha': 0.02, 'omega': 12.0, 'dt': 0.002}],
                   'errors': ['none'], 'seeds': [5], 'durations': [1.0],
                   'estimators': ['rotvec2']})[0]
    assert inline.key != plain.key


def shortened_example(tmp_path):
    """Return the shipped navigation campaign with fewer seeds and a shorter duration."""
    with open(os.path.join(EXAMPLES, 'navigation_campaign.yaml')) as stream:
        document = yaml.safe_load(stream)
    for motion in document['motions']:
        motion['params_file'] = os.path.join(EXAMPLES, motion['params_file'])
    for estimator in document['estimators']:
        if isinstance(estimator, dict):
            estimator['path'] = os.path.join(EXAMPLES, estimator['path'])
    document['seeds'] = {'first': 0, 'count': 2}
    document['durations'] = [2.0]
    path = tmp_path / 'navigation_campaign.yaml'
    path.write_text(yaml.safe_dump(document))
    return path


def runs_table(folder):
    """Return the runs table of a results folder, timing columns aside, as text."""
    with open(folder / 'runs.csv', newline='') as stream:
        rows = list(csv.DictReader(stream))
    return [{name: value for name, value in row.items()
             if name not in ('compute_s', 'ticks_per_s')} for row in rows]


def test_the_navigation_campaign_is_the_same_on_one_and_two_workers(tmp_path):
    """The example runs on a local Dask cluster of 1 and of 2 workers with identical rows."""
    campaign = shortened_example(tmp_path)
    tables = []
    for workers in (1, 2):
        out = tmp_path / f'results_{workers}'
        assert main(['montecarlo', str(campaign), '--engine', 'dask', '--workers', str(workers),
                     '--format', 'csv', '--out', str(out)]) == 0
        tables.append(runs_table(out))
    assert len(tables[0]) == 2 * 2 * 2
    assert all(row['status'] == 'ok' and row['motion'] == 'navigation' for row in tables[0])
    assert tables[0] == tables[1]
