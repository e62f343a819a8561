"""
Navigation-grade truth reaches the user: parameters, description, ticks, messages, bags, CLI.

References are written here: the roll-pitch-yaw rotation from elementary matrices, the
geomagnetic field from its intensity and angles, the circle and its derivative with mpmath,
rclpy's and rosbags' serializers for every new message.
"""

import csv
import io
import json
import math

import mpmath
import numpy
import pytest
from quat_ref_node.cli import main as quat_ref_main
from quat_ref_node.core.algebra.rotation import from_roll_pitch_yaw, to_matrix
from quat_ref_node.core.errors import DescriptionError, ParameterError
from quat_ref_node.core.motion.description import ModelDescription
from quat_ref_node.core.motion.navigation import EARTH_ROTATION_RATE
from quat_ref_node.core.motion.ticks import compute_block, initial_truth
from quat_ref_node.formats import cdr, ros_conversion
from quat_ref_node.formats.bags import BagReader, write_bag
from quat_ref_node.parameters import read_params_file, resolve
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.typesys import get_typestore, Stores

T0_NS = 1_700_000_000_123_456_789
DT_NS = 10_000_000
#: A body at rest in attitude (precession at zero rates, tilted by theta) on a circle.
CIRCLE = {'model': 'precession', 'omega_p': 0.0, 'omega_s': 0.0, 'theta': 0.3,
          'dt': DT_NS * 1e-9, 'start_time_ns': T0_NS, 'translation': 'circle',
          'translation.radius': 20.0, 'translation.speed': 5.0,
          'position_offset': [1.0, -2.0, 0.5], 'magnetometer': True, 'publish_odometry': True,
          'mag.intensity': 4.8e-5, 'mag.declination': 0.0576, 'mag.inclination': 1.1345}
#: The same with Earth rate, a lever arm and a mounting, the body spinning about x.
MOUNTED = {**CIRCLE, 'omega_s': 0.7, 'theta': 0.0, 'earth_rate': True, 'latitude': 0.84,
           'lever_arm': [0.5, 0.0, 0.2], 'mounting_rpy': [0.1, -0.4, 2.0]}


def unpadded(data: bytes, layout: cdr.CdrLayout) -> bytes:
    """Return ``data`` with the layout's alignment bytes zeroed (CDR leaves them unspecified)."""
    result = bytearray(data)
    for position in layout.padding:
        result[position] = 0
    return bytes(result)


def elementary(axis: int, angle: float) -> numpy.ndarray:
    """Return the matrix of a rotation by ``angle`` about coordinate axis ``axis``."""
    c, s = math.cos(angle), math.sin(angle)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    matrix = numpy.eye(3)
    matrix[i, i], matrix[i, j], matrix[j, i], matrix[j, j] = c, -s, s, c
    return matrix


def field_enu(intensity: float, declination: float, inclination: float) -> numpy.ndarray:
    """Return the field in ENU: north component F cos I turned east by D, down F sin I."""
    horizontal = intensity * math.cos(inclination)
    north, east, down = horizontal * math.cos(declination), \
        horizontal * math.sin(declination), intensity * math.sin(inclination)
    return numpy.array([east, north, -down])


@pytest.mark.parametrize('rpy', [(0.0, 0.0, 0.0), (0.1, -0.4, 2.0), (math.pi, 0.5, -3.0),
                                 (-1.2, 1.5, 0.3)])
def test_roll_pitch_yaw_is_fixed_axis_x_then_y_then_z(rpy):
    """C(q) = R_z(yaw) R_y(pitch) R_x(roll), as tf2's setRPY."""
    roll, pitch, yaw = rpy
    expected = elementary(2, yaw) @ elementary(1, pitch) @ elementary(0, roll)
    q = from_roll_pitch_yaw(roll, pitch, yaw)
    assert abs(numpy.linalg.norm(q) - 1.0) < 1e-15
    numpy.testing.assert_allclose(to_matrix(q), expected, atol=2e-16)


def test_navigation_off_changes_nothing():
    """Defaults: no motion, no new topic, the description's JSON without navigation keys."""
    config = resolve({})
    assert config.motion is None
    text = config.description(0).to_json()
    assert 'navigation' not in text and 'body_frame_id' not in text
    assert ros_conversion.NavigationOutput.of(config) is None


