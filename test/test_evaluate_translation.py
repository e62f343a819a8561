"""
``quat_ref evaluate`` scoring position and velocity, against offsets known by construction.

The bag's model moves on a circle (written here in closed form) on the rotating Earth. The
estimates, written with rosbags' own types, are stamped between the ticks; their position is
the closed-form circle at that stamp plus a chosen offset, and their Odometry twist the
closed-form velocity plus a chosen offset, turned into the body frame by the estimate's own
orientation (REP-105). The reported errors must be exactly those offsets.
"""

import json
import math

from derived_bags import derive_bag, estimate_messages, read_truth
import numpy
import pytest
from quat_ref_node.cli import main
from quat_ref_node.formats.bags import write_bag
from quat_ref_node.parameters import resolve
from scipy.spatial.transform import Rotation

TICKS = 400
DT_NS = 20_000_000
RADIUS, SPEED, OFFSET = 30.0, 5.0, (120.0, -40.0, 8.0)
#: Estimates are stamped this long after each tick: off the tick grid.
STAMP_SHIFT_NS = 7_654_321
POSITION_OFFSET = numpy.array([1.5, -2.0, 0.25])
VELOCITY_OFFSET = numpy.array([0.12, -0.05, 0.3])
#: Keys of an attitude-only report, as before positions were scored.
ATTITUDE_REPORT_KEYS = {
    'bag', 'estimate_topic', 'estimate_type', 'truth', 'threshold_deg', 'passed', 'count',
    'rms_rad', 'max_rad', 'max_stamp_ns', 'final_rad', 'final_stamp_ns', 'first_stamp_ns',
    'drift_rate_rad_per_s', 'tilt', 'yaw', 'nees', 't0_ns', 'rejected', 'rejected_total',
    'align', 'alignment_offset_rad', 'horizon_ns'}


def circle(t):
    """
    Return the body point's position and velocity on the circle at times t, reference frame.

    :param t: times, s, (N,).
    """
    w = SPEED / RADIUS
    position = numpy.column_stack([OFFSET[0] + RADIUS * numpy.cos(w * t),
                                   OFFSET[1] + RADIUS * numpy.sin(w * t),
                                   numpy.full(len(t), OFFSET[2])])
    velocity = numpy.column_stack([-SPEED * numpy.sin(w * t), SPEED * numpy.cos(w * t),
                                   numpy.zeros(len(t))])
    return position, velocity


@pytest.fixture(scope='module')
def bags(tmp_path_factory):
    """Return the estimate stamps and bags with pose_stamped, odometry and quaternion estimates."""
    folder = tmp_path_factory.mktemp('translation')
    truth_bag = str(folder / 'truth')
    write_bag(resolve({'model': 'coning', 'alpha': 0.1, 'omega': 2.0, 'dt': DT_NS * 1e-9,
                       'duration': TICKS * DT_NS * 1e-9, 'earth_rate': True,
                       'translation': 'circle', 'translation.radius': RADIUS,
                       'translation.speed': SPEED, 'position_offset': list(OFFSET)}),
              truth_bag)
    grid, truth = read_truth(truth_bag)
    stamps, orientations = grid[1:] + STAMP_SHIFT_NS, truth[1:]
    t = (stamps - grid[0]) * 1e-9
    positions, velocities = circle(t)
    body_velocities = orientations.inv().apply(velocities + VELOCITY_OFFSET)
    paths = {}
    for kind in ('pose_stamped', 'odometry', 'quaternion_stamped'):
        msgtype, messages = estimate_messages(kind, stamps, orientations)
        for (_, message), position, velocity in zip(messages, positions + POSITION_OFFSET,
                                                    body_velocities):
            pose = getattr(message, 'pose', None)
            pose = getattr(pose, 'pose', pose)
            if pose is not None:
                pose.position.x, pose.position.y, pose.position.z = position
            if kind == 'odometry':
                linear = message.twist.twist.linear
                linear.x, linear.y, linear.z = velocity
        paths[kind] = str(folder / kind)
        derive_bag(truth_bag, paths[kind], {'/estimate': (msgtype, messages)})
    paths['no_model'] = str(folder / 'no_model')
    derive_bag(truth_bag, paths['no_model'],
               {'/estimate': estimate_messages('odometry', grid[1:], truth[1:])},
               drop=['/quat_ref/model'])
    return stamps, paths


def report_of(capsys, tmp_path, path, *options):
    """Run ``quat_ref evaluate`` on a bag's /estimate; return (report, stdout)."""
    report = tmp_path / 'report.json'
    report.unlink(missing_ok=True)  # evaluate never overwrites; each run writes it anew
    status = main(['evaluate', path, '--estimate', '/estimate', '--report', str(report),
                   *options])
    out = capsys.readouterr().out
    assert status == 0, out
    return json.loads(report.read_text()), out


def check_constant(part, value, unit, stamps, tolerance):
    """
    Assert RMS, max and final of a constant error are ``value``, max first, final last.

    :param part: the statistics.
    :param value: the constant.
    :param unit: the unit in the keys.
    :param stamps: the estimate stamps.
    :param tolerance: the absolute tolerance.
    """
    for key in ('rms', 'max', 'final'):
        assert part[f'{key}_{unit}'] == pytest.approx(value, abs=tolerance), key
    assert abs(part[f'drift_rate_{unit}_per_s']) < tolerance
    assert stamps[0] <= part['max_stamp_ns'] <= stamps[-1]


