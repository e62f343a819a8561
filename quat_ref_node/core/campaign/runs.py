"""
Monte Carlo campaigns: the runs, their keys and their results.

A campaign is the product motions x error grades x sensor timings x seeds x durations x
estimators (one ideal timing when the campaign sweeps none); each
element is a :class:`RunSpec`, a few hundred bytes of plain values from which a worker
recomputes everything (the exact ticks block by block from the measured-IMU stream, the sensor
errors from the seed), so nothing but specs and :class:`RunResult` summaries travel between
processes. A run's result is a function of its spec alone: the same on any worker, in any
order. :mod:`.campaign_file` reads a campaign file into runs, :mod:`.computation` computes one
run, :mod:`.summary` merges the results.

Everything here is pure numpy; the engine that distributes the runs and the files are in
:mod:`quat_ref_node.runner`. docs/montecarlo.md is the user-facing contract (the campaign
file, the estimator interface, the result columns).
"""

from collections.abc import Sequence
from dataclasses import dataclass, field
import functools
import hashlib
import itertools
import json
import math
from typing import Any, Dict, Iterator, List, Mapping, Optional, Tuple, TYPE_CHECKING, Union

import numpy
from numpy.typing import NDArray

from ..algebra.timebase import duration_ticks
from ..errors import ParameterError, QuatRefError
from ..estimators.attitude import ALGORITHMS, INCREMENTS
from ..estimators.library_adapters import ADAPTERS
from ..motion.ticks import DEFAULT_BLOCK

if TYPE_CHECKING:  # the timing's stamps need scipy: loaded only where a run has a timing
    from ..imu.sensor_timing import SensorTiming

Array = NDArray[numpy.float64]

#: Changes whenever a run's computation or its result's fields change: part of every key, so
#: results of an older computation are never taken for current ones.
RESULT_VERSION = 1
#: Time points per run at which the error angle and NEES are kept, for the plots against time.
DEFAULT_CHECKPOINTS = 100
#: The increment-fed algorithms of ``quat_ref bench``, run by the campaign itself.
ALGORITHM_ESTIMATORS = tuple(name for name, algorithm in ALGORITHMS.items()
                             if algorithm.reads == INCREMENTS)
#: The libraries' filters (docs/estimators.md): user factories the package names.
LIBRARY_ESTIMATORS = tuple(ADAPTERS)
#: The built-in estimators: a campaign names them without an entry point.
BUILTIN_ESTIMATORS = ALGORITHM_ESTIMATORS + LIBRARY_ESTIMATORS


class CampaignError(ParameterError):
    """A campaign file entry is invalid: the message names the entry (``motions[2].dt``)."""


class EstimatorError(QuatRefError):
    """A user's estimator failed or returned arrays of the wrong shape."""


@dataclass(frozen=True)
class EstimatorSpec:
    """
    One estimator of a campaign.

    :param name: its name in the results.
    :param builtin: the built-in algorithm's name, or ``''`` for a user's entry point.
    :param entry_point: ``module:function`` of a user's estimator factory, or ``''``.
    :param path: a folder put on ``sys.path`` before the module is imported, or ``''``.
    :param options: JSON values handed to the factory.
    """

    name: str
    builtin: str = ''
    entry_point: str = ''
    path: str = ''
    options: Tuple[Tuple[str, Any], ...] = ()

    def as_dict(self) -> Dict[str, Any]:
        """Return the estimator as JSON values (its part of a run key)."""
        return {'name': self.name, 'builtin': self.builtin, 'entry_point': self.entry_point,
                'options': dict(self.options)}


@dataclass(frozen=True)
class CampaignGrade:
    """
    One error grade of a campaign: the sensor's errors and its band-limited front end.

    :param name: its name in the results.
    :param errors: the error model as :meth:`ErrorModelSpec.as_dict` gives it (its temperature
        included), seed 0, as JSON.
    :param front_end: the front ends as :meth:`FrontEnds.description` gives them, as JSON, or
        ``''``: none, and nothing of it in a run's key.
    """

    name: str
    errors: str
    front_end: str = ''