def test_magnetometer_alone_keeps_the_imu_bytes():
    """Navigation on for the field only: imu/data_raw and the truth are the plain model's."""
    plain, magnetic = resolve({'k3': 0.04}), resolve({'k3': 0.04, 'magnetometer': True})
    assert magnetic.motion is not None
    rows = []
    for config in (plain, magnetic):
        block = compute_block(config.model, config.timebase(T0_NS), 1, 300, config.gravity,
                              config.motion)
        rows.append(dict(ros_conversion.serialized_ticks(
            block.stamps_ns, block.quaternions, block, 'imu_link', 'world', True, tf=True,
            navigation=ros_conversion.NavigationOutput.of(config))))
    assert set(rows[1]) - set(rows[0]) == {'mag'}
    for key, value in rows[0].items():
        assert numpy.array_equal(value, rows[1][key]), key


@pytest.mark.parametrize('values, name, allowed', [
    ({'translation.radius': 5.0}, 'translation.radius', 'unset with translation none'),
    ({'translation': 'figure_eight', 'translation.radius': 5.0}, 'translation.radius',
     'translation.half_length'),
    ({'translation': 'circle', 'translation.radius': 0.0}, 'translation.radius', 'radius in'),
    ({'translation': 'circle', 'translation.speed': 'fast'}, 'translation.speed', 'a number'),
    ({'translation': 'vibration', 'translation.amplitude': [1e-3, -1e-3, 0.0]},
     'translation.amplitude[1]', '[0.0, 100000.0]'),
    ({'translation': 'harmonics', 'translation.terms': [0.5, 1.0, 0.0]}, 'translation.terms',
     '7 numbers per term'),
    ({'translation': 'harmonics', 'translation.terms': [2e4, 1, 0, 0, 0, 0, 0]},
     'translation.terms[0].frequency', '10000.0'),
    ({'position_offset': [0.0, 2e5, 0.0]}, 'position_offset[1]', '100000.0'),
    ({'lever_arm': [1.0, 2.0]}, 'lever_arm', 'three real numbers'),
    ({'mounting_rpy': [0.0, 7.0, 0.0]}, 'mounting_rpy[1]', '6.28'),
    ({'latitude': 2.0}, 'latitude', '1.57'),
    ({'mag.intensity': 0.01}, 'mag.intensity', '0.001'),
    ({'mag.inclination': -2.0}, 'mag.inclination', '1.57'),
    ({'earth_rate': 1}, 'earth_rate', 'true or false'),
    ({'lever_arm': [0.1, 0, 0], 'body_frame_id': 'imu_link'}, 'body_frame_id',
     'other than frame_id'),
    ({'publish_odometry': True, 'body_frame_id': 'world'}, 'body_frame_id',
     'other than reference_frame_id'),
    ({'body_frame_id': '/base'}, 'body_frame_id', 'tf2 frame id'),
])
def test_bad_navigation_parameters_are_named(values, name, allowed):
    """Each bad value is refused before anything starts, naming it and what is allowed."""
    with pytest.raises(ParameterError) as raised:
        resolve(values)
    assert raised.value.name == name and allowed in raised.value.allowed, raised.value


def test_harmonic_terms_and_integers_from_a_params_file(tmp_path):
    """Dotted translation.* names, nested mag:, integer vectors: read as the node reads them."""
    path = tmp_path / 'nav.yaml'
    path.write_text('/**:\n  ros__parameters:\n    translation: harmonics\n'
                    '    translation.terms: [0.5, 1.0, 0.0, 0.0, 0.0, 2.0, 0.0]\n'
                    '    position_offset: [1, 2, 3]\n    mag:\n      intensity: 4.0e-5\n')
    config = resolve(read_params_file(str(path)).values)
    assert config.motion.translation.parameters() == {
        'terms': [{'frequency': 0.5, 'cos': [1, 0, 0], 'sin': [0, 2, 0]}],
        'offset': [1.0, 2.0, 3.0]}
    assert config.motion.magnetic_field.intensity == 4.0e-5


