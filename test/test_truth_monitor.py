"""
The truth_monitor node against estimators with known errors, bad input, and signals.

* In process: virtual_gyro (sim mode) -> a first-order gyro integrator node -> truth_monitor.
  The expected error is computed here on an independent path: the test integrates the core's
  increments itself and compares with the truth through scipy's Rotation (scalar last, its own
  composition and rotation vectors), not through quat_ref_node's metrics.
* In process: hand-made estimates (NaN, zero quaternion, early, backwards, duplicate and
  far-future stamps, huge components, estimates before the model) and model descriptions
  (deep, huge, NaN, mistyped) are counted by reason and never stop the node.
* In process: a flood into a queue of 5 is accounted for exactly (used + rejected + lost =
  sent); an estimate topic of another type is reported.
* As a process: Ctrl-C and SIGTERM end it with the JSON report written.
* /diagnostics: OK while it scores the truth itself; WARN for rejected estimates; ERROR above
  threshold_deg and when no estimate arrives for longer than the horizon.
"""

import json
import math
import os
import signal
import subprocess
import sys
import time

from child_process import child_report
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseWithCovarianceStamped, QuaternionStamped, Vector3Stamped
from nav_msgs.msg import Odometry
import numpy
import pytest
from quat_ref_node.core.errors import ParameterError
from quat_ref_node.core.motion.description import ModelDescription
from quat_ref_node.core.motion.ticks import compute_block
from quat_ref_node.formats.ros_conversion import ns_from_time, time_from_ns
from quat_ref_node.nodes.node_support import ThrottledWarnings
from quat_ref_node.nodes.truth_monitor import PublicationGaps, TruthMonitor
from quat_ref_node.nodes.virtual_gyro import VirtualGyro
from quat_ref_node.parameters import resolve
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from reference import hamilton, tilt_and_yaw_by_geometry
from ros_test_domain import domain_id
from scipy.spatial.transform import Rotation
from sensor_msgs.msg import Imu
from std_msgs.msg import Float64, String
from virtual_gyro_listener import DiagnosticsListener, init_context, spin_until, status_values

DOMAIN_ID = domain_id()
TICKS = 300
GYRO = {'clock_mode': 'sim', 'rate_multiplier': 5.0, 'dt': 0.01, 'duration': TICKS * 0.01,
        'k1': 0.3, 'k2': -0.2, 'k3': 0.5, 'qos_depth': 1000, 'start_time_ns': 0}
RELIABLE = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


def first_order_step(q, rate, dt):
    """Return ``normalize(q o (1, rate dt / 2))``: the first-order attitude update."""
    step = hamilton(q, [1.0] + [0.5 * w * dt for w in rate])
    norm = math.sqrt(sum(c * c for c in step))
    return [c / norm for c in step]


def rotation(q_wxyz) -> Rotation:
    """Return the scipy rotation of a scalar-first quaternion (body to reference)."""
    w, x, y, z = q_wxyz
    return Rotation.from_quat([x, y, z, w])


class FirstOrderIntegrator(Node):
    """Integrate imu/data_raw to first order; publish each attitude on ``estimate``."""

    def __init__(self, context, dt: float) -> None:
        """Start at the identity (the truth at t0)."""
        super().__init__('first_order_integrator', context=context)
        self.dt = dt
        self.q = [1.0, 0.0, 0.0, 0.0]
        self.publisher = self.create_publisher(QuaternionStamped, 'estimate', RELIABLE)
        self.create_subscription(Imu, 'imu/data_raw', self.on_imu, RELIABLE)

    def on_imu(self, message: Imu) -> None:
        """Advance the attitude by one tick and publish it with the tick's stamp."""
        rate = [message.angular_velocity.x, message.angular_velocity.y,
                message.angular_velocity.z]
        self.q = first_order_step(self.q, rate, self.dt)
        estimate = QuaternionStamped()
        estimate.header.stamp = message.header.stamp
        estimate.header.frame_id = 'world'
        w, x, y, z = self.q
        estimate.quaternion.x, estimate.quaternion.y = x, y
        estimate.quaternion.z, estimate.quaternion.w = z, w
        self.publisher.publish(estimate)


class ErrorListener(Node):
    """Keep what truth_monitor publishes."""

    def __init__(self, context) -> None:
        """Subscribe to the error, its angle and the summaries."""
        super().__init__('error_listener', context=context)
        self.errors, self.angles, self.summaries = [], [], []
        self.create_subscription(Vector3Stamped, 'truth_monitor/error', self.errors.append,
                                 RELIABLE)
        self.create_subscription(Float64, 'truth_monitor/error_angle', self.angles.append,
                                 RELIABLE)
        self.create_subscription(String, 'truth_monitor/summary', self.summaries.append,
                                 RELIABLE)


@pytest.fixture(scope='module')
def context():
    """Yield an rclpy context of this module's own ROS domain."""
    context = init_context(DOMAIN_ID)
    yield context
    context.try_shutdown()


def monitor_parameters(tmp_path, **values):
    """Return truth_monitor overrides with a report in ``tmp_path``."""
    values = {'qos_reliability': 'reliable', 'report': str(tmp_path / 'report.json'),
              **values}
    return [Parameter(name, value=value) for name, value in values.items()]


def expected_errors():
    """Return stamps, body-frame error vectors, tilt and yaw of the first-order integrator."""
    config = resolve(GYRO)
    model = config.description(0).build_model()
    block = compute_block(model, config.timebase(0), 1, TICKS, config.modelled_gravity)
    q = [1.0, 0.0, 0.0, 0.0]
    estimates = []
    for rate in block.rates.tolist():
        q = first_order_step(q, rate, config.dt_ns * 1e-9)
        estimates.append(q)
    truth = Rotation.from_quat(block.quaternions[:, [1, 2, 3, 0]])
    estimates = Rotation.from_quat(numpy.array(estimates)[:, [1, 2, 3, 0]])
    tilt, yaw = tilt_and_yaw_by_geometry(estimates * truth.inv())
    return block.stamps_ns, (truth.inv() * estimates).as_rotvec(), tilt, yaw


