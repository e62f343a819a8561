"""
The sensor's timing in the measured-IMU stream, the parameter table and bags (docs/timing.md).

The samples' values are checked against 30-digit quadrature over their own true intervals
(test/reference.py), the instants against Python integers, the delivered stamps and counts
against the clock, stamps and delivery computed part by part, and a bag against the stream
regenerated from the bag's own latched description.
"""

from pathlib import Path
import re

import numpy
import pytest
from quat_ref_node.cli import main
from quat_ref_node.core.errors import ParameterError
from quat_ref_node.core.imu.clock import SensorClock
from quat_ref_node.core.imu.delivery import Delivery
from quat_ref_node.core.imu.stamps import DriverStamps
from quat_ref_node.core.imu.stream import described_timing, ImuStream
from quat_ref_node.core.imu.timing_presets import TIMING_FIELDS, TIMING_PRESETS
from quat_ref_node.core.motion.description import ModelDescription
from quat_ref_node.formats.bags import write_bag
from quat_ref_node.parameters import resolve
from reference import ConingReference
from rosbags.highlevel import AnyReader
from statistics_bounds import FAMILY_FALSE_ALARM

EPS = numpy.finfo(float).eps
DT = 0.01
DT_NS = 10_000_000
CONING = {'model': 'coning', 'alpha': 0.4, 'omega': 3.0, 'dt': DT}


def concatenated(blocks, name):
    """Return one field of every block's delivered messages, end to end."""
    return numpy.concatenate([getattr(block.delivered, name) for block in blocks])


def delivered_values(blocks):
    """Return the rates and forces each delivered message holds, end to end."""
    rates = numpy.concatenate([block.sensed.rates[block.delivered.rows] for block in blocks])
    force = numpy.concatenate([block.sensed.specific_force[block.delivered.rows]
                               for block in blocks])
    return rates, force


def test_the_fields_are_the_parts_own():
    """Every timing field names a field of its part, and every part's field is a timing field."""
    parts = {'clock': SensorClock, 'stamps': DriverStamps, 'delivery': Delivery}
    for part, kind in parts.items():
        own = set(kind.__dataclass_fields__) - {'dt_ns', 'seed'}
        assert own == {name for name, owner in TIMING_FIELDS.items() if owner == part}


def test_ideal_is_no_timing_at_all():
    """The default and the ideal preset leave the timing out: today's stream, every byte."""
    assert resolve(CONING).timing is None
    assert resolve({**CONING, 'timing.preset': 'ideal', 'timing.seed': 9}).timing is None
    assert resolve({**CONING, 'timing.policy': 'true', 'timing.offset_ns': 0}).timing is None
    assert 'timing' not in resolve(CONING).description(0).to_json()


def test_the_samples_hold_the_exact_means_over_their_true_intervals():
    """Each delivered sample's rate and force is the 30-digit quadrature mean of its interval."""
    config = resolve({**CONING, 'timing.preset': 'mcu_uart', 'timing.jitter_ns': 400_000.0,
                      'timing.frequency_error_ppm': -900.0, 'timing.offset_ns': 3_000_000,
                      'timing.seed': 4})
    blocks = list(config.imu_stream().blocks(1, 300, 64))
    starts, ends = concatenated(blocks, 'true_starts_ns'), concatenated(blocks, 'true_instants_ns')
    rates, force = delivered_values(blocks)
    lengths = ends - starts
    assert len(numpy.unique(lengths)) > 100  # irregular: jitter and skew
    reference = ConingReference(0.4, 3.0)
    for index in range(0, len(starts), 17):
        start, end = int(starts[index]), int(ends[index])
        increment = numpy.array(reference.increment_between(start, end), dtype=float)
        mean_force = numpy.array(reference.mean_specific_force_between(start, end, 9.80665),
                                 dtype=float)
        expected_rate = increment / ((end - start) * 1e-9)
        assert numpy.max(numpy.abs(rates[index] - expected_rate)) <= (
            8 * EPS * numpy.linalg.norm(expected_rate)), index
        assert numpy.max(numpy.abs(force[index] - mean_force)) <= 8 * EPS * 9.80665, index


def test_a_100_ppm_skew_over_1000_s_moves_the_instants_by_exactly_100_ms():
    """Sample 100 000 at 10 ms, 100 ppm fast, is taken exactly 100 ms early, 1 us a sample."""
    config = resolve({**CONING, 'timing.frequency_error_ppm': 100.0})
    blocks = list(config.imu_stream().blocks(99_999, 2, 4096))
    instants = concatenated(blocks, 'true_instants_ns').tolist()
    assert instants == [99_999 * DT_NS - 99_999_000, 999_900_000_000]