def test_old_descriptions_parse_as_the_pivot():
    """A description without navigation (every bag so far) builds the model pivoting in place."""
    old = json.dumps({'format': 'quat_ref_node/model', 'format_version': 1, 'model': 'coning',
                      'parameters': {'alpha': 0.1, 'omega': 3.0}, 'dt_ns': DT_NS, 't0_ns': 0,
                      'gravity': 9.80665, 'frame_id': 'imu_link',
                      'reference_frame_id': 'world', 'package_version': '0.1.0'})
    description = ModelDescription.from_json(old)
    assert description.navigation is None and description.body_frame_id is None
    assert description.to_json() == json.dumps(json.loads(old), sort_keys=True)
    motion = description.build_motion()
    block = motion.block(1, 50, DT_NS)
    model = description.build_model()
    increments, force = model.increments_and_mean_force(1, 50, DT_NS, 9.80665)
    assert numpy.array_equal(block.increments, increments)
    assert numpy.array_equal(block.mean_specific_force, force)


@pytest.mark.parametrize('values', [CIRCLE, MOUNTED, {
    'translation': 'harmonics', 'translation.terms': [0.5, 1, 0, 0, 0, 2, 0] * 16}])
def test_descriptions_round_trip_the_motion(values):
    """to_json and from_json rebuild the same motion, bit for bit, at the deepest nesting too."""
    config = resolve(values)
    text = config.description(T0_NS).to_json()
    description = ModelDescription.from_json(text)
    assert description == config.description(T0_NS)
    rebuilt, original = description.build_motion().block(1, 20, DT_NS), \
        config.motion.block(1, 20, DT_NS)
    for name in ('increments', 'mean_specific_force', 'mean_magnetic_field', 'position',
                 'imu_quaternion'):
        assert numpy.array_equal(getattr(rebuilt, name), getattr(original, name)), name


@pytest.mark.parametrize('change, name', [
    ({'earth_rate': 1}, 'earth_rate'),
    ({'lever_arm': 'up'}, 'lever_arm'),
    ({'lever_arm': [0.0, 0.0, 1e9]}, 'lever_arm[2]'),
    ({'rotation': {'model': 'coning'}}, 'navigation'),
    ({'translation': {'preset': 'spiral'}}, 'translation'),
    ({'translation': {'preset': 'circle', 'parameters': {'radius': True}}}, 'radius'),
    ({'magnetic_field': {'intensity': 'strong'}}, 'intensity'),
    ({'mounting': [2.0, 0.0, 0.0, 0.0]}, 'mounting[0]'),
    ({'launch_codes': 1}, 'navigation description'),
])
def test_bad_navigation_in_a_description_is_refused(change, name):
    """Text from the network: every navigation entry is checked, errors are DescriptionError."""
    data = json.loads(resolve(MOUNTED).description(T0_NS).to_json())
    data['navigation'].update(change)
    with pytest.raises(DescriptionError) as raised:
        ModelDescription.from_json(json.dumps(data))
    assert raised.value.name == name, raised.value


def test_navigation_block_is_not_a_list():
    """A navigation entry that is not an object is refused."""
    data = json.loads(resolve(CIRCLE).description(T0_NS).to_json())
    data['navigation'] = [1, 2]
    with pytest.raises(DescriptionError):
        ModelDescription.from_json(json.dumps(data))


def circle_position(t, radius=20.0, speed=5.0, offset=(1.0, -2.0, 0.5)):
    """Return the circle of CIRCLE at time t, in mpmath."""
    w = mpmath.mpf(speed) / radius
    return [offset[0] + radius * mpmath.cos(w * t), offset[1] + radius * mpmath.sin(w * t),
            mpmath.mpf(offset[2])]


@pytest.fixture(scope='module')
def circle_bag(tmp_path_factory):
    """Return the messages per topic of a bag of CIRCLE (bags always have /tf)."""
    path = str(tmp_path_factory.mktemp('nav') / 'bag')
    write_bag(resolve({**CIRCLE, 'duration': 2.0}), path)
    with BagReader(path) as reader:
        return {name: [message for _, message in reader.messages(name)]
                for name in reader.topics()}


