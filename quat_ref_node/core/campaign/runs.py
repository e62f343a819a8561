"""
Monte Carlo campaigns: the campaign model, run keys, one run's computation, mergeable summaries.

A campaign is the product motions x error grades x seeds x durations x estimators; each
element is a :class:`RunSpec`, a few hundred bytes of plain values from which a worker
recomputes everything (the exact ticks block by block from the model, the sensor errors from
the seed), so nothing but specs and :class:`RunResult` summaries travel between processes.
A run's result is a function of its spec alone: the same on any worker, in any order.

Everything here is pure numpy; the engine that distributes the runs and the files are in
:mod:`quat_ref_node.runner`. docs/montecarlo.md is the user-facing contract (the campaign
file, the estimator interface, the result columns).
"""

from dataclasses import dataclass, field
import hashlib
import importlib
import json
import math
import os
import sys
import time
from typing import Any, Callable, Dict, Iterable, List, Mapping, Optional, Sequence, Tuple

import numpy
from numpy.typing import NDArray

from ..algebra.rotation import conjugate, multiply, to_rotation_vector
from ..algebra.timebase import duration_ticks, ns_to_seconds
from ..errors import ParameterError, QuatRefError
from ..estimators.attitude import ALGORITHMS, INCREMENTS, Propagator
from ..imu.stream import ImuStream
from ..motion.ticks import DEFAULT_BLOCK, TickBlock
from ..scoring.attitude import attitude_error, tilt_and_yaw
from ..scoring.consistency import nees, NEES_CONFIDENCE, NEES_DOF, NeesStatistics
from ..scoring.error_statistics import ErrorStatistics

Array = NDArray[numpy.float64]

#: Changes whenever a run's computation or its result's fields change: part of every key, so
#: results of an older computation are never taken for current ones.
RESULT_VERSION = 1
#: Time points per run at which the error angle and NEES are kept, for the plots against time.
DEFAULT_CHECKPOINTS = 100
#: The built-in estimators: the increment-fed algorithms of ``quat_ref bench``.
BUILTIN_ESTIMATORS = tuple(name for name, algorithm in ALGORITHMS.items()
                           if algorithm.reads == INCREMENTS)
#: Percentiles of the summaries.
PERCENTILES = (5.0, 50.0, 95.0)
#: Two-sided confidence of the intervals of the means.
MEAN_CONFIDENCE = 0.95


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

    def parameters(self) -> Dict[str, Any]:
        """Return what the key is computed from, as JSON values."""
        return {'result_version': RESULT_VERSION, 'motion': self.motion,
                'motion_values': dict(self.motion_values), 'grade': self.grade,
                'errors': json.loads(self.errors), 'seed': self.seed,
                'duration': self.duration, 'estimator': self.estimator.as_dict(),
                'block_size': self.block_size, 'checkpoints': self.checkpoints}

    def key(self) -> str:
        """Return the run's key: a hash of its parameters (the name of its result)."""
        text = json.dumps(self.parameters(), sort_keys=True, separators=(',', ':'))
        return hashlib.sha256(text.encode('utf-8')).hexdigest()[:24]

    def label(self) -> str:
        """Return a short description for messages."""
        return (f'motion={self.motion} grade={self.grade} seed={self.seed} '
                f'duration={self.duration:g} estimator={self.estimator.name}')


#: The scalar fields of a run's row, after its parameters, in order.
METRICS = ('rms_rad', 'max_rad', 'final_rad', 'drift_rad_per_s', 'tilt_rms_rad',
           'tilt_max_rad', 'tilt_final_rad', 'yaw_rms_rad', 'yaw_max_rad', 'yaw_final_rad',
           'nees_mean', 'nees_count', 'estimates')
#: Fields that vary from machine to machine: left out of every reproducibility comparison.
TIMINGS = ('compute_s', 'ticks_per_s')
#: The parameter fields of a row.
PARAMETER_FIELDS = ('key', 'motion', 'grade', 'seed', 'duration_s', 'ticks', 'estimator',
                    'status', 'message')


