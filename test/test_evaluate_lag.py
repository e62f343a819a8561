"""
``quat_ref evaluate``'s lag report, against closed forms computed here.

An estimate that is the coning truth (docs/model.md §4, written out here with numpy) delayed by
a known latency has that lag; end to end, a strapdown integrating a constant body rate from a
``quat_ref bag`` whose sensor clock runs fast drifts from the truth at its stamps by the angle
``|omega| (n dt - tau_n)`` (tau_n the true instant the bag's truth/imu_time gives), and its lag
and RMS errors are that drift's least-squares closed forms; trusting sensor-count stamps it
makes no error at all. Estimates are written by rosbags (derived_bags.py), the strapdown is
scipy's rotations.
"""

import json
import math
from pathlib import Path

from derived_bags import derive_bag, estimate_messages, read_truth
import numpy
import pytest
from quat_ref_node.cli import main
from quat_ref_node.core.scoring.lag import lag_lines, lag_summary, LagSamples
from quat_ref_node.formats.bags import write_bag
from quat_ref_node.parameters import resolve
from rosbags.highlevel import AnyReader
from scipy.spatial.transform import Rotation

DT_NS = 10_000_000
ALPHA, OMEGA = 0.3, 2.0
LATENCY_NS = 3_500_000


def coning(t: numpy.ndarray) -> Rotation:
    """
    Return the coning attitude at model times ``t``: (cos a/2, 0, sin a/2 cos Wt, sin a/2 sin Wt).

    :param t: times, s.
    """
    half = ALPHA / 2.0
    wxyz = numpy.stack([numpy.full_like(t, math.cos(half)), numpy.zeros_like(t),
                        math.sin(half) * numpy.cos(OMEGA * t),
                        math.sin(half) * numpy.sin(OMEGA * t)], axis=1)
    return Rotation.from_quat(numpy.roll(wxyz, -1, axis=1))


def run_evaluate(capsys, tmp_path, bag, *options):
    """Run evaluate on /estimate with a report; return (status, stdout, stderr, report)."""
    report = tmp_path / 'report.json'
    report.unlink(missing_ok=True)  # quat_ref never overwrites: a new run
    status = main(['evaluate', str(bag), '--estimate', '/estimate', '--report', str(report),
                   *map(str, options)])
    captured = capsys.readouterr()
    data = json.loads(report.read_text()) if status in (0, 1) else None
    return status, captured.out, captured.err, data


@pytest.fixture(scope='module')
def delayed_bag(tmp_path_factory):
    """Return a coning bag without timing whose /estimate is the truth 3.5 ms late, and t."""
    folder = tmp_path_factory.mktemp('delayed')
    truth = str(folder / 'truth')
    write_bag(resolve({'model': 'coning', 'alpha': ALPHA, 'omega': OMEGA,
                       'dt': DT_NS * 1e-9, 'duration': 10.0}), truth)
    stamps, _ = read_truth(truth)
    t0_ns, stamps = int(stamps[0]), stamps[1:]
    estimates = coning((stamps - t0_ns - LATENCY_NS) * 1e-9)
    path = str(folder / 'estimate')
    derive_bag(truth, path, {'/estimate': estimate_messages('pose_stamped', stamps, estimates)})
    derive_bag(truth, path + '_heading', {'/estimate': estimate_messages(
        'pose_stamped', stamps, Rotation.from_euler('z', 1.2) * estimates)})
    return path, (stamps - t0_ns) * 1e-9


