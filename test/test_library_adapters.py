"""
Tests of the libraries' attitude filters behind the user-estimator interface (docs/estimators.md).

Each adapter's quaternions equal, bit for bit, those of its library called here directly on the
same measured data (a consumer IMU on a spinning, precessing body), the conversions written
again here from the libraries' documented units and the pairing of docs/model.md §9; a
campaign names them as built-ins; ``quat_ref estimate`` writes the same quaternions into a new
bag, which ``quat_ref evaluate`` scores as a loop written here does; a missing library is one
line naming its extra.
"""

import json
import math
import os
import sys

import numpy
import pytest
from quat_ref_node.cli import main
from quat_ref_node.core.campaign.campaign_file import parse_campaign
from quat_ref_node.core.campaign.computation import compute_run
from quat_ref_node.core.campaign.runs import CampaignError
from quat_ref_node.core.errors import ExtraError
from quat_ref_node.core.estimators import library_adapters
from quat_ref_node.core.imu.error_model import ErrorModelSpec, ImuErrorModel
from quat_ref_node.core.imu.stream import ImuStream
from quat_ref_node.parameters import read_params_file, resolve
from rosbags.highlevel import AnyReader
from rosbags.typesys import get_typestore, Stores

REPOSITORY = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PRECESSION = os.path.join(REPOSITORY, 'config', 'precession.yaml')
NAMES = ('vqf', 'fusion', 'madgwick', 'mahony', 'ekf', 'gtsam')
#: Block sizes the adapters are fed in: their state must carry across blocks.
BLOCKS = (1, 70, 129)


def campaign(estimators=NAMES, grade='consumer', duration=2.0) -> dict:
    """Return a one-seed campaign on config/precession.yaml (6 rad/s, 10 ms ticks)."""
    return {'motions': [{'params_file': PRECESSION}], 'errors': [grade],
            'seeds': {'first': 3, 'count': 1}, 'durations': [duration],
            'estimators': list(estimators)}


def runs(document):
    """Return the runs of a campaign document."""
    return parse_campaign(document, REPOSITORY,
                          lambda path, node: read_params_file(path, node).values, resolve).runs


def measured_run(spec):
    """Return (setup, truth, dtheta, dv) of a run, as the campaign's stream makes them."""
    config = resolve(dict(spec.motion_values))
    timebase = config.timebase(0)
    errors = ErrorModelSpec.from_dict({**json.loads(spec.errors), 'seed': spec.seed})
    stream = ImuStream.of(config.model, timebase, config.modelled_gravity, config.motion,
                          ImuErrorModel(errors, timebase), config.magnetometer, None)
    ticks = round(spec.duration / timebase.dt)
    truth, dtheta, dv = [], [], []
    for block in stream.blocks(1, ticks):
        truth.append(block.truth.quaternions)
        dtheta.append(block.measured.measured_increments)
        dv.append(block.measured.measured_velocity_increments)
    setup = {'initial_attitude': stream.initial_truth().quaternions[0].copy(),
             'dt_ns': timebase.dt_ns, 'dt': timebase.dt, 'gravity': config.modelled_gravity,
             'options': dict(spec.estimator.options)}
    return setup, numpy.concatenate(truth), numpy.concatenate(dtheta), numpy.concatenate(dv)


def at_tick_start(force):
    """Return the force at each tick's start: the mean of the tick and the one before (§9)."""
    paired = force.copy()
    paired[1:] = (force[:-1] + force[1:]) / 2.0
    return paired


def at_tick_end(force):
    """Return the force at each tick's end: the tick's mean, extrapolated half a tick (§9)."""
    paired = force.copy()
    paired[1:] = (3.0 * force[1:] - force[:-1]) / 2.0
    return paired