@dataclass
class RunResult:
    """
    One run's summary: its row and the error at the checkpoints (a few kB).

    :param key: the run's key.
    :param row: :data:`PARAMETER_FIELDS`, :data:`METRICS` and :data:`TIMINGS` by name;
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


# --- the campaign file -------------------------------------------------------------------

#: Top-level keys of a campaign file.
CAMPAIGN_KEYS = ('motions', 'errors', 'seeds', 'durations', 'estimators', 'block_size',
                 'checkpoints')
#: The motion parameters a campaign takes (from a params file or inline): the rotation, the
#: tick and gravity; the others are the node's (QoS, frames...) and change nothing here.
MOTION_KEYS_EXTRA = ('name', 'params_file', 'node_name')
#: Largest campaign, in runs: a typo in a seed range should not queue a billion runs.
MAX_RUNS = 10_000_000


@dataclass(frozen=True)
class Campaign:
    """
    A validated campaign: the runs in a fixed order.

    :param runs: every run, motions outermost, then grades, durations, estimators, seeds.
    """

    runs: Tuple[RunSpec, ...]


def _entry(where: str, value: Any, allowed: str) -> CampaignError:
    return CampaignError(where, value, allowed)


def _mapping(where: str, value: Any) -> Mapping[str, Any]:
    if not isinstance(value, Mapping):
        raise _entry(where, value, 'a mapping')
    return value


def _name(where: str, value: Any) -> str:
    if not isinstance(value, str) or not value or len(value) > 64 or value != value.strip():
        raise _entry(where, value, 'a name of 1 to 64 characters without surrounding spaces')
    return value


def _unique(where: str, names: Sequence[str]) -> None:
    for index, name in enumerate(names):
        if name in names[:index]:
            raise _entry(f'{where}[{index}].name', name,
                         'a name not used by an earlier entry (give each one a name:)')


def _motion_parameter_names() -> Tuple[str, ...]:
    # The model's table lives beside the node's parameters; the core reads the models' rows.
    from ..motion.models import model_parameter_names, MODELS
    names = {name for model in MODELS for name in model_parameter_names(model)}
    return tuple(sorted(names | {'model', 'dt', 'gravity'}))


def parse_motions(entries: Any, base_dir: str,
                  read_params: Callable[[str, str], Mapping[str, Any]],
                  check: Callable[[Mapping[str, Any]], Any],
                  navigation_names: Sequence[str] = ()) -> List[Tuple[str, Dict]]:
    """
    Return each motion's name and parameter values, checked.

    :param entries: the ``motions`` list of the campaign file.
    :param base_dir: the folder relative params files are found in.
    :param read_params: ``(path, node_name) -> values`` of a params file.
    :param check: validates a full set of values (raises ParameterError), e.g. ``resolve``.
    :param navigation_names: the parameters of the navigation-grade motion (Earth rate,
        translation, lever arm, mounting, magnetometer), taken from params files and entries
        as the model's are.
    :raises CampaignError: naming the entry.
    """
    if not isinstance(entries, list) or not entries:
        raise _entry('motions', entries, 'a non-empty list of motions (params_file: or model '
                     'options such as model: coning, alpha:, omega:, dt:)')
    known = tuple(sorted(set(_motion_parameter_names()) | set(navigation_names)))
    motions = []
    for index, raw in enumerate(entries):
        where = f'motions[{index}]'
        entry = _mapping(where, raw)
        for key in entry:
            if key not in known and key not in MOTION_KEYS_EXTRA:
                raise _entry(f'{where}.{key}', entry[key], 'one of ' + ', '.join(
                    MOTION_KEYS_EXTRA + known))
        values: Dict[str, Any] = {}
        if 'params_file' in entry:
            path = entry['params_file']
            if not isinstance(path, str) or not path:
                raise _entry(f'{where}.params_file', path, 'a path to a ROS 2 params file')
            node = entry.get('node_name', 'virtual_gyro')
            try:
                read = read_params(os.path.join(base_dir, path), node)
            except ParameterError as error:
                raise _entry(f'{where}.params_file', path, error.allowed) from None
            values.update({k: v for k, v in read.items() if k in known})
        values.update({k: v for k, v in entry.items() if k in known})
        if not values:
            raise _entry(where, dict(entry), 'a params_file: or model options (model:, its '
                         'parameters, dt:, gravity:)')
        try:
            check(values)
        except ParameterError as error:
            raise _entry(f'{where}.{error.name}', error.value, error.allowed) from None
        default = (os.path.splitext(os.path.basename(entry['params_file']))[0]
                   if 'params_file' in entry else str(values.get('model', 'motion')))
        motions.append((_name(f'{where}.name', entry.get('name', default)), values))
    _unique('motions', [name for name, _ in motions])
    return motions


def parse_errors(entries: Any) -> List[Tuple[str, str]]:
    """
    Return each error grade's name and error model (JSON of ``as_dict``, seed 0).

    An entry is a preset's name (``tactical``), ``none``, or a mapping with ``error_model``
    (a preset to start from, or ``custom``), ``gyro:`` and ``accel:`` terms and a ``name``.

    :param entries: the ``errors`` list of the campaign file.
    :raises CampaignError: naming the entry.
    """
    from ..imu.presets import error_model_spec
    from ..imu.sensor_specs import ERROR_MODELS

    if not isinstance(entries, list) or not entries:
        raise _entry('errors', entries, 'a non-empty list of error grades: ' + ', '.join(
            ERROR_MODELS) + ', or mappings with error_model:, gyro:, accel:')
    grades = []
    for index, raw in enumerate(entries):
        where = f'errors[{index}]'
        entry = {'error_model': raw} if isinstance(raw, str) else dict(_mapping(where, raw))
        for key in entry:
            if key not in ('name', 'error_model', 'gyro', 'accel'):
                raise _entry(f'{where}.{key}', entry[key], 'one of name, error_model, gyro, '
                             'accel')
        model = entry.get('error_model', 'custom')
        if model not in ERROR_MODELS:
            raise _entry(f'{where}.error_model', model, 'one of ' + ', '.join(ERROR_MODELS))
        terms = {}
        for sensor in ('gyro', 'accel'):
            if sensor in entry:
                terms[sensor] = dict(_mapping(f'{where}.{sensor}', entry[sensor]))
        try:
            spec = error_model_spec(model, 0, terms.get('gyro'), terms.get('accel'))
        except ParameterError as error:
            raise _entry(f'{where}.{error.name}', error.value, error.allowed) from None
        name = _name(f'{where}.name', entry.get('name', model))
        grades.append((name, json.dumps(spec.as_dict(), sort_keys=True)))
    _unique('errors', [name for name, _ in grades])
    return grades


def parse_seeds(value: Any) -> List[int]:
    """
    Return the seeds: ``{first: A, count: N}`` (A .. A+N-1), or a list of seeds.

    :param value: the ``seeds`` entry of the campaign file.
    :raises CampaignError: naming the entry.
    """
    from ..errors import MAX_SEED

    allowed = f'{{first: A, count: N}} or a list of integers in [0, {MAX_SEED}]'
    if isinstance(value, list) and value:
        seeds = value
    elif isinstance(value, Mapping) and set(value) == {'first', 'count'}:
        first, count = value['first'], value['count']
        for key, number in (('first', first), ('count', count)):
            if isinstance(number, bool) or not isinstance(number, int) or number < (
                    1 if key == 'count' else 0):
                raise _entry(f'seeds.{key}', number, 'an integer >= ' + (
                    '1' if key == 'count' else '0'))
        if count > MAX_RUNS or first + count - 1 > MAX_SEED:
            raise _entry('seeds.count', count, f'at most {MAX_RUNS}, with the last seed at '
                         f'most {MAX_SEED}')
        seeds = list(range(first, first + count))
    else:
        raise _entry('seeds', value, allowed)
    for index, seed in enumerate(seeds):
        if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= MAX_SEED:
            raise _entry(f'seeds[{index}]', seed, allowed)
    if len(set(seeds)) != len(seeds):
        raise _entry('seeds', value, 'seeds that are all different')
    return seeds


def parse_durations(value: Any) -> List[float]:
    """
    Return the durations, s: a number or a list of positive numbers.

    :param value: the ``durations`` entry of the campaign file.
    :raises CampaignError: naming the entry.
    """
    values = value if isinstance(value, list) else [value]
    if not values:
        raise _entry('durations', value, 'a positive number of seconds, or a list of them')
    for index, duration in enumerate(values):
        if (isinstance(duration, bool) or not isinstance(duration, (int, float))
                or not math.isfinite(duration) or duration <= 0.0):
            raise _entry(f'durations[{index}]', duration, 'a positive number of seconds')
    return [float(duration) for duration in values]


def load_factory(entry_point: str, path: str = '') -> Callable[..., Any]:
    """
    Import a user's estimator factory ``module:function``.

    :param entry_point: ``module:function`` (the module dotted, importable).
    :param path: a folder put first on ``sys.path`` for the import, or ``''``.
    :raises EstimatorError: if it cannot be imported or is not callable.
    """
    module_name, _, function_name = entry_point.partition(':')
    if path and path not in sys.path:
        sys.path.insert(0, path)
    try:
        module = importlib.import_module(module_name)
    except Exception as error:  # a user's module may raise anything on import
        raise EstimatorError(f'cannot import {module_name!r} of {entry_point!r}: '
                             f'{type(error).__name__}: {error}') from None
    factory = getattr(module, function_name, None)
    if not callable(factory):
        raise EstimatorError(f'{module_name!r} has no function {function_name!r}')
    return factory


def parse_estimators(entries: Any, base_dir: str) -> List[EstimatorSpec]:
    """
    Return the estimators: built-in names, or ``{name:, entry_point: module:function}``.

    A user's entry point is imported here once, so that a missing module stops the campaign
    before anything runs.

    :param entries: the ``estimators`` list of the campaign file.
    :param base_dir: the folder a relative ``path:`` is taken from.
    :raises CampaignError: naming the entry.
    """
    allowed = ('a built-in name (' + ', '.join(BUILTIN_ESTIMATORS) + ') or a mapping with '
               'name:, entry_point: module:function, and optionally path: and options:')
    if not isinstance(entries, list) or not entries:
        raise _entry('estimators', entries, 'a non-empty list of estimators: ' + allowed)
    estimators = []
    for index, raw in enumerate(entries):
        where = f'estimators[{index}]'
        if isinstance(raw, str):
            if raw not in BUILTIN_ESTIMATORS:
                raise _entry(where, raw, allowed)
            estimators.append(EstimatorSpec(name=raw, builtin=raw))
            continue
        entry = _mapping(where, raw)
        for key in entry:
            if key not in ('name', 'entry_point', 'path', 'options'):
                raise _entry(f'{where}.{key}', entry[key], 'one of name, entry_point, path, '
                             'options')
        point = entry.get('entry_point')
        if not isinstance(point, str) or point.count(':') != 1 or not all(point.split(':')):
            raise _entry(f'{where}.entry_point', point, 'module:function, e.g. '
                         'my_estimators:make_estimator')
        path = entry.get('path', '')
        if not isinstance(path, str):
            raise _entry(f'{where}.path', path, 'a folder, relative to the campaign file')
        path = os.path.abspath(os.path.join(base_dir, path)) if path else ''
        options = entry.get('options', {})
        try:
            options = json.loads(json.dumps(_mapping(f'{where}.options', options),
                                            allow_nan=False))
        except (TypeError, ValueError):
            raise _entry(f'{where}.options', options, 'a mapping of JSON values') from None
        try:
            load_factory(point, path)
        except EstimatorError as error:
            raise _entry(f'{where}.entry_point', point, f'an importable factory ({error})'
                         ) from None
        estimators.append(EstimatorSpec(name=_name(f'{where}.name', entry.get('name', point)),
                                        entry_point=point, path=path,
                                        options=tuple(sorted(options.items()))))
    _unique('estimators', [estimator.name for estimator in estimators])
    return estimators


def parse_campaign(document: Any, base_dir: str,
                   read_params: Callable[[str, str], Mapping[str, Any]],
                   check: Callable[[Mapping[str, Any]], Any],
                   navigation_names: Sequence[str] = ()) -> Campaign:
    """
    Validate a whole campaign document; return its runs. Nothing runs on an error.

    :param document: the parsed YAML.
    :param base_dir: the campaign file's folder.
    :param read_params: reads a params file, see :func:`parse_motions`.
    :param check: validates a motion's values, see :func:`parse_motions`.
    :param navigation_names: the navigation-grade motion's parameters, see
        :func:`parse_motions`.
    :raises CampaignError: naming the first bad entry and what is allowed.
    """
    document = _mapping('campaign', document)
    for key in document:
        if key not in CAMPAIGN_KEYS:
            raise _entry(str(key), document[key], 'one of ' + ', '.join(CAMPAIGN_KEYS))
    for key in CAMPAIGN_KEYS[:5]:
        if key not in document:
            raise _entry(key, None, 'an entry of the campaign file (see docs/montecarlo.md)')
    motions = parse_motions(document['motions'], base_dir, read_params, check,
                            navigation_names)
    grades = parse_errors(document['errors'])
    seeds = parse_seeds(document['seeds'])
    durations = parse_durations(document['durations'])
    estimators = parse_estimators(document['estimators'], base_dir)
    block_size = document.get('block_size', DEFAULT_BLOCK)
    if isinstance(block_size, bool) or not isinstance(block_size, int) or not (
            1 <= block_size <= 1 << 22):
        raise _entry('block_size', block_size, f'an integer in [1, {1 << 22}]')
    checkpoints = document.get('checkpoints', DEFAULT_CHECKPOINTS)
    if isinstance(checkpoints, bool) or not isinstance(checkpoints, int) or not (
            1 <= checkpoints <= 10000):
        raise _entry('checkpoints', checkpoints, 'an integer in [1, 10000]')
    count = len(motions) * len(grades) * len(seeds) * len(durations) * len(estimators)
    if count > MAX_RUNS:
        raise _entry('seeds', document['seeds'], f'a campaign of at most {MAX_RUNS} runs (this '
                     f'one has {count})')
    runs = tuple(
        RunSpec(motion=motion, motion_values=tuple(sorted(values.items())), grade=grade,
                errors=errors, seed=seed, duration=duration, estimator=estimator,
                block_size=block_size, checkpoints=checkpoints)
        for motion, values in motions for grade, errors in grades for duration in durations
        for estimator in estimators for seed in seeds)
    return Campaign(runs=runs)


# --- one run ------------------------------------------------------------------------------

#: ``step(stamps_ns, dtheta, dv, mag) -> quaternions or (quaternions, covariances)``.
StepFunction = Callable[..., Any]


class _Builtin:
    """A built-in algorithm behind the estimator interface (estimates at its update ticks)."""

    def __init__(self, name: str, initial: Array, dt: float) -> None:
        self.propagator = Propagator(ALGORITHMS[name], initial, dt)

    def __call__(self, first: int, measured: Array) -> Tuple[NDArray[numpy.int64], Array,
                                                             Optional[Array]]:
        updates = self.propagator.feed(measured)
        return updates.ticks, updates.quaternions, None


class _User:
    """A user's step function, checked: one quaternion (and covariance) per tick."""

    def __init__(self, step: StepFunction, name: str) -> None:
        self.step = step
        self.name = name

    def __call__(self, first: int, stamps: NDArray[numpy.int64], dtheta: Array,
                 dv: Optional[Array], mag: Optional[Array]
                 ) -> Tuple[NDArray[numpy.int64], Array, Optional[Array]]:
        count = len(stamps)
        output = self.step(stamps, dtheta, dv, mag)
        covariances = None
        if isinstance(output, tuple):
            if len(output) != 2:
                raise EstimatorError(f'estimator {self.name!r} returned a tuple of '
                                     f'{len(output)}; expected quaternions or (quaternions, '
                                     'covariances)')
            output, covariances = output
        quaternions = numpy.asarray(output, dtype=float)
        if quaternions.shape != (count, 4):
            raise EstimatorError(f'estimator {self.name!r} returned quaternions of shape '
                                 f'{quaternions.shape}; expected ({count}, 4), one per tick')
        if covariances is not None:
            covariances = numpy.asarray(covariances, dtype=float)
            if covariances.shape != (count, 3, 3):
                raise EstimatorError(f'estimator {self.name!r} returned covariances of shape '
                                     f'{covariances.shape}; expected ({count}, 3, 3)')
        ticks = numpy.arange(first, first + count, dtype=numpy.int64)
        return ticks, quaternions, covariances