def test_monitor_reports_the_integrators_error(context, tmp_path):
    """Every published error and the report equal the independently computed error."""
    gyro = VirtualGyro(context=context, parameter_overrides=[
        Parameter(name, value=value) for name, value in GYRO.items()])
    integrator = FirstOrderIntegrator(context, 0.01)
    monitor = TruthMonitor(context=context, parameter_overrides=monitor_parameters(
        tmp_path, summary_period=0.2))
    listener = ErrorListener(context)
    nodes = [gyro, integrator, monitor, listener]
    executor = SingleThreadedExecutor(context=context)
    for node in nodes:
        executor.add_node(node)
    try:
        assert spin_until(executor, lambda: gyro.topic_publishers['imu'].get_subscription_count()
                          and integrator.publisher.get_subscription_count()
                          and monitor.error_publisher.get_subscription_count())
        gyro.start()
        assert spin_until(executor, lambda: len(listener.errors) >= TICKS
                          and len(listener.angles) >= TICKS and listener.summaries)
        report = json.loads(open(monitor.write_report()).read())
    finally:
        gyro.stop()
        executor.shutdown()
        for node in nodes:
            node.destroy_node()
    stamps, vectors, tilt, yaw = expected_errors()
    assert [ns_from_time(m.header.stamp) for m in listener.errors] == stamps.tolist()
    assert all(m.header.frame_id == 'imu_link' for m in listener.errors)
    received = numpy.array([[m.vector.x, m.vector.y, m.vector.z] for m in listener.errors])
    angles = numpy.linalg.norm(vectors, axis=1)
    assert angles[-1] > 1e-5  # the first-order integrator does drift
    assert numpy.allclose(received, vectors, rtol=1e-9, atol=1e-14)
    assert numpy.allclose([m.data for m in listener.angles], angles, rtol=1e-9, atol=1e-14)
    assert report['count'] == TICKS and report['rejected_total'] == 0
    assert report['max_rad'] == pytest.approx(angles.max(), rel=1e-9)
    assert report['rms_rad'] == pytest.approx(math.sqrt(numpy.mean(angles ** 2)), rel=1e-9)
    assert report['final_rad'] == pytest.approx(angles[-1], rel=1e-9)
    assert report['final_stamp_ns'] == int(stamps[-1])
    slope = numpy.polyfit((stamps - stamps[0]) * 1e-9, angles, 1)[0]
    assert report['drift_rate_rad_per_s'] == pytest.approx(slope, rel=1e-7)
    assert report['model']['parameters']['k1'] == GYRO['k1']
    assert report['estimate_topic'] == '/estimate'
    for name, values in (('tilt', tilt), ('yaw', yaw)):
        assert report[name]['rms_rad'] == pytest.approx(math.sqrt(numpy.mean(values ** 2)),
                                                        rel=1e-7)
        assert report[name]['max_rad'] == pytest.approx(numpy.abs(values).max(), rel=1e-7)
        assert report[name]['final_rad'] == pytest.approx(values[-1], rel=1e-7)
    assert report['nees'] is None  # QuaternionStamped carries no covariance
    summary = json.loads(listener.summaries[-1].data)
    assert 0 < summary['count'] <= TICKS


def quaternion_stamped(stamp_ns, q_wxyz):
    """Return a QuaternionStamped estimate."""
    message = QuaternionStamped()
    message.header.stamp = time_from_ns(stamp_ns)
    w, x, y, z = q_wxyz
    message.quaternion.x, message.quaternion.y = float(x), float(y)
    message.quaternion.z, message.quaternion.w = float(z), float(w)
    return message


T0_NS = 5_000_000_000
DESCRIPTION = ModelDescription(model='three_frequency',
                               parameters={'k1': 0.3, 'k2': -0.2, 'k3': 0.5},
                               dt_ns=10_000_000, t0_ns=T0_NS)
#: A constant body-frame error of the hand-made estimates, rad.
OFFSET = numpy.array([0.01, -0.02, 0.005])


def offset_estimates(stamps_ns):
    """Return truth o exp(OFFSET) at ``stamps_ns``, scalar first, (N, 4), by scipy."""
    truth = DESCRIPTION.build_model().quaternion((numpy.asarray(stamps_ns) - T0_NS) * 1e-9)
    estimates = Rotation.from_quat(truth[:, [1, 2, 3, 0]]) * Rotation.from_rotvec(OFFSET)
    return estimates.as_quat()[:, [3, 0, 1, 2]]


def offset_estimate(stamp_ns):
    """Return truth o exp(OFFSET) at ``stamp_ns``, scalar first."""
    return offset_estimates([stamp_ns])[0].tolist()


def estimate(stamp_ns):
    """Return a QuaternionStamped estimate with the error OFFSET."""
    return quaternion_stamped(stamp_ns, offset_estimate(stamp_ns))


class Rig:
    """A feeder node publishing estimates and model descriptions to a TruthMonitor."""

    def __init__(self, context, tmp_path, estimate_class=QuaternionStamped, **parameters):
        """Create the feeder (no estimate publisher for class None), the monitor, an executor."""
        self.feeder = Node('feeder', context=context)
        self.estimates = (None if estimate_class is None else
                          self.feeder.create_publisher(estimate_class, 'estimate', RELIABLE))
        self.models = self.feeder.create_publisher(String, 'quat_ref/model', LATCHED)
        self.monitor = TruthMonitor(context=context, parameter_overrides=monitor_parameters(
            tmp_path, **{'summary_period': 0.0, **parameters}))
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.feeder)
        self.executor.add_node(self.monitor)

    def __enter__(self):
        """Wait until the monitor subscribes to the model (and the estimates, same type)."""
        assert spin_until(self.executor, lambda: self.models.get_subscription_count())
        return self

    def __exit__(self, *exception):
        """Destroy the nodes."""
        self.executor.shutdown()
        self.feeder.destroy_node()
        self.monitor.destroy_node()

    def wait_for_estimates(self):
        """Wait until the monitor subscribes to the estimates."""
        assert spin_until(self.executor, lambda: self.estimates.get_subscription_count())

    def handled(self):
        """Return how many estimates the monitor has used, rejected or failed on."""
        summary = self.monitor.summary()
        return (summary['count'] + summary['rejected_total'] + summary['waiting_for_model']
                + summary['callback_errors'] + summary.get('skipped', 0)
                + summary.get('unaligned', 0))

    def send_model(self, text):
        """Publish a model description and wait until the monitor has taken or refused it."""
        bad, before = self.monitor.bad_models, self.monitor.description
        self.models.publish(String(data=text))
        assert spin_until(self.executor, lambda: self.monitor.bad_models > bad
                          or self.monitor.description != before)

    def send_estimates(self, messages):
        """Publish estimates and wait until the monitor has handled them all."""
        expected = self.handled() + len(messages)
        for message in messages:
            self.estimates.publish(message)
        assert spin_until(self.executor, lambda: self.handled() >= expected)
        assert self.handled() == expected


def test_malformed_estimates_are_counted_and_skipped(context, tmp_path):
    """NaN, zero norm, early and backwards stamps, a bad model: counted, the node lives on."""
    with Rig(context, tmp_path) as rig:
        rig.wait_for_estimates()
        rig.send_estimates([estimate(T0_NS + n * 10_000_000) for n in (1, 2)])  # before model
        assert rig.monitor.summary()['waiting_for_model'] == 2
        rig.send_model('{"not": "a model"}')
        fields = json.loads(DESCRIPTION.to_json())
        for broken in ({**fields, 'parameters': None}, {**fields, 'frame_id': 5}):
            rig.send_model(json.dumps(broken))  # must not kill the node
        rig.send_model(DESCRIPTION.to_json())
        assert rig.monitor.description is not None and not rig.monitor.feed.holding
        rig.send_estimates([
            quaternion_stamped(T0_NS + 30_000_000, (math.nan, 0.0, 0.0, 1.0)),
            quaternion_stamped(T0_NS + 30_000_000, (0.0, 0.0, 0.0, 0.0)),
            estimate(T0_NS - 1),  # before t0
            estimate(T0_NS + 40_000_000),
            estimate(T0_NS + 35_000_000),  # backwards
            estimate(T0_NS + 50_000_000)])
        summary = rig.monitor.summary()
    assert summary['bad_model_messages'] == 3 and summary['waiting_for_model'] == 0
    assert {k: v for k, v in summary['rejected'].items() if v} == {
        'not_finite': 1, 'zero_norm': 1, 'before_start': 1, 'backwards': 1}
    assert summary['count'] == 4 and summary['lost'] == 0 and summary['callback_errors'] == 0
    assert summary['max_rad'] == pytest.approx(numpy.linalg.norm(OFFSET), rel=1e-9)
    assert summary['final_stamp_ns'] == T0_NS + 50_000_000
    assert summary['drift_rate_rad_per_s'] == pytest.approx(0.0, abs=1e-9)


