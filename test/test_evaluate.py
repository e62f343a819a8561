"""
``quat_ref evaluate`` and the shared error metrics, against errors known by construction.

Estimates are the bag's own truth (decoded by rosbags) composed with a chosen body-frame error
through scipy's Rotation, written by rosbags' serializer; the expected statistics are computed
here with numpy from that chosen error, never through quat_ref_node's metrics.
"""

import json
import math
import os

from derived_bags import derive_bag, estimate_messages, read_truth, TYPESTORE
import numpy
import pytest
from quat_ref_node.cli import main
from quat_ref_node.core.scoring.error_statistics import ErrorStatistics
from quat_ref_node.core.scoring.tracker import ErrorTracker, REJECTIONS
from quat_ref_node.core.scoring.truth import truth_from_samples
from quat_ref_node.formats.bags import write_bag
from quat_ref_node.parameters import resolve
from scipy.spatial.transform import Rotation

TICKS = 1000
DT_NS = 20_000_000
AXIS = numpy.array([0.6, 0.8, 0.0])
#: The chosen error angle grows linearly: 1 mrad + 0.1 mrad/s.
ANGLE_0, ANGLE_RATE = 1e-3, 1e-4


def chosen_error(stamps_ns) -> numpy.ndarray:
    """Return the body-frame error rotation vectors put into the estimates, rad."""
    t = (numpy.asarray(stamps_ns) - stamps_ns[0] + DT_NS) * 1e-9
    return (ANGLE_0 + ANGLE_RATE * t)[:, None] * AXIS


@pytest.fixture(scope='module')
def truth_bag(tmp_path_factory):
    """Write a quat_ref bag of TICKS ticks; return its folder."""
    path = str(tmp_path_factory.mktemp('truth') / 'truth')
    write_bag(resolve({'k1': 0.3, 'k2': -0.2, 'k3': 0.5, 'dt': DT_NS * 1e-9,
                       'duration': TICKS * DT_NS * 1e-9}), path)
    return path


@pytest.fixture(scope='module')
def estimate_bags(tmp_path_factory, truth_bag):
    """Return bags with each estimate kind at the IMU stamps, error chosen_error(t)."""
    stamps, truth = read_truth(truth_bag)
    stamps, truth = stamps[1:], truth[1:]  # the IMU ticks 1 .. TICKS
    estimates = truth * Rotation.from_rotvec(chosen_error(stamps))
    folder = tmp_path_factory.mktemp('estimates')
    paths = {}
    for kind in ('imu', 'quaternion_stamped', 'pose_stamped', 'odometry'):
        paths[kind] = str(folder / kind)
        derive_bag(truth_bag, paths[kind],
                   {'/estimate': estimate_messages(kind, stamps, estimates)})
    paths['no_model'] = str(folder / 'no_model')
    derive_bag(truth_bag, paths['no_model'],
               {'/estimate': estimate_messages('pose_stamped', stamps, estimates)},
               drop=['/quat_ref/model'])
    paths['no_truth'] = str(folder / 'no_truth')
    derive_bag(truth_bag, paths['no_truth'],
               {'/estimate': estimate_messages('pose_stamped', stamps, estimates)},
               drop=['/quat_ref/model', '/truth/orientation'])
    heading = Rotation.from_euler('z', 1.2)
    paths['heading'] = str(folder / 'heading')
    derive_bag(truth_bag, paths['heading'], {
        '/estimate': estimate_messages('quaternion_stamped', stamps, heading * estimates)})
    return stamps, paths


def expected(stamps) -> dict:
    """Return the statistics of chosen_error, computed with numpy."""
    angles = numpy.linalg.norm(chosen_error(stamps), axis=1)
    return {'count': len(angles), 'max_rad': angles.max(), 'final_rad': angles[-1],
            'rms_rad': math.sqrt(numpy.mean(angles ** 2)),
            'drift_rate_rad_per_s': numpy.polyfit(stamps * 1e-9, angles, 1)[0]}


def run_evaluate(capsys, *args):
    """Run ``quat_ref evaluate`` in process; return (status, stdout, stderr)."""
    status = main(['evaluate', *map(str, args)])
    captured = capsys.readouterr()
    return status, captured.out, captured.err


