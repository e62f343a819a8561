"""
``quat_ref evaluate``: warm-up, alignment time, the offset's one form, stamps off the truth.

The estimates are the bag's own truth turned, in the reference frame, by rotations chosen here
(scipy): one during a warm-up of :data:`WARM_UP_S`, another after it. Aligned on the second,
the estimates after the warm-up score exactly zero, and the offset reported is the chosen
rotation's rotation vector.
"""

import json

from derived_bags import derive_bag, estimate_messages, read_truth
import numpy
import pytest
from quat_ref_node.cli import main
from quat_ref_node.formats.bags import write_bag
from quat_ref_node.parameters import resolve
from scipy.spatial.transform import Rotation

DT_S = 0.01
DURATION_S = 6.0
WARM_UP_S = 2.0
#: The estimator's start-up error, and its frame's offset once started (reference frame).
START_UP = Rotation.from_rotvec([0.3, -0.2, 1.1])
SETTLED_YAW = Rotation.from_euler('z', 0.7)
SETTLED = Rotation.from_rotvec([0.05, 0.02, -0.4])
#: Wall-clock seconds of a stamp from 2026: what an estimator off sim time stamps.
WALL_CLOCK_S = 1_797_273_892


@pytest.fixture(scope='module')
def bags(tmp_path_factory):
    """Return the truth stamps and bags whose /estimate starts up, then settles."""
    folder = tmp_path_factory.mktemp('warm_up')
    truth_bag = str(folder / 'truth')
    write_bag(resolve({'model': 'coning', 'alpha': 0.1, 'omega': 2.0, 'dt': DT_S,
                       'duration': DURATION_S}), truth_bag)
    grid, truth = read_truth(truth_bag)
    warm = (grid - grid[0]) < round(WARM_UP_S * 1e9)
    paths = {}
    for name, settled in (('yaw', SETTLED_YAW), ('initial', SETTLED)):
        turned = Rotation.concatenate([START_UP * truth[i] if warm[i] else settled * truth[i]
                                       for i in range(len(grid))])
        paths[name] = str(folder / name)
        derive_bag(truth_bag, paths[name],
                   {'/estimate': estimate_messages('quaternion_stamped', grid, turned)})
    paths['wall_clock'] = str(folder / 'wall_clock')
    derive_bag(truth_bag, paths['wall_clock'], {'/estimate': estimate_messages(
        'quaternion_stamped', grid + WALL_CLOCK_S * 10**9, truth)})
    late_truth = str(folder / 'late_truth')
    write_bag(resolve({'model': 'coning', 'alpha': 0.1, 'omega': 2.0, 'dt': DT_S,
                       'duration': DURATION_S, 'start_time_ns': WALL_CLOCK_S * 10**9}),
              late_truth)
    paths['sim_stamps'] = str(folder / 'sim_stamps')
    derive_bag(late_truth, paths['sim_stamps'],
               {'/estimate': estimate_messages('quaternion_stamped', grid - grid[0], truth)})
    return grid, warm, paths


def evaluate(capsys, tmp_path, bag, *options, estimate='/estimate'):
    """Run evaluate on ``estimate``; return (status, stdout, stderr, report or None)."""
    report = tmp_path / 'report.json'
    report.unlink(missing_ok=True)
    status = main(['evaluate', bag, '--estimate', estimate, '--report', str(report),
                   *options])
    captured = capsys.readouterr()
    data = json.loads(report.read_text()) if report.exists() else None
    return status, captured.out, captured.err, data


def test_without_a_warm_up_the_first_sample_aligns_on_the_start_up(capsys, tmp_path, bags):
    """As before: --align yaw takes the first estimate, whose start-up error then stays."""
    _, _, paths = bags
    status, out, _, data = evaluate(capsys, tmp_path, paths['yaw'], '--align', 'yaw')
    assert status == 0
    assert 'skipped' not in data and 'skipped' not in out
    assert data['max_rad'] > 0.1
    assert data['alignment_stamp_ns'] == data['first_stamp_ns']


def test_skip_leaves_the_warm_up_out_and_aligns_on_the_first_scored(capsys, tmp_path, bags):
    """--skip-s 2: the warm-up is skipped, counted; the settled estimates score zero."""
    grid, warm, paths = bags
    status, out, _, data = evaluate(capsys, tmp_path, paths['yaw'], '--align', 'yaw',
                                    '--skip-s', str(WARM_UP_S))
    assert status == 0
    assert data['skipped'] == int(warm.sum()) and data['unaligned'] == 0
    assert data['count'] == int((~warm).sum())
    assert data['count'] + data['rejected_total'] + data['skipped'] == len(grid)
    assert data['first_stamp_ns'] == data['alignment_stamp_ns'] == int(grid[~warm][0])
    assert data['max_rad'] < 1e-9
    assert data['alignment_offset_rad'] == pytest.approx([0.0, 0.0, 0.7], abs=1e-9)
    assert (f'samples: {data["count"]} used, 0 rejected, {data["skipped"]} skipped (warm-up, '
            f'before t = {WARM_UP_S:g} s)') in out
    assert 'alignment offset (yaw at t = 2 s): rotation vector (' in out


