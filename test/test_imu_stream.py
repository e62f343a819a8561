"""
The measured-IMU stream: any partition gives the same bits, its stages are a list, one caller.

The stream (quat_ref_node/core/imu/stream.py) is the one place the sensor-error pipeline is
applied; every consumer reads its blocks. These tests hold what the consumers rely on: blocks
of any size (and a short first one) give identical values, a later first tick gives the tail
of the run from tick 1, a restamped stream changes stamps only, a sensor at rest measures its
errors alone, and a stage of one's own joins the list after the errors without any consumer
changing. A source scan checks that ``ImuErrorModel.apply`` has exactly one caller.
"""

import ast
import dataclasses
import glob
import os

import numpy
import pytest
from quat_ref_node.core import make_model, ParameterError, Timebase
from quat_ref_node.core.imu.error_model import ImuErrorModel, preset
from quat_ref_node.core.imu.stream import ImuStream, MotionTruth, SensorErrors

PACKAGE = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                       'quat_ref_node')
TIMEBASE = Timebase(5_000_000)
FIELDS = ('measured_increments', 'measured_velocity_increments', 'gyro_bias_mean_rate',
          'accel_bias_mean_force')


def stream() -> ImuStream:
    """Return a coning motion with gravity through the tactical preset's errors."""
    model = make_model('coning', {'alpha': 0.05, 'omega': 7.0})
    return ImuStream.of(model, TIMEBASE, 9.80665,
                        errors=ImuErrorModel(preset('tactical', seed=5), TIMEBASE))


def joined(blocks) -> dict:
    """Return the truth's and the measurement's arrays of consecutive blocks, joined."""
    blocks = list(blocks)
    arrays = {name: numpy.concatenate([getattr(block.measured, name) for block in blocks])
              for name in FIELDS}
    for name in ('stamps_ns', 'increments', 'quaternions', 'specific_force'):
        arrays['truth_' + name] = numpy.concatenate([getattr(block.truth, name)
                                                     for block in blocks])
    return arrays


def test_any_partition_gives_the_same_bits():
    """Blocks of 1000, of 37 and of 64 after a first one of 5 hold identical values."""
    whole = joined(stream().blocks(1, 1000, 1000))
    for block_size, first_block in ((37, None), (64, 5), (1, None)):
        parts = joined(stream().blocks(1, 1000, block_size, first_block))
        for name, values in whole.items():
            assert numpy.array_equal(parts[name], values), (name, block_size, first_block)


def test_a_later_first_tick_is_the_tail_of_the_run_from_tick_1():
    """With errors the ticks before ``first`` are computed and dropped, not skipped."""
    whole = joined(stream().blocks(1, 1000, 128))
    tail = joined(stream().blocks(601, 400, 128))
    assert len(tail['truth_stamps_ns']) == 400
    for name, values in whole.items():
        assert numpy.array_equal(tail[name], values[600:]), name


def test_a_restamped_stream_changes_the_stamps_only():
    """starting_at(t0) adds t0 to every stamp; increments, attitudes and errors are the same."""
    t0_ns = 1_700_000_000_000_000_007
    plain = joined(stream().blocks(1, 300, 100))
    moved = joined(stream().starting_at(t0_ns).blocks(1, 300, 100))
    assert numpy.array_equal(moved['truth_stamps_ns'], plain['truth_stamps_ns'] + t0_ns)
    assert moved['truth_stamps_ns'][0] == t0_ns + TIMEBASE.dt_ns
    for name in plain:
        if name != 'truth_stamps_ns':
            assert numpy.array_equal(moved[name], plain[name]), name