def checkpoint_ticks(ticks: int, checkpoints: int) -> NDArray[numpy.int64]:
    """
    Return the checkpoint ticks of a run: ``k ticks // P`` for k = 1..P, distinct and >= 1.

    :param ticks: the run's ticks.
    :param checkpoints: P.
    """
    marks = numpy.arange(1, checkpoints + 1, dtype=numpy.int64) * ticks // checkpoints
    return numpy.unique(marks[marks >= 1])


class _Checkpoints:
    """The error angle and NEES of the latest estimate at or before each checkpoint tick."""

    def __init__(self, marks: NDArray[numpy.int64]) -> None:
        self.marks = marks
        self.angles = numpy.full(len(marks), numpy.nan)
        self.nees = numpy.full(len(marks), numpy.nan)
        self.last_angle = math.nan
        self.last_nees = math.nan
        self.filled = 0

    def add(self, end_tick: int, ticks: NDArray[numpy.int64], angles: Array,
            values: Array) -> None:
        """Fill the checkpoints up to ``end_tick`` (the block's last) from its estimates."""
        # The marks before this block were filled by the blocks before it.
        end = int(numpy.searchsorted(self.marks, end_tick, side='right'))
        for index in range(self.filled, end):
            position = numpy.searchsorted(ticks, self.marks[index], side='right') - 1
            if position >= 0:
                self.angles[index], self.nees[index] = angles[position], values[position]
            else:
                self.angles[index], self.nees[index] = self.last_angle, self.last_nees
        self.filled = end
        if len(ticks):
            self.last_angle, self.last_nees = float(angles[-1]), float(values[-1])