@pytest.mark.parametrize('kind', ['imu', 'quaternion_stamped', 'pose_stamped', 'odometry'])
def test_every_estimate_type_gives_the_chosen_error(capsys, tmp_path, estimate_bags, kind):
    """The report's count, RMS, max, final and drift equal those of the chosen error."""
    stamps, paths = estimate_bags
    report = tmp_path / 'report.json'
    status, out, _ = run_evaluate(capsys, paths[kind], '--estimate', 'estimate', '--report',
                                  report)
    assert status == 0
    data = json.loads(report.read_text())
    for key, value in expected(stamps).items():
        assert data[key] == pytest.approx(value, rel=1e-9, abs=1e-15), key
    assert data['max_stamp_ns'] == data['final_stamp_ns'] == stamps[-1]
    assert data['rejected_total'] == 0 and data['estimate_type'] == kind
    assert data['truth'].startswith('regenerated from /quat_ref/model')
    assert f'{TICKS} used, 0 rejected' in out and 'drift rate' in out


@pytest.mark.parametrize('topic', ['/truth/pose', '/truth/orientation'])
def test_the_recorded_truth_has_exactly_zero_error(capsys, tmp_path, truth_bag, topic):
    """Truth regenerated at the recorded stamps is the recorded truth, bit for bit."""
    report = tmp_path / 'report.json'
    status, out, _ = run_evaluate(capsys, truth_bag, '--estimate', topic, '--threshold-deg', 0,
                                  '--report', report)
    assert status == 0 and 'PASS' in out
    data = json.loads(report.read_text())
    assert data['count'] == TICKS + 1
    assert data['max_rad'] == 0.0 and data['rms_rad'] == 0.0 and data['final_rad'] == 0.0


def test_threshold_gates_the_exit_status(capsys, estimate_bags):
    """Max error 3 mrad = 0.172 deg: passes at 0.2 deg (exit 0), fails at 0.15 deg (exit 1)."""
    path = estimate_bags[1]['quaternion_stamped']
    status, out, _ = run_evaluate(capsys, path, '--estimate', '/estimate', '--threshold-deg',
                                  0.2)
    assert status == 0 and 'threshold: PASS: max 0.171887 deg <= 0.2 deg' in out
    status, out, _ = run_evaluate(capsys, path, '--estimate', '/estimate', '--threshold-deg',
                                  0.15)
    assert status == 1 and 'threshold: FAIL: max 0.171887 deg > 0.15 deg' in out


def test_truth_topic_replaces_a_missing_model(capsys, tmp_path, estimate_bags):
    """Without quat_ref/model, truth/orientation at the same stamps gives the same error."""
    stamps, paths = estimate_bags
    report = tmp_path / 'report.json'
    status, out, _ = run_evaluate(capsys, paths['no_model'], '--estimate', '/estimate',
                                  '--report', report)
    assert status == 0 and 'matched by exact stamp' in out
    data = json.loads(report.read_text())
    assert data['max_rad'] == pytest.approx(expected(stamps)['max_rad'], rel=1e-12)
    assert data['count'] == TICKS


def test_alignment_removes_a_heading_offset(capsys, tmp_path, estimate_bags):
    """A 1.2 rad heading offset: none sees it, yaw and initial remove it."""
    stamps, paths = estimate_bags
    results = {}
    for align in ('none', 'yaw', 'initial'):
        report = tmp_path / f'{align}.json'
        status, _, _ = run_evaluate(capsys, paths['heading'], '--estimate', '/estimate',
                                    '--align', align, '--report', report)
        assert status == 0
        results[align] = json.loads(report.read_text())
    assert results['none']['max_rad'] > 1.0
    # Both remove the heading exactly; what they also remove of the first sample's own error
    # (|c_1| = 1.002 mrad) rotates along, so the max stays within |c_1| of the chosen max.
    first = numpy.linalg.norm(chosen_error(stamps)[0])
    for align in ('yaw', 'initial'):
        assert abs(results[align]['max_rad'] - expected(stamps)['max_rad']) <= first + 1e-12
    assert results['initial']['alignment_offset_rad'] is not None


