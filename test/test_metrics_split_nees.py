"""
The tilt / yaw split of the attitude error and the NEES, against errors known by construction.

Errors are built here with scipy's rotations from axis-angle rotations (a yaw about reference z,
a tilt about a horizontal axis) or drawn from a Gaussian of a stated covariance with an explicit
numpy Generator; the expected tilt and yaw come from test/reference.py's geometric split, the
expected NEES from numpy.linalg.solve, the chi-square bounds from scipy.stats.chi2 here. Never
from quat_ref_node's formulas (docs/model.md §14 defines them).
"""

import copy
import functools
import json
import math

from derived_bags import derive_bag, read_truth, TYPESTORE
from geometry_msgs.msg import PoseWithCovarianceStamped
from nav_msgs.msg import Odometry
import numpy
import pytest
from quat_ref_node.cli import main
from quat_ref_node.core.errors import ParameterError
from quat_ref_node.core.scoring.attitude_errors import tilt_and_yaw
from quat_ref_node.core.scoring.consistency import NEES_EXCLUSIONS, NeesStatistics
from quat_ref_node.core.scoring.error_statistics import ErrorStatistics
from quat_ref_node.core.scoring.feed import EstimateFeed
from quat_ref_node.core.scoring.tracker import ErrorTracker, summary_lines
from quat_ref_node.core.scoring.truth import truth_from_samples
from quat_ref_node.formats.bags import write_bag
from quat_ref_node.formats.ros_conversion import estimate_sample
from quat_ref_node.parameters import resolve
from reference import tilt_and_yaw_by_geometry
from scipy.spatial.transform import Rotation
from scipy.stats import chi2
from sensor_msgs.msg import Imu

T0 = 1_000_000_000
MS = 1_000_000
Z = numpy.array([0.0, 0.0, 1.0])


def wxyz(rotations: Rotation) -> numpy.ndarray:
    """Return scalar-first quaternions of scipy rotations."""
    return numpy.roll(rotations.as_quat(), 1, axis=-1)


def about_z(angles) -> Rotation:
    """Return rotations about reference z by ``angles``."""
    return Rotation.from_rotvec(numpy.asarray(angles)[:, None] * Z)


def about_horizontal(angles, azimuths) -> Rotation:
    """Return rotations by ``angles`` about the horizontal axes (cos a, sin a, 0)."""
    axes = numpy.stack([numpy.cos(azimuths), numpy.sin(azimuths), numpy.zeros(len(azimuths))],
                       axis=1)
    return Rotation.from_rotvec(numpy.asarray(angles)[:, None] * axes)


def track(truth: Rotation, estimate: Rotation, covariances=None, align='none'):
    """Return (tracker, samples) of estimates at 1 ms steps against truth at the same stamps."""
    stamps = T0 + MS * numpy.arange(1, len(truth) + 1)
    tracker = ErrorTracker(truth_from_samples(stamps, wxyz(truth)), T0, align)
    return tracker, tracker.add(stamps, wxyz(estimate), covariances)


# --- Tilt and yaw.

@pytest.mark.parametrize('yaw_first', [True, False])
def test_a_known_yaw_and_tilt_are_recovered_for_random_attitudes(yaw_first):
    """Error yaw(psi) o tilt(theta) or tilt o yaw, in the reference frame: split gives both."""
    rng = numpy.random.default_rng(20240611)
    count = 2000
    truth = Rotation.random(count, random_state=rng)
    psi = rng.uniform(-math.pi + 1e-6, math.pi - 1e-6, count)
    theta = rng.uniform(0.0, math.pi - 1e-3, count)
    yaw, tilt = about_z(psi), about_horizontal(theta, rng.uniform(-math.pi, math.pi, count))
    error = yaw * tilt if yaw_first else tilt * yaw
    # The swing-twist yaw of tilt o yaw is the same psi: the twist does not depend on the order.
    tracker, samples = track(truth, error * truth)
    numpy.testing.assert_allclose(samples.tilt, theta, rtol=0, atol=1e-9)
    numpy.testing.assert_allclose(samples.yaw, psi, rtol=0, atol=1e-9)
    direct_tilt, direct_yaw = tilt_and_yaw(wxyz(truth), wxyz(error * truth))
    numpy.testing.assert_allclose(direct_tilt, theta, rtol=0, atol=1e-9)
    numpy.testing.assert_allclose(direct_yaw, psi, rtol=0, atol=1e-9)
    # The tilt is the angle between the true and the estimated reference z seen in the body.
    seen_true, seen_estimated = truth.inv().apply(Z), (error * truth).inv().apply(Z)
    angle = numpy.arctan2(numpy.linalg.norm(numpy.cross(seen_true, seen_estimated), axis=1),
                          numpy.sum(seen_true * seen_estimated, axis=1))
    numpy.testing.assert_allclose(samples.tilt, angle, rtol=0, atol=1e-9)