def test_a_stamp_far_in_the_future_does_not_stop_the_evaluation(context, tmp_path):
    """One estimate at sec = 2**31 - 1 is rejected by reason; every later one is still used."""
    good = [T0_NS + n * 10_000_000 for n in range(1, 21)]
    far = estimate(T0_NS)
    far.header.stamp.sec = 2**31 - 1
    with Rig(context, tmp_path, horizon=30.0) as rig:
        rig.wait_for_estimates()
        rig.send_model(DESCRIPTION.to_json())
        rig.send_estimates([estimate(stamp) for stamp in good[:10]] + [far]
                           + [estimate(stamp) for stamp in good[10:]])
        summary = rig.monitor.summary()
    assert {k: v for k, v in summary['rejected'].items() if v} == {'beyond_horizon': 1}
    assert summary['count'] == 20 and summary['final_stamp_ns'] == good[-1]
    assert summary['horizon_ns'] == 30 * 10**9


def bad_model_texts():
    """Return model descriptions any node could publish that must not stop the monitor."""
    fields = json.loads(DESCRIPTION.to_json())

    def changed(**changes):
        return json.dumps({**fields, **changes})
    nan = changed(parameters={'k1': 123.5, 'k2': 0.0, 'k3': 0.0}).replace('123.5', 'NaN')
    return [
        '[' * 100000 + ']' * 100000,  # json.loads: RecursionError
        '[' * 1000 + ']' * 1000,
        changed(frame_id='x' * 2_000_000),  # a valid description of 2 MB
        nan, changed(gravity=1.0).replace('1.0', 'Infinity'), 'NaN', 'not json', 'null',
        '{"not": "a model"}', changed(parameters=[0.3, -0.2, 0.5]),
        changed(parameters={'k1': True, 'k2': 0.0, 'k3': 0.0}), changed(dt_ns=True),
        changed(dt_ns=0), changed(t0_ns=10**30), changed(t0_ns=-1), changed(model=None),
        changed(model='gyroscope'), changed(format_version=True), changed(frame_id=[1]),
    ]


def test_malformed_models_are_counted_and_the_monitor_lives_on(context, tmp_path):
    """Deep, huge, NaN, mistyped or out-of-range descriptions: counted, warned, not fatal."""
    texts = bad_model_texts()
    with Rig(context, tmp_path) as rig:
        rig.wait_for_estimates()
        start = time.monotonic()
        for text in texts:
            rig.send_model(text)
        elapsed = time.monotonic() - start
        rig.send_model(DESCRIPTION.to_json())
        rig.send_estimates([estimate(T0_NS + n * 10_000_000) for n in range(1, 4)])
        summary = rig.monitor.summary()
        logged = rig.monitor.warnings.logged
        period = rig.monitor.warnings.period_s
    assert summary['bad_model_messages'] == len(texts) and summary['count'] == 3
    assert summary['model'] == json.loads(DESCRIPTION.to_json())
    assert len(json.dumps(summary)) < 4000  # no huge string copied into the summary
    # Warnings are per kind of fault, each at most once per period.
    model_warnings = {kind: n for kind, n in logged.items() if kind.startswith('bad model')}
    assert 8 <= len(model_warnings) < len(texts)
    assert max(model_warnings.values()) <= 1 + elapsed // period


def imu(stamp_ns, q_wxyz, covariance_first=0.0, frame_id='imu_link'):
    """Return an Imu estimate (orientation given unless covariance_first is -1)."""
    message = Imu()
    message.header.stamp = time_from_ns(stamp_ns)
    message.header.frame_id = frame_id
    w, x, y, z = q_wxyz
    message.orientation.x, message.orientation.y = float(x), float(y)
    message.orientation.z, message.orientation.w = float(z), float(w)
    message.orientation_covariance[0] = covariance_first
    return message


def test_a_table_of_malformed_imu_messages_never_stops_the_monitor(context, tmp_path,
                                                                   monkeypatch):
    """Every bad Imu is counted by reason; a far-future stamp poisons nothing; never fatal."""
    from quat_ref_node.formats import ros_conversion

    handle = ros_conversion.estimate_sample

    def fragile_sample(estimate_type, message):
        if message.header.frame_id == 'explode':  # an unforeseen failure
            raise ZeroDivisionError('simulated')
        return handle(estimate_type, message)
    monkeypatch.setattr(ros_conversion, 'estimate_sample', fragile_sample)
    ms = 1_000_000
    good = offset_estimate
    nan_covariance = imu(T0_NS + 20 * ms, good(T0_NS + 20 * ms))
    nan_covariance.orientation_covariance = [math.nan] * 9
    non_normal_ns = 5 * 10**9 + 2**32 - 1  # sec 5, nanosec 2**32 - 1
    non_normal = imu(non_normal_ns, good(non_normal_ns))
    non_normal.header.stamp.sec, non_normal.header.stamp.nanosec = 5, 2**32 - 1
    negative = imu(0, good(T0_NS))
    negative.header.stamp.sec = -5
    far = imu(0, good(T0_NS))
    far.header.stamp.sec = 2**31 - 1
    table = [
        (imu(T0_NS + 10 * ms, good(T0_NS + 10 * ms)), 'used'),
        (imu(T0_NS + 15 * ms, (math.nan, 0.0, 0.0, 1.0)), 'not_finite'),
        (imu(T0_NS + 15 * ms, (math.inf, 0.0, 0.0, 1.0)), 'not_finite'),
        (nan_covariance, 'used'),
        (imu(T0_NS + 25 * ms, good(T0_NS + 25 * ms), covariance_first=-1.0), 'no_orientation'),
        (imu(T0_NS + 25 * ms, (0.0, 0.0, 0.0, 0.0)), 'zero_norm'),
        (imu(T0_NS + 30 * ms, [1e300 * c for c in good(T0_NS + 30 * ms)]), 'used'),
        (negative, 'before_start'),
        (far, 'beyond_horizon'),
        (imu(T0_NS + 30 * ms, good(T0_NS + 30 * ms)), 'duplicate'),
        (imu(T0_NS + 28 * ms, good(T0_NS + 28 * ms)), 'backwards'),
        (imu(T0_NS + 40 * ms, good(T0_NS + 40 * ms), frame_id='explode'), 'callback_error'),
        (non_normal, 'used'),  # nanosec beyond 1e9: sec + nanosec, as rclpy.time reads it
        (imu(T0_NS + 10 * 10**9, good(T0_NS + 10 * 10**9)), 'used'),
    ]
    with Rig(context, tmp_path, estimate_class=Imu, estimate_type='imu', horizon=20.0) as rig:
        rig.wait_for_estimates()
        rig.send_model(DESCRIPTION.to_json())
        rig.send_estimates([message for message, _ in table])
        summary = rig.monitor.summary()
        logged = dict(rig.monitor.warnings.logged)
    expected = {reason: sum(1 for _, outcome in table if outcome == reason)
                for reason in {outcome for _, outcome in table} - {'used', 'callback_error'}}
    assert {k: v for k, v in summary['rejected'].items() if v} == expected
    assert summary['count'] == 5 and summary['callback_errors'] == 1
    assert logged == {'failed estimate (ZeroDivisionError)': 1}
    assert summary['horizon_ns'] == 20 * 10**9
    # Every used estimate has the error OFFSET, the one scaled by 1e300 too.
    assert summary['max_rad'] == pytest.approx(numpy.linalg.norm(OFFSET), rel=1e-9)
    assert summary['rms_rad'] == pytest.approx(numpy.linalg.norm(OFFSET), rel=1e-9)
    assert summary['final_stamp_ns'] == T0_NS + 10 * 10**9
    assert summary['drift_rate_rad_per_s'] == pytest.approx(0.0, abs=1e-9)


