"""
``quat_ref evaluate`` scoring each estimate against the truth of its own frame, mounted IMU.

The bag is written by ``quat_ref bag`` from a params file that mounts the IMU (mounting_rpy)
at a lever arm. The published truth/pose is the IMU's truth and truth/odometry the body's, so
each scores zero in auto mode; scored against the other frame, the error angle is the mounting
angle, computed here from the roll, pitch and yaw with elementary rotation matrices, and the
position error's norm the lever arm's length. Without a mounting and a lever arm the output
stays byte for byte what it was before the truth frame could be chosen.
"""

import json
import math

from derived_bags import derive_bag, TYPESTORE
import numpy
import pytest
from quat_ref_node.cli import main
from quat_ref_node.core.motion.description import ModelDescription
from quat_ref_node.core.scoring.truth import translation_truth_from_model, truth_from_model
from quat_ref_node.formats.bags import write_bag
from quat_ref_node.parameters import resolve
from rosbags.rosbag2 import Reader

ROLL, PITCH, YAW = 0.3, -0.2, 1.1
LEVER_ARM = (0.5, -0.3, 0.2)
TICKS = 200
PARAMS = f"""/**:
  ros__parameters:
    model: three_frequency
    k1: 0.3
    k2: -0.2
    k3: 0.5
    dt: 0.01
    gravity: 9.80665
    translation: circle
    translation.radius: 20.0
    translation.speed: 5.0
    lever_arm: {list(LEVER_ARM)}
    mounting_rpy: [{ROLL!r}, {PITCH!r}, {YAW!r}]
    body_frame_id: base_link
    publish_odometry: true
"""


def mounting_angle():
    """Return the angle of R = Rz(yaw) Ry(pitch) Rx(roll) (fixed-axis roll, pitch, yaw), rad."""
    c, s = math.cos, math.sin
    rx = numpy.array([[1, 0, 0], [0, c(ROLL), -s(ROLL)], [0, s(ROLL), c(ROLL)]])
    ry = numpy.array([[c(PITCH), 0, s(PITCH)], [0, 1, 0], [-s(PITCH), 0, c(PITCH)]])
    rz = numpy.array([[c(YAW), -s(YAW), 0], [s(YAW), c(YAW), 0], [0, 0, 1]])
    return math.acos((numpy.trace(rz @ ry @ rx) - 1.0) / 2.0)


def read_topic(path, topic):
    """Return the deserialized messages of a bag's topic, by rosbags."""
    with Reader(path) as reader:
        connections = [c for c in reader.connections if c.topic == topic]
        return [TYPESTORE.deserialize_cdr(data, connection.msgtype)
                for connection, _, data in reader.messages(connections)]


def stamp_of(message):
    """Return a message's header stamp, ns."""
    return message.header.stamp.sec * 10**9 + message.header.stamp.nanosec


@pytest.fixture(scope='module')
def mounted_bag(tmp_path_factory):
    """Write the mounted bag and one with Odometry estimates built from truth/pose."""
    folder = tmp_path_factory.mktemp('mounted')
    params = folder / 'mounted.yaml'
    params.write_text(PARAMS)
    path = str(folder / 'bag')
    assert main(['bag', '--params', str(params), '--duration', str(TICKS * 0.01),
                 '--out', path]) == 0
    poses = read_topic(path, '/truth/pose')
    derived = {}
    for child in ('imu_link', ''):
        messages = []
        for odometry, pose in zip(read_topic(path, '/truth/odometry'), poses):
            odometry.child_frame_id = child
            odometry.pose.pose = pose.pose  # the IMU's pose, velocity not scored below
            messages.append((stamp_of(pose), odometry))
        derived[child] = str(folder / f'odometry_{child or "empty"}')
        derive_bag(path, derived[child], {'/estimate': ('nav_msgs/msg/Odometry', messages)})
    return path, derived


def report_of(capsys, tmp_path, bag, topic, *options):
    """Run ``quat_ref evaluate``; return its report and stdout."""
    report = tmp_path / 'report.json'
    report.unlink(missing_ok=True)  # quat_ref never overwrites: a new run
    assert main(['evaluate', bag, '--estimate', topic, '--report', str(report), *options]) == 0
    return json.loads(report.read_text()), capsys.readouterr().out


def assert_constant(part, value, unit, tolerance):
    """Assert the RMS, max and final of a statistic are ``value``."""
    for key in ('rms', 'max', 'final'):
        assert part[f'{key}_{unit}'] == pytest.approx(value, abs=tolerance), key


@pytest.mark.parametrize('topic', ['/truth/pose', '/truth/orientation'])
def test_the_imu_truth_scores_zero_and_the_mounting_against_the_body(capsys, tmp_path,
                                                                     mounted_bag, topic):
    bag, _ = mounted_bag
    for options in ((), ('--truth-frame', 'imu')):
        data, out = report_of(capsys, tmp_path, bag, topic, *options)
        assert data['count'] == TICKS + 1
        assert data['max_rad'] == 0.0 and data['rms_rad'] == 0.0
        assert data['truth_frame'] == {'frame': 'imu', 'frame_id': 'imu_link',
                                       'requested': options[1] if options else 'auto'}
        assert 'truth frame: imu (imu_link' in out
        if topic == '/truth/pose':
            assert data['position']['max_m'] == 0.0
    data, out = report_of(capsys, tmp_path, bag, topic, '--truth-frame', 'body')
    assert data['truth_frame']['frame'] == 'body' and 'truth frame: body (base_link' in out
    assert_constant(data, mounting_angle(), 'rad', 1e-12)
    if topic == '/truth/pose':
        assert_constant(data['position'], math.hypot(*LEVER_ARM), 'm', 1e-12)