def test_random_errors_split_as_the_geometric_reference_does():
    """Any error: tilt and yaw equal test/reference.py's construction from the moved z axis."""
    rng = numpy.random.default_rng(3)
    truth = Rotation.random(1000, random_state=rng)
    error = Rotation.from_rotvec(rng.normal(0.0, 0.8, (1000, 3)))
    _, samples = track(truth, error * truth)
    tilt, yaw = tilt_and_yaw_by_geometry(error)
    numpy.testing.assert_allclose(samples.tilt, tilt, rtol=0, atol=1e-9)
    numpy.testing.assert_allclose(samples.yaw, yaw, rtol=0, atol=1e-9)
    # For small errors the split adds up: angle^2 = tilt^2 + yaw^2 to second order.
    small = Rotation.from_rotvec(rng.normal(0.0, 1e-4, (1000, 3)))
    _, samples = track(truth, small * truth)
    numpy.testing.assert_allclose(samples.angles ** 2, samples.tilt ** 2 + samples.yaw ** 2,
                                  rtol=1e-3)


def test_a_pure_yaw_has_no_tilt_and_a_pure_tilt_no_yaw():
    """Yaw errors up to +-pi (sign: counterclockwise about reference z is positive)."""
    rng = numpy.random.default_rng(17)
    truth = Rotation.random(500, random_state=rng)
    psi = numpy.concatenate([[0.1, -0.1, math.pi - 1e-9, -math.pi + 1e-9, 1e-12],
                             rng.uniform(-math.pi, math.pi, 495)])
    _, samples = track(truth, about_z(psi) * truth)
    numpy.testing.assert_allclose(samples.tilt, 0.0, rtol=0, atol=1e-12)
    numpy.testing.assert_allclose(samples.yaw, psi, rtol=0, atol=1e-12)
    theta = rng.uniform(0.0, math.pi - 1e-6, 500)
    _, samples = track(truth, about_horizontal(theta, rng.uniform(-3.0, 3.0, 500)) * truth)
    numpy.testing.assert_allclose(samples.yaw, 0.0, rtol=0, atol=1e-12)
    numpy.testing.assert_allclose(samples.tilt, theta, rtol=0, atol=1e-12)


def test_the_yaw_is_wrapped_and_the_quaternion_sign_is_free():
    """-q gives the same split; a yaw of pi is pi, never -pi."""
    truth = Rotation.identity(4)
    half_turn = about_z([math.pi, math.pi, -math.pi, 0.5])
    quaternions = wxyz(half_turn)
    quaternions[1] *= -1.0
    quaternions[3] *= -1.0
    stamps = T0 + MS * numpy.arange(1, 5)
    tracker = ErrorTracker(truth_from_samples(stamps, wxyz(truth)), T0)
    samples = tracker.add(stamps, quaternions)
    numpy.testing.assert_allclose(samples.yaw, [math.pi, math.pi, math.pi, 0.5], atol=1e-15)
    assert (samples.yaw > -math.pi).all() and (samples.yaw <= math.pi).all()