def test_plot_is_a_png(capsys, tmp_path, estimate_bags):
    """--plot writes a PNG image."""
    plot = tmp_path / 'error.png'
    status, out, _ = run_evaluate(capsys, estimate_bags[1]['odometry'], '--estimate',
                                  '/estimate', '--plot', plot, '--threshold-deg', 1)
    assert status == 0 and f'plot: {plot}' in out
    assert plot.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


def test_plot_title_names_the_bag_not_its_path(capsys, tmp_path, estimate_bags, monkeypatch):
    """The figure says which bag by its folder's name: no path of this machine in it."""
    import quat_ref_node.cli.evaluate as evaluate

    titles = []
    monkeypatch.setattr(evaluate, 'draw_estimate_errors',
                        lambda kept, t0_ns, title, threshold: titles.append(title))
    monkeypatch.setattr(evaluate, 'save_png', lambda figure, path: None)
    bag = estimate_bags[1]['odometry']
    status, _, _ = run_evaluate(capsys, bag, '--estimate', '/estimate', '--plot',
                                tmp_path / 'unused.png', '--threshold-deg', 1)
    assert status == 0
    assert titles == [f'/estimate in {os.path.basename(str(bag))} (align none)']


def test_usage_errors_exit_2_with_a_clear_message(capsys, tmp_path, estimate_bags, truth_bag):
    """Missing topic (topics listed), no orientation type, unreadable bag, no truth at all."""
    paths = estimate_bags[1]
    status, _, err = run_evaluate(capsys, paths['imu'], '--estimate', '/ekf/odom')
    assert status == 2 and 'has no topic /ekf/odom' in err
    assert '/estimate (sensor_msgs/msg/Imu)' in err and '/truth/pose' in err
    status, _, err = run_evaluate(capsys, truth_bag, '--estimate', '/clock')
    assert status == 2 and 'carries no orientation' in err
    status, _, err = run_evaluate(capsys, tmp_path / 'nothing', '--estimate', '/estimate')
    assert status == 2 and 'no bag at' in err
    broken = tmp_path / 'broken'
    broken.mkdir()
    (broken / 'metadata.yaml').write_text('this is: [not a bag')
    status, _, err = run_evaluate(capsys, broken, '--estimate', '/estimate')
    assert status == 2 and 'cannot read' in err
    status, _, err = run_evaluate(capsys, paths['no_truth'], '--estimate', '/estimate')
    assert status == 2 and 'no truth to compare with' in err
    no_parameters = json.dumps({'format': 'quat_ref_node/model', 'format_version': 1,
                                'model': 'three_frequency', 'parameters': {}, 'dt_ns': DT_NS,
                                't0_ns': 0})
    derive_bag(truth_bag, str(tmp_path / 'bad_model'), {'/quat_ref/model': (
        'std_msgs/msg/String', [(0, TYPESTORE.types['std_msgs/msg/String'](data=no_parameters))])},
        drop=['/quat_ref/model'])
    status, _, err = run_evaluate(capsys, tmp_path / 'bad_model', '--estimate', '/truth/pose')
    assert status == 2 and 'does not hold a quat_ref_node model description' in err
    with pytest.raises(SystemExit) as stop:  # an existing path, a folder here, is refused
        run_evaluate(capsys, truth_bag, '--estimate', '/truth/pose', '--report', tmp_path)
    assert stop.value.code == 2 and 'exists already' in capsys.readouterr().err


def test_raw_imu_has_no_orientation(capsys, truth_bag):
    """imu/data_raw (orientation not provided) is refused: every message is rejected."""
    status, _, err = run_evaluate(capsys, truth_bag, '--estimate', 'imu/data_raw')
    assert status == 2 and f'{TICKS} no_orientation' in err


# --- --horizon-s: one bad stamp among good ones.

#: The good estimate after which the bad one was logged.
MIDDLE = TICKS // 2