def test_bag_topics_of_navigation(circle_bag):
    """The bag holds the new topics with a message per tick (odometry from tick 0)."""
    assert len(circle_bag['/imu/mag']) == 200
    assert len(circle_bag['/truth/odometry']) == 201
    assert '/tf_static' not in circle_bag  # no lever arm, no mounting


def test_mag_is_the_field_rotated_into_the_published_attitude(circle_bag):
    """At constant attitude, imu/mag = C^T m_n exactly, with C from truth/orientation."""
    m_n = field_enu(4.8e-5, 0.0576, 1.1345)
    for mag, truth in zip(circle_bag['/imu/mag'], circle_bag['/truth/orientation'][1:]):
        assert mag.header.stamp == truth.header.stamp and mag.header.frame_id == 'imu_link'
        q = truth.quaternion
        matrix = to_matrix([q.w, q.x, q.y, q.z])
        field = mag.magnetic_field
        numpy.testing.assert_allclose([field.x, field.y, field.z], matrix.T @ m_n, rtol=0,
                                      atol=1e-20)
        assert list(mag.magnetic_field_covariance) == [0.0] * 9


def test_odometry_is_the_circle_and_its_derivative(circle_bag):
    """Position r(t_n), body-frame velocity C^T r'(t_n) with r' from mpmath.diff of the circle."""
    mpmath.mp.dps = 30
    for n, odometry in enumerate(circle_bag['/truth/odometry']):
        t = mpmath.mpf(n) * DT_NS / 10**9
        assert odometry.header.frame_id == 'world' and odometry.child_frame_id == 'base_link'
        position = odometry.pose.pose.position
        numpy.testing.assert_allclose([position.x, position.y, position.z],
                                      [float(c) for c in circle_position(t)], rtol=0, atol=4e-15)
        q = odometry.pose.pose.orientation
        matrix = to_matrix([q.w, q.x, q.y, q.z])
        velocity = [float(mpmath.diff(lambda s, i=i: circle_position(s)[i], t))
                    for i in range(3)]
        twist = odometry.twist.twist
        numpy.testing.assert_allclose([twist.linear.x, twist.linear.y, twist.linear.z],
                                      matrix.T @ velocity, rtol=0, atol=1e-14)
        assert [twist.angular.x, twist.angular.y, twist.angular.z] == [0.0, 0.0, 0.0]


def test_pose_and_tf_carry_the_imu_position(circle_bag):
    """Without lever arm the IMU is at the body point: truth/pose and /tf carry r(t_n)."""
    for pose, odometry in zip(circle_bag['/truth/pose'], circle_bag['/truth/odometry']):
        assert pose.pose.position == odometry.pose.pose.position
    for tf, pose in zip(circle_bag['/tf'], circle_bag['/truth/pose']):
        transform = tf.transforms[0]
        assert transform.child_frame_id == 'imu_link'
        translation = transform.transform.translation
        position = pose.pose.position
        assert (translation.x, translation.y, translation.z) == (position.x, position.y,
                                                                 position.z)


@pytest.fixture(scope='module')
def mounted_block():
    """Return the configuration of MOUNTED and its first 100 ticks."""
    config = resolve(MOUNTED)
    return config, compute_block(config.model, config.timebase(T0_NS), 1, 100, config.gravity,
                                 config.motion)


def test_mounted_truth_is_the_body_turned_by_the_mounting(mounted_block):
    """IMU attitude = body o q_m; IMU position = r + C r_b; the body spins about x at 0.7."""
    config, block = mounted_block
    states = block.navigation
    mounting = elementary(2, 2.0) @ elementary(1, -0.4) @ elementary(0, 0.1)
    for n in range(block.count):
        t = (n + 1) * DT_NS * 1e-9
        body = elementary(0, 0.7 * t)  # precession with theta = 0: a spin about x
        numpy.testing.assert_allclose(to_matrix(states.body_quaternion[n]), body, atol=1e-14)
        numpy.testing.assert_allclose(to_matrix(block.quaternions[n]), body @ mounting,
                                      atol=1e-14)
        circle = numpy.array([float(c) for c in circle_position(mpmath.mpf(t))])
        numpy.testing.assert_allclose(block.imu_position[n], circle + body @ [0.5, 0.0, 0.2],
                                      rtol=0, atol=3e-14)
        numpy.testing.assert_allclose(states.body_angular_velocity[n], [0.7, 0.0, 0.0],
                                      atol=1e-15)