def direct(name, setup, rates, force):
    """Call the library itself on mean rates and forces; return its quaternions."""
    dt, q0, gravity = setup['dt'], setup['initial_attitude'], setup['gravity']
    if name == 'vqf':
        from vqf import VQF
        filter_ = VQF(dt)
        state = filter_.state
        state['gyrQuat'] = q0
        filter_.state = state
        return filter_.updateBatch(numpy.ascontiguousarray(rates),
                                   numpy.ascontiguousarray(at_tick_end(force)))['quat6D']
    out = numpy.empty((len(rates), 4))
    if name == 'gtsam':
        import gtsam
        pim = gtsam.PreintegratedImuMeasurements(gtsam.PreintegrationParams.MakeSharedU(gravity),
                                                 gtsam.imuBias.ConstantBias())
        keyframe = gtsam.NavState(gtsam.Rot3.Quaternion(*q0), numpy.zeros(3), numpy.zeros(3))
        window = round(0.1 / dt)  # the default window, 0.1 s
        for n in range(len(rates)):
            pim.integrateMeasurement(force[n], rates[n], dt)
            state = pim.predict(keyframe, gtsam.imuBias.ConstantBias())
            out[n] = state.attitude().toQuaternion().coeffs()[[3, 0, 1, 2]]  # x, y, z, w
            if (n + 1) % window == 0:
                keyframe = state
                pim.resetIntegration()
        return out
    if name == 'fusion':
        import imufusion
        ahrs = imufusion.Ahrs()
        ahrs.set_settings(imufusion.AhrsSettings(sample_rate=1.0 / dt,
                                                 convention=imufusion.CONVENTION_NWU))
        ahrs.set_sample_period(dt)
        ahrs.set_quaternion(q0)
        ahrs.skip_startup()
        gyroscope = rates * (180.0 / math.pi)
        accelerometer = at_tick_start(force) / gravity
        for n in range(len(rates)):
            ahrs.update_no_magnetometer(gyroscope[n], accelerometer[n])
            out[n] = ahrs.get_quaternion()
        return out
    from ahrs.filters import EKF, Madgwick, Mahony
    if name == 'ekf':
        ekf = EKF(frequency=1.0 / dt, frame='NED')
        update, paired = (lambda q, n: ekf.update(q, gyr=rates[n], acc=acc[n], dt=dt),
                          at_tick_end(force))
    else:
        filter_ = (Madgwick if name == 'madgwick' else Mahony)(frequency=1.0 / dt)
        update, paired = (lambda q, n: filter_.updateIMU(q, gyr=rates[n], acc=acc[n], dt=dt),
                          at_tick_start(force))
    acc = paired
    q = q0
    for n in range(len(rates)):
        q = update(q, n)
        out[n] = q
    return out


def in_blocks(step, dtheta, dv):
    """Feed a step consecutive blocks of varying sizes; return all its quaternions."""
    out, start, index = [], 0, 0
    while start < len(dtheta):
        stop = start + BLOCKS[index % len(BLOCKS)]
        out.append(numpy.asarray(step(numpy.arange(start + 1, stop + 1)[:len(dtheta) - start],
                                      dtheta[start:stop], dv[start:stop], None)))
        start, index = stop, index + 1
    return numpy.concatenate(out)


def error_angles(truth, estimates):
    """Return the angle of conj(truth) * estimate per row (Fusion's are float32s)."""
    estimates = estimates / numpy.linalg.norm(estimates, axis=1, keepdims=True)
    w = numpy.abs(numpy.sum(truth * estimates, axis=1))
    return 2.0 * numpy.arccos(numpy.minimum(w, 1.0))


@pytest.fixture(scope='module')
def consumer_runs():
    """Return the five estimators' runs on the consumer grade, with their measured data."""
    return {spec.estimator.name: (spec, *measured_run(spec)) for spec in runs(campaign())}


@pytest.mark.parametrize('name', NAMES)
def test_an_adapter_gives_its_librarys_own_quaternions_bit_for_bit(consumer_runs, name):
    """The same data through the interface in blocks, and straight into the library: equal."""
    spec, setup, truth, dtheta, dv = consumer_runs[name]
    factory, _ = library_adapters.ADAPTERS[name]
    adapted = in_blocks(factory(dict(setup)), dtheta, dv)
    expected = direct(name, setup, dtheta / setup['dt'], dv / setup['dt'])
    assert adapted.shape == (len(dtheta), 4)
    assert numpy.array_equal(adapted, expected)
    # A real filter: it tracks the truth (tilt corrected), which an integrator of this gyro
    # does not (the campaign's rotvec2 on the same run: tenths of a radian).
    assert error_angles(truth, adapted).max() < 0.2