@pytest.mark.parametrize('preset', [name for name in TIMING_PRESETS if name != 'ideal'])
def test_any_partition_gives_the_same_messages(preset):
    """Blocks of 1, 7, 64 and 1000 samples deliver the same messages, bit for bit."""
    config = resolve({**CONING, 'timing.preset': preset, 'timing.drop_probability': 0.05,
                      'timing.duplicate_probability': 0.05, 'error_model': 'consumer',
                      'timing.seed': 11})
    stream = config.imu_stream(123)
    reference = list(stream.blocks(1, 400, 1000))
    for size in (1, 7, 64):
        blocks = list(stream.blocks(1, 400, size))
        for name in ('samples', 'stamps_ns', 'true_starts_ns', 'true_instants_ns',
                     'delivery_ns', 'duplicate', 'dropped_before', 'burst_position'):
            assert numpy.array_equal(concatenated(blocks, name),
                                     concatenated(reference, name)), (size, name)
        measured = numpy.concatenate([block.measured.measured_rates[block.delivered.rows]
                                      for block in blocks])
        assert numpy.array_equal(measured, numpy.concatenate(
            [block.measured.measured_rates[block.delivered.rows] for block in reference]))


def test_the_stream_delivers_what_the_parts_give():
    """Stamps, drops, duplicates and bursts are those of clock, stamps and delivery in turn."""
    values = {'frequency_error_ppm': 250.0, 'jitter_ns': 20_000.0, 'policy': 'arrival',
              'latency_ns': 700_000, 'random_latency_ns': 90_000.0, 'drop_probability': 0.1,
              'drop_run_mean': 2.0, 'duplicate_probability': 0.1, 'read_period_ns': 30_000_000}
    config = resolve({**CONING, **{f'timing.{k}': v for k, v in values.items()},
                      'timing.seed': 5})
    blocks = list(config.imu_stream().blocks(1, 2000, 333))
    clock = SensorClock(DT_NS, frequency_error_ppm=250.0, jitter_ns=20_000.0, seed=5)
    instants, _ = clock.instants(1, 2000, clock.initial_state())
    stamps = DriverStamps(DT_NS, 'arrival', 700_000, 90_000.0, seed=5)
    stamped, _ = stamps.stamps(1, instants, stamps.initial_state())
    delivery = Delivery(0.1, 2.0, 0.1, 30_000_000, seed=5)
    plan, _ = delivery.plan(1, instants, delivery.initial_state())
    assert numpy.array_equal(concatenated(blocks, 'samples'), plan.samples)
    assert numpy.array_equal(concatenated(blocks, 'stamps_ns'),
                             stamped.stamps_ns[plan.samples - 1])
    assert numpy.array_equal(concatenated(blocks, 'delivery_ns'), plan.delivery_ns)
    assert sum(block.delivered.drops for block in blocks) == plan.drops > 0
    assert sum(block.delivered.duplicates for block in blocks) == plan.duplicates > 0
    assert sum(block.delivered.bursts for block in blocks) == plan.bursts > 0


def test_a_fifo_that_stamps_with_the_read_time():
    """The common bug: every message of a read carries the read time (plus the offset)."""
    config = resolve({**CONING, 'timing.preset': 'fifo_read_time_stamps',
                      'timing.time_offset_ns': -250})
    blocks = list(config.imu_stream().blocks(1, 100, 30))
    stamps, delivery = concatenated(blocks, 'stamps_ns'), concatenated(blocks, 'delivery_ns')
    assert numpy.array_equal(stamps, delivery - 250)
    assert len(numpy.unique(stamps)) == 25  # reads every 4 samples of a clock 500 ppm fast


def test_the_description_regenerates_the_timing_bit_for_bit():
    """The latched description carries the timing: the stream it builds is the same."""
    config = resolve({**CONING, 'timing.preset': 'usb_fifo', 'timing.seed': 3,
                      'timing.jitter_ns': 1000.0, 'gravity': 9.8})
    description = ModelDescription.from_json(config.description(777).to_json())
    assert described_timing(description) == config.timing
    regenerated = list(ImuStream.from_descriptions(description).blocks(1, 300, 50))
    original = list(config.imu_stream(777).blocks(1, 300, 300))
    for name in ('stamps_ns', 'true_instants_ns', 'delivery_ns'):
        assert numpy.array_equal(concatenated(regenerated, name), concatenated(original, name))
    assert numpy.array_equal(delivered_values(regenerated)[0], delivered_values(original)[0])