def _setup(spec: RunSpec, config: Any, initial: Array, errors: Any) -> Dict[str, Any]:
    """Return what a user's factory is called with (docs/montecarlo.md)."""
    return {'initial_attitude': initial.copy(), 'dt_ns': config.dt_ns,
            'dt': ns_to_seconds(config.dt_ns), 'gravity': config.modelled_gravity,
            'seed': spec.seed, 'options': dict(spec.estimator.options),
            'gyro_noise_density': tuple(errors.gyro.noise_density),
            'accel_noise_density': tuple(errors.accel.noise_density),
            'mag_noise_density': tuple(errors.mag.noise_density),
            'navigation': None if config.motion is None else config.description(0).navigation,
            'motion': spec.motion, 'grade': spec.grade}


def compute_run(spec: RunSpec, resolve: Callable[[Mapping[str, Any]], Any]) -> RunResult:
    """
    Compute one run from its spec alone; a failure is returned as a ``failed`` row.

    The ticks come block by block from the model (exact), the sensor errors from the seed
    (counter-based draws, so a tick's error does not depend on the blocks); the estimator
    sees the measured increments and is scored against the exact truth.

    :param spec: the run.
    :param resolve: turns the motion's values into a configuration
        (:func:`quat_ref_node.parameters.resolve`).
    """
    start = time.perf_counter()
    row: Dict[str, Any] = {'key': spec.key(), 'motion': spec.motion, 'grade': spec.grade,
                           'seed': spec.seed, 'duration_s': spec.duration, 'ticks': 0,
                           'estimator': spec.estimator.name, 'status': 'ok', 'message': ''}
    try:
        result = _compute(spec, resolve, row)
    except Exception as error:  # a user's estimator may raise anything: the run fails alone
        row.update(status='failed', message=f'{type(error).__name__}: {error}')
        row.update(dict.fromkeys(METRICS, math.nan))
        result = RunResult(key=row['key'], row=row)
    elapsed = time.perf_counter() - start
    row.update(compute_s=elapsed, ticks_per_s=row['ticks'] / elapsed if elapsed > 0 else 0.0)
    return result