@pytest.mark.parametrize('name', NAMES)
def test_the_campaign_runs_the_adapter_and_scores_the_librarys_output(consumer_runs, name):
    """compute_run's final and max error angles are those of the direct call's quaternions."""
    spec, setup, truth, dtheta, dv = consumer_runs[name]
    assert spec.estimator.entry_point == library_adapters.entry_point(name)
    result = compute_run(spec, resolve)
    assert result.ok, result.row['message']
    angles = error_angles(truth, direct(name, setup, dtheta / setup['dt'], dv / setup['dt']))
    assert result.row['final_rad'] == pytest.approx(angles[-1], rel=1e-9, abs=1e-12)
    assert result.row['max_rad'] == pytest.approx(angles.max(), rel=1e-9)
    assert result.row['rms_rad'] == pytest.approx(math.sqrt(numpy.mean(angles ** 2)), rel=1e-9)


def test_gtsam_in_windows_of_one_tick_is_the_exact_exponential_of_each_increment():
    """A window of one tick: each tick's attitude is the last one times exp(dtheta / 2)."""
    spec = runs(campaign(['gtsam'], grade='none', duration=1.0))[0]
    setup, truth, dtheta, dv = measured_run(spec)
    step = library_adapters.make_gtsam({**setup, 'options': {'window_s': 1e-9}})
    estimates = step(None, dtheta, dv, None)
    q = setup['initial_attitude']
    expected = []
    for phi in dtheta:
        angle = math.sqrt(phi @ phi)
        d = numpy.concatenate([[math.cos(angle / 2)], math.sin(angle / 2) / angle * phi])
        q = numpy.array([q[0] * d[0] - q[1:] @ d[1:],
                         *(q[0] * d[1:] + d[0] * q[1:] + numpy.cross(q[1:], d[1:]))])
        expected.append(q)
    expected = numpy.array(expected)
    # gtsam returns the quaternion with w >= 0: the same rotation as -q.
    signs = numpy.sign(numpy.sum(estimates * expected, axis=1))[:, None]
    assert numpy.max(numpy.abs(estimates - signs * expected)) < 1e-12


def test_the_paired_force_beats_the_stamped_one_on_a_fast_spin():
    """docs/model.md §9: fed as stamped, Mahony's tilt is off by about |u x w| dt / 2."""
    spec = runs({**campaign(['mahony'], grade='none', duration=10.0)})[0]
    setup, truth, dtheta, dv = measured_run(spec)
    errors = {}
    for timing in library_adapters.ACCEL_TIMINGS:
        options = {'accel_timing': timing, 'k_P': 1.0}
        step = library_adapters.make_mahony({**setup, 'options': options})
        errors[timing] = error_angles(truth, step(None, dtheta, dv, None))[-200:].mean()
    assert errors['paired'] < errors['stamped'] / 10


def test_a_campaign_names_the_libraries_as_built_ins(tmp_path, capsys):
    """estimators: [vqf, fusion] on the command line: every run ok, one summary line each."""
    path = tmp_path / 'adapters.yaml'
    path.write_text(json.dumps(campaign(['vqf', 'fusion'], duration=1.0)))
    status = main(['montecarlo', str(path), '--engine', 'processes', '--workers', '1',
                   '--format', 'csv', '--out', str(tmp_path / 'out')])
    out = capsys.readouterr().out
    assert status == 0
    assert 'fusion / consumer / precession / 1 s: 1 runs' in out
    assert 'vqf / consumer / precession / 1 s: 1 runs' in out


def test_a_missing_library_is_named_with_its_extra(monkeypatch):
    """Without vqf: the factory and the campaign file say which extra to install."""
    monkeypatch.setitem(sys.modules, 'vqf', None)  # import vqf raises ImportError
    with pytest.raises(ExtraError, match=r"^the vqf estimator needs the 'estimators' extra "
                       r"\(vqf cannot be imported\): pip install 'quat_ref_node\[estimators\]'"):
        library_adapters.make_vqf({'gravity': 9.8, 'dt': 0.01, 'initial_attitude': [1, 0, 0, 0],
                                   'options': {}})
    with pytest.raises(CampaignError, match=r"'estimators\[1\]' = 'vqf' is invalid; expected "
                       r"an installed library: the vqf estimator needs the 'estimators' extra"):
        runs(campaign(['fusion', 'vqf']))


def test_an_adapter_without_gravity_is_refused():
    """The filters correct tilt with the accelerometer: no gravity, no run."""
    with pytest.raises(ValueError, match='corrects its tilt with the accelerometer'):
        library_adapters.make_fusion({'gravity': None, 'dt': 0.01, 'options': {},
                                      'initial_attitude': [1.0, 0.0, 0.0, 0.0]})


