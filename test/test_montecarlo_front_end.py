"""
Campaigns whose error grades carry a band-limited front end or a temperature.

A run with either is the stream of them (``ImuStream.of(..., front_end=...)``, the error model
with its temperature) into an integrator written here; the scores follow closed forms: a
first-order gyro on coning at ``Omega`` costs the estimate ``alpha (1 - H) (exp(i Omega t) -
1)`` across the cone and a drift ``Omega alpha^2 (1 - |H|^2) / 2`` along it (``H`` from
scipy.signal), and a warm-up's bias ``b(T(t))`` on the three axes costs ``sqrt(3)`` times its
integral (mpmath quadrature). Grades without them keep the keys recorded before.
"""

import hashlib
import json
import math
import os

import mpmath
import numpy
import pytest
from quat_ref_node.cli import main
from quat_ref_node.core.campaign.campaign_file import parse_campaign
from quat_ref_node.core.campaign.computation import compute_run
from quat_ref_node.core.campaign.runs import CampaignError
from quat_ref_node.core.imu.error_model import error_model_spec, ImuErrorModel
from quat_ref_node.core.imu.front_end_output import FrontEnd, FrontEnds
from quat_ref_node.core.imu.presets import temperature_preset
from quat_ref_node.core.imu.stream import ImuStream
from quat_ref_node.parameters import read_params_file, resolve
import scipy.signal
import yaml

REPOSITORY = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
EXAMPLES = os.path.join(REPOSITORY, 'examples')
TESTS = os.path.dirname(os.path.abspath(__file__))
#: config/coning.yaml: alpha 0.01 rad, Omega 2 pi 10 rad/s, dt 1 ms.
ALPHA, OMEGA = 0.01, 62.83185307179586
USER = {'name': 'arw', 'entry_point': 'montecarlo_estimator:make_estimator',
        'path': EXAMPLES}


def gyro_front_end(bandwidth_hz: float, output: str = 'integrating') -> dict:
    """Return a grade's ``front_end:`` of a first-order gyro."""
    return {'gyro': {'output': output, 'analog': 'first_order', 'bandwidth_hz': bandwidth_hz}}


def document(errors: list, durations=(2.0,), estimators=('rotvec2',), seeds=(0,)) -> dict:
    """Return a campaign on config/coning.yaml."""
    return {'motions': [{'params_file': 'config/coning.yaml'}], 'errors': errors,
            'seeds': list(seeds), 'durations': list(durations),
            'estimators': list(estimators), 'block_size': 700, 'checkpoints': 20}


def parse(values: dict):
    """Return the runs of a campaign document."""
    return parse_campaign(values, REPOSITORY,
                          lambda path, node: read_params_file(path, node).values, resolve).runs


def hamilton(a, b):
    """Return the Hamilton product of two scalar-first quaternions (written here)."""
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return numpy.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
                        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])


# --- one run against the stream ------------------------------------------------------------