def _compute(spec: RunSpec, resolve: Callable[[Mapping[str, Any]], Any],
             row: Dict[str, Any]) -> RunResult:
    from ..imu.error_model import ErrorModelSpec, ImuErrorModel

    config = resolve(dict(spec.motion_values))
    dt_ns = config.dt_ns
    ticks = max(1, duration_ticks(spec.duration, dt_ns))
    row['ticks'] = ticks
    timebase = config.timebase(0)
    errors = ErrorModelSpec.from_dict({**json.loads(spec.errors), 'seed': spec.seed})
    stream = ImuStream.of(config.model, timebase, config.modelled_gravity, config.motion,
                          ImuErrorModel(errors, timebase), config.magnetometer)
    initial = stream.initial_truth().quaternions[0]
    estimator = spec.estimator
    if estimator.builtin:
        builtin = _Builtin(estimator.builtin, initial, timebase.dt)
    else:
        factory = load_factory(estimator.entry_point, estimator.path)
        user = _User(factory(_setup(spec, config, initial, errors)), estimator.name)
    statistics = {part: ErrorStatistics() for part in ('angle', 'tilt', 'yaw')}
    nees_statistics = NeesStatistics()
    marks = checkpoint_ticks(ticks, spec.checkpoints)
    checkpoints = _Checkpoints(marks)
    estimates = 0
    for block in stream.blocks(1, ticks, spec.block_size):
        measured = block.measured
        if estimator.builtin:
            est_ticks, quaternions, covariances = builtin(block.first,
                                                          measured.measured_increments)
        else:
            est_ticks, quaternions, covariances = user(
                block.first, block.truth.stamps_ns, measured.measured_increments,
                measured.measured_velocity_increments, measured.measured_magnetic_field)
        estimates += len(est_ticks)
        values = _score(block.truth, est_ticks, quaternions, covariances, statistics,
                        nees_statistics, dt_ns)
        checkpoints.add(block.first + block.count - 1, est_ticks, values[0], values[1])
    angle = statistics['angle'].summary()
    tilt = statistics['tilt'].split_summary() or {}
    yaw = statistics['yaw'].split_summary() or {}
    nees_summary = nees_statistics.summary()
    row.update(
        rms_rad=_or_nan(angle['rms_rad']), max_rad=_or_nan(angle['max_rad']),
        final_rad=_or_nan(angle['final_rad']),
        drift_rad_per_s=_or_nan(angle['drift_rate_rad_per_s']),
        tilt_rms_rad=_or_nan(tilt.get('rms_rad')), tilt_max_rad=_or_nan(tilt.get('max_rad')),
        tilt_final_rad=_or_nan(tilt.get('final_rad')),
        yaw_rms_rad=_or_nan(yaw.get('rms_rad')), yaw_max_rad=_or_nan(yaw.get('max_rad')),
        yaw_final_rad=_or_nan(yaw.get('final_rad')),
        nees_mean=_or_nan(None if nees_summary is None else nees_summary['mean']),
        nees_count=nees_statistics.count, estimates=estimates)
    return RunResult(key=row['key'], row=row,
                     checkpoint_times=ns_to_seconds(marks * dt_ns).tolist(),
                     checkpoint_angles=checkpoints.angles.tolist(),
                     checkpoint_nees=checkpoints.nees.tolist())