def test_a_heading_offset_moves_the_yaw_only():
    """An estimator whose reference heading is off by beta: tilt unchanged, yaw + beta."""
    rng = numpy.random.default_rng(29)
    truth = Rotation.random(800, random_state=rng)
    psi, theta = rng.uniform(-0.5, 0.5, 800), rng.uniform(0.0, 0.3, 800)
    error = about_z(psi) * about_horizontal(theta, rng.uniform(-3.0, 3.0, 800))
    beta = 1.2
    _, plain = track(truth, error * truth)
    _, offset = track(truth, about_z([beta] * 800) * error * truth)
    numpy.testing.assert_allclose(offset.tilt, plain.tilt, rtol=0, atol=1e-12)
    numpy.testing.assert_allclose(offset.yaw, plain.yaw + beta, rtol=0, atol=1e-12)
    # Aligning the heading removes the first sample's yaw and never changes a tilt.
    _, aligned = track(truth, about_z([beta] * 800) * error * truth, align='yaw')
    numpy.testing.assert_allclose(aligned.tilt, plain.tilt, rtol=0, atol=1e-12)
    numpy.testing.assert_allclose(aligned.yaw, plain.yaw - psi[0], rtol=0, atol=1e-12)
    # Truth and estimate turned together about reference z: nothing changes.
    turn = about_z(rng.uniform(-3.0, 3.0, 800))
    _, turned = track(turn * truth, turn * error * truth)
    numpy.testing.assert_allclose(turned.tilt, plain.tilt, rtol=0, atol=1e-12)
    numpy.testing.assert_allclose(turned.yaw, plain.yaw, rtol=0, atol=1e-12)


def test_the_summary_reports_tilt_and_yaw_statistics():
    """RMS, max (of |yaw|), final (signed) of the split, computed here with numpy."""
    rng = numpy.random.default_rng(41)
    truth = Rotation.random(300, random_state=rng)
    psi, theta = rng.uniform(-0.2, 0.2, 300), rng.uniform(0.0, 0.1, 300)
    psi[-1] = -0.15
    tracker, _ = track(truth, about_z(psi) * about_horizontal(theta, rng.uniform(-3, 3, 300))
                       * truth)
    summary = tracker.summary()
    stamps = T0 + MS * numpy.arange(1, 301)
    for name, values in (('tilt', theta), ('yaw', psi)):
        part = summary[name]
        assert part['rms_rad'] == pytest.approx(math.sqrt(numpy.mean(values ** 2)), rel=1e-9)
        assert part['max_rad'] == pytest.approx(numpy.abs(values).max(), rel=1e-9)
        assert part['max_stamp_ns'] == stamps[numpy.argmax(numpy.abs(values))]
        assert part['final_rad'] == pytest.approx(values[-1], rel=1e-9)
        slope = numpy.polyfit((stamps - stamps[0]) * 1e-9, values, 1)[0]
        assert part['drift_rate_rad_per_s'] == pytest.approx(slope, rel=1e-6)
    assert summary['yaw']['final_rad'] < 0.0
    lines = summary_lines(summary)
    assert lines[2].startswith('tilt: RMS ') and lines[3].startswith('yaw: RMS ')
    assert 'max |yaw|' in lines[3] and lines[4].startswith('drift rate')
    assert summary['nees'] is None and not any(line.startswith('NEES') for line in lines)


# --- NEES.

def gaussian_estimates(rng, count, covariances):
    """Return (truth, estimates, errors): errors ~ N(0, P) about the reference axes."""
    truth = Rotation.random(count, random_state=rng)
    factors = numpy.linalg.cholesky(covariances)
    errors = numpy.einsum('nij,nj->ni', factors, rng.standard_normal((count, 3)))
    return truth, Rotation.from_rotvec(errors) * truth, errors


def anisotropic_covariances(rng, count):
    """Return random SPD covariances: standard deviations 1 mrad to 30 mrad, random axes."""
    axes = Rotation.random(count, random_state=rng).as_matrix()
    deviations = numpy.stack([numpy.full(count, 1e-3), rng.uniform(3e-3, 1e-2, count),
                              numpy.full(count, 3e-2)], axis=1)
    return numpy.einsum('nij,nj,nkj->nik', axes, deviations ** 2, axes)


def chi_square_mean_bounds(count, confidence):
    """Return the two-sided bounds of the mean of ``count`` chi-square(3) samples."""
    tail = 0.5 * (1.0 - confidence)
    return chi2.ppf(tail, 3 * count) / count, chi2.ppf(1.0 - tail, 3 * count) / count


