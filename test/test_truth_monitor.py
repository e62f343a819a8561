"""
The truth_monitor node against estimators with known errors, bad input, and signals.

* In process: virtual_gyro (sim mode) -> a first-order gyro integrator node -> truth_monitor.
  The expected error is computed here on an independent path: the test integrates the core's
  increments itself and compares with the truth through scipy's Rotation (scalar last, its own
  composition and rotation vectors), not through quat_ref_node's metrics.
* In process: hand-made estimates (NaN, zero quaternion, early and backwards stamps, a bad
  model message, estimates before the model) are counted and do not stop the node.
* As a process: Ctrl-C and SIGTERM end it with the JSON report written.
"""

import json
import math
import os
import signal
import subprocess
import sys
import time

from geometry_msgs.msg import QuaternionStamped, Vector3Stamped
import numpy
import pytest
from quat_ref_node.core.description import ModelDescription
from quat_ref_node.core.errors import ParameterError
from quat_ref_node.core.ticks import compute_block
from quat_ref_node.parameters import resolve
from quat_ref_node.ros_conversion import ns_from_time, time_from_ns
from quat_ref_node.truth_monitor import TruthMonitor
from quat_ref_node.virtual_gyro import VirtualGyro
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from reference import hamilton
from ros_test_domain import domain_id
from scipy.spatial.transform import Rotation
from sensor_msgs.msg import Imu
from std_msgs.msg import Float64, String
from virtual_gyro_listener import init_context, spin_for, spin_until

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
    """Return stamps and body-frame error vectors of the first-order integrator, rad."""
    config = resolve(GYRO)
    model = config.description(0).build_model()
    block = compute_block(model, config.timebase(0), 1, TICKS, config.modelled_gravity)
    q = [1.0, 0.0, 0.0, 0.0]
    estimates = []
    for rate in block.rates.tolist():
        q = first_order_step(q, rate, config.dt_ns * 1e-9)
        estimates.append(q)
    truth = Rotation.from_quat(block.quaternions[:, [1, 2, 3, 0]])
    errors = (truth.inv() * Rotation.from_quat(numpy.array(estimates)[:, [1, 2, 3, 0]]))
    return block.stamps_ns, errors.as_rotvec()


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
    stamps, vectors = expected_errors()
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


def test_malformed_estimates_are_counted_and_skipped(context, tmp_path):
    """NaN, zero norm, early and backwards stamps, a bad model: counted, the node lives on."""
    t0_ns = 5_000_000_000
    description = ModelDescription(model='three_frequency',
                                   parameters={'k1': 0.3, 'k2': -0.2, 'k3': 0.5},
                                   dt_ns=10_000_000, t0_ns=t0_ns)
    model = description.build_model()
    offset = numpy.array([0.01, -0.02, 0.005])  # a constant body-frame error, rad
    error = Rotation.from_rotvec(offset)

    def estimate(stamp_ns):
        truth = model.quaternion([(stamp_ns - t0_ns) * 1e-9])[0]
        x, y, z, w = (rotation(truth) * error).as_quat()
        return quaternion_stamped(stamp_ns, (w, x, y, z))

    feeder = Node('feeder', context=context)
    estimates = feeder.create_publisher(QuaternionStamped, 'estimate', RELIABLE)
    models = feeder.create_publisher(String, 'quat_ref/model', LATCHED)
    monitor = TruthMonitor(context=context, parameter_overrides=monitor_parameters(
        tmp_path, summary_period=0.0))
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(feeder)
    executor.add_node(monitor)
    try:
        assert spin_until(executor, lambda: estimates.get_subscription_count()
                          and models.get_subscription_count())
        early = [estimate(t0_ns + n * 10_000_000) for n in (1, 2)]  # before the model
        for message in early:
            estimates.publish(message)
        spin_for(executor, 0.2)
        assert monitor.summary()['waiting_for_model'] == 2
        models.publish(String(data='{"not": "a model"}'))
        spin_for(executor, 0.2)
        fields = json.loads(description.to_json())
        for broken in ({**fields, 'parameters': None}, {**fields, 'frame_id': 5}):
            models.publish(String(data=json.dumps(broken)))  # must not kill the node
            spin_for(executor, 0.2)
        models.publish(String(data=description.to_json()))
        assert spin_until(executor, lambda: monitor.tracker is not None)
        bad = [quaternion_stamped(t0_ns + 30_000_000, (math.nan, 0.0, 0.0, 1.0)),
               quaternion_stamped(t0_ns + 30_000_000, (0.0, 0.0, 0.0, 0.0)),
               estimate(t0_ns - 1),  # before t0
               estimate(t0_ns + 40_000_000),
               estimate(t0_ns + 35_000_000),  # backwards
               estimate(t0_ns + 50_000_000)]
        for message in bad:
            estimates.publish(message)
        assert spin_until(executor, lambda: sum(monitor.tracker.rejected.values()) == 4
                          and monitor.tracker.statistics.count == 4)
        summary = monitor.summary()
    finally:
        executor.shutdown()
        feeder.destroy_node()
        monitor.destroy_node()
    assert summary['bad_model_messages'] == 3 and summary['waiting_for_model'] == 0
    assert {k: v for k, v in summary['rejected'].items() if v} == {
        'not_finite': 1, 'zero_norm': 1, 'before_start': 1, 'backwards': 1}
    assert summary['count'] == 4
    assert summary['max_rad'] == pytest.approx(numpy.linalg.norm(offset), rel=1e-9)
    assert summary['final_stamp_ns'] == t0_ns + 50_000_000
    assert summary['drift_rate_rad_per_s'] == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize('number', [signal.SIGINT, signal.SIGTERM])
def test_signal_writes_the_report(tmp_path, number):
    """As a process, Ctrl-C or SIGTERM ends it cleanly and the report is written."""
    report = tmp_path / 'report.json'
    environment = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN_ID), PYTHONUNBUFFERED='1')
    process = subprocess.Popen(
        [os.path.join(os.path.dirname(sys.executable), 'truth_monitor'), '--ros-args', '-p',
         f'report:={report}', '-p', 'estimate_type:=odometry', '-r', '__node:=monitor_' +
         str(int(number))], env=environment, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
        text=True)
    deadline = time.monotonic() + 30.0
    output = ''
    while 'comparing' not in output and time.monotonic() < deadline:
        output += process.stdout.readline()
    process.send_signal(number)
    output += process.communicate(timeout=30)[0]
    assert process.returncode == 0, output
    data = json.loads(report.read_text())
    assert data['estimate_type'] == 'odometry' and data['model'] is None
    assert data['count'] == 0
    assert 'no model description' in output and str(report) in output


def test_help_and_bad_parameter(tmp_path):
    """--help lists the parameters; a bad value is refused with exit status 2 and the range."""
    program = os.path.join(os.path.dirname(sys.executable), 'truth_monitor')
    shown = subprocess.run([program, '--help'], capture_output=True, text=True, timeout=30)
    assert shown.returncode == 0 and 'estimate_type' in shown.stdout
    environment = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN_ID))
    refused = subprocess.run([program, '--ros-args', '-p', 'align:=sideways'],
                             capture_output=True, text=True, timeout=30, env=environment)
    assert refused.returncode == 2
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