def _or_nan(value: Optional[float]) -> float:
    return math.nan if value is None else float(value)


def _score(block: TickBlock, ticks: NDArray[numpy.int64], quaternions: Array,
           covariances: Optional[Array], statistics: Dict[str, ErrorStatistics],
           nees_statistics: NeesStatistics, dt_ns: int) -> Tuple[Array, Array]:
    """Add one block's estimates to the statistics; return their angles and NEES."""
    if len(ticks) == 0:
        return numpy.zeros(0), numpy.zeros(0)
    truth = block.quaternions[ticks - block.first]
    angles = numpy.linalg.norm(attitude_error(truth, quaternions), axis=1)
    tilt, yaw = tilt_and_yaw(truth, quaternions)
    stamps = ticks * dt_ns
    statistics['angle'].add(stamps, angles)
    statistics['tilt'].add(stamps, tilt)
    statistics['yaw'].add(stamps, yaw)
    values = numpy.full(len(ticks), numpy.nan)
    if covariances is not None:
        # The covariance is about the reference axes: the error there is e o conj(truth).
        frame_errors = to_rotation_vector(multiply(quaternions, conjugate(truth)))
        values, reasons = nees(frame_errors, covariances)
        nees_statistics.add(values, reasons)
    return angles, values


# --- summaries ----------------------------------------------------------------------------