def expected_verdict(mean, count):
    """Return the verdict on a mean NEES of ``count`` samples at 95 %, from scipy here."""
    low, high = chi_square_mean_bounds(count, 0.95)
    return 'overconfident' if mean > high else 'underconfident' if mean < low else 'consistent'


def test_a_consistent_estimator_has_nees_within_its_chi_square_bounds():
    """Errors drawn from the stated covariance: mean NEES within the 99.9 % bounds."""
    rng = numpy.random.default_rng(12345)
    count = 4000
    covariances = anisotropic_covariances(rng, count)
    truth, estimates, errors = gaussian_estimates(rng, count, covariances)
    tracker, samples = track(truth, estimates, covariances)
    expected = numpy.einsum('ni,ni->n', errors, numpy.linalg.solve(covariances,
                                                                   errors[:, :, None])[..., 0])
    numpy.testing.assert_allclose(samples.nees, expected, rtol=1e-8)
    nees = tracker.summary()['nees']
    low, high = chi_square_mean_bounds(count, 0.999)
    assert nees['count'] == count and low < nees['mean'] < high
    assert nees['mean'] == pytest.approx(expected.mean(), rel=1e-9)
    assert nees['mean_bounds'] == pytest.approx(chi_square_mean_bounds(count, 0.95), rel=1e-12)
    assert nees['verdict'] == expected_verdict(nees['mean'], count)
    sample_low, sample_high = chi2.ppf([0.025, 0.975], 3)
    assert nees['sample_bounds'] == pytest.approx([sample_low, sample_high], rel=1e-12)
    inside = numpy.mean((expected >= sample_low) & (expected <= sample_high))
    assert nees['fraction_inside'] == pytest.approx(inside, abs=1e-12)
    assert abs(inside - 0.95) < 3.3 * math.sqrt(0.95 * 0.05 / count)  # binomial, 99.9 %
    assert nees['excluded_total'] == 0


@pytest.mark.parametrize('factor, verdict', [(0.25, 'overconfident'), (4.0, 'underconfident')])
def test_a_wrongly_scaled_covariance_is_flagged(factor, verdict):
    """Stating 1/4 of the true covariance is overconfident (mean ~ 12); 4 times, underconfident."""
    rng = numpy.random.default_rng(777)
    count = 1000
    covariances = anisotropic_covariances(rng, count)
    truth, estimates, _ = gaussian_estimates(rng, count, covariances)
    tracker, _ = track(truth, estimates, factor * covariances)
    nees = tracker.summary()['nees']
    low, high = chi_square_mean_bounds(count, 0.999)
    assert nees['verdict'] == verdict
    assert nees['mean'] == pytest.approx(3.0 / factor, rel=0.1)
    assert nees['mean'] > high if factor < 1 else nees['mean'] < low
    line = summary_lines(tracker.summary())[-1]
    assert line.startswith(f'NEES: {count} samples, mean ') and f'): {verdict};' in line


def test_the_covariance_is_about_the_axes_of_the_estimates_own_frame():
    """Estimates with a heading offset, aligned by yaw: P is about the estimator's axes."""
    rng = numpy.random.default_rng(99)
    count = 500
    # Strongly anisotropic in x against y: the wrong frame would change every NEES.
    covariance = numpy.diag([1e-6, 1e-2, 1e-4])
    truth = Rotation.random(count, random_state=rng)
    errors = rng.multivariate_normal(numpy.zeros(3), covariance, count)
    errors[0] = 0.0  # so that the alignment offset is exactly the heading offset
    offset = about_z([0.9] * count)
    estimates = Rotation.from_rotvec(errors) * offset * truth
    _, samples = track(truth, estimates, numpy.tile(covariance, (count, 1, 1)), align='yaw')
    expected = numpy.sum(errors ** 2 / numpy.diag(covariance), axis=1)
    numpy.testing.assert_allclose(samples.nees, expected, rtol=1e-6, atol=1e-12)