@pytest.fixture(scope='module')
def bad_stamp_bags(tmp_path_factory, truth_bag):
    """
    Return the good stamps and bags of chosen_error estimates with one bad stamp among them.

    far: stamped sec = 2**31 - 1 (2038, the largest a ROS 2 stamp holds); near: 30 s after
    the good one before it, past the end of the 20 s run. The bad one is logged between two
    good ones, as a recorder receives it.
    """
    stamps, truth = read_truth(truth_bag)
    stamps, truth = stamps[1:], truth[1:]
    estimates = truth * Rotation.from_rotvec(chosen_error(stamps))
    msgtype, good = estimate_messages('quaternion_stamped', stamps, estimates)
    folder = tmp_path_factory.mktemp('bad_stamp')
    paths = {}
    for name, stamp in (('far', (2**31 - 1) * 10**9), ('near', int(stamps[MIDDLE]) + 30 * 10**9)):
        _, [(_, bad)] = estimate_messages('quaternion_stamped', [stamp], Rotation.identity(1))
        messages = good[:MIDDLE + 1] + [(int(stamps[MIDDLE]) + 1, bad)] + good[MIDDLE + 1:]
        paths[name] = str(folder / name)
        derive_bag(truth_bag, paths[name], {'/estimate': (msgtype, messages)})
    return stamps, paths


def evaluate_report(capsys, tmp_path, path, *options):
    """Run evaluate on /estimate with a report; return (status, stdout, report, nonzero)."""
    report = tmp_path / 'report.json'
    report.unlink(missing_ok=True)  # evaluate never overwrites; each run writes it anew
    status, out, err = run_evaluate(capsys, path, '--estimate', '/estimate', '--report', report,
                                    *options)
    assert status == 0, err
    data = json.loads(report.read_text())
    assert set(data['rejected']) == set(REJECTIONS)
    assert data['count'] + data['rejected_total'] == TICKS + 1  # every message is accounted for
    return out, data, {reason: count for reason, count in data['rejected'].items() if count}


@pytest.mark.parametrize('horizon_s', [None, 1e6, 0.02])
def test_one_stamp_far_ahead_is_rejected_the_rest_used(capsys, tmp_path, bad_stamp_bags,
                                                       horizon_s):
    """A stamp at sec = 2**31 - 1 is beyond any horizon; 0.02 s = dt still takes every step."""
    stamps, paths = bad_stamp_bags
    options = [] if horizon_s is None else ['--horizon-s', horizon_s]
    out, data, rejected = evaluate_report(capsys, tmp_path, paths['far'], *options)
    assert rejected == {'beyond_horizon': 1}
    for key, value in expected(stamps).items():
        assert data[key] == pytest.approx(value, rel=1e-9, abs=1e-15), key
    horizon_s = 60.0 if horizon_s is None else horizon_s
    assert data['horizon_ns'] == round(horizon_s * 1e9)
    assert f'samples: {TICKS} used, 1 rejected (1 beyond_horizon)' in out
    assert (f'beyond_horizon: 1 estimate(s) stamped more than {horizon_s:g} s after the last '
            'accepted one') in out and '--horizon-s sets it' in out


def test_a_horizon_shorter_than_a_step_rejects_every_estimate(capsys, bad_stamp_bags):
    """At 0.019 s no 20 ms step is taken, nor continues the one before: no usable estimate."""
    status, out, err = run_evaluate(capsys, bad_stamp_bags[1]['far'], '--estimate', '/estimate',
                                    '--horizon-s', 0.019)
    assert status == 2 and out == ''
    assert (f'no usable estimate on /estimate: samples: 0 used, {TICKS + 1} rejected '
            f'({TICKS + 1} beyond_horizon)') in err
    assert 'more than 0.019 s after the last accepted one' in err


def test_a_shorter_horizon_rejects_a_bad_stamp_the_default_takes(capsys, tmp_path,
                                                                 bad_stamp_bags):
    """30 s ahead is within 60 s: taken, every later good one is 'backwards'; 10 s rejects it."""
    stamps, paths = bad_stamp_bags
    out, data, rejected = evaluate_report(capsys, tmp_path, paths['near'])
    later = TICKS - MIDDLE - 1
    assert rejected == {'backwards': later} and data['count'] == MIDDLE + 2
    assert data['final_stamp_ns'] == stamps[MIDDLE] + 30 * 10**9
    out, data, rejected = evaluate_report(capsys, tmp_path, paths['near'], '--horizon-s', 10)
    assert rejected == {'beyond_horizon': 1} and data['horizon_ns'] == 10 * 10**9
    for key, value in expected(stamps).items():
        assert data[key] == pytest.approx(value, rel=1e-9, abs=1e-15), key