def test_an_injected_latency_is_recovered_as_the_lag(capsys, tmp_path, delayed_bag):
    """q_est(t) = q_true(t - 3.5 ms): --lag reports 3.5 ms, its RMS at stamp the closed form."""
    path, t = delayed_bag
    status, out, _, data = run_evaluate(capsys, tmp_path, path, '--lag')
    assert status == 0
    lag = data['lag']
    assert abs(lag['lag_ns'] - LATENCY_NS) <= max(lag['lag_bound_ns'], 1.0)
    assert lag['lag_bound_ns'] < 1.0 and lag['rms_at_lag_rad'] < 1e-12
    angles = (coning(t).inv() * coning(t - LATENCY_NS * 1e-9)).magnitude()
    rms = math.sqrt(numpy.mean(angles ** 2))
    assert lag['rms_at_stamp_rad'] == pytest.approx(rms, rel=1e-6)
    assert data['rms_rad'] == pytest.approx(rms, rel=1e-9)  # the tracker's own, at the stamps
    assert lag['estimates'] == lag['used'] == len(t) and lag['false_alarm'] == 1e-3
    assert lag['lag_bound_ns'] == pytest.approx(3.2905267 * lag['lag_se_ns'], rel=1e-7)
    assert (f'lag: 3.5 ms +- {lag["lag_bound_ns"] * 1e-6:.3g} ms (99.9 % bound; standard error '
            f'{lag["lag_se_ns"] * 1e-6:.3g} ms; over {len(t)} estimates)') in out
    assert f'(at the stamps: RMS {math.degrees(rms):.6g} deg)' in out


def test_the_lag_is_that_of_the_aligned_estimate(capsys, tmp_path, delayed_bag):
    """A 1.2 rad heading offset: --align yaw removes it exactly, the lag is the one without."""
    path = delayed_bag[0]
    plain = run_evaluate(capsys, tmp_path, path, '--lag', '--align', 'yaw')[3]['lag']
    turned = run_evaluate(capsys, tmp_path, path + '_heading', '--lag', '--align', 'yaw')[3]
    assert turned['lag']['lag_ns'] == pytest.approx(plain['lag_ns'], abs=1e-3)
    assert turned['lag']['rms_at_lag_rad'] == pytest.approx(plain['rms_at_lag_rad'], rel=1e-6)
    assert abs(plain['lag_ns'] - LATENCY_NS) < 0.2 * LATENCY_NS


def test_without_timing_or_lag_the_output_is_unchanged(capsys, tmp_path, delayed_bag):
    """No timing in the description: no lag unless asked; --no-lag the same bytes."""
    path = delayed_bag[0]
    status, out, _, data = run_evaluate(capsys, tmp_path, path)
    assert status == 0 and 'lag' not in data
    assert '\nlag: ' not in out and 'error at the lag' not in out
    again = run_evaluate(capsys, tmp_path, path, '--no-lag')
    assert again[:2] == (status, out) and again[3] == data


def test_a_bracket_shorter_than_the_lag_says_so(capsys, tmp_path, delayed_bag):
    """--max-lag-s 0.001 cannot hold 3.5 ms: the lag line says why; the exit status stays 0."""
    status, out, _, data = run_evaluate(capsys, tmp_path, delayed_bag[0], '--lag',
                                        '--max-lag-s', 0.001)
    assert status == 0
    assert 'lag: not estimated: --max-lag-s: expected a bracket holding the lag' in out
    assert data['lag']['max_lag_ns'] == 1_000_000 and 'lag_ns' not in data['lag']


@pytest.mark.parametrize('options, message', [
    (['--max-lag-s', 'nan'], "parameter '--max-lag-s' = nan is invalid"),
    (['--max-lag-s', '0'], "parameter '--max-lag-s' = 0.0 is invalid"),
    (['--lag', '--model-topic', '/nothing'], '--lag needs /nothing in the bag')])
def test_bad_lag_options_are_one_line_errors_naming_them(capsys, tmp_path, delayed_bag,
                                                         options, message):
    """A bad bracket, or --lag without a model description to take the body rate from."""
    status, out, err, _ = run_evaluate(capsys, tmp_path, delayed_bag[0], *options)
    assert status == 2 and out == '' and message in err
    assert err.count('\n') == 1 and 'Traceback' not in err


#: A constant body rate: regular precession without precession spins at omega_s about x.
SPIN = {'model': 'precession', 'omega_p': 0.0, 'omega_s': 0.5, 'theta': 0.3}
RATE = 0.5
#: The sensor's clock runs 500 ppm fast: sample n is taken 5 us early per sample.
PPM = 500.0
DURATION_S = 20.0