def test_a_run_is_the_front_end_and_temperature_stream_into_a_loop_written_here():
    """Front end, warm-up and white noise: the run's scores are a hand loop's on the stream."""
    grade = {'name': 'filtered', 'error_model': 'custom', 'gyro': {'noise_density': 2.0e-4},
             'temperature': {'preset': 'mems_warm_up', 'tau': 2.0},
             'front_end': gyro_front_end(40.0)}
    spec = parse(document([grade], durations=[1.0], seeds=[5], estimators=[dict(USER)]))[0]
    result = compute_run(spec, resolve)
    assert result.ok, result.row['message']
    config = resolve(dict(spec.motion_values))
    timebase = config.timebase(0)
    errors = error_model_spec('custom', 5, {'noise_density': 2.0e-4},
                              temperature=temperature_preset('mems_warm_up').with_fields(
                                  {'tau': 2.0}))
    front_end = FrontEnds(gyro=FrontEnd('integrating', 'first_order', (40.0,) * 3))
    stream = ImuStream.of(config.model, timebase, errors=ImuErrorModel(errors, timebase),
                          front_end=front_end)
    ticks = 1000
    truth, measured = [], []
    for block in stream.blocks(1, ticks, 333):
        truth.append(block.truth.quaternions)
        measured.append(block.measured.measured_increments)
        assert block.front_end is not None
    truth, measured = numpy.concatenate(truth), numpy.concatenate(measured)
    q = config.model.quaternion_at_ticks(0, 1, timebase.dt_ns)[0]
    angles = []
    for n in range(ticks):
        phi = measured[n]
        angle = math.sqrt(phi @ phi)
        q = hamilton(q, numpy.concatenate([[math.cos(angle / 2)],
                                           math.sin(angle / 2) / angle * phi]))
        q /= math.sqrt(q @ q)
        error = hamilton([truth[n][0], *-truth[n][1:]], q)
        angles.append(2.0 * math.atan2(math.sqrt(error[1:] @ error[1:]), abs(error[0])))
    angles = numpy.array(angles)
    row = result.row
    assert row['ticks'] == ticks and row['estimates'] == ticks
    assert row['rms_rad'] == pytest.approx(math.sqrt(numpy.mean(angles ** 2)), rel=1e-9)
    assert row['max_rad'] == pytest.approx(angles.max(), rel=1e-9)
    assert row['final_rad'] == pytest.approx(angles[-1], rel=1e-9)
    marks = [k * ticks // 20 for k in range(1, 21)]
    assert result.checkpoint_angles == pytest.approx([angles[m - 1] for m in marks], rel=1e-9)
    # Without the front end the same seed scores otherwise: the filter reached the run.
    plain = dict(grade, name='plain')
    plain.pop('front_end')
    other = compute_run(parse(document([plain], durations=[1.0], seeds=[5],
                                       estimators=[dict(USER)]))[0], resolve)
    assert abs(other.row['rms_rad'] - row['rms_rad']) > 1e-3


def front_end_setup(setup):
    """Return a step holding the initial attitude; fail unless setup has the front end."""
    if setup['front_end'] != setup['options']['expected']:
        raise AssertionError(f"setup front_end {setup['front_end']}")

    def step(stamps_ns, dtheta, dv, mag):
        return numpy.tile(setup['initial_attitude'], (len(stamps_ns), 1))
    return step


@pytest.mark.parametrize('front_end', [None, gyro_front_end(25.0, 'sampled')])
def test_a_users_setup_holds_the_grades_front_end(front_end):
    """setup['front_end'] is the grade's front ends' description, None without one."""
    expected = None if front_end is None else FrontEnds.from_description(
        front_end).description()
    grade = {'name': 'g', 'error_model': 'custom'}
    if front_end is not None:
        grade['front_end'] = front_end
    user = {'name': 'setup', 'entry_point': 'test_montecarlo_front_end:front_end_setup',
            'path': TESTS, 'options': {'expected': expected}}
    result = compute_run(parse(document([grade], durations=[0.01], estimators=[user]))[0],
                         resolve)
    assert result.ok, result.row['message']


# --- the scores' closed forms --------------------------------------------------------------

@pytest.fixture(scope='module')
def coning_results():
    """Return rotvec2's results on coning for 2 s (20 periods) by grade."""
    errors = [{'name': 'exact', 'error_model': 'custom'}]
    errors += [{'name': f'fe{hz:g}', 'error_model': 'custom',
                'front_end': gyro_front_end(float(hz))} for hz in (10, 30, 100)]
    return {spec.grade: compute_run(spec, resolve) for spec in parse(document(errors))}


@pytest.mark.parametrize('bandwidth_hz', [10.0, 30.0, 100.0])
def test_a_first_order_gyro_costs_coning_its_gain_and_phase(coning_results, bandwidth_hz):
    """RMS sqrt(2 a^2 |1 - H|^2 + d^2 T^2 / 3), final d T, d = Omega a^2 (1 - |H|^2) / 2."""
    result = coning_results[f'fe{bandwidth_hz:g}']
    assert result.ok, result.row['message']
    wc = 2.0 * math.pi * bandwidth_hz
    _, (response,) = scipy.signal.freqs([wc], [1.0, wc], worN=[OMEGA])
    duration = 2.0
    drift = OMEGA * ALPHA ** 2 * (1.0 - abs(response) ** 2) / 2.0
    # Across the cone the error turns with the rate: |exp(i Omega t) - 1| has an RMS of
    # sqrt(2) over whole periods, and is 0 at their end.
    rms = math.sqrt(2.0 * ALPHA ** 2 * abs(1.0 - response) ** 2 + drift ** 2 * duration ** 2
                    / 3.0)
    assert result.row['rms_rad'] == pytest.approx(rms, rel=1e-2)
    assert result.row['final_rad'] == pytest.approx(drift * duration, rel=1e-2)
    assert result.row['max_rad'] == pytest.approx(2.0 * ALPHA * abs(1.0 - response),
                                                  rel=5e-2)


def test_the_narrower_the_front_end_the_worse_the_score(coning_results):
    """Exact: rotvec2's truncation alone; each narrower bandwidth scores worse."""
    grades = ('exact', 'fe100', 'fe30', 'fe10')
    scores = [coning_results[grade].row['rms_rad'] for grade in grades]
    assert scores[0] < 1e-8
    assert scores == sorted(scores) and scores[1] > 1e3 * scores[0]


def test_a_warm_up_bias_costs_root_three_times_its_integral():
    """mems_warm_up on the three gyro axes, 20 s: final and rms from mpmath quadrature."""
    grade = {'name': 'warm', 'error_model': 'custom',
             'temperature': {'preset': 'mems_warm_up'}}
    exact, warm = (compute_run(spec, resolve) for spec in parse(document(
        [{'name': 'exact', 'error_model': 'custom'}, grade], durations=[20.0])))
    assert warm.ok, warm.row['message']
    mpmath.mp.dps = 30
    degree = mpmath.pi / 180
    b1, b2 = 0.015 * degree, 1e-4 * degree  # the preset's figures, deg/s/K and deg/s/K^2

    def bias(t):
        x = 15 * (1 - mpmath.exp(-t / 300))
        return b1 * x + b2 * x ** 2

    def angle(t):
        return mpmath.sqrt(3) * mpmath.quad(bias, [0, t])
    final = float(angle(20))
    rms = float(mpmath.sqrt(mpmath.quad(lambda t: angle(t) ** 2, [0, 20]) / 20))
    # The body turns by at most 2 alpha: the bias's direction, hence the sum, by O(alpha^2).
    assert warm.row['final_rad'] == pytest.approx(final, rel=2e-3)
    assert warm.row['rms_rad'] == pytest.approx(rms, rel=2e-3)
    assert exact.row['rms_rad'] < 1e-7 < 1e-3 * warm.row['rms_rad']  # rotvec2's truncation


# --- keys ----------------------------------------------------------------------------------

def test_grades_without_either_keep_their_keys_and_with_either_get_new_ones():
    """The keys recorded before front ends and temperatures; each addition its own key."""
    white = {'name': 'white', 'error_model': 'custom', 'gyro': {'noise_density': 2.0e-4}}
    values = document(['tactical', white], seeds=[3])
    values['block_size'], values['checkpoints'] = 1000, 10
    runs = parse(values)
    # Recorded on the tree before errors: took temperature: and front_end:.
    assert [run.key() for run in runs] == ['1ec3c3f124634f85ddd943b4',
                                           '248286fcc78e7667df6e124d']
    assert all('front_end' not in run.parameters() for run in runs)
    assert all('temperature' not in run.parameters()['errors'] for run in runs)
    values['errors'] = [dict(white, name='a', front_end=gyro_front_end(30.0)),
                        dict(white, name='b', temperature={'preset': 'mems_warm_up'}),
                        dict(white, name='c', front_end=gyro_front_end(31.0))]
    changed = parse(values)
    keys = [run.key() for run in changed]
    assert len(set(keys) | {runs[1].key()}) == 4
    for run in changed:
        text = json.dumps(run.parameters(), sort_keys=True, separators=(',', ':'))
        assert run.key() == hashlib.sha256(text.encode('utf-8')).hexdigest()[:24]
    assert changed[0].parameters()['front_end']['gyro']['bandwidth_hz'] == [30.0] * 3
    assert changed[1].parameters()['errors']['temperature']['tau'] == 300.0


# --- refusals ------------------------------------------------------------------------------

FRONT = {'name': 'f', 'error_model': 'custom'}


@pytest.mark.parametrize('grade, name, allowed', [
    (dict(FRONT, front_end=gyro_front_end(-5.0)), 'errors[1].front_end.gyro.bandwidth_hz',
     'a number > 0 Hz, or three (x, y, z)'),
    (dict(FRONT, front_end=gyro_front_end('2.0e1')), 'errors[1].front_end.gyro.bandwidth_hz',
     'a number > 0 Hz'),
    (dict(FRONT, front_end={'gyro': {'analog': 'first_order', 'bandwidth_hz': 5.0}}),
     'errors[1].front_end.gyro.output', 'one of integrating, sampled'),
    (dict(FRONT, front_end={'gyro': {'output': 'integrating', 'analog': 'first_order'}}),
     'errors[1].front_end.gyro.bandwidth_hz', 'with analog first_order'),
    (dict(FRONT, front_end={'gyro': {'output': 'integrating', 'digital': 'cic',
                                     'sample_rate_hz': 1500.0}}),
     'errors[1].front_end.gyro.sample_rate_hz', 'a whole multiple (1 to 65536) of the output '
     'rate 1000.0 Hz'),
    (dict(FRONT, front_end={'gyro': {'output': 'integrating', 'colour': 'red'}}),
     'errors[1].front_end.gyro.colour', 'a front-end field: analog, bandwidth_hz'),
    (dict(FRONT, front_end={'mag': {'output': 'integrating'}}), 'errors[1].front_end.mag',
     'gyro or accel'),
    (dict(FRONT, front_end={}), 'errors[1].front_end', 'a mapping with gyro: and/or accel:'),
    (dict(FRONT, front_end='fast'), 'errors[1].front_end', 'a mapping with gyro:'),
    ({'name': 'f', 'error_model': 'none', 'front_end': gyro_front_end(5.0)},
     'errors[1].front_end', 'unset with error_model none'),
    (dict(FRONT, temperature={'preset': 'mems_warm_up', 'tau': -1.0}),
     'errors[1].temperature.tau', 'a time constant in (0, 1e+12] s'),
    (dict(FRONT, temperature={'preset': 'oven'}), 'errors[1].temperature.preset',
     'one of mems_warm_up'),
    (dict(FRONT, temperature={'colour': 3}), 'errors[1].temperature.colour',
     'a temperature field: profile'),
    (dict(FRONT, temperature={'profile': 'ramp', 'end': 40.0}), 'errors[1].temperature.end',
     'unset with profile ramp'),
    (dict(FRONT, temperature=25.0), 'errors[1].temperature', 'a mapping'),
    ({'name': 'f', 'error_model': 'none', 'temperature': {'preset': 'mems_warm_up'}},
     'errors[1].error_model', "'custom' or a preset"),
    (dict(FRONT, vibration=1), 'errors[1].vibration', 'one of name, error_model, gyro, accel, '
     'temperature, front_end'),
])
def test_a_bad_grade_is_refused_naming_its_entry_and_range(grade, name, allowed):
    """Each mistake: a CampaignError naming errors[1].<field>, its value and its range."""
    with pytest.raises(CampaignError) as caught:
        parse(document(['tactical', grade]))
    assert caught.value.name == name
    assert allowed in caught.value.allowed, caught.value.allowed


def test_an_internal_rate_is_checked_at_every_motions_tick():
    """A CIC at 2 kHz divides a 1 ms tick, not a 0.75 ms one: the motion is named."""
    values = document([dict(FRONT, front_end={'gyro': {
        'output': 'integrating', 'digital': 'cic', 'sample_rate_hz': 2000.0}})])
    assert len(parse(values)) == 1
    values['motions'].append({'name': 'slow', 'model': 'coning', 'alpha': 0.01,
                              'omega': 6.0, 'dt': 0.00075})
    with pytest.raises(CampaignError) as caught:
        parse(values)
    assert caught.value.name == 'errors[0].front_end.gyro.sample_rate_hz'
    assert caught.value.allowed.endswith('(motion slow)')


def test_the_command_names_a_bad_front_end_on_one_line(tmp_path, capsys):
    """Exit 2, one line with the entry, the value quoted and the range; nothing written."""
    path = tmp_path / 'bad.yaml'
    values = document([dict(FRONT, front_end=gyro_front_end(0.0))])
    values['motions'][0]['params_file'] = os.path.join(REPOSITORY, 'config', 'coning.yaml')
    path.write_text(yaml.safe_dump(values))
    out = tmp_path / 'results'
    assert main(['montecarlo', str(path), '--out', str(out), '--engine', 'processes']) == 2
    error = capsys.readouterr().err
    assert error.count('\n') == 1, error
    assert ("parameter 'errors[0].front_end.gyro.bandwidth_hz' = 0.0 is invalid; expected a "
            'number > 0 Hz, or three (x, y, z)') in error
    assert not out.exists()


def test_the_example_campaign_parses_with_its_front_ends_and_temperature():
    """examples/front_end_campaign.yaml: its grades and run count, as docs/montecarlo.md says."""
    from quat_ref_node.cli.montecarlo import load_campaign

    runs = load_campaign(os.path.join(EXAMPLES, 'front_end_campaign.yaml')).runs
    grades = {run.grade: run for run in runs}
    assert set(grades) == {'tactical', 'tactical_30hz', 'tactical_200hz', 'tactical_warm_up'}
    assert len(runs) == 40
    assert not grades['tactical'].front_end
    assert json.loads(grades['tactical_30hz'].front_end)['gyro']['bandwidth_hz'] == [30.0] * 3
    assert 'temperature' in json.loads(grades['tactical_warm_up'].errors)