#: The rotation covariance of the Odometry estimates, about the world axes, rad^2.
COVARIANCE = numpy.diag([1e-4, 4e-4, 2.5e-5])


def with_covariance(message_class, stamp_ns, q_wxyz, rotation_block):
    """Return an Odometry or PoseWithCovarianceStamped estimate with a rotation covariance."""
    message = message_class()
    message.header.stamp = time_from_ns(stamp_ns)
    message.header.frame_id = 'world'
    w, x, y, z = q_wxyz
    orientation = message.pose.pose.orientation
    orientation.x, orientation.y, orientation.z, orientation.w = (float(c) for c in (x, y, z, w))
    covariance = numpy.zeros((6, 6))
    covariance[:3, :3] = numpy.eye(3)
    covariance[3:, 3:] = rotation_block
    message.pose.covariance = covariance.reshape(36).tolist()
    return message


@pytest.mark.parametrize('message_class, estimate_type', [
    (Odometry, 'odometry'), (PoseWithCovarianceStamped, 'pose_with_covariance_stamped')])
def test_covariances_give_nees_and_malformed_ones_never_stop_the_monitor(
        context, tmp_path, message_class, estimate_type):
    """Good covariances: NEES as computed here; malformed ones: excluded by reason, scored."""
    asymmetric = COVARIANCE.copy()
    asymmetric[0, 2] = 1e-5
    not_provided = COVARIANCE.copy()
    not_provided[0, 0] = -1.0
    malformed = [(numpy.zeros((3, 3)), 'unknown'), (not_provided, 'not_provided'),
                 (numpy.full((3, 3), math.nan), 'not_finite'),
                 (numpy.full((3, 3), math.inf), 'not_finite'),
                 (asymmetric, 'not_symmetric'),
                 (-COVARIANCE, 'not_positive_definite'),
                 (numpy.ones((3, 3)), 'not_positive_definite')]
    good = [T0_NS + n * 10_000_000 for n in range(1, 21)]
    bad = [T0_NS + 300_000_000 + n * 10_000_000 for n in range(len(malformed))]
    messages = [with_covariance(message_class, stamp, offset_estimate(stamp), COVARIANCE)
                for stamp in good]
    messages += [with_covariance(message_class, stamp, offset_estimate(stamp), block)
                 for stamp, (block, _) in zip(bad, malformed)]
    with Rig(context, tmp_path, estimate_class=message_class,
             estimate_type=estimate_type) as rig:
        rig.wait_for_estimates()
        rig.send_model(DESCRIPTION.to_json())
        rig.send_estimates(messages)
        summary = rig.monitor.summary()
        text = rig.monitor.summary_text()
    assert summary['count'] == len(good) + len(bad) and summary['callback_errors'] == 0
    assert summary['rejected_total'] == 0
    # The error about the world axes is the body-frame OFFSET turned by the truth.
    truth = DESCRIPTION.build_model().quaternion((numpy.array(good) - T0_NS) * 1e-9)
    errors = Rotation.from_quat(truth[:, [1, 2, 3, 0]]).apply(OFFSET)
    expected = numpy.einsum('ni,ni->n', errors, numpy.linalg.solve(COVARIANCE, errors.T).T)
    nees = summary['nees']
    assert nees['count'] == len(good)
    assert nees['mean'] == pytest.approx(expected.mean(), rel=1e-7)
    excluded = dict.fromkeys(nees['excluded'], 0)
    for _, reason in malformed:
        excluded[reason] += 1
    assert nees['excluded'] == excluded and nees['excluded_total'] == len(malformed)
    assert f'NEES: {len(good)} samples, mean ' in text
    assert f'{len(malformed)} excluded (1 not_provided, 2 not_finite, 1 unknown' in text
    assert 'tilt: RMS ' in text and 'yaw: RMS ' in text


def test_a_flood_is_counted_exactly_as_used_rejected_or_lost(context, tmp_path):
    """
    With a queue of 5, most of a flood never reaches the monitor: it says how many.

    The monitor does not spin while the flood is published, so however fast this machine is,
    it can take afterwards only what the queues still hold: the feeder's last 5000 (its
    history), the monitor's 5 and what is on the way between them; the rest is lost.
    """
    sent = 20000
    # The flood spans 200 s: the estimates taken after it are that far ahead of the first.
    with Rig(context, tmp_path, qos_depth=5, horizon=1000.0) as rig:
        rig.wait_for_estimates()
        rig.send_model(DESCRIPTION.to_json())
        rig.send_estimates([estimate(T0_NS + 10_000_000)])  # counting starts at the first
        stamps = T0_NS + 10_000_000 * numpy.arange(2, sent + 1)
        quaternions = offset_estimates(stamps)
        quaternions[::100, 0] = math.nan  # a few rejected
        flood = [quaternion_stamped(stamp, q) for stamp, q in zip(stamps.tolist(), quaternions)]
        start = time.monotonic()
        for message in flood:
            rig.estimates.publish(message)
        publishing_s = time.monotonic() - start
        assert spin_until(rig.executor, lambda: rig.monitor.gaps.last == sent)
        summary = rig.monitor.summary()
    used, rejected, lost = summary['count'], summary['rejected_total'], summary['lost']
    print(f'flood: {sent} sent in {publishing_s:.2f} s ({sent / publishing_s:.0f}/s): '
          f'{used} used, {rejected} rejected, {lost} lost')
    assert used + rejected + lost == sent and summary['lost_exact']
    assert lost > sent // 2 and used > 1
    assert {k for k, v in summary['rejected'].items() if v} <= {'not_finite'}
    assert summary['callback_errors'] == 0 and summary['waiting_for_model'] == 0


@pytest.fixture
def other_context():
    """Yield a second context: a process's participant refuses one topic with two types."""
    context = init_context(DOMAIN_ID)
    yield context
    context.try_shutdown()


def test_an_estimate_topic_of_another_type_is_reported(context, other_context, tmp_path):
    """imu/data_raw read as quaternion_stamped: a warning once, and in the summary."""
    raw_gyro = Node('raw_gyro', context=other_context)
    raw_gyro.create_publisher(Imu, 'estimate', RELIABLE)
    try:
        with Rig(context, tmp_path, estimate_class=None) as rig:
            assert spin_until(rig.executor, lambda: rig.monitor.type_mismatch is not None)
            for _ in range(3):
                rig.monitor.check_publishers()
            summary = rig.monitor.summary()
            text = rig.monitor.summary_text()
            logged = dict(rig.monitor.warnings.logged)
    finally:
        raw_gyro.destroy_node()
    expected = ('estimate_topic /estimate is published as sensor_msgs/msg/Imu by 1 '
                'publisher(s), but estimate_type is quaternion_stamped '
                '(geometry_msgs/msg/QuaternionStamped): set -p estimate_type:=imu')
    assert summary['type_mismatch'] == expected and expected in text
    assert summary['estimate_publishers'] == {'sensor_msgs/msg/Imu': 1}
    assert logged == {'estimate type sensor_msgs/msg/Imu': 1}