def timed_run(folder: Path, policy: str):
    """
    Write a bag of the spin with the fast clock; return it, t0, the stamps and true instants.

    :param folder: where.
    :param policy: the stamping policy.
    """
    path = str(folder / policy)
    write_bag(resolve({**SPIN, 'dt': DT_NS * 1e-9, 'duration': DURATION_S,
                       'timing.frequency_error_ppm': PPM, 'timing.policy': policy}), path)
    rates, stamps, instants = [], [], []
    with AnyReader([Path(path)]) as reader:
        for connection, _, raw in reader.messages():
            if connection.topic not in ('/imu/data_raw', '/truth/imu_time'):
                continue
            message = reader.deserialize(raw, connection.msgtype)
            if connection.topic == '/imu/data_raw':
                w = message.angular_velocity
                rates.append([w.x, w.y, w.z])
            else:
                stamps.append(message.header.stamp.sec * 10**9 + message.header.stamp.nanosec)
                instants.append(message.time_ref.sec * 10**9 + message.time_ref.nanosec)
    truth_stamps, truth = read_truth(path)
    return (path, int(truth_stamps[0]), truth[0], numpy.array(rates),
            numpy.array(stamps, dtype=numpy.int64), numpy.array(instants, dtype=numpy.int64))


@pytest.mark.parametrize('policy', ['true', 'sensor'])
def test_a_strapdown_on_a_fast_clock_drifts_by_omega_times_the_clock_error(capsys, tmp_path,
                                                                           policy):
    """
    The strapdown integrates each rate sample over the nominal period, as its stamps step.

    With true stamps its attitude after n samples, exp(omega n dt) q_0, is stamped tau_n: the
    error at the stamp is |omega| (n dt - tau_n), s |omega| t with the stamps' skew s = e /
    (1 - e), and the least-squares lag of e_n(delta) = omega (n dt - tau_n + delta) is
    -mean(n dt - tau_n): the estimate leads. With sensor-count stamps n dt the same attitude is
    the truth at its stamp: no error, no lag.
    """
    path, t0_ns, initial, rates, stamps, instants = timed_run(tmp_path, policy)
    count = round(DURATION_S * 1e9 / DT_NS)
    assert len(rates) == count and numpy.allclose(rates, [RATE, 0.0, 0.0], rtol=0, atol=1e-12)
    steps = Rotation.from_rotvec(rates * DT_NS * 1e-9)
    attitudes, attitude = [], initial
    for step in steps:
        attitude = attitude * step
        attitudes.append(attitude.as_quat())
    derive_bag(path, str(tmp_path / 'estimate'), {'/estimate': estimate_messages(
        'quaternion_stamped', stamps, Rotation.from_quat(attitudes))})
    status, out, _, data = run_evaluate(capsys, tmp_path, tmp_path / 'estimate')
    assert status == 0 and 'lag: ' in out  # the description's timing asks for it
    lag = data['lag']
    n = numpy.arange(1, count + 1, dtype=numpy.int64)
    if policy == 'sensor':
        assert (stamps - t0_ns == n * DT_NS).all()
        assert data['max_rad'] < 1e-12 and abs(lag['lag_ns']) < 1.0
        return
    assert (stamps == instants).all()
    ahead_s = (n * DT_NS - (instants - t0_ns)) * 1e-9  # n dt - tau_n
    skew = PPM * 1e-6 / (1 - PPM * 1e-6)
    true_s = (instants - t0_ns) * 1e-9
    assert data['final_rad'] == pytest.approx(RATE * ahead_s[-1], rel=1e-9)
    assert data['final_rad'] == pytest.approx(skew * RATE * true_s[-1], rel=1e-3)
    assert data['drift_rate_rad_per_s'] == pytest.approx(skew * RATE, rel=1e-3)
    assert lag['lag_ns'] == pytest.approx(-ahead_s.mean() * 1e9, abs=1.0)
    assert lag['lag_ns'] == pytest.approx(-skew * true_s.mean() * 1e9, rel=1e-3)
    assert lag['rms_at_stamp_rad'] == pytest.approx(RATE * math.sqrt(numpy.mean(ahead_s ** 2)),
                                                    rel=1e-9)
    assert lag['rms_at_lag_rad'] == pytest.approx(RATE * ahead_s.std(), rel=1e-6)