def read_topic(bag, topic):
    """Return (stamps, messages) of a topic, read with rosbags alone."""
    stamps, messages = [], []
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        connections = [c for c in reader.connections if c.topic == topic]
        for connection, _, data in reader.messages(connections):
            message = reader.deserialize(data, connection.msgtype)
            stamps.append(message.header.stamp.sec * 10 ** 9 + message.header.stamp.nanosec)
            messages.append(message)
    return numpy.array(stamps), messages


def vector(v):
    """Return a Vector3 as an array."""
    return numpy.array([v.x, v.y, v.z])


@pytest.mark.parametrize('name', ['vqf', 'fusion'])
def test_estimate_writes_the_librarys_output_and_evaluate_scores_it(tmp_path, capsys, name):
    """A bag's IMU through quat_ref estimate, then evaluate: a loop written here agrees."""
    raw, new = tmp_path / 'raw', tmp_path / 'new'
    assert main(['bag', '--params', PRECESSION, '--duration', '3', '--error-model', 'consumer',
                 '--error-seed', '5', '--out', str(raw)]) == 0
    capsys.readouterr()
    assert main(['estimate', str(raw), '--estimator', name, '--out', str(new)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[-1] == f'next: quat_ref evaluate {new} --estimate /estimate/imu'
    stamps, imu = read_topic(new, '/imu/data_raw')
    estimate_stamps, estimates = read_topic(new, '/estimate/imu')
    assert numpy.array_equal(stamps, estimate_stamps)
    truth_stamps, truth = read_topic(new, '/truth/orientation')
    rates = numpy.array([vector(m.angular_velocity) for m in imu])
    force = numpy.array([vector(m.linear_acceleration) for m in imu])
    setup = {'dt': 0.01, 'gravity': 9.80665, 'initial_attitude': numpy.array(
        [truth[0].quaternion.w, truth[0].quaternion.x, truth[0].quaternion.y,
         truth[0].quaternion.z]), 'options': {}}
    assert truth_stamps[0] == 0 and stamps[0] == 10 ** 7
    expected = direct(name, setup, rates, force)
    written = numpy.array([[m.orientation.w, m.orientation.x, m.orientation.y, m.orientation.z]
                           for m in estimates])
    assert numpy.array_equal(written, expected)
    assert all(m.header.frame_id == imu[0].header.frame_id for m in estimates)
    # Every topic of the source is copied, message for message.
    assert numpy.array_equal(read_topic(raw, '/imu/data_raw')[0], stamps)
    report = tmp_path / 'report.json'
    assert main(['evaluate', str(new), '--estimate', '/estimate/imu',
                 '--report', str(report)]) == 0
    summary = json.loads(report.read_text())
    by_stamp = {int(s): m.quaternion for s, m in zip(truth_stamps, truth)}
    true = numpy.array([[by_stamp[s].w, by_stamp[s].x, by_stamp[s].y, by_stamp[s].z]
                        for s in stamps])
    angles = error_angles(true, expected)
    assert summary['count'] == len(stamps) and summary['rejected_total'] == 0
    assert math.isfinite(summary['rms_rad'])
    assert summary['rms_rad'] == pytest.approx(math.sqrt(numpy.mean(angles ** 2)), rel=1e-9)
    assert summary['max_rad'] == pytest.approx(angles.max(), rel=1e-9)
    assert summary['nees']['excluded']['unknown'] == len(stamps)  # no covariance claimed


def test_estimate_refuses_an_existing_output_and_a_bag_without_model(tmp_path, capsys):
    """An existing --out is never overwritten; without the model there is no start or tick."""
    raw = tmp_path / 'raw'
    assert main(['bag', '--duration', '0.2', '--error-model', 'tactical', '--out',
                 str(raw)]) == 0
    capsys.readouterr()
    with pytest.raises(SystemExit) as stop:
        main(['estimate', str(raw), '--estimator', 'vqf', '--out', str(raw)])
    assert stop.value.code == 2
    assert capsys.readouterr().err.splitlines()[0] == (
        f"quat_ref estimate: error: argument --out: '{raw}' exists already; quat_ref never "
        'overwrites: choose another --out or delete it')
    assert main(['estimate', str(raw), '--estimator', 'vqf', '--out', str(tmp_path / 'x'),
                 '--model-topic', '/none']) == 2
    assert 'has no /none' in capsys.readouterr().err
    assert not os.path.exists(tmp_path / 'x')