@dataclass(frozen=True)
class CampaignTiming:
    """
    One sensor timing of a campaign: a preset and the timing fields that replace its values.

    The seed of its draws is the run's seed (each timing draw has its own counter-based
    stream, none shared with the sensor errors: docs/timing.md §11).

    :param name: its name in the results.
    :param preset: a timing preset (``ideal``, ``usb_fifo``, ...: docs/timing.md §11).
    :param fields: the fields that replace the preset's (``frequency_error_ppm``, ...),
        sorted by name.
    """

    name: str
    preset: str = 'ideal'
    fields: Tuple[Tuple[str, Any], ...] = ()

    def as_dict(self) -> Dict[str, Any]:
        """Return the timing as JSON values (its part of a run key)."""
        return {'name': self.name, 'preset': self.preset, 'fields': dict(self.fields)}

    def at(self, dt_ns: int, seed: int, name: str = 'timing') -> Optional['SensorTiming']:
        """
        Return the sensor timing at a tick length and seed, or None when it is ideal.

        :param dt_ns: the motion's tick, ns.
        :param seed: the seed of its draws: the run's.
        :param name: the prefix of its fields in the messages (``timings[2]``).
        :raises ParameterError: naming ``<name>.<field>`` and the allowed range.
        """
        from ..imu.sensor_timing import timing_of  # the stamps' fit needs scipy
        return timing_of(self.preset, dt_ns, dict(self.fields), seed, name)


@dataclass(frozen=True)
class RunSpec:
    """
    Everything one run depends on; its :meth:`key` names its result.

    :param motion: the motion's name in the campaign.
    :param motion_values: the parameter values of the motion (model, its parameters, dt,
        gravity), sorted by name.
    :param grade: the error grade's name in the campaign.
    :param errors: the error model as :meth:`ErrorModelSpec.as_dict` gives it, seed 0.
    :param seed: the seed of the sensor errors.
    :param duration: the run's simulated time, s.
    :param estimator: the estimator.
    :param block_size: ticks per block (the blocks set the rounding of some algorithms, so
        they are part of the key).
    :param checkpoints: time points kept for the plots.
    :param timing: the sensor timing of a campaign that sweeps them, or None: the ideal
        timing, and nothing of it in the key (a campaign without ``timings:``).
    :param front_end: the grade's front ends (:attr:`CampaignGrade.front_end`), or ``''``:
        none, and nothing of it in the key.
    """

    motion: str
    motion_values: Tuple[Tuple[str, Any], ...]
    grade: str
    errors: str
    seed: int
    duration: float
    estimator: EstimatorSpec
    block_size: int = DEFAULT_BLOCK
    checkpoints: int = DEFAULT_CHECKPOINTS
    timing: Optional[CampaignTiming] = None
    front_end: str = ''

    def parameters(self, errors: bool = True) -> Dict[str, Any]:
        """
        Return what the key is computed from, as JSON values.

        :param errors: include the error model (``errors``).
        """
        values = {'result_version': RESULT_VERSION, 'motion': self.motion,
                  'motion_values': dict(self.motion_values), 'grade': self.grade,
                  'seed': self.seed, 'duration': self.duration,
                  'estimator': self.estimator.as_dict(), 'block_size': self.block_size,
                  'checkpoints': self.checkpoints}
        if self.timing is not None:
            values['timing'] = self.timing.as_dict()
        if self.front_end:
            values['front_end'] = json.loads(self.front_end)
        if errors:
            values['errors'] = json.loads(self.errors)
        return values

    def key(self) -> str:
        """Return the run's key: a hash of its parameters (the name of its result)."""
        # The text json.dumps(self.parameters(), sort_keys=True, separators=(',', ':')) gives,
        # field by field: the error model's part, the longest, is made once per grade.
        parts = {name: _key_text(value) for name, value in self.parameters(errors=False).items()}
        parts['errors'] = _errors_key_text(self.errors)
        text = '{' + ','.join(f'{_key_text(name)}:{parts[name]}' for name in sorted(parts)) + '}'
        return hashlib.sha256(text.encode('utf-8')).hexdigest()[:24]

    def label(self) -> str:
        """Return a short description for messages."""
        timing = '' if self.timing is None else f' timing={self.timing.name}'
        return (f'motion={self.motion} grade={self.grade}{timing} seed={self.seed} '
                f'duration={self.duration:g} estimator={self.estimator.name}')


def _key_text(value: Any) -> str:
    return json.dumps(value, sort_keys=True, separators=(',', ':'))


@functools.lru_cache(maxsize=256)
def _errors_key_text(errors: str) -> str:
    return _key_text(json.loads(errors))