def test_an_estimate_topic_of_an_unsupported_type_lists_the_supported(context, other_context,
                                                                      tmp_path):
    """A type that carries no orientation: the warning lists what is supported."""
    chatter = Node('chatter', context=other_context)
    chatter.create_publisher(String, 'estimate', RELIABLE)
    try:
        with Rig(context, tmp_path, estimate_class=None, estimate_type='odometry') as rig:
            assert spin_until(rig.executor, lambda: rig.monitor.type_mismatch is not None)
            mismatch = rig.monitor.summary()['type_mismatch']
    finally:
        chatter.destroy_node()
    assert mismatch == (
        'estimate_topic /estimate is published as std_msgs/msg/String by 1 publisher(s), but '
        'estimate_type is odometry (nav_msgs/msg/Odometry): std_msgs/msg/String carries no '
        'orientation estimate; supported: imu (sensor_msgs/msg/Imu), quaternion_stamped '
        '(geometry_msgs/msg/QuaternionStamped), pose_stamped (geometry_msgs/msg/PoseStamped), '
        'pose_with_covariance_stamped (geometry_msgs/msg/PoseWithCovarianceStamped), '
        'odometry (nav_msgs/msg/Odometry)')


@pytest.mark.parametrize('number, burst', [(signal.SIGINT, 1), (signal.SIGTERM, 1),
                                           (signal.SIGINT, 20)])
def test_signal_writes_the_report(tmp_path, number, burst):
    """As a process, Ctrl-C or SIGTERM ends it cleanly; a burst cannot cut the report short."""
    report = tmp_path / 'report.json'
    environment = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN_ID), PYTHONUNBUFFERED='1')
    process = subprocess.Popen(
        [os.path.join(os.path.dirname(sys.executable), 'truth_monitor'), '--ros-args', '-p',
         f'report:={report}', '-p', 'estimate_type:=odometry', '-r',
         f'__node:=monitor_{int(number)}_{burst}'], env=environment, stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT, text=True)
    deadline = time.monotonic() + 30.0
    output = ''
    while 'comparing' not in output and time.monotonic() < deadline:
        output += process.stdout.readline()
    for _ in range(burst):
        process.send_signal(number)
    output += process.communicate(timeout=30)[0]
    assert process.returncode == 0, child_report(process, output)
    assert 'Traceback' not in output and 'KeyboardInterrupt' not in output
    data = json.loads(report.read_text())
    assert data['estimate_type'] == 'odometry' and data['model'] is None
    assert data['count'] == 0
    assert 'no model description' in output and str(report) in output


ESTIMATE_STATUS = 'truth_monitor: estimate'


def test_diagnostics_are_ok_while_the_monitor_scores_the_truth_itself(context, tmp_path):
    """virtual_gyro's truth/orientation as the estimate: error 0, OK once the model is there."""
    gyro = VirtualGyro(context=context, parameter_overrides=[Parameter(name, value=value) for
                                                             name, value in {
        **GYRO, 'rate_multiplier': 1.0, 'wait_for_subscribers': 1}.items()])
    monitor = TruthMonitor(context=context, parameter_overrides=monitor_parameters(
        tmp_path, estimate_topic='truth/orientation'))
    listener = DiagnosticsListener(context)
    nodes = [gyro, monitor, listener]
    executor = SingleThreadedExecutor(context=context)
    for node in nodes:
        executor.add_node(node)

    def scored():
        return [status for status in listener.statuses(ESTIMATE_STATUS)
                if int(status_values(status)['used (last 1 s)']) > 0]
    try:
        assert spin_until(executor, lambda: monitor.diagnostics_publisher.get_subscription_count()
                          and gyro.diagnostics_publisher.get_subscription_count())
        gyro.start()
        assert spin_until(executor, lambda: len(scored()) >= 2 and any(
            status_values(status)['used'] == str(TICKS + 1)
            for status in listener.statuses(ESTIMATE_STATUS)))
    finally:
        gyro.stop()
        executor.shutdown()
        for node in nodes:
            node.destroy_node()
    with_model = [status for status in listener.statuses(ESTIMATE_STATUS)
                  if status_values(status)['model'] == 'true']
    assert with_model and all(status.level == DiagnosticStatus.OK for status in with_model)
    assert all(status.hardware_id == 'imu_link' for status in with_model)
    for status in scored():
        values = status_values(status)
        assert values['error angle, deg'] == values['RMS error angle, deg'] == '0'
        assert values['rejected'] == '0' and values['lost'] == '0'
        assert values['estimate topic'] == '/truth/orientation'


def first_status(rig, listener, condition):
    """Spin the rig until a status of the monitor meets ``condition``; return that status."""
    def found():
        return next((status for status in listener.statuses(ESTIMATE_STATUS)
                     if condition(status_values(status))), None)
    assert spin_until(rig.executor, lambda: found() is not None)
    return found()


def turned_estimate(stamp_ns, angle_deg):
    """Return truth o (rotation of ``angle_deg`` about body z) at ``stamp_ns``."""
    truth = DESCRIPTION.build_model().quaternion(numpy.array([(stamp_ns - T0_NS) * 1e-9]))[0]
    turned = rotation(truth) * Rotation.from_euler('z', angle_deg, degrees=True)
    x, y, z, w = turned.as_quat()
    return quaternion_stamped(stamp_ns, (w, x, y, z))


def test_diagnostics_warn_of_rejections_and_err_above_the_threshold(context, tmp_path):
    """Within threshold_deg: OK; a NaN estimate: WARN naming the reason; 3 deg off: ERROR."""
    with Rig(context, tmp_path, threshold_deg=2.0) as rig:
        listener = DiagnosticsListener(context)
        rig.executor.add_node(listener)
        rig.wait_for_estimates()
        rig.send_model(DESCRIPTION.to_json())
        rig.send_estimates([estimate(T0_NS + n * 10_000_000) for n in range(1, 11)])
        ok = first_status(rig, listener, lambda values: values['used'] == '10')
        rig.send_estimates([quaternion_stamped(T0_NS + 110_000_000, (math.nan, 0.0, 0.0, 1.0))])
        warned = first_status(rig, listener, lambda values: values['rejected'] == '1')
        rig.send_estimates([turned_estimate(T0_NS + 120_000_000, 3.0)])
        failed = first_status(rig, listener, lambda values: values['used'] == '11')
        rig.executor.remove_node(listener)
        listener.destroy_node()
    offset_deg = math.degrees(numpy.linalg.norm(OFFSET))  # 1.31 deg: within the threshold
    assert ok.level == DiagnosticStatus.OK and ok.hardware_id == 'imu_link'
    assert float(status_values(ok)['error angle, deg']) == pytest.approx(offset_deg, rel=1e-5)
    assert status_values(ok)['threshold, deg'] == '2'
    assert warned.level == DiagnosticStatus.WARN
    assert warned.message.startswith('1 estimate(s) rejected in the last 1 s (1 not_finite)')
    assert status_values(warned)['rejected: not_finite'] == '1'
    assert failed.level == DiagnosticStatus.ERROR
    assert float(status_values(failed)['error angle, deg']) == pytest.approx(3.0, rel=1e-9)
    assert failed.message.startswith('error 3 deg is above threshold_deg 2')