#: The IMU's mounting, fixed-axis roll, pitch, yaw (rad), and a constant error in its frame.
MOUNTING_RPY = (0.3, -0.2, 1.1)
OFFSET = numpy.array([2e-3, -1e-3, 0.5e-3])


def test_a_mounted_imu_with_an_error_has_the_least_squares_lag(capsys, tmp_path):
    """
    The IMU's truth is q o q_m and its rate conj(q_m) omega q_m; a constant error biases the lag.

    q_est = coning(t - L) q_m exp(c): the lag is the delta minimizing sum |log(conj(coning(t -
    delta) q_m) q_est)|^2, found here by scipy's bounded scalar minimization, which is L only
    without c.
    """
    from scipy.optimize import minimize_scalar

    truth = str(tmp_path / 'truth')
    write_bag(resolve({'model': 'coning', 'alpha': ALPHA, 'omega': OMEGA, 'dt': DT_NS * 1e-9,
                       'duration': 10.0, 'mounting_rpy': list(MOUNTING_RPY)}), truth)
    stamps, _ = read_truth(truth)
    t0_ns, stamps = int(stamps[0]), stamps[1:]
    t = (stamps - t0_ns) * 1e-9
    mounting = Rotation.from_euler('xyz', MOUNTING_RPY)
    estimates = coning(t - LATENCY_NS * 1e-9) * mounting * Rotation.from_rotvec(OFFSET)
    derive_bag(truth, str(tmp_path / 'estimate'), {
        '/estimate': estimate_messages('quaternion_stamped', stamps, estimates)})
    status, out, _, data = run_evaluate(capsys, tmp_path, tmp_path / 'estimate', '--lag')
    assert status == 0 and data['truth_frame']['frame'] == 'imu'

    def squares(delta_s):
        errors = ((coning(t - delta_s) * mounting).inv() * estimates).magnitude()
        return float(numpy.sum(errors ** 2))
    best = minimize_scalar(squares, bounds=(0.0, 0.01), method='bounded',
                           options={'xatol': 1e-12}).x
    lag_ns = data['lag']['lag_ns']
    assert abs(best * 1e9 - LATENCY_NS) > 10_000  # the error moves the lag by more than 10 us
    assert lag_ns == pytest.approx(best * 1e9, abs=10.0)
    assert data['lag']['rms_at_lag_rad'] == pytest.approx(math.sqrt(squares(best) / len(t)),
                                                          rel=1e-6)


def test_the_lag_history_is_bounded_and_evenly_decimated():
    """1000 estimates into 100 places, in uneven batches: every 16th is kept (63 <= 100)."""
    history = LagSamples(capacity=100)
    stamps = 10**9 + DT_NS * numpy.arange(1000, dtype=numpy.int64)
    t = (stamps - LATENCY_NS) * 1e-9
    estimates = numpy.roll(coning(t).as_quat(), 1, axis=1)
    for part in numpy.split(numpy.arange(1000), [1, 8, 308, 309, 900]):
        history.add(stamps[part], estimates[part])
    assert history.seen == 1000 and history.stride == 16 and history.kept == 63

    def truth(at_ns):
        rotations = coning(numpy.asarray(at_ns) * 1e-9)
        half = ALPHA / 2.0  # docs/model.md §4: the body rate of coning
        s = numpy.asarray(at_ns) * 1e-9 * OMEGA
        rates = numpy.stack([numpy.full_like(s, -2.0 * OMEGA * math.sin(half) ** 2),
                             -OMEGA * math.sin(ALPHA) * numpy.sin(s),
                             OMEGA * math.sin(ALPHA) * numpy.cos(s)], axis=1)
        return numpy.roll(rotations.as_quat(), 1, axis=1), rates
    summary = lag_summary(history, truth)
    assert summary['estimates'] == 1000 and summary['used'] == 63
    assert abs(summary['lag_ns'] - LATENCY_NS) < 1.0
    assert 'over 63 of 1000 estimates, evenly decimated' in lag_lines(summary)[0]
    kept = LagSamples(capacity=100)
    kept.add(stamps[::16], estimates[::16])
    assert lag_summary(kept, truth) == {**summary, 'estimates': 63}