#: The scalar fields of a run's row, after its parameters, in order.
METRICS = ('rms_rad', 'max_rad', 'final_rad', 'drift_rad_per_s', 'tilt_rms_rad',
           'tilt_max_rad', 'tilt_final_rad', 'yaw_rms_rad', 'yaw_max_rad', 'yaw_final_rad',
           'nees_mean', 'nees_count', 'estimates')
#: Fields that vary from machine to machine: left out of every reproducibility comparison.
TIMINGS = ('compute_s', 'ticks_per_s')
#: The parameter fields of a row.
PARAMETER_FIELDS = ('key', 'motion', 'grade', 'seed', 'duration_s', 'ticks', 'estimator',
                    'status', 'message')
#: The field of a row that names its timing, after ``grade``: only in a campaign with timings.
TIMING_FIELD = 'timing'


def parameter_fields(timed: bool) -> Tuple[str, ...]:
    """
    Return the parameter fields of a row: :data:`PARAMETER_FIELDS`, and the timing's.

    :param timed: the campaign sweeps timings (``timings:``).
    """
    if not timed:
        return PARAMETER_FIELDS
    after = PARAMETER_FIELDS.index('grade') + 1
    return PARAMETER_FIELDS[:after] + (TIMING_FIELD,) + PARAMETER_FIELDS[after:]


def first_fields(spec: RunSpec) -> Dict[str, Any]:
    """
    Return a run's parameter fields before it is computed: ticks 0, status ok.

    :param spec: the run.
    """
    row: Dict[str, Any] = {'key': spec.key(), 'motion': spec.motion, 'grade': spec.grade}
    if spec.timing is not None:
        row[TIMING_FIELD] = spec.timing.name
    row.update(seed=spec.seed, duration_s=spec.duration, ticks=0,
               estimator=spec.estimator.name, status='ok', message='')
    return row


@dataclass
class RunResult:
    """
    One run's summary: its row and the error at the checkpoints (a few kB).

    :param key: the run's key.
    :param row: :data:`PARAMETER_FIELDS` (and :data:`TIMING_FIELD` with a timing),
        :data:`METRICS` and :data:`TIMINGS` by name;
        ``status`` is ``'ok'`` or ``'failed'`` (then ``message`` says why).
    :param checkpoint_times: the checkpoint times, s.
    :param checkpoint_angles: the error angle of the latest estimate at each, rad (NaN
        before the first estimate).
    :param checkpoint_nees: its NEES there (NaN without a usable covariance).
    """

    key: str
    row: Dict[str, Any]
    checkpoint_times: List[float] = field(default_factory=list)
    checkpoint_angles: List[float] = field(default_factory=list)
    checkpoint_nees: List[float] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        """Return True when the run completed."""
        return self.row['status'] == 'ok'

    def as_dict(self) -> Dict[str, Any]:
        """Return the result as JSON values (NaN as None)."""
        return {'key': self.key, 'row': {k: _finite_or_none(v) for k, v in self.row.items()},
                'checkpoint_times': self.checkpoint_times,
                'checkpoint_angles': [_finite_or_none(v) for v in self.checkpoint_angles],
                'checkpoint_nees': [_finite_or_none(v) for v in self.checkpoint_nees]}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> 'RunResult':
        """
        Return the result :meth:`as_dict` wrote.

        :param data: the mapping.
        """
        row = {k: (math.nan if v is None and k in METRICS else v)
               for k, v in data['row'].items()}
        return cls(key=data['key'], row=row,
                   checkpoint_times=list(data['checkpoint_times']),
                   checkpoint_angles=[math.nan if v is None else v
                                      for v in data['checkpoint_angles']],
                   checkpoint_nees=[math.nan if v is None else v
                                    for v in data['checkpoint_nees']])


def _finite_or_none(value: Any) -> Any:
    return None if isinstance(value, float) and not math.isfinite(value) else value


def run_ticks(duration: float, dt_ns: int) -> int:
    """
    Return the ticks of a run: its duration's, and at least one.

    :param duration: the run's simulated time, s.
    :param dt_ns: the motion's tick, ns.
    """
    return max(1, duration_ticks(duration, dt_ns))