def test_mounted_gyro_includes_the_earth_rate(mounted_block):
    """Mean gyro rate = C_s^T (body spin in the reference frame + Earth rate), tick mean."""
    config, block = mounted_block
    earth = EARTH_ROTATION_RATE * numpy.array([0.0, math.cos(0.84), math.sin(0.84)])
    mounting = elementary(2, 2.0) @ elementary(1, -0.4) @ elementary(0, 0.1)
    nodes, weights = numpy.polynomial.legendre.leggauss(12)
    dt = DT_NS * 1e-9
    for n in range(block.count):
        times = (n + 0.5 + 0.5 * nodes) * dt
        mean = sum(w * 0.5 * (mounting.T @ ([0.7, 0, 0] + elementary(0, 0.7 * t).T @ earth))
                   for w, t in zip(weights, times))
        numpy.testing.assert_allclose(block.rates[n], mean, rtol=0, atol=1e-15)


def test_new_messages_match_rclpy_and_rosbags(mounted_block):
    """MagneticField, Odometry and /tf_static rows equal the reference serializers' bytes."""
    from nav_msgs.msg import Odometry
    from rosbags_tf import tf_message
    from sensor_msgs.msg import MagneticField
    config, block = mounted_block
    output = ros_conversion.NavigationOutput.of(config)
    states = block.navigation
    mag_rows = ros_conversion.serialized_magnetic_field_rows(
        block.stamps_ns, states.mean_magnetic_field, 'imu_link')
    odometry_rows = ros_conversion.serialized_odometry(block, 'world', 'base_link')
    mag_layout = cdr.magnetic_field_layout('imu_link')
    odometry_layout = cdr.odometry_layout('world', 'base_link')
    for n in range(block.count):
        stamp = int(block.stamps_ns[n])
        mag = MagneticField()
        mag.header.stamp = ros_conversion.time_from_ns(stamp)
        mag.header.frame_id = 'imu_link'
        mag.magnetic_field.x, mag.magnetic_field.y, mag.magnetic_field.z = \
            (float(v) for v in states.mean_magnetic_field[n])
        assert unpadded(serialize_message(mag), mag_layout) == mag_rows[n].tobytes()
        odometry = Odometry()
        odometry.header.stamp = ros_conversion.time_from_ns(stamp)
        odometry.header.frame_id, odometry.child_frame_id = 'world', 'base_link'
        pose, twist = odometry.pose.pose, odometry.twist.twist
        pose.position.x, pose.position.y, pose.position.z = (float(v)
                                                             for v in states.position[n])
        w, x, y, z = (float(v) for v in states.body_quaternion[n])
        pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w = \
            x, y, z, w
        twist.linear.x, twist.linear.y, twist.linear.z = (float(v)
                                                          for v in states.body_velocity[n])
        twist.angular.x, twist.angular.y, twist.angular.z = \
            (float(v) for v in states.body_angular_velocity[n])
        data = odometry_rows[n].tobytes()
        assert unpadded(serialize_message(odometry), odometry_layout) == data
        assert all(data[p] == 0 for p in odometry_layout.padding)
        decoded = deserialize_message(data, Odometry)
        assert decoded.child_frame_id == 'base_link'
    typestore = get_typestore(Stores.ROS2_JAZZY)
    static = ros_conversion.serialized_static_tf(T0_NS, output, 'imu_link')
    expected = typestore.serialize_cdr(tf_message(
        typestore, T0_NS, output.mounting, output.lever_arm, 'base_link', 'imu_link'),
        'tf2_msgs/msg/TFMessage')
    assert unpadded(bytes(expected), cdr.tf_message_layout('base_link', 'imu_link')) == static


