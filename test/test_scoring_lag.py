"""
The estimate's lag against the truth, against closed forms.

An estimate that is the coning truth delayed by a known latency has that lag; a constant rate
integrated over stamp intervals of skew s drifts from the truth by the angle ``s |omega| t``
(the issue's closed form, checked on an exact quaternion exponential), whose best lag, RMS
errors and standard error are closed forms too; noisy estimates recover the lag within its
standard error (a statistical family at the false-alarm rate of statistics_bounds.py, with its
base seed + ``seed_offset``); bad inputs are refused by name.
"""

import math

import numpy
import pytest
from quat_ref_node.core.algebra.rotation import angle_between, from_rotation_vector, multiply
from quat_ref_node.core.algebra.timebase import ns_to_seconds
from quat_ref_node.core.errors import ParameterError
from quat_ref_node.core.motion.models import make_model
from quat_ref_node.core.scoring.lag import estimate_lag
from scipy import stats
from statistics_bounds import check_confidence, normal_quantile

DT_NS = 5_000_000
CONING = make_model('coning', {'alpha': 0.3, 'omega': 2.0})


def coning_truth(stamps_ns: numpy.ndarray):
    """
    Return the coning model's attitudes and body rates at integer-ns instants.

    :param stamps_ns: model time, int64 ns.
    """
    return (CONING.quaternion_at_stamps(stamps_ns, 0, DT_NS),
            CONING.angular_velocity(ns_to_seconds(stamps_ns)))


def stamps(count: int = 2_000) -> numpy.ndarray:
    """
    Return the stamps of ``count`` estimates, 5 ms apart from 1 s.

    :param count: the estimates.
    """
    return numpy.int64(10**9) + DT_NS * numpy.arange(count, dtype=numpy.int64)


@pytest.mark.parametrize('latency_ns', [12_345_678, -3_000_001, 40_000_000, 1])
def test_a_delayed_truth_has_its_latency_as_lag(latency_ns):
    """q_est(t) = q_true(t - L): the lag is L to well under 1 us, the RMS at stamp its angle."""
    t = stamps()
    estimate = CONING.quaternion_at_stamps(t - latency_ns, 0, DT_NS)
    found = estimate_lag(estimate, t, coning_truth)
    assert abs(found.lag_ns - latency_ns) < 1.0
    angles = angle_between(coning_truth(t)[0], estimate)
    assert found.rms_at_stamp == pytest.approx(math.sqrt(numpy.mean(angles ** 2)), rel=1e-6)
    assert found.rms_at_lag < 1e-12 and found.lag_se_ns < 1e-3
    assert found.count == t.size and 1 <= found.iterations <= 20
    # The sign of the quaternions is no information.
    assert estimate_lag(-estimate, t, coning_truth).lag_ns == pytest.approx(found.lag_ns)


def test_a_skewed_strapdown_drifts_by_s_omega_t_and_leads_by_s_mean_t():
    """Constant omega over stamp intervals (1 + s) dt: the error is s |omega| t exactly."""
    omega = numpy.array([0.3, -0.2, 0.5])
    rate = float(numpy.linalg.norm(omega))
    skew, dt_ns, count = 1e-4, 10_000_000, 1_000
    stamp_step_ns = 10_001_000  # (1 + s) dt
    step = from_rotation_vector(omega * ns_to_seconds(stamp_step_ns))
    estimate = numpy.empty((count, 4))
    attitude = numpy.array([1.0, 0.0, 0.0, 0.0])
    for k in range(count):
        attitude = multiply(attitude, step)
        estimate[k] = attitude
    instants = dt_ns * numpy.arange(1, count + 1, dtype=numpy.int64)

    def truth(at_ns):
        seconds = ns_to_seconds(at_ns)
        return from_rotation_vector(seconds[:, None] * omega), numpy.tile(omega, (len(at_ns), 1))

    t = ns_to_seconds(instants)
    angles = angle_between(truth(instants)[0], estimate)
    assert numpy.max(numpy.abs(angles - skew * rate * t)) < 1e-12
    found = estimate_lag(estimate, instants, truth)
    # e_i(delta) = omega (s t_i + delta): least squares at delta = -s mean(t).
    assert found.lag_ns == pytest.approx(-skew * t.mean() * 1e9, abs=0.01)
    assert found.rms_at_stamp == pytest.approx(skew * rate * math.sqrt(numpy.mean(t * t)),
                                               rel=1e-9)
    assert found.rms_at_lag == pytest.approx(skew * rate * t.std(), rel=1e-6)
    assert found.lag_se_ns == pytest.approx(skew * t.std() / math.sqrt(3 * count - 1) * 1e9,
                                            rel=1e-6)