def test_diagnostics_err_when_no_estimate_arrives_for_longer_than_the_horizon(context,
                                                                              tmp_path):
    """A horizon of 1 s and no estimator: an ERROR, which names the missing model too."""
    with Rig(context, tmp_path, horizon=1.0) as rig:
        listener = DiagnosticsListener(context)
        rig.executor.add_node(listener)
        failed = first_status(rig, listener, lambda values: float(
            values['since the last estimate, s']) > 1.0)
        rig.executor.remove_node(listener)
        listener.destroy_node()
    assert failed.level == DiagnosticStatus.ERROR and failed.hardware_id == ''
    assert failed.message.startswith('no estimate on /estimate for ')
    assert '(more than the horizon, 1 s): is the estimator running' in failed.message
    assert 'no model description on quat_ref/model yet' in failed.message


def test_help_and_bad_parameter(tmp_path):
    """--help lists the parameters; a bad value is refused with exit status 2 and the range."""
    program = os.path.join(os.path.dirname(sys.executable), 'truth_monitor')
    shown = subprocess.run([program, '--help'], capture_output=True, text=True, timeout=30)
    assert shown.returncode == 0 and 'estimate_type' in shown.stdout, child_report(shown)
    assert 'threshold_deg' in shown.stdout and '/diagnostics' in shown.stdout
    environment = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN_ID))
    refused = subprocess.run([program, '--ros-args', '-p', 'align:=sideways'],
                             capture_output=True, text=True, timeout=30, env=environment)
    assert refused.returncode == 2, child_report(refused)
    assert 'align' in refused.stderr and 'none, initial, yaw' in refused.stderr


def test_a_report_folder_or_a_bad_topic_name_is_refused_at_start(context, tmp_path):
    """report:=FOLDER would fail only at exit; a bad topic name in rclpy: refuse both at once."""
    with pytest.raises(ParameterError) as raised:
        TruthMonitor(context=context, parameter_overrides=[
            Parameter('report', value=str(tmp_path))])
    assert "'report'" in str(raised.value) and 'not a folder' in str(raised.value)
    with pytest.raises(ParameterError) as raised:
        TruthMonitor(context=context, parameter_overrides=monitor_parameters(
            tmp_path, estimate_topic='ekf odom'))
    assert "'estimate_topic' = 'ekf odom'" in str(raised.value)
    assert 'a valid ROS topic name' in str(raised.value)
    with pytest.raises(ParameterError) as raised:
        TruthMonitor(context=context, parameter_overrides=monitor_parameters(
            tmp_path, horizon=0.0))
    assert "'horizon' = 0.0" in str(raised.value) and '[1e-06, 1000000.0]' in str(raised.value)


def test_publication_gaps_count_what_one_publisher_sent_and_never_arrived():
    """Gaps of one publisher are lost messages; a restart or several publishers are not."""
    gaps = PublicationGaps()
    for number in (7, 8, 11, 12, 20):  # counting starts at the first received
        gaps.add(number, publishers=1)
    assert gaps.lost == 2 + 7 and gaps.exact
    for number in (1, 2, 4):  # the publisher restarted: numbers start again
        gaps.add(number, publishers=1)
    assert gaps.lost == 9 + 1 and gaps.exact
    for number in (5, 100, 6, 101):  # two publishers interleaved: no gap can be told
        gaps.add(number, publishers=2)
    assert gaps.lost == 10 and not gaps.exact
    for number in (102, 104):  # one left: counting starts again from its next message
        gaps.add(number, publishers=1)
    assert gaps.lost == 11
    gaps.add(None, publishers=1)  # a middleware without sequence numbers
    assert gaps.lost is None


def test_throttled_warnings_log_each_kind_once_per_period():
    """The first of each kind is logged; then one per period, with how many were held back."""
    logged, now = [], [0.0]
    warnings = ThrottledWarnings(logged.append, 10.0, clock=lambda: now[0])
    for second in range(25):
        now[0] = float(second)
        warnings.warn('a', 'bad a')
        warnings.warn('b', 'bad b')
    assert logged == ['bad a', 'bad b', 'bad a (9 more like it in the last 10 s)',
                      'bad b (9 more like it in the last 10 s)',
                      'bad a (9 more like it in the last 10 s)',
                      'bad b (9 more like it in the last 10 s)']
    assert warnings.logged == {'a': 3, 'b': 3}


#: A description whose body moves on a circle (centre, radius, speed) on the rotating Earth.
CIRCLE = {'radius': 12.0, 'speed': 3.0, 'offset': [50.0, -20.0, 4.0]}
MOVING = ModelDescription(model='three_frequency', parameters={'k1': 0.3, 'k2': -0.2, 'k3': 0.5},
                          dt_ns=10_000_000, t0_ns=T0_NS, navigation={
                              'translation': {'preset': 'circle', 'parameters': CIRCLE},
                              'earth_rate': True}, body_frame_id='base_link')
POSITION_OFFSET = numpy.array([0.4, -0.3, 0.2])
VELOCITY_OFFSET = numpy.array([-0.02, 0.05, 0.01])


def circle_truth(stamps_ns):
    """Return the circle's positions and velocities at the stamps, closed form, world frame."""
    t = (numpy.asarray(stamps_ns) - T0_NS) * 1e-9
    w = CIRCLE['speed'] / CIRCLE['radius']
    centre, radius = CIRCLE['offset'], CIRCLE['radius']
    positions = numpy.column_stack([centre[0] + radius * numpy.cos(w * t),
                                    centre[1] + radius * numpy.sin(w * t),
                                    numpy.full(len(t), centre[2])])
    velocities = radius * w * numpy.column_stack([-numpy.sin(w * t), numpy.cos(w * t),
                                                  numpy.zeros(len(t))])
    return positions, velocities


def moving_odometry(stamps_ns):
    """Return Odometry estimates: attitude error OFFSET, position and velocity offsets."""
    quaternions = offset_estimates(stamps_ns)
    positions, velocities = circle_truth(stamps_ns)
    # REP-105: the twist is in the child (body) frame, turned by the estimate's orientation.
    body = Rotation.from_quat(quaternions[:, [1, 2, 3, 0]]).inv().apply(
        velocities + VELOCITY_OFFSET)
    messages = []
    for stamp, q, position, velocity in zip(stamps_ns, quaternions, positions + POSITION_OFFSET,
                                            body):
        message = Odometry()
        message.header.stamp = time_from_ns(int(stamp))
        message.header.frame_id = 'world'
        message.child_frame_id = 'base_link'
        pose = message.pose.pose
        pose.orientation.w, pose.orientation.x, pose.orientation.y, pose.orientation.z = (
            float(c) for c in q)
        pose.position.x, pose.position.y, pose.position.z = (float(c) for c in position)
        linear = message.twist.twist.linear
        linear.x, linear.y, linear.z = (float(c) for c in velocity)
        messages.append(message)
    return messages