#: What a summary groups runs by.
GROUP_FIELDS = ('estimator', 'grade', 'motion', 'duration_s')
#: The metrics a summary describes.
SUMMARY_METRICS = ('rms_rad', 'max_rad', 'final_rad', 'drift_rad_per_s', 'tilt_rms_rad',
                   'yaw_rms_rad', 'nees_mean')


class CampaignSummary:
    """
    Partial results of a campaign, merged in any grouping and order.

    It holds each completed run's scalars and checkpoints by key (a few kB per run, nothing
    per tick). :meth:`merge` is a union: associative, commutative, and a run counted twice (a
    retried task reported twice) counts once; the statistics are computed in key order, so
    they are bit-identical however the partial results were reduced.
    """

    def __init__(self, results: Iterable[RunResult] = ()) -> None:
        """
        Start from some results (failed ones are left out).

        :param results: run results.
        """
        self.runs: Dict[str, RunResult] = {}
        for result in results:
            if result.ok:
                self.runs[result.key] = result

    def merge(self, other: 'CampaignSummary') -> 'CampaignSummary':
        """
        Return the summary of both; neither is changed.

        :param other: the other partial summary.
        """
        merged = CampaignSummary()
        merged.runs = {**self.runs, **other.runs}
        return merged

    def groups(self) -> Dict[Tuple[Any, ...], List[RunResult]]:
        """Return the runs of each group of :data:`GROUP_FIELDS`, in key order."""
        grouped: Dict[Tuple[Any, ...], List[RunResult]] = {}
        for key in sorted(self.runs):
            result = self.runs[key]
            grouped.setdefault(tuple(result.row[f] for f in GROUP_FIELDS), []).append(result)
        return dict(sorted(grouped.items(), key=lambda item: tuple(map(str, item[0]))))

    def table(self) -> List[Dict[str, Any]]:
        """
        Return one row per group: the runs, and per metric its mean, interval, std, percentiles.

        The interval is that of the mean; the percentiles :data:`PERCENTILES`; NaN where no
        run of the group has the metric.
        """
        from scipy.stats import t as student_t

        rows = []
        for group, results in self.groups().items():
            row: Dict[str, Any] = dict(zip(GROUP_FIELDS, group))
            row['runs'] = len(results)
            for metric in SUMMARY_METRICS:
                values = numpy.array([r.row[metric] for r in results], dtype=float)
                values = values[numpy.isfinite(values)]
                described = describe(values, student_t)
                row.update({f'{metric}_{name}': value for name, value in described.items()})
            rows.append(row)
        return rows

    def bands(self, group: Tuple[Any, ...]) -> Dict[str, Array]:
        """
        Return the checkpoint times, the error-angle percentiles and the mean NEES of a group.

        :param group: a key of :meth:`groups`.
        :returns: ``times``, ``p5``/``p50``/``p95`` (rad), ``nees_mean`` and ``nees_runs``
            (the runs with a NEES at each checkpoint).
        """
        results = self.groups()[group]
        angles = numpy.array([r.checkpoint_angles for r in results], dtype=float)
        values = numpy.array([r.checkpoint_nees for r in results], dtype=float)
        bands = {'times': numpy.array(results[0].checkpoint_times)}
        with numpy.errstate(all='ignore'):
            for level in PERCENTILES:
                bands[f'p{level:g}'] = numpy.nanpercentile(angles, level, axis=0)
            counts = numpy.isfinite(values).sum(axis=0)
            bands['nees_runs'] = counts
            bands['nees_mean'] = numpy.where(counts > 0, numpy.nansum(values, axis=0)
                                             / numpy.maximum(counts, 1), numpy.nan)
        return bands