@pytest.mark.parametrize('value', ['0', '-1', 'nan', 'inf', '1e-10', '2e6'])
def test_a_bad_horizon_is_exit_2_naming_the_option(capsys, truth_bag, value):
    """A horizon outside [1 ns, 1e6 s] is refused before the bag is read."""
    status, out, err = run_evaluate(capsys, truth_bag, '--estimate', '/truth/pose',
                                    '--horizon-s', value)
    assert status == 2 and out == ''
    assert err.startswith("quat_ref evaluate: error: parameter '--horizon-s' = ")
    assert 'Traceback' not in err


# --- The shared metrics directly.

def test_error_vectors_match_scipy_for_random_rotations():
    """The error vector of conj(t) * e equals scipy's (t^-1 e).as_rotvec(), angles up to pi."""
    rng = numpy.random.default_rng(7)
    truth = Rotation.random(500, random_state=rng)
    estimate = Rotation.random(500, random_state=rng)
    stamps = numpy.arange(500, dtype=numpy.int64) * 1000
    wxyz = numpy.roll(truth.as_quat(), 1, axis=1)
    tracker = ErrorTracker(truth_from_samples(stamps, wxyz), 0)
    samples = tracker.add(stamps, -numpy.roll(estimate.as_quat(), 1, axis=1))  # sign is free
    assert numpy.allclose(samples.vectors, (truth.inv() * estimate).as_rotvec(), atol=1e-12)


def test_statistics_merge_batches_exactly():
    """Statistics fed in uneven batches equal numpy's over all samples at once."""
    rng = numpy.random.default_rng(11)
    stamps = numpy.cumsum(rng.integers(1, 10**7, 3000)).astype(numpy.int64) + 10**18
    angles = 1e-3 + 2e-5 * (stamps - stamps[0]) * 1e-9 + rng.normal(0.0, 1e-5, 3000)
    statistics = ErrorStatistics()
    for part_stamps, part_angles in zip(numpy.split(stamps, [1, 7, 2000]),
                                        numpy.split(angles, [1, 7, 2000])):
        statistics.add(part_stamps, part_angles)
    summary = statistics.summary()
    assert summary['count'] == 3000
    assert summary['rms_rad'] == pytest.approx(math.sqrt(numpy.mean(angles ** 2)), rel=1e-12)
    assert summary['max_rad'] == angles.max()
    assert summary['max_stamp_ns'] == stamps[numpy.argmax(angles)]
    slope = numpy.polyfit((stamps - stamps[0]) * 1e-9, angles, 1)[0]
    assert summary['drift_rate_rad_per_s'] == pytest.approx(slope, rel=1e-9)


def test_rejections_in_one_batch():
    """Bad samples are counted by reason; out-of-order ones compare with the accepted ones."""
    good = [1.0, 0.0, 0.0, 0.0]
    stamps = [100, 200, 150, 300, 50, 400, 400]
    quaternions = [good, good, good, [numpy.nan, 0, 0, 1], good, [0.0, 0.0, 1e-9, 0.0], good]
    tracker = ErrorTracker(truth_from_samples([100, 150, 200, 300, 400], [good] * 5), 60)
    samples = tracker.add(stamps, quaternions)
    assert samples.stamps_ns.tolist() == [100, 200, 400]
    assert {k: v for k, v in tracker.rejected.items() if v} == {
        'backwards': 1, 'not_finite': 1, 'before_start': 1, 'zero_norm': 1}
    later = tracker.add([350, 300, 400], [good, good, good])  # no truth, backwards, equal
    assert later.stamps_ns.tolist() == []
    assert tracker.rejected['backwards'] == 2 and tracker.rejected['no_truth'] == 1
    assert tracker.rejected['duplicate'] == 1  # counted once already