def malformed_table():
    """Return (covariance, reason) pairs: the reason it is excluded from NEES, or ''."""
    good = numpy.diag([1e-4, 2e-4, 3e-4])
    asymmetric = good.copy()
    asymmetric[0, 1] = 1e-5
    rounding = good.copy()
    rounding[0, 1], rounding[1, 0] = 1e-20, 1.0000000001e-20  # rounding-level asymmetry: used
    not_provided = numpy.zeros((3, 3))
    not_provided[0, 0] = -1.0
    with_nan = good.copy()
    with_nan[2, 1] = math.nan
    return [
        (good, ''),
        (numpy.zeros((3, 3)), 'unknown'),
        (not_provided, 'not_provided'),
        (with_nan, 'not_finite'),
        (numpy.full((3, 3), math.inf), 'not_finite'),
        (asymmetric, 'not_symmetric'),
        (rounding, ''),
        (numpy.diag([1e-4, -1e-4, 1e-4]), 'not_positive_definite'),
        (numpy.diag([1e-4, 1e-4, 0.0]), 'not_positive_definite'),
        (numpy.diag([1.0, 1.0, 1e-13]), 'not_positive_definite'),  # singular to float64
        (numpy.ones((3, 3)), 'not_positive_definite'),  # rank 1
        (numpy.diag([1e-320] * 3), 'not_positive_definite'),  # e^T P^-1 e overflows
        (numpy.diag([1e300] * 3), ''),
        (numpy.diag([1.0, 1.0, 1e-11]), ''),
    ]


def test_malformed_covariances_are_excluded_by_reason_and_still_scored():
    """Every sample is scored for attitude; NEES only where the covariance is usable."""
    table = malformed_table()
    count = len(table)
    rng = numpy.random.default_rng(8)
    truth = Rotation.random(count, random_state=rng)
    errors = rng.normal(0.0, 1e-2, (count, 3))
    tracker, samples = track(truth, Rotation.from_rotvec(errors) * truth,
                             numpy.array([covariance for covariance, _ in table]))
    assert len(samples.stamps_ns) == count and tracker.summary()['count'] == count
    used = numpy.array([reason == '' for _, reason in table])
    assert numpy.isfinite(samples.nees).tolist() == used.tolist()
    for index in numpy.flatnonzero(used):
        covariance = table[index][0]
        expected = errors[index] @ numpy.linalg.solve(covariance, errors[index])
        assert samples.nees[index] == pytest.approx(expected, rel=1e-6)
    nees = tracker.summary()['nees']
    expected_counts = dict.fromkeys(NEES_EXCLUSIONS, 0)
    for _, reason in table:
        if reason:
            expected_counts[reason] += 1
    assert nees['excluded'] == expected_counts and nees['count'] == used.sum()
    assert nees['excluded_total'] == count - used.sum()
    line = summary_lines(tracker.summary())[-1]
    assert line.endswith(f'; {count - used.sum()} excluded (1 not_provided, 2 not_finite, '
                         '1 unknown, 1 not_symmetric, 5 not_positive_definite)')


def test_only_malformed_covariances_give_no_nees_but_a_line():
    """All excluded: no mean, no verdict, the exclusions said."""
    truth = Rotation.identity(3)
    tracker, _ = track(truth, truth, numpy.zeros((3, 3, 3)))
    nees = tracker.summary()['nees']
    assert nees['count'] == 0 and nees['mean'] is None and nees['verdict'] is None
    assert summary_lines(tracker.summary())[-1] == (
        'NEES: no estimate with a usable covariance; 3 excluded (3 unknown)')


def test_the_feed_carries_covariances_and_fills_a_missing_one():
    """Samples with and without covariance in one batch: the one without is not_provided."""
    tracker = ErrorTracker(lambda stamps: numpy.tile([1.0, 0.0, 0.0, 0.0], (len(stamps), 1)),
                           T0)
    feed = EstimateFeed(tracker, batch_size=3)
    small = numpy.array([math.cos(5e-4), math.sin(5e-4), 0.0, 0.0])  # 1 mrad about x
    feed.add((T0 + MS, small, numpy.eye(3) * 1e-6))
    feed.add((T0 + 2 * MS, small, None))
    feed.add((T0 + 3 * MS, small, numpy.eye(3) * 4e-6))
    nees = tracker.summary()['nees']
    assert nees['count'] == 2 and nees['excluded']['not_provided'] == 1
    assert nees['mean'] == pytest.approx((1.0 + 0.25) / 2, rel=1e-9)
    plain = ErrorTracker(tracker.truth, T0)
    plain_feed = EstimateFeed(plain)
    plain_feed.add((T0 + MS, small, None))
    assert plain.summary()['nees'] is None and plain.summary()['count'] == 1