@pytest.mark.parametrize(('name', 'value', 'expected'), [
    ('timing.jitter_ns', 600_000.0, "parameter 'timing.jitter_ns' = 600000.0 is invalid; "
     'expected a finite real number in [0.0, 500000.0] ns (dt_ns / 20 at dt_ns = 10000000)'),
    ('timing.policy', 'stamped', "parameter 'timing.policy' = 'stamped' is invalid; expected "
     'one of true, sensor, arrival, fitted'),
    ('timing.drop_probability', True, "parameter 'timing.drop_probability' = True is invalid; "
     'expected a number: the stationary rate of dropped samples, in [0, 0.5]'),
    ('timing.preset', 'gps', "parameter 'timing.preset' = 'gps' is invalid; expected one of "
     'ideal, mcu_uart, usb_fifo, arrival_stamps, fifo_read_time_stamps'),
])
def test_bad_timing_values_are_refused_by_name_and_range(name, value, expected):
    """A bad value names its parameter, quotes the value and states the range."""
    with pytest.raises(ParameterError) as raised:
        resolve({**CONING, name: value})
    assert str(raised.value) == expected


def test_a_first_interval_before_model_time_0_is_refused():
    """Jitter may take sample 0 before model time 0: the offset it needs is named."""
    seed = next(seed for seed in range(100) if SensorClock(
        DT_NS, jitter_ns=400_000.0, seed=seed).initial_state().last_instant_ns < 0)
    early = -SensorClock(DT_NS, jitter_ns=400_000.0, seed=seed).initial_state().last_instant_ns
    with pytest.raises(ParameterError) as raised:
        resolve({**CONING, 'timing.jitter_ns': 400_000.0, 'timing.seed': seed})
    assert str(raised.value) == (
        f"parameter 'timing.offset_ns' = 0 is invalid; expected at least {early} ns: with "
        f'jitter_ns 400000 and seed {seed} sample 0 is taken {early} ns before model time 0, '
        'where the run starts')
    assert resolve({**CONING, 'timing.jitter_ns': 400_000.0, 'timing.seed': seed,
                    'timing.offset_ns': early}).timing.clock.initial_state().last_instant_ns == 0


def test_a_bag_holds_the_delivered_messages_and_their_truth(tmp_path):
    """imu/data_raw at its delivery times with the driver's stamps; truth/imu_time the truth."""
    config = resolve({**CONING, 'timing.preset': 'usb_fifo', 'timing.drop_probability': 0.02,
                      'timing.duplicate_probability': 0.02, 'timing.seed': 8,
                      'duration': 5.0, 'start_time_ns': 10**9})
    out = tmp_path / 'timed'
    write_bag(config, str(out), 'mcap', block_ticks=77)
    with AnyReader([Path(out)]) as reader:
        connections = {c.topic: c for c in reader.connections}
        log, header, true = [], [], []
        last_log = -1
        for connection, log_ns, raw in reader.messages():
            assert log_ns >= last_log  # one time order over every topic
            last_log = log_ns
            message = reader.deserialize(raw, connection.msgtype)
            if connection.topic == '/imu/data_raw':
                log.append(log_ns)
                header.append(message.header.stamp.sec * 10**9 + message.header.stamp.nanosec)
            elif connection.topic == '/truth/imu_time':
                true.append(message.time_ref.sec * 10**9 + message.time_ref.nanosec)
        description = reader.connections and ModelDescription.from_json(
            reader.deserialize(next(reader.messages([connections['/quat_ref/model']]))[2],
                               'std_msgs/msg/String').data)
    blocks = list(ImuStream.from_descriptions(description).blocks(1, 500, 500))
    assert log == (concatenated(blocks, 'delivery_ns') + 10**9).tolist()
    assert header == (concatenated(blocks, 'stamps_ns') + 10**9).tolist()
    assert true == (concatenated(blocks, 'true_instants_ns') + 10**9).tolist()
    assert len(header) != 500  # drops and duplicates happened