def test_odometry_estimates_are_scored_for_position_and_velocity(context, tmp_path):
    """Known offsets, stamps between ticks: published and summarized exactly."""
    received = {'position': [], 'velocity': []}
    listener = Node('translation_listener', context=context)
    for name in received:
        listener.create_subscription(Vector3Stamped, f'truth_monitor/{name}_error',
                                     received[name].append, RELIABLE)
    stamps = [T0_NS + n * 10_000_000 + 3_456_789 for n in range(1, 41)]
    with Rig(context, tmp_path, estimate_class=Odometry, estimate_type='odometry') as rig:
        rig.executor.add_node(listener)
        rig.wait_for_estimates()
        assert spin_until(rig.executor, lambda: all(
            rig.monitor.count_subscribers(f'truth_monitor/{name}_error') for name in received))
        rig.send_model(MOVING.to_json())
        rig.send_estimates(moving_odometry(stamps))
        assert spin_until(rig.executor, lambda: all(len(v) == len(stamps)
                                                    for v in received.values()))
        summary = rig.monitor.summary()
        text = rig.monitor.summary_text()
    listener.destroy_node()
    assert summary['count'] == len(stamps) and summary['rejected_total'] == 0
    for name, offset in (('position', POSITION_OFFSET), ('velocity', VELOCITY_OFFSET)):
        messages = received[name]
        assert [ns_from_time(m.header.stamp) for m in messages] == stamps
        assert {m.header.frame_id for m in messages} == {'world'}
        vectors = numpy.array([[m.vector.x, m.vector.y, m.vector.z] for m in messages])
        assert numpy.abs(vectors - offset).max() < 1e-11, name
    unit = {'position': 'm', 'velocity': 'm_per_s'}
    for name, offset in (('position', POSITION_OFFSET), ('velocity', VELOCITY_OFFSET)):
        part = summary[name]
        assert part['count'] == len(stamps) and part['not_finite'] == 0
        for key in ('rms', 'max', 'final'):
            assert part[f'{key}_{unit[name]}'] == pytest.approx(numpy.linalg.norm(offset),
                                                                abs=1e-11)
    assert summary['position']['vertical']['final_m'] == pytest.approx(POSITION_OFFSET[2],
                                                                       abs=1e-11)
    assert summary['position']['horizontal']['max_m'] == pytest.approx(0.5, abs=1e-11)
    assert 'position error: RMS 0.538516 m' in text and 'velocity error: RMS ' in text


def test_an_attitude_only_monitor_has_no_position_outputs(context, tmp_path):
    with Rig(context, tmp_path) as rig:
        assert rig.monitor.position_publisher is None and rig.monitor.velocity_publisher is None
        summary = rig.monitor.summary()
    assert 'position' not in summary and 'velocity' not in summary


#: The IMU turned by fixed-axis roll, pitch, yaw in the body, at a lever arm from the body point.
ROLL_PITCH_YAW = (0.3, -0.2, 1.1)
LEVER_ARM = (0.5, -0.3, 0.2)


def mounting_quaternion():
    """Return q_m = q_z(yaw) o q_y(pitch) o q_x(roll), elementary half-angle quaternions."""
    roll, pitch, yaw = ROLL_PITCH_YAW
    elementary = [[math.cos(a / 2.0)] + [math.sin(a / 2.0) if i == axis else 0.0
                                         for i in range(3)]
                  for axis, a in ((2, yaw), (1, pitch), (0, roll))]
    return hamilton(hamilton(elementary[0], elementary[1]), elementary[2])


def mounting_angle():
    """Return the angle of Rz(yaw) Ry(pitch) Rx(roll), from the matrices' trace, rad."""
    roll, pitch, yaw = ROLL_PITCH_YAW
    c, s = math.cos, math.sin
    rx = numpy.array([[1, 0, 0], [0, c(roll), -s(roll)], [0, s(roll), c(roll)]])
    ry = numpy.array([[c(pitch), 0, s(pitch)], [0, 1, 0], [-s(pitch), 0, c(pitch)]])
    rz = numpy.array([[c(yaw), -s(yaw), 0], [s(yaw), c(yaw), 0], [0, 0, 1]])
    return math.acos((numpy.trace(rz @ ry @ rx) - 1.0) / 2.0)


MOUNTED = ModelDescription(
    model='three_frequency', parameters={'k1': 0.3, 'k2': -0.2, 'k3': 0.5}, dt_ns=10_000_000,
    t0_ns=T0_NS, body_frame_id='base_link', navigation={
        'translation': {'preset': 'circle', 'parameters': CIRCLE},
        'lever_arm': list(LEVER_ARM), 'mounting': mounting_quaternion()})


def mounted_odometry(stamps_ns, child_frame_id):
    """
    Return exact Odometry estimates of the body (base_link) or of the IMU (any other child).

    The body's attitude is the model's quaternion, its point the circle in closed form; the
    IMU's attitude is the body's times q_m, its point the body's plus C(q) r_b (scipy).
    """
    body = DESCRIPTION.build_model().quaternion((numpy.asarray(stamps_ns) - T0_NS) * 1e-9)
    positions, _ = circle_truth(stamps_ns)
    if child_frame_id != 'base_link':
        turned = Rotation.from_quat(body[:, [1, 2, 3, 0]])
        positions = positions + turned.apply(LEVER_ARM)
        body = numpy.array([hamilton(q, mounting_quaternion()) for q in body])
    messages = []
    for stamp, q, position in zip(stamps_ns, body, positions):
        message = Odometry()
        message.header.stamp = time_from_ns(int(stamp))
        message.header.frame_id = 'world'
        message.child_frame_id = child_frame_id
        pose = message.pose.pose
        pose.orientation.w, pose.orientation.x, pose.orientation.y, pose.orientation.z = (
            float(c) for c in q)
        pose.position.x, pose.position.y, pose.position.z = (float(c) for c in position)
        messages.append(message)
    return messages


@pytest.mark.parametrize('child, truth_frame, scored, model_first', [
    ('base_link', 'auto', 'body', True), ('imu_link', 'auto', 'imu', False),
    ('', 'auto', 'imu', True), ('base_link', 'imu', 'imu', True),
    ('imu_link', 'body', 'body', False)])
def test_a_mounted_imu_is_scored_in_the_frame_of_the_estimate(context, tmp_path, child,
                                                              truth_frame, scored, model_first):
    """Exact estimates of their own frame score zero; of the other, the mounting and arm."""
    errors = []
    listener = Node('frame_listener', context=context)
    listener.create_subscription(Vector3Stamped, 'truth_monitor/error', errors.append, RELIABLE)
    stamps = [T0_NS + n * 10_000_000 + 3_456_789 for n in range(1, 31)]
    with Rig(context, tmp_path, estimate_class=Odometry, estimate_type='odometry',
             truth_frame=truth_frame) as rig:
        rig.executor.add_node(listener)
        rig.wait_for_estimates()
        assert spin_until(rig.executor,
                          lambda: rig.monitor.count_subscribers('truth_monitor/error'))
        if model_first:
            rig.send_model(MOUNTED.to_json())
        rig.send_estimates(mounted_odometry(stamps, child))
        if not model_first:
            rig.send_model(MOUNTED.to_json())
        assert spin_until(rig.executor, lambda: len(errors) == len(stamps))
        summary = rig.monitor.summary()
        text = rig.monitor.summary_text()
    listener.destroy_node()
    frame_id = {'imu': 'imu_link', 'body': 'base_link'}[scored]
    assert summary['truth_frame'] == {'frame': scored, 'frame_id': frame_id,
                                      'requested': truth_frame}
    assert f'truth frame: {scored} ({frame_id}' in text
    assert {m.header.frame_id for m in errors} == {frame_id}
    assert summary['count'] == len(stamps) and summary['rejected_total'] == 0
    own = (child == 'base_link') == (scored == 'body')
    angle = 0.0 if own else mounting_angle()
    distance = 0.0 if own else math.hypot(*LEVER_ARM)
    for key in ('rms', 'max', 'final'):
        assert summary[f'{key}_rad'] == pytest.approx(angle, abs=1e-12), key
        assert summary['position'][f'{key}_m'] == pytest.approx(distance, abs=1e-11), key