def test_mounted_tf_carries_the_body_and_the_static_mounting(tmp_path):
    """/tf: world -> base_link (body point, body attitude); /tf_static once: base_link -> IMU."""
    path = str(tmp_path / 'bag')
    write_bag(resolve({**MOUNTED, 'duration': 0.5}), path)
    with BagReader(path) as reader:
        static = [message for _, message in reader.messages('/tf_static')]
        tf = [message.transforms[0] for _, message in reader.messages('/tf')]
        odometry = [message for _, message in reader.messages('/truth/odometry')]
        pose = [message for _, message in reader.messages('/truth/pose')]
    assert len(static) == 1 and len(static[0].transforms) == 1
    fixed = static[0].transforms[0]
    assert (fixed.header.frame_id, fixed.child_frame_id) == ('base_link', 'imu_link')
    translation, rotation = fixed.transform.translation, fixed.transform.rotation
    assert (translation.x, translation.y, translation.z) == (0.5, 0.0, 0.2)
    numpy.testing.assert_allclose(
        to_matrix([rotation.w, rotation.x, rotation.y, rotation.z]),
        elementary(2, 2.0) @ elementary(1, -0.4) @ elementary(0, 0.1), atol=1e-15)
    assert len(tf) == len(odometry) == 51
    for transform, body, imu in zip(tf, odometry, pose):
        assert (transform.header.frame_id, transform.child_frame_id) == ('world', 'base_link')
        assert transform.transform.translation.x == body.pose.pose.position.x
        assert transform.transform.rotation == body.pose.pose.orientation
        # Chaining world -> base_link -> imu_link gives the IMU pose of truth/pose.
        q = body.pose.pose.orientation
        lever = to_matrix([q.w, q.x, q.y, q.z]) @ [0.5, 0.0, 0.2]
        numpy.testing.assert_allclose(
            [imu.pose.position.x, imu.pose.position.y, imu.pose.position.z],
            [body.pose.pose.position.x + lever[0], body.pose.pose.position.y + lever[1],
             body.pose.pose.position.z + lever[2]], rtol=0, atol=1e-14)


def test_initial_truth_is_tick_zero_of_the_motion():
    """Tick 0: positions and attitudes at t = 0, no increments."""
    config = resolve(MOUNTED)
    start = initial_truth(config.model, config.timebase(T0_NS), config.motion)
    assert start.increments.shape == (0, 3) and int(start.stamps_ns[0]) == T0_NS
    numpy.testing.assert_allclose(start.navigation.position[0], [21.0, -2.0, 0.5], atol=1e-15)


def test_increments_columns_with_navigation(tmp_path, capsys):
    """quat_ref increments adds dv_*, m_* and px .. vz; dv = f dt, the state the circle's."""
    path = tmp_path / 'nav.yaml'
    lines = [f'    {name}: {json.dumps(value)}' for name, value in CIRCLE.items()
             if name not in ('start_time_ns', 'dt')]
    path.write_text('/**:\n  ros__parameters:\n' + '\n'.join(lines) + '\n')
    assert quat_ref_main(['increments', '--params', str(path), '--count', '5']) == 0
    rows = list(csv.DictReader(io.StringIO(capsys.readouterr().out)))
    assert list(rows[0])[9:] == ['f_x', 'f_y', 'f_z', 'dv_x', 'dv_y', 'dv_z', 'm_x', 'm_y',
                                 'm_z', 'px', 'py', 'pz', 'vx', 'vy', 'vz']
    for row in rows:
        t = mpmath.mpf(row['t'])
        numpy.testing.assert_allclose([float(row[k]) for k in ('px', 'py', 'pz')],
                                      [float(c) for c in circle_position(t)], atol=4e-15)
        velocity = [float(mpmath.diff(lambda s, i=i: circle_position(s)[i], t))
                    for i in range(3)]
        numpy.testing.assert_allclose([float(row[k]) for k in ('vx', 'vy', 'vz')], velocity,
                                      rtol=0, atol=1e-14)
        for axis in 'xyz':
            assert float(row[f'dv_{axis}']) == pytest.approx(float(row[f'f_{axis}']) * 0.01,
                                                             rel=1e-15, abs=1e-18)