def test_faults_act_on_the_measurement_and_regenerate_from_the_description():
    """A stuck axis holds, a dead one reads NaN, on the sensor's own samples; bit for bit."""
    config = resolve({**CONING, 'error_model': 'custom', 'gravity': 9.8,
                      'faults.schedule': ['stuck gyro.x at 0.05 for 0.03',
                                          'dead_nan gyro.y at 0.1 for 0.02',
                                          'spike accel.z rate 20 value 5'],
                      'faults.seed': 2, 'timing.frequency_error_ppm': 500.0})
    stream = config.imu_stream()
    blocks = list(stream.blocks(1, 40, 7))
    rates = numpy.concatenate([block.measured.measured_rates for block in blocks])
    exact = numpy.concatenate([block.sensed.rates for block in blocks])
    instants = numpy.concatenate([block.intervals[1] for block in blocks])
    stuck = (instants >= 50_000_000) & (instants < 80_000_000)
    first = int(numpy.argmax(stuck))
    assert numpy.all(rates[stuck, 0] == exact[first - 1, 0])  # the value before the window
    assert numpy.all(rates[~stuck, 0] == exact[~stuck, 0])
    dead = (instants >= 100_000_000) & (instants < 120_000_000)
    assert numpy.all(numpy.isnan(rates[dead, 1])) and not numpy.isnan(rates[~dead, 1]).any()
    description = ModelDescription.from_json(config.description(0).to_json())
    again = list(ImuStream.from_descriptions(description, stream.error_model.description())
                 .blocks(1, 40, 40))
    assert numpy.array_equal(again[0].measured.measured_rates, rates, equal_nan=True)
    assert numpy.array_equal(again[0].measured.measured_specific_force, numpy.concatenate(
        [block.measured.measured_specific_force for block in blocks]))
    assert numpy.array_equal(again[0].faults.kinds,
                             numpy.concatenate([block.faults.kinds for block in blocks]))


def test_faults_need_a_measurement():
    """Without an error model there is nothing measured to fault: the message says what to do."""
    with pytest.raises(ParameterError, match=r"^parameter 'faults.schedule' = \['stuck gyro.x "
                       r"at 1'\] is invalid; expected unset with error_model none"):
        resolve({**CONING, 'faults.schedule': ['stuck gyro.x at 1']})


def test_the_timing_report_recovers_the_injected_truth(tmp_path, capsys):
    """quat_ref timing checks the bag against its description and recovers skew and counts."""
    params = tmp_path / 'usb.yaml'
    params.write_text('virtual_gyro:\n  ros__parameters:\n    timing.preset: usb_fifo\n'
                      '    timing.drop_probability: 0.05\n    timing.seed: 3\n')
    bag = str(tmp_path / 'usb')
    assert main(['bag', '--params', str(params), '--duration', '20', '--out', bag]) == 0
    capsys.readouterr()
    assert main(['timing', bag]) == 0
    report = capsys.readouterr().out
    config = resolve({'timing.preset': 'usb_fifo', 'timing.drop_probability': 0.05,
                      'timing.seed': 3})
    blocks = list(config.imu_stream().blocks(1, 2000, 2000))
    drops = sum(block.delivered.drops for block in blocks)
    duplicates = sum(block.delivered.duplicates for block in blocks)
    bursts = sum(block.delivered.bursts for block in blocks)
    assert 'the bag holds what its description regenerates' in report
    # the FIFO's reads with more than one message: all but those left with one by drops
    assert f'drops {drops}, duplicates {duplicates}, bursts ' in report and drops > 0
    assert int(re.search(r'bursts (\d+)', report).group(1)) <= bursts
    assert 'frequency error 500.0000 +- 0.0000 ppm (configured 500 ppm)' in report
    assert 'NOT consistent' not in report


def test_the_timing_report_refuses_an_ideal_bag(tmp_path, capsys):
    """A bag of the ideal timing has nothing to report: the message says what to give."""
    bag = str(tmp_path / 'ideal')
    assert main(['bag', '--duration', '1', '--out', bag]) == 0
    assert main(['timing', bag]) == 2
    assert 'was written with the ideal timing' in capsys.readouterr().err


def test_increments_write_the_timing_and_fault_columns(tmp_path, capsys):
    """A row per delivered message with its timing; the fault bits of each sample's kinds."""
    params = tmp_path / 'faults.yaml'
    params.write_text('virtual_gyro:\n  ros__parameters:\n    error_model: custom\n'
                      "    faults.schedule: ['stuck gyro.x at 0.03 for 0.02', "
                      "'dead_nan gyro.z at 0.05 for 0.01']\n"
                      '    timing.preset: usb_fifo\n    timing.duplicate_probability: 0.2\n'
                      '    timing.seed: 6\n')
    assert main(['increments', '--params', str(params), '--count', '40', '--dt', '0.01']) == 0
    lines = capsys.readouterr().out.splitlines()
    header = lines[0].split(',')
    rows = [dict(zip(header, line.split(','))) for line in lines[1:]]
    clock = SensorClock(DT_NS, frequency_error_ppm=500.0, seed=6)
    instants = clock.instants(1, 40, clock.initial_state())[0].tolist()
    for row in rows:
        instant = instants[int(row['n']) - 1]
        assert float(row['true_end_ns']) == instant
        assert float(row['t']) == instant / 1e9
        expected = (1 if 30_000_000 <= instant < 50_000_000 else 0) + (
            16 if 50_000_000 <= instant < 60_000_000 else 0)
        assert float(row['fault_kinds']) == expected, row['n']
        assert float(row['stamp_ns']) == int(row['n']) * DT_NS  # the sensor's count
    duplicates = [row for row in rows if row['duplicate'] == '1.0']
    assert duplicates and len(rows) == 40 + len(duplicates)
    assert {float(row['delivery_ns']) % 40_000_000 for row in rows} == {0.0}  # FIFO reads