#: DESCRIPTION with a sensor timing: its lag is reported by default.
TIMED = resolve({'k1': 0.3, 'k2': -0.2, 'k3': 0.5, 'dt': 0.01,
                 'timing.frequency_error_ppm': 100.0}).description(T0_NS)
LATENCY_NS = 3_500_000


def delayed_estimates(stamps_ns, latency_ns):
    """Return QuaternionStamped estimates: the truth ``latency_ns`` before each stamp."""
    late = (numpy.asarray(stamps_ns) - T0_NS - latency_ns) * 1e-9
    return [quaternion_stamped(stamp, q)
            for stamp, q in zip(stamps_ns, TIMED.build_model().quaternion(late).tolist())]


@pytest.mark.parametrize('lag', ['auto', 'off'])
def test_the_summary_reports_an_injected_latency_as_the_lag(context, tmp_path, lag):
    """The truth 3.5 ms late, stamps between ticks: the lag is 3.5 ms; off: no lag at all."""
    stamps = [T0_NS + n * 10_000_000 + 1_234_567 for n in range(1, 101)]
    with Rig(context, tmp_path, lag=lag) as rig:
        rig.wait_for_estimates()
        rig.send_model(TIMED.to_json())
        rig.send_estimates(delayed_estimates(stamps, LATENCY_NS))
        summary = rig.monitor.summary()
        text = rig.monitor.summary_text()
    assert summary['count'] == len(stamps)
    if lag == 'off':
        assert 'lag' not in summary and 'lag:' not in text
        return
    found = summary['lag']
    assert found['estimates'] == found['used'] == len(stamps)
    assert abs(found['lag_ns'] - LATENCY_NS) <= max(found['lag_bound_ns'], 1.0)
    assert found['rms_at_lag_rad'] < 1e-9
    assert found['rms_at_stamp_rad'] == pytest.approx(summary['rms_rad'], rel=1e-9)
    assert f'lag: 3.5 ms +- {found["lag_bound_ns"] * 1e-6:.3g} ms' in text


#: The hand-made estimator's start-up error and its frame's settled offset (reference frame).
START_UP = Rotation.from_rotvec([0.3, -0.2, 1.1])
SETTLED = Rotation.from_rotvec([0.05, 0.02, -0.4])


def settling_estimates(ticks, warm_up_ticks):
    """Return estimates at ticks 1 ... ``ticks``: START_UP * truth before ``warm_up_ticks``."""
    stamps = [T0_NS + n * 10_000_000 for n in range(1, ticks + 1)]
    truth = DESCRIPTION.build_model().quaternion((numpy.array(stamps) - T0_NS) * 1e-9)
    messages = []
    for n, stamp, q in zip(range(1, ticks + 1), stamps, truth):
        turned = (START_UP if n < warm_up_ticks else SETTLED) * rotation(q)
        x, y, z, w = turned.as_quat()
        messages.append(quaternion_stamped(stamp, (w, x, y, z)))
    return stamps, messages


@pytest.mark.parametrize('parameters, skipped, aligned_tick', [
    ({'skip_s': 0.1}, 9, 10),
    ({'align_at_s': 0.2}, 0, 20),
    ({'skip_s': 0.1, 'align_at_s': 0.0}, 9, 1),
])
def test_a_warm_up_is_skipped_and_the_alignment_taken_when_asked(context, tmp_path,
                                                                 parameters, skipped,
                                                                 aligned_tick):
    """skip_s leaves the start-up out; align_at_s takes the offset of its estimate."""
    stamps, messages = settling_estimates(40, 10)
    with Rig(context, tmp_path, align='initial', **parameters) as rig:
        rig.wait_for_estimates()
        rig.send_model(DESCRIPTION.to_json())
        rig.send_estimates(messages)
        summary = rig.monitor.summary()
        text = rig.monitor.summary_text()
    assert summary['skipped'] == skipped and summary['unaligned'] == 0
    assert summary['count'] == 40 - skipped and summary['rejected_total'] == 0
    assert summary['alignment_stamp_ns'] == stamps[aligned_tick - 1]
    offset = START_UP if aligned_tick < 10 else SETTLED
    assert summary['alignment_offset_rad'] == pytest.approx(offset.as_rotvec(), abs=1e-9)
    # Scored against the other offset, the error's angle is that of conj(R) * E at each stamp.
    expected_max = (0.0 if aligned_tick >= 10 and skipped
                    else (SETTLED.inv() * START_UP).magnitude())
    assert summary['max_rad'] == pytest.approx(expected_max, abs=1e-9)
    assert f', {skipped} skipped (warm-up, before t = ' in text
    assert 'alignment offset (initial at t = ' in text


def test_align_at_without_an_alignment_is_refused(context, tmp_path):
    """align_at_s needs align initial or yaw; a value in (-1, 0) is no time."""
    for values, allowed in (({'align_at_s': 1.0}, '-1 without an alignment'),
                            ({'align': 'yaw', 'align_at_s': -0.5}, '-1, or 0 to 1e6 s')):
        with pytest.raises(ParameterError, match=allowed):
            TruthMonitor(context=context,
                         parameter_overrides=monitor_parameters(tmp_path, **values))


@pytest.mark.parametrize('shift_ns, first, phrase', [
    (1_797_273_892 * 10**9, 'start 1.79727e+09 s after', 'start 1.79727e+09 s after'),
    (-T0_NS, 'end 4.99 s before', 'end 4.61 s before'),
])
def test_stamps_off_the_truths_time_base_are_warned_once_and_diagnosed(context, tmp_path,
                                                                       shift_ns, first, phrase):
    """
    Wall-clock stamps against ticks from t0 (or before t0): a throttled warning, WARN.

    The warning names the offset of the first estimate; the summary and /diagnostics that of
    all so far.
    """
    logged = []
    with Rig(context, tmp_path) as rig:
        rig.monitor.warnings._warn = logged.append
        listener = DiagnosticsListener(context)
        rig.executor.add_node(listener)
        rig.wait_for_estimates()
        rig.send_model(DESCRIPTION.to_json())
        rig.send_estimates([quaternion_stamped(T0_NS + n * 10_000_000 + shift_ns,
                                               offset_estimate(T0_NS + n * 10_000_000))
                            for n in range(1, 40)])

        def warned():
            return next((status for status in listener.statuses(ESTIMATE_STATUS)
                         if status.level == DiagnosticStatus.WARN and phrase in status.message),
                        None)
        assert spin_until(rig.executor, lambda: warned() is not None)
        summary = rig.monitor.summary()
        rig.executor.remove_node(listener)
        listener.destroy_node()
    assert f"the estimate stamps {phrase} the truth's t0" in summary['time_base']
    warnings = [text for text in logged if 'the estimate stamps' in text]
    assert len(warnings) == 1 and first in warnings[0]  # once: throttled
    assert 'use_sim_time:=true' in warnings[0]
    assert summary['count'] + summary['rejected_total'] == 39  # and the monitor lives on