@pytest.mark.parametrize('kind', ['pose_stamped', 'odometry'])
def test_a_known_position_offset_is_reported_exactly(capsys, tmp_path, bags, kind):
    stamps, paths = bags
    data, out = report_of(capsys, tmp_path, paths[kind])
    position = data['position']
    assert position['count'] == TICKS and position['not_finite'] == 0
    check_constant(position, float(numpy.linalg.norm(POSITION_OFFSET)), 'm', stamps, 1e-12)
    check_constant(position['horizontal'], math.hypot(*POSITION_OFFSET[:2]), 'm', stamps,
                   1e-12)
    check_constant(position['vertical'], POSITION_OFFSET[2], 'm', stamps, 1e-12)
    assert position['final_stamp_ns'] == stamps[-1]
    assert f'position error: RMS {numpy.linalg.norm(POSITION_OFFSET):.6g} m' in out
    assert 'position error, horizontal: RMS 2.5 m' in out
    assert ('velocity' in data) == (kind == 'odometry')


def test_a_known_velocity_offset_is_reported_exactly(capsys, tmp_path, bags):
    stamps, paths = bags
    data, out = report_of(capsys, tmp_path, paths['odometry'])
    velocity = data['velocity']
    assert velocity['count'] == TICKS and velocity['not_finite'] == 0
    assert 'horizontal' not in velocity
    check_constant(velocity, float(numpy.linalg.norm(VELOCITY_OFFSET)), 'm_per_s', stamps,
                   1e-12)
    assert f'velocity error: RMS {numpy.linalg.norm(VELOCITY_OFFSET):.6g} m/s' in out


def test_an_attitude_only_estimate_reports_as_before(capsys, tmp_path, bags):
    _, paths = bags
    data, out = report_of(capsys, tmp_path, paths['quaternion_stamped'])
    assert set(data) == ATTITUDE_REPORT_KEYS
    assert 'position' not in out and 'velocity' not in out


def test_without_the_model_positions_are_not_scored_and_a_note_says_why(capsys, tmp_path, bags):
    _, paths = bags
    data, out = report_of(capsys, tmp_path, paths['no_model'])
    assert 'position' not in data and 'velocity' not in data
    assert 'position: not scored: no /quat_ref/model in the bag' in out


def test_a_yaw_alignment_turns_the_estimators_frame_back(capsys, tmp_path, bags):
    """An estimator whose frame is turned about up by beta: its positions are turned too."""
    _, paths = bags
    heading = Rotation.from_euler('z', 0.7)
    grid, truth = read_truth(paths['odometry'])
    positions, _ = circle((grid[1:] - grid[0]) * 1e-9)
    msgtype, messages = estimate_messages('pose_stamped', grid[1:], heading * truth[1:])
    for (_, message), position in zip(messages, heading.apply(positions + POSITION_OFFSET)):
        message.pose.position.x, message.pose.position.y, message.pose.position.z = position
    turned = str(tmp_path / 'turned')
    derive_bag(paths['quaternion_stamped'], turned, {'/turned': (msgtype, messages)})
    data, _ = report_of(capsys, tmp_path, turned, '--align', 'yaw', '--estimate', '/turned')
    assert data['alignment_offset_rad'] == pytest.approx([0.0, 0.0, 0.7], abs=1e-12)
    check_constant(data['position'], float(numpy.linalg.norm(POSITION_OFFSET)), 'm', grid[1:],
                   1e-9)
    check_constant(data['position']['vertical'], POSITION_OFFSET[2], 'm', grid[1:], 1e-9)
    unaligned, _ = report_of(capsys, tmp_path, turned, '--estimate', '/turned')
    assert unaligned['position']['max_m'] > 10.0  # the turn alone moves it by tens of metres


def test_vector_statistics_merge_in_any_tree_as_one_run():
    """Three batches merged ((a b) c) and (a (b c)) equal one pass; the split is numpy's."""
    from quat_ref_node.core.scoring.translation_errors import VectorErrorStatistics

    generator = numpy.random.default_rng(7)
    stamps = numpy.cumsum(generator.integers(1, 10**7, 300)).astype(numpy.int64)
    errors = generator.normal(size=(300, 3))
    errors[17] = numpy.nan
    parts = []
    for chunk in (slice(0, 90), slice(90, 200), slice(200, 300)):
        part = VectorErrorStatistics('m', split=True)
        part.add(stamps[chunk], errors[chunk])
        parts.append(part)
    whole = VectorErrorStatistics('m', split=True)
    whole.add(stamps, errors)
    left = parts[0].merged(parts[1]).merged(parts[2]).summary()
    right = parts[0].merged(parts[1].merged(parts[2])).summary()
    finite = numpy.isfinite(errors).all(axis=1)
    vertical = errors[finite, 2]
    for merged in (left, right):
        assert merged['count'] == whole.summary()['count'] == 299 and merged['not_finite'] == 1
        assert merged['rms_m'] == pytest.approx(
            math.sqrt(numpy.mean(numpy.sum(errors[finite] ** 2, axis=1))), rel=1e-12)
        assert merged['vertical']['max_m'] == numpy.abs(vertical).max()
        assert merged['vertical']['final_m'] == vertical[-1]
        assert merged['horizontal']['drift_rate_m_per_s'] == pytest.approx(
            numpy.polyfit(stamps[finite] * 1e-9, numpy.hypot(*errors[finite, :2].T), 1)[0],
            rel=1e-6)