def test_the_timing_report_recovers_noisy_stamps_within_its_bounds(tmp_path, capsys,
                                                                   seed_offset):
    """Arrival stamps (1 ms + an exponential of 200 us): offset L + s, no skew, in the bounds."""
    params = tmp_path / 'arrival.yaml'
    params.write_text('virtual_gyro:\n  ros__parameters:\n    timing.preset: arrival_stamps\n'
                      f'    timing.seed: {21 + seed_offset}\n')
    bag = str(tmp_path / 'arrival')
    assert main(['bag', '--params', str(params), '--duration', '100', '--out', bag]) == 0
    capsys.readouterr()
    # a family of two bounds at the suite's false-alarm rate (statistics_bounds.py)
    assert main(['timing', bag, '--false-alarm', str(FAMILY_FALSE_ALARM / 2)]) == 0
    report = capsys.readouterr().out
    found = re.search(r'offset ([-\d.]+) \+- ([\d.]+) ns, skew ([-\d.]+) \+- ([\d.]+) ppm',
                      report)
    offset, offset_bound, skew, skew_bound = (float(value) for value in found.groups())
    assert abs(offset - 1_200_000.0) <= offset_bound and 1_000.0 < offset_bound < 20_000.0
    assert abs(skew) <= skew_bound
    assert 'frequency error 20.0000 +- 0.0000 ppm (configured 20 ppm)' in report


def test_the_timing_options_are_the_parameters(tmp_path, capsys):
    """--timing-* and --fault set the rows of the same names: the same rows as a params file."""
    params = tmp_path / 'same.yaml'
    params.write_text('virtual_gyro:\n  ros__parameters:\n    error_model: custom\n'
                      '    timing.preset: arrival_stamps\n    timing.jitter_ns: 1000\n'
                      '    timing.offset_ns: 10000\n    timing.seed: 9\n'
                      "    faults.schedule: ['spike gyro.y rate 5 value 1']\n"
                      '    faults.seed: 4\n')
    assert main(['increments', '--params', str(params), '--count', '50']) == 0
    from_file = capsys.readouterr().out
    assert main(['increments', '--count', '50', '--error-model', 'custom', '--timing-preset',
                 'arrival_stamps', '--timing-jitter-ns', '1000', '--timing-offset-ns', '10000',
                 '--timing-seed', '9',
                 '--fault', 'spike gyro.y rate 5 value 1', '--faults-seed', '4']) == 0
    assert capsys.readouterr().out == from_file
    assert ',fault_kinds,fault_axes,stamp_ns,' in from_file.splitlines()[0]


def test_a_stamp_before_the_epoch_is_refused_before_anything_is_written(tmp_path, capsys):
    """A negative time offset past tick 0's stamp: refused by name with the least it may be."""
    bag = tmp_path / 'early'
    assert main(['bag', '--duration', '1', '--timing-time-offset-ns', '-20000000',
                 '--out', str(bag)]) == 2
    assert capsys.readouterr().err.splitlines()[0] == (
        "quat_ref bag: error: parameter 'timing.time_offset_ns' = -20000000 is invalid; "
        'expected at least 0 ns for a run whose tick 0 is stamped 0 ns (start_time_ns): a '
        'stamp before the epoch does not fit a ROS message')
    assert not bag.exists() and not list(tmp_path.iterdir())
    assert main(['bag', '--duration', '1', '--timing-time-offset-ns', '-20000000',
                 '--start-time-ns', '20000000', '--out', str(bag)]) == 0
    with pytest.raises(ParameterError, match="^parameter 'timing.time_offset_ns' = -2 is"):
        resolve({'timing.time_offset_ns': -2, 'start_time_ns': 1})