def test_a_covariance_of_another_shape_is_refused():
    """ErrorTracker.add takes one (3, 3) covariance per estimate."""
    truth = Rotation.identity(2)
    with pytest.raises(ParameterError) as raised:
        track(truth, truth, numpy.zeros((2, 6, 6)))
    assert raised.value.name == 'covariances' and '(2, 3, 3)' in str(raised.value)


# --- Merging: associative, so that runs can be tree-reduced.

def run_statistics(rng, count):
    """Return the tracker of one Monte Carlo-like run: same stamps as the others."""
    covariances = anisotropic_covariances(rng, count)
    truth, estimates, _ = gaussian_estimates(rng, count, covariances)
    covariances[::7] = 0.0  # some unknown
    tracker, samples = track(truth, estimates, covariances)
    return tracker, samples


def test_statistics_merge_associatively_as_one_pooled_set():
    """((a b) (c d)), (((a b) c) d) and (a (b (c d))) agree with numpy over all samples."""
    rng = numpy.random.default_rng(2024)
    runs = [run_statistics(rng, count) for count in (50, 120, 7, 300)]
    trees = {
        'balanced': lambda s: s[0].merged(s[1]).merged(s[2].merged(s[3])),
        'left': lambda s: functools.reduce(lambda a, b: a.merged(b), s),
        'right': lambda s: s[0].merged(s[1].merged(s[2].merged(s[3]))),
    }
    stamps = numpy.concatenate([samples.stamps_ns for _, samples in runs])
    for attribute, values_of in (('statistics', lambda s: s.angles),
                                 ('tilt_statistics', lambda s: s.tilt),
                                 ('yaw_statistics', lambda s: s.yaw)):
        values = numpy.concatenate([values_of(samples) for _, samples in runs])
        parts = [getattr(tracker, attribute) for tracker, _ in runs]
        before = [copy.deepcopy(part.summary()) for part in parts]
        for name, tree in trees.items():
            summary = tree(parts).summary()
            assert summary['count'] == len(values), name
            assert summary['rms_rad'] == pytest.approx(math.sqrt(numpy.mean(values ** 2)),
                                                       rel=1e-12)
            worst = numpy.argmax(numpy.abs(values))
            assert summary['max_rad'] == abs(values[worst]) and (
                summary['max_stamp_ns'] == stamps[worst])
            # The runs share their time base: the final is that of the latest stamp, here the
            # last (longest) run's.
            assert summary['final_rad'] == values[-1]
            assert summary['first_stamp_ns'] == stamps.min()
            slope = numpy.polyfit((stamps - stamps.min()) * 1e-9, values, 1)[0]
            assert summary['drift_rate_rad_per_s'] == pytest.approx(slope, rel=1e-8, abs=1e-12)
        assert [part.summary() for part in parts] == before  # merging changes neither
    nees = numpy.concatenate([samples.nees for _, samples in runs])
    used = nees[numpy.isfinite(nees)]
    parts = [tracker.nees_statistics for tracker, _ in runs]
    for name, tree in trees.items():
        summary = tree(parts).summary()
        assert summary['count'] == len(used)
        assert summary['mean'] == pytest.approx(used.mean(), rel=1e-12)
        low, high = chi2.ppf([0.025, 0.975], 3)
        inside = numpy.mean((used >= low) & (used <= high))
        assert summary['fraction_inside'] == pytest.approx(inside, abs=1e-12)
        assert summary['excluded'] == {**dict.fromkeys(NEES_EXCLUSIONS, 0),
                                       'unknown': len(nees) - len(used)}