def describe(values: Array, student_t: Any) -> Dict[str, float]:
    """
    Return mean, the bounds of its two-sided confidence interval, std and percentiles.

    The interval is Student's t with n - 1 degrees of freedom at :data:`MEAN_CONFIDENCE`
    (NaN bounds with fewer than two values).

    :param values: finite values.
    :param student_t: ``scipy.stats.t``.
    """
    count = len(values)
    nan = math.nan
    if count == 0:
        return {'mean': nan, 'ci_low': nan, 'ci_high': nan, 'std': nan,
                **{f'p{level:g}': nan for level in PERCENTILES}}
    mean = float(numpy.mean(values))
    std = float(numpy.std(values, ddof=1)) if count > 1 else nan
    half = (float(student_t.ppf(0.5 + 0.5 * MEAN_CONFIDENCE, count - 1)) * std / math.sqrt(count)
            if count > 1 else nan)
    result = {'mean': mean, 'ci_low': mean - half, 'ci_high': mean + half, 'std': std}
    result.update({f'p{level:g}': float(numpy.percentile(values, level))
                   for level in PERCENTILES})
    return result


def nees_mean_bounds(runs: int, confidence: float = NEES_CONFIDENCE) -> Tuple[float, float]:
    """
    Return the two-sided bounds of the mean NEES over ``runs`` independent consistent runs.

    ``runs`` times the mean of chi-square(3) values is chi-square(3 runs).

    :param runs: the number of runs averaged, >= 1.
    :param confidence: the probability inside the bounds.
    """
    from ..scoring.consistency import chi_square_interval

    low, high = chi_square_interval(NEES_DOF * runs, confidence)
    return low / runs, high / runs