def test_align_at_scores_the_warm_up_with_the_later_offset(capsys, tmp_path, bags):
    """--align-at-s 3: the offset of t = 3 s; the start-up is scored against it."""
    grid, warm, paths = bags
    status, _, _, data = evaluate(capsys, tmp_path, paths['initial'], '--align', 'initial',
                                  '--align-at-s', '3')
    assert status == 0
    assert data['skipped'] == 0 and data['count'] == len(grid)
    assert data['alignment_stamp_ns'] == int(grid[(grid - grid[0]) >= 3 * 10**9][0])
    # The offset's one form: the rotation vector of the chosen rotation, as scipy gives it.
    assert data['alignment_offset_rad'] == pytest.approx(SETTLED.as_rotvec(), abs=1e-9)
    # The warm-up is scored against the settled offset: conj(t) conj(S) U t, whose angle is
    # that of conj(S) U at every stamp.
    assert data['max_rad'] == pytest.approx((SETTLED.inv() * START_UP).magnitude(), abs=1e-9)
    assert data['max_stamp_ns'] < grid[0] + WARM_UP_S * 1e9
    assert data['final_rad'] < 1e-9


def test_skip_with_align_at_before_it_aligns_on_a_skipped_estimate(capsys, tmp_path, bags):
    """--skip-s 2 --align-at-s 0: aligned on the start-up, which is not scored."""
    _, warm, paths = bags
    status, _, _, data = evaluate(capsys, tmp_path, paths['initial'], '--align', 'initial',
                                  '--skip-s', '2', '--align-at-s', '0')
    assert status == 0
    assert data['skipped'] == int(warm.sum())
    assert data['alignment_offset_rad'] == pytest.approx(START_UP.as_rotvec(), abs=1e-9)
    assert data['max_rad'] > 0.1


def test_align_at_after_the_last_estimate_scores_nothing(capsys, tmp_path, bags):
    """No estimate to align with: every scored one waits, and evaluate says none is usable."""
    _, _, paths = bags
    status, _, err, _ = evaluate(capsys, tmp_path, paths['initial'], '--align', 'initial',
                                 '--align-at-s', '100')
    assert status == 2
    assert 'unaligned (no estimate at or after t = 100 s to align with yet)' in err


@pytest.mark.parametrize('options, message', [
    (['--align-at-s', '1'], '--align-at-s needs --align initial or --align yaw'),
    (['--skip-s', '-1'], "parameter '--skip-s' = -1.0 is invalid"),
    (['--align', 'yaw', '--align-at-s', 'nan'], "parameter '--align-at-s' = nan is invalid"),
])
def test_bad_warm_up_options_are_usage_errors(capsys, tmp_path, bags, options, message):
    """Exit 2 naming the option."""
    _, _, paths = bags
    status, _, err, _ = evaluate(capsys, tmp_path, paths['yaw'], *options)
    assert status == 2 and message in err


def test_wall_clock_stamps_against_ticks_from_zero_are_an_input_error(capsys, tmp_path, bags):
    """Stamps 1.8e9 s after t0: exit 2 naming the offset and the fix, no report."""
    _, _, paths = bags
    status, out, err, data = evaluate(capsys, tmp_path, paths['wall_clock'])
    assert status == 2 and data is None and out == ''
    assert (f"/estimate: the estimate stamps start {WALL_CLOCK_S:.6g} s after the truth's t0 "
            "(0 ns), none within 1e+06 s of it, so they are not on the time base of the bag's "
            'truth (stamped in wall-clock time?): run the estimator with use_sim_time:=true') \
        in err


def test_sim_stamps_against_a_wall_clock_truth_are_an_input_error(capsys, tmp_path, bags):
    """Stamps from 0 against a truth at wall-clock t0: every one before it, the offset named."""
    _, _, paths = bags
    status, _, err, _ = evaluate(capsys, tmp_path, paths['sim_stamps'])
    assert status == 2
    end = WALL_CLOCK_S - DURATION_S
    assert f"the estimate stamps end {end:.6g} s before the truth's t0" in err


def test_stamps_near_the_truth_are_not_flagged(capsys, tmp_path, bags):
    """The estimates of the truth bag itself: no time-base error, zero error."""
    _, _, paths = bags
    status, _, err, data = evaluate(capsys, tmp_path, paths['sim_stamps'].replace(
        'sim_stamps', 'truth'), estimate='/truth/orientation')
    assert status == 0 and err == '' and data['max_rad'] == 0.0


def test_the_yaw_offset_is_the_rotation_vector_of_the_heading_part(capsys, tmp_path, bags):
    """A tilted frame offset under --align yaw: the offset reported is (0, 0, psi) alone."""
    _, _, paths = bags
    status, _, _, data = evaluate(capsys, tmp_path, paths['initial'], '--align', 'yaw',
                                  '--skip-s', str(WARM_UP_S))
    assert status == 0
    x, y, z, w = SETTLED.as_quat()
    psi = 2.0 * numpy.arctan2(z, w)  # the twist about reference z of the settled offset
    assert data['alignment_offset_rad'] == [0.0, 0.0, pytest.approx(psi, abs=1e-12)]
    assert data['yaw']['max_rad'] < 1e-9 < data['tilt']['max_rad']  # the tilt part stays