def test_batches_added_in_order_are_the_same_as_merged_halves():
    """Adding in stamp order and merging two halves give the same statistics."""
    rng = numpy.random.default_rng(4)
    stamps = T0 + numpy.cumsum(rng.integers(1, 10 * MS, 1000))
    angles = rng.normal(0.0, 1e-3, 1000)
    whole, first, second = ErrorStatistics(), ErrorStatistics(), ErrorStatistics()
    whole.add(stamps, angles)
    first.add(stamps[:400], angles[:400])
    second.add(stamps[400:], angles[400:])
    merged, summary = first.merged(second).summary(), whole.summary()
    for key in ('count', 'max_rad', 'max_stamp_ns', 'final_rad', 'final_stamp_ns',
                'first_stamp_ns'):
        assert merged[key] == summary[key], key
    assert merged['rms_rad'] == pytest.approx(summary['rms_rad'], rel=1e-14)
    assert merged['drift_rate_rad_per_s'] == pytest.approx(summary['drift_rate_rad_per_s'],
                                                           rel=1e-10, abs=1e-15)
    empty = ErrorStatistics()
    assert empty.merged(whole).summary() == whole.summary()
    assert whole.merged(empty).summary() == whole.summary()


def test_nees_of_other_confidences_do_not_merge():
    """A 95 % and a 99 % statistics cannot be combined: their counts inside differ in kind."""
    with pytest.raises(ParameterError) as raised:
        NeesStatistics(0.95).merged(NeesStatistics(0.99))
    assert raised.value.name == 'confidence'
    with pytest.raises(ParameterError):
        NeesStatistics(1.0)


# --- Reading covariances from messages.

def test_the_rotation_block_is_read_from_each_message_type():
    """Odometry and PoseWithCovarianceStamped: rows and columns 3..5; Imu: its 3 x 3."""
    full = numpy.arange(36, dtype=float)
    block = full.reshape(6, 6)[3:, 3:]
    odometry = Odometry()
    odometry.pose.covariance = full.tolist()
    odometry.pose.pose.orientation.w = 1.0
    pose = PoseWithCovarianceStamped()
    pose.pose.covariance = full.tolist()
    pose.pose.pose.orientation.w = 1.0
    imu = Imu()
    imu.orientation_covariance = numpy.arange(9, dtype=float).tolist()
    imu.orientation.w = 1.0
    for kind, message, expected in (('odometry', odometry, block),
                                    ('pose_with_covariance_stamped', pose, block),
                                    ('imu', imu, numpy.arange(9.0).reshape(3, 3))):
        stamp, quaternion, covariance = estimate_sample(kind, message)
        assert stamp == 0 and quaternion.tolist() == [1.0, 0.0, 0.0, 0.0]
        assert covariance.tolist() == expected.tolist(), kind


# --- quat_ref evaluate on Odometry estimates with covariance.

TICKS = 600
DT_NS = 10_000_000
#: Standard deviations of the estimator's error about the world axes, rad.
DEVIATIONS = numpy.array([2e-3, 1e-3, 2e-2])


@pytest.fixture(scope='module')
def covariance_bags(tmp_path_factory):
    """Return the errors and bags of Odometry estimates whose error has DEVIATIONS."""
    folder = tmp_path_factory.mktemp('covariance')
    truth_path = str(folder / 'truth')
    write_bag(resolve({'k1': 0.3, 'k2': -0.2, 'k3': 0.5, 'dt': DT_NS * 1e-9,
                       'duration': TICKS * DT_NS * 1e-9}), truth_path)
    stamps, truth = read_truth(truth_path)
    stamps, truth = stamps[1:], truth[1:]
    rng = numpy.random.default_rng(31)
    errors = rng.standard_normal((len(stamps), 3)) * DEVIATIONS
    estimates = Rotation.from_rotvec(errors) * truth
    covariance = numpy.zeros((6, 6))
    covariance[:3, :3] = numpy.eye(3)  # the position's: never read
    covariance[3:, 3:] = numpy.diag(DEVIATIONS ** 2)
    paths = {}
    for name, scale in (('consistent', 1.0), ('overconfident', 0.25)):
        blocks = [scale * covariance] * len(stamps)
        blocks[10] = numpy.zeros((6, 6))  # one 'unknown'
        blocks[20] = numpy.full((6, 6), math.nan)  # one 'not_finite'
        paths[name] = str(folder / name)
        derive_bag(truth_path, paths[name],
                   {'/ekf/odom': odometry_messages(stamps, estimates, blocks)})
    return stamps, errors, paths