def test_odometry_of_the_body_frame_scores_zero_against_the_body(capsys, tmp_path,
                                                                 mounted_bag):
    bag, _ = mounted_bag
    for options in ((), ('--truth-frame', 'body')):
        data, out = report_of(capsys, tmp_path, bag, '/truth/odometry', *options)
        assert data['truth_frame']['frame'] == 'body'
        assert data['max_rad'] == 0.0 and data['position']['max_m'] == 0.0
        assert data['velocity']['max_m_per_s'] < 1e-13  # turned by the estimate's attitude
    data, _ = report_of(capsys, tmp_path, bag, '/truth/odometry', '--truth-frame', 'imu')
    assert_constant(data, mounting_angle(), 'rad', 1e-12)
    assert_constant(data['position'], math.hypot(*LEVER_ARM), 'm', 1e-12)


@pytest.mark.parametrize('child', ['imu_link', ''])
def test_odometry_of_the_imu_frame_or_no_frame_scores_against_the_imu(capsys, tmp_path,
                                                                      mounted_bag, child):
    _, derived = mounted_bag
    data, _ = report_of(capsys, tmp_path, derived[child], '/estimate')
    assert data['truth_frame']['frame'] == 'imu'
    assert data['max_rad'] == 0.0 and data['position']['max_m'] == 0.0


def test_truth_at_stamps_is_the_published_truth_on_the_grid_and_exact_between(mounted_bag):
    bag, _ = mounted_bag
    text = read_topic(bag, '/quat_ref/model')[0].data
    description = ModelDescription.from_json(text)
    published = {'imu': read_topic(bag, '/truth/orientation'),
                 'body': read_topic(bag, '/truth/odometry')}
    poses = read_topic(bag, '/truth/pose')
    stamps = numpy.array([stamp_of(m) for m in poses], dtype=numpy.int64)
    for frame, messages in published.items():
        quaternions = [m.quaternion if frame == 'imu' else m.pose.pose.orientation
                       for m in messages]
        expected = numpy.array([[q.w, q.x, q.y, q.z] for q in quaternions])
        assert numpy.array_equal(truth_from_model(description, frame)(stamps), expected)
    positions = numpy.array([[p.pose.position.x, p.pose.position.y, p.pose.position.z]
                             for p in poses])
    assert numpy.array_equal(translation_truth_from_model(description, 'imu')(stamps)[0],
                             positions)
    # Between ticks: the IMU's attitude is the body's turned by the mounting, and the IMU
    # point the body point plus the lever arm turned into the reference frame, by matrices.
    between = stamps[:-1] + 3_456_789
    body = truth_from_model(description, 'body')(between)
    imu = truth_from_model(description, 'imu')(between)
    relative = [matrix(b).T @ matrix(i) for b, i in zip(body, imu)]
    angles = [math.acos(min(1.0, (numpy.trace(r) - 1.0) / 2.0)) for r in relative]
    assert numpy.allclose(angles, mounting_angle(), atol=1e-7)  # acos near 1: sqrt(eps)
    assert max(numpy.abs(r - relative[0]).max() for r in relative) < 1e-14
    body_points = translation_truth_from_model(description, 'body')(between)[0]
    imu_points = translation_truth_from_model(description, 'imu')(between)[0]
    turned = numpy.array([matrix(b) @ LEVER_ARM for b in body])
    assert numpy.allclose(imu_points - body_points, turned, atol=1e-13)


def matrix(q):
    """Return the rotation matrix of a unit quaternion (w, x, y, z), written out."""
    w, x, y, z = q
    return numpy.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def test_without_a_mounting_every_truth_frame_gives_the_same_bytes(capsys, tmp_path):
    bag = str(tmp_path / 'plain')
    write_bag(resolve({'k1': 0.3, 'k2': -0.2, 'k3': 0.5, 'dt': 0.01, 'duration': 1.0,
                       'translation': 'circle', 'publish_odometry': True}), bag)
    outputs = {}
    for topic in ('/truth/pose', '/truth/odometry'):
        for options in ((), ('--truth-frame', 'auto'), ('--truth-frame', 'imu'),
                        ('--truth-frame', 'body')):
            report = tmp_path / 'report.json'
            report.unlink(missing_ok=True)  # quat_ref never overwrites: a new run
            assert main(['evaluate', bag, '--estimate', topic, '--report', str(report),
                         *options]) == 0
            outputs.setdefault(topic, set()).add((capsys.readouterr().out,
                                                  report.read_bytes()))
        (out, report_bytes), = outputs[topic]  # one output for all four
        assert 'truth frame' not in out and b'truth_frame' not in report_bytes


def test_the_body_frame_without_the_model_is_an_input_error(capsys, tmp_path, mounted_bag):
    bag, _ = mounted_bag
    path = str(tmp_path / 'no_model')
    derive_bag(bag, path, {}, drop=['/quat_ref/model'])
    assert main(['evaluate', path, '--estimate', '/truth/pose', '--truth-frame', 'body']) == 2
    assert '--truth-frame body needs /quat_ref/model' in capsys.readouterr().err