def test_a_sensor_at_rest_measures_gravity_and_its_errors():
    """At rest the truth is no rotation and +g on z; with a fixed bias alone the gyro reads it."""
    bias = [1e-3, -2e-3, 3e-3]
    errors = ImuErrorModel(preset('tactical', seed=1).with_terms(
        gyro={'noise_density': 0.0, 'bias_instability': 0.0, 'random_walk': 0.0,
              'markov': [], 'turn_on_bias_sigma': 0.0, 'bias': bias, 'quantization': 'none'}),
        TIMEBASE)
    [block] = ImuStream.at_rest(errors).blocks(1, 50, 50)
    assert not block.truth.increments.any()
    assert numpy.array_equal(block.truth.quaternions, numpy.tile([1.0, 0.0, 0.0, 0.0], (50, 1)))
    assert numpy.array_equal(block.truth.specific_force, numpy.tile([0.0, 0.0, 9.80665], (50, 1)))
    numpy.testing.assert_allclose(block.measured.measured_increments,
                                  numpy.tile(bias, (50, 1)) * TIMEBASE.dt, rtol=1e-6)


@dataclasses.dataclass(frozen=True)
class HoldEveryTenth:
    """A stage of one's own: the 10th, 20th ... tick repeats the gyro increment before it."""

    def initial_state(self):
        """Return the increment of the tick before the first block: none yet."""
        return None

    def apply(self, block, previous):
        """Return the block with every 10th tick's increment held, and the last increment."""
        increments = block.measured.measured_increments.copy()
        for row, tick in enumerate(range(block.first, block.first + block.count)):
            if tick % 10 == 0:
                increments[row] = increments[row - 1] if row else previous
        measured = dataclasses.replace(block.measured, measured_increments=increments)
        return dataclasses.replace(block, measured=measured), increments[-1].copy()


def test_a_stage_of_ones_own_joins_the_list_after_the_errors():
    """The stage sees the measurement, carries its state across blocks, any partition."""
    base = stream()
    held = ImuStream(base.truth, [*base.stages, HoldEveryTenth()])
    plain = joined(base.blocks(1, 200, 200))['measured_increments']
    for block_size in (200, 10, 7):
        values = joined(held.blocks(1, 200, block_size))['measured_increments']
        ticks = numpy.arange(1, 201)
        assert numpy.array_equal(values[ticks % 10 != 0], plain[ticks % 10 != 0])
        assert numpy.array_equal(values[9::10], plain[8::10])


def test_the_stream_is_built_from_its_parts():
    """of() gives a motion truth and the errors stage; without errors there is no stage."""
    built = stream()
    assert isinstance(built.truth, MotionTruth) and len(built.stages) == 1
    assert isinstance(built.stages[0], SensorErrors) and built.error_model is not None
    ideal = ImuStream.of(built.truth.model, TIMEBASE)
    assert ideal.stages == () and ideal.error_model is None
    [block] = ideal.blocks(1, 10, 10)
    assert block.measured is None


def apply_callers() -> set:
    """Return (module, receiver) of every ``X.apply(...)`` call in the package's source."""
    callers = set()
    for path in glob.glob(os.path.join(PACKAGE, '**', '*.py'), recursive=True):
        tree = ast.parse(open(path, encoding='utf-8').read())
        for node in ast.walk(tree):
            if (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
                    and node.func.attr == 'apply'):
                callers.add((os.path.relpath(path, PACKAGE), ast.unparse(node.func.value)))
    return callers


def test_the_error_pipeline_is_applied_in_one_place():
    """ImuErrorModel.apply is called by the errors stage alone, Faults.apply by its own."""
    assert apply_callers() == {
        ('core/imu/stream.py', 'self.model'),  # SensorErrors: the pipeline of a block
        ('core/imu/stream.py', 'stage'),  # the stream's stages, in order
        ('core/imu/stream.py', 'self.faults'),  # SensorFaults: the faults of a measurement
        ('core/imu/error_model.py', 'stage'),  # the pipeline's own error stages, in order
        # TemperatureStage: the profile's offsets of the block, then the stateless stage's own
        ('core/imu/deterministic_stages.py', 'super()'),
    }


def test_a_block_size_below_one_is_refused_by_name():
    """block_size 0 and first_block 0 are errors that name the parameter."""
    for block_size, first_block, name in ((0, None, 'block_size'), (10, 0, 'first_block')):
        with pytest.raises(ParameterError, match=name):
            next(stream().blocks(1, 10, block_size, first_block))