def odometry_messages(stamps, rotations, covariances):
    """Return rosbags Odometry messages with the given pose covariances."""
    types = TYPESTORE.types
    messages = []
    for stamp, (x, y, z, w), covariance in zip(stamps, rotations.as_quat(), covariances):
        stamp = int(stamp)
        header = types['std_msgs/msg/Header'](
            stamp=types['builtin_interfaces/msg/Time'](sec=stamp // 10**9,
                                                       nanosec=stamp % 10**9),
            frame_id='world')
        vector = types['geometry_msgs/msg/Vector3'](x=0.0, y=0.0, z=0.0)
        pose = types['geometry_msgs/msg/Pose'](
            position=types['geometry_msgs/msg/Point'](x=0.0, y=0.0, z=0.0),
            orientation=types['geometry_msgs/msg/Quaternion'](x=x, y=y, z=z, w=w))
        messages.append((stamp, types['nav_msgs/msg/Odometry'](
            header=header, child_frame_id='imu_link',
            pose=types['geometry_msgs/msg/PoseWithCovariance'](
                pose=pose, covariance=numpy.asarray(covariance, dtype=float).reshape(36)),
            twist=types['geometry_msgs/msg/TwistWithCovariance'](
                twist=types['geometry_msgs/msg/Twist'](linear=vector, angular=vector),
                covariance=numpy.zeros(36)))))
    return 'nav_msgs/msg/Odometry', messages


@pytest.mark.parametrize('name', ['consistent', 'overconfident'])
def test_evaluate_reports_tilt_yaw_and_nees_of_odometry(capsys, tmp_path, covariance_bags,
                                                        name):
    """The report's split and NEES equal those computed here from the drawn errors."""
    stamps, errors, paths = covariance_bags
    report, plot = tmp_path / 'report.json', tmp_path / 'plot.png'
    status = main(['evaluate', paths[name], '--estimate', '/ekf/odom', '--report', str(report),
                   '--plot', str(plot)])
    out = capsys.readouterr().out
    assert status == 0
    data = json.loads(report.read_text())
    assert data['count'] == TICKS and data['estimate_type'] == 'odometry'
    tilt, yaw = tilt_and_yaw_by_geometry(Rotation.from_rotvec(errors))
    assert data['tilt']['rms_rad'] == pytest.approx(math.sqrt(numpy.mean(tilt ** 2)), rel=1e-9)
    assert data['tilt']['max_rad'] == pytest.approx(tilt.max(), rel=1e-9)
    assert data['yaw']['final_rad'] == pytest.approx(yaw[-1], rel=1e-9)
    assert data['yaw']['max_rad'] == pytest.approx(numpy.abs(yaw).max(), rel=1e-9)
    scale = 1.0 if name == 'consistent' else 0.25
    nees = numpy.sum(errors ** 2 / (scale * DEVIATIONS ** 2), axis=1)
    used = numpy.ones(TICKS, dtype=bool)
    used[[10, 20]] = False
    assert data['nees']['count'] == TICKS - 2
    assert data['nees']['mean'] == pytest.approx(nees[used].mean(), rel=1e-9)
    assert data['nees']['excluded'] == {**dict.fromkeys(NEES_EXCLUSIONS, 0), 'unknown': 1,
                                        'not_finite': 1}
    verdict = expected_verdict(nees[used].mean(), TICKS - 2)
    assert data['nees']['verdict'] == verdict
    low, high = chi_square_mean_bounds(TICKS - 2, 0.999)
    assert (low < data['nees']['mean'] < high) == (name == 'consistent')
    if name == 'overconfident':
        assert verdict == 'overconfident'
    assert 'tilt: RMS ' in out and 'yaw: RMS ' in out and f'NEES: {TICKS - 2} samples' in out
    assert f'): {verdict};' in out and '2 excluded (1 not_finite, 1 unknown)' in out
    assert plot.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


def test_evaluate_lists_the_pose_with_covariance_type(capsys, covariance_bags):
    """A topic of no orientation names every supported type, PoseWithCovarianceStamped too."""
    status = main(['evaluate', covariance_bags[2]['consistent'], '--estimate', '/clock'])
    assert status == 2
    assert 'geometry_msgs/msg/PoseWithCovarianceStamped' in capsys.readouterr().err