def test_noisy_estimates_recover_the_lag_within_its_standard_error(seed_offset):
    """Isotropic noise of 1 mrad: the lag within its bound, its error the predicted one."""
    confidence = check_confidence(2)
    rng = numpy.random.default_rng(77 + seed_offset)
    t = stamps(4_000)
    latency_ns, sigma = 7_654_321, 1e-3
    noise = from_rotation_vector(rng.normal(0.0, sigma, (t.size, 3)))
    estimate = multiply(CONING.quaternion_at_stamps(t - latency_ns, 0, DT_NS), noise)
    found = estimate_lag(estimate, t, coning_truth)
    assert abs(found.lag_ns - latency_ns) <= normal_quantile(confidence) * found.lag_se_ns
    # The variance estimate has 3 N - 1 degrees of freedom; the lag's error is sigma over
    # the root of the rates' sum of squares at the truth.
    rates = coning_truth(t - latency_ns)[1]
    predicted = sigma / math.sqrt(numpy.sum(rates * rates)) * 1e9
    dof = 3 * t.size - 1
    tail = (1 - confidence) / 2
    low, high = stats.chi2.ppf([tail, 1 - tail], dof) / dof
    assert math.sqrt(low) <= found.lag_se_ns / predicted <= math.sqrt(high)


def bad_calls():
    """Yield (parameter, keyword changes) of calls that are refused."""
    t = stamps(10)
    good = CONING.quaternion_at_stamps(t, 0, DT_NS)
    nan = good.copy()
    nan[3, 1] = math.nan
    zero = good.copy()
    zero[2] = 0.0
    yield 'q_est', {'q_est': good[:, :3]}
    yield 'q_est', {'q_est': good[:1], 'stamps_ns': t[:1]}
    yield 'q_est[3]', {'q_est': nan}
    yield 'q_est[2]', {'q_est': zero}
    yield 'stamps_ns', {'stamps_ns': t.astype(float)}
    yield 'stamps_ns', {'stamps_ns': t[:9]}
    yield 'stamps_ns', {'stamps_ns': t + 2**62}
    yield 'truth', {'truth': lambda at: (coning_truth(at)[0], coning_truth(at)[1][:, :2])}
    yield 'truth', {'truth': lambda at: (coning_truth(at)[0], numpy.zeros((len(at), 3)))}
    yield 'max_lag_ns', {'max_lag_ns': 0}
    yield 'tolerance_ns', {'tolerance_ns': 0.0}
    yield 'max_iterations', {'max_iterations': 0}


@pytest.mark.parametrize('name, changes', list(bad_calls()))
def test_bad_inputs_are_refused_by_name(name, changes):
    """Shapes, values, the truth's answer and the iteration's limits."""
    t = stamps(10)
    arguments = {'q_est': CONING.quaternion_at_stamps(t, 0, DT_NS), 'stamps_ns': t,
                 'truth': coning_truth, **changes}
    with pytest.raises(ParameterError) as raised:
        estimate_lag(**arguments)
    assert raised.value.name == name


def test_a_lag_beyond_the_bracket_or_too_slow_to_converge_is_refused():
    """The bracket and the iteration limit are named in the error."""
    t = stamps()
    estimate = CONING.quaternion_at_stamps(t - 200_000_000, 0, DT_NS)
    with pytest.raises(ParameterError, match="'max_lag_ns'.*iterate 1 reached") as raised:
        estimate_lag(estimate, t, coning_truth, max_lag_ns=100_000_000)
    assert raised.value.name == 'max_lag_ns'
    with pytest.raises(ParameterError, match="'max_iterations'") as raised:
        estimate_lag(estimate, t, coning_truth, max_iterations=1)
    assert estimate_lag(estimate, t, coning_truth).lag_ns == pytest.approx(2e8, abs=1.0)