@dataclass(frozen=True)
class CampaignMotion:
    """
    One motion of a campaign.

    :param name: its name in the campaign.
    :param values: its parameter values, sorted by name (a run's ``motion_values``).
    :param dt_ns: its tick, ns (to count a run's ticks before it runs).
    """

    name: str
    values: Tuple[Tuple[str, Any], ...]
    dt_ns: int


class RunGrid(Sequence[RunSpec]):
    """
    The runs of a campaign, each made when asked for: a product held as its factors.

    The order is motions outermost, then grades, timings, durations, estimators, seeds;
    ``grid[i]`` is the i-th run of that order without making the others, so a campaign of
    millions of runs is counted, priced and refused before it takes any memory.
    """

    def __init__(self, motions: Sequence, grades: Sequence, durations: Sequence,
                 estimators: Sequence, seeds: Sequence, block_size: int,
                 checkpoints: int, timings: Sequence = (None,)) -> None:
        """
        Hold the factors.

        :param motions: the :class:`CampaignMotion` s.
        :param grades: the :class:`CampaignGrade` s.
        :param durations: the durations, s.
        :param estimators: the :class:`EstimatorSpec` s.
        :param seeds: the seeds (a range is kept as one).
        :param block_size: ticks per block.
        :param checkpoints: time points kept per run.
        :param timings: the :class:`CampaignTiming` s, or ``(None,)``: a campaign without
            ``timings:``, each run of the ideal timing with nothing of it in its key.
        """
        self.motions = tuple(motions)
        self.grades = tuple(grades)
        self.timings = tuple(timings)
        self.durations = tuple(durations)
        self.estimators = tuple(estimators)
        self.seeds = seeds
        self.block_size = block_size
        self.checkpoints = checkpoints
        # Innermost last: an index is these digits, in this mixed radix.
        self._factors = (self.motions, self.grades, self.timings, self.durations,
                         self.estimators, self.seeds)

    @property
    def timed(self) -> bool:
        """Return whether the campaign sweeps timings: its rows name theirs."""
        return self.timings != (None,)

    def __len__(self) -> int:
        """Return the number of runs."""
        return math.prod(len(factor) for factor in self._factors)

    def __getitem__(self, index: Union[int, slice]) -> Any:
        """
        Return a run (or a list of them, for a slice).

        :param index: its position in the campaign's order.
        """
        if isinstance(index, slice):
            return [self[position] for position in range(len(self))[index]]
        position = range(len(self))[index]  # IndexError out of range, negative from the end
        digits = []
        for factor in reversed(self._factors):
            position, digit = divmod(position, len(factor))
            digits.append(factor[digit])
        return self._run(*reversed(digits))

    def __iter__(self) -> Iterator[RunSpec]:
        """Return the runs in order, one at a time."""
        return itertools.starmap(self._run, itertools.product(*self._factors))

    def _run(self, motion: CampaignMotion, grade: CampaignGrade,
             timing: Optional[CampaignTiming], duration: float, estimator: EstimatorSpec,
             seed: int) -> RunSpec:
        return RunSpec(motion=motion.name, motion_values=motion.values, grade=grade.name,
                       errors=grade.errors, seed=seed, duration=duration, estimator=estimator,
                       block_size=self.block_size, checkpoints=self.checkpoints,
                       timing=timing, front_end=grade.front_end)

    def ticks_at(self, index: int) -> int:
        """
        Return the ticks of the run at a position, without making it.

        :param index: its position in the campaign's order.
        """
        position = range(len(self))[index] // (len(self.estimators) * len(self.seeds))
        duration = self.durations[position % len(self.durations)]
        motion = self.motions[position // (len(self.durations) * len(self.timings)
                                           * len(self.grades))]
        return run_ticks(duration, motion.dt_ns)

    def ticks(self) -> int:
        """Return the ticks of all the runs together."""
        per_motion_and_duration = (len(self.grades) * len(self.timings) * len(self.estimators)
                                   * len(self.seeds))
        return per_motion_and_duration * sum(run_ticks(duration, motion.dt_ns)
                                             for motion in self.motions
                                             for duration in self.durations)

    def longest_ticks(self) -> int:
        """Return the ticks of the longest run."""
        return max(run_ticks(duration, motion.dt_ns) for motion in self.motions
                   for duration in self.durations)


@dataclass(frozen=True)
class Campaign:
    """
    A validated campaign: the runs in a fixed order.

    :param runs: every run, motions outermost, then grades, timings, durations, estimators,
        seeds.
    """

    runs: RunGrid
