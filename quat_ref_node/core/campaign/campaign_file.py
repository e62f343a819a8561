"""
The campaign file: its entries checked and expanded into runs, nothing run on an error.

Every entry is validated before anything runs (docs/montecarlo.md); a bad one is a
:class:`~.runs.CampaignError` naming it (``motions[2].dt``) and what is allowed.
"""

from dataclasses import replace
import importlib
import json
import math
import os
import sys
from typing import Any, Callable, Dict, List, Mapping, Sequence, Tuple, TYPE_CHECKING

import numpy
from numpy.typing import NDArray

from .runs import (BUILTIN_ESTIMATORS, Campaign, CampaignError, CampaignGrade, CampaignMotion,
                   CampaignTiming, DEFAULT_CHECKPOINTS, EstimatorError, EstimatorSpec,
                   LIBRARY_ESTIMATORS, RunGrid)
from ..errors import ExtraError, import_extra, ParameterError, quoted
from ..estimators import library_adapters
from ..imu.timing_presets import TIMING_FIELDS, TIMING_PRESETS
from ..motion.ticks import DEFAULT_BLOCK

if TYPE_CHECKING:  # the clock's draws need scipy: loaded only with a timing
    from ..imu.clock import SensorClock
    from ..imu.front_end_output import FrontEnds

Array = NDArray[numpy.float64]

#: Top-level keys of a campaign file.
CAMPAIGN_KEYS = ('motions', 'errors', 'seeds', 'durations', 'estimators', 'timings',
                 'block_size', 'checkpoints')
#: The motion parameters a campaign takes (from a params file or inline): the rotation, the
#: tick and gravity; the others are the node's (QoS, frames...) and change nothing here.
MOTION_KEYS_EXTRA = ('name', 'params_file', 'node_name')
#: Largest campaign, in runs: a typo in a seed range should not queue a billion runs.
MAX_RUNS = 10_000_000
#: Longest run, s (about 32 years): its last stamp, about duration x 1e9 ns, fits int64 at
#: any tick.
MAX_DURATION_S = 1.0e9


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
                  motion_names: Sequence[str] = ()) -> List[CampaignMotion]:
    """
    Return each motion's name, parameter values and tick, checked.

    :param entries: the ``motions`` list of the campaign file.
    :param base_dir: the folder relative params files are found in.
    :param read_params: ``(path, node_name) -> values`` of a params file.
    :param check: validates a full set of values (raises ParameterError) and returns their
        configuration, which has ``dt_ns``: ``resolve``.
    :param motion_names: the parameters of the motion around the model, the navigation-grade
        motion's (Earth rate, translation, lever arm, mounting, magnetometer) and the angular
        vibration's, taken from params files and entries as the model's are.
    :raises CampaignError: naming the entry.
    """
    if not isinstance(entries, list) or not entries:
        raise _entry('motions', entries, 'a non-empty list of motions (params_file: or model '
                     'options such as model: coning, alpha:, omega:, dt:)')
    known = tuple(sorted(set(_motion_parameter_names()) | set(motion_names)))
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
            config = check(values)
        except ParameterError as error:
            raise _entry(f'{where}.{error.name}', error.value, error.allowed) from None
        default = (os.path.splitext(os.path.basename(entry['params_file']))[0]
                   if 'params_file' in entry else str(values.get('model', 'motion')))
        motions.append(CampaignMotion(name=_name(f'{where}.name', entry.get('name', default)),
                                      values=tuple(sorted(values.items())),
                                      dt_ns=config.dt_ns))
    _unique('motions', [motion.name for motion in motions])
    return motions


#: The keys of an ``errors:`` entry.
GRADE_KEYS = ('name', 'error_model', 'gyro', 'accel', 'temperature', 'front_end')


def parse_errors(entries: Any, motions: Sequence[CampaignMotion] = ()) -> List[CampaignGrade]:
    """
    Return the error grades: each one's name, error model (seed 0) and front ends.

    An entry is a preset's name (``tactical``), ``none``, or a mapping with ``error_model``
    (a preset to start from, or ``custom``), ``gyro:`` and ``accel:`` terms, ``temperature:``
    (the fields of the ``temperature.*`` rows, ``preset`` among them), ``front_end:`` (``gyro:``
    and ``accel:``, each the fields of the ``front_end.<sensor>.*`` rows) and a ``name``.

    :param entries: the ``errors`` list of the campaign file.
    :param motions: the campaign's motions: a front end is checked at each one's tick (its
        internal rate must be a whole multiple of the output rate).
    :raises CampaignError: naming the entry (``errors[1].front_end.gyro.bandwidth_hz``).
    """
    from ..imu.presets import error_model_spec, temperature_of
    from ..imu.sensor_specs import ERROR_MODELS

    if not isinstance(entries, list) or not entries:
        raise _entry('errors', entries, 'a non-empty list of error grades: ' + ', '.join(
            ERROR_MODELS) + ', or mappings with error_model:, gyro:, accel:, temperature:, '
            'front_end:')
    grades = []
    for index, raw in enumerate(entries):
        where = f'errors[{index}]'
        entry = {'error_model': raw} if isinstance(raw, str) else dict(_mapping(where, raw))
        for key in entry:
            if key not in GRADE_KEYS:
                raise _entry(f'{where}.{key}', entry[key], 'one of ' + ', '.join(GRADE_KEYS))
        model = entry.get('error_model', 'custom')
        if model not in ERROR_MODELS:
            raise _entry(f'{where}.error_model', model, 'one of ' + ', '.join(ERROR_MODELS))
        terms = {}
        for sensor in ('gyro', 'accel'):
            if sensor in entry:
                terms[sensor] = dict(_mapping(f'{where}.{sensor}', entry[sensor]))
        given = (_mapping(f'{where}.temperature', entry['temperature'])
                 if 'temperature' in entry else None)
        try:
            spec = error_model_spec(model, 0, terms.get('gyro'), terms.get('accel'),
                                    temperature=None if given is None else temperature_of(given))
        except ParameterError as error:
            raise _entry(f'{where}.{error.name}', error.value, error.allowed) from None
        front_end = ''
        if 'front_end' in entry:
            front_end = json.dumps(_front_ends(f'{where}.front_end', entry['front_end'], model,
                                               motions).description(), sort_keys=True)
        name = _name(f'{where}.name', entry.get('name', model))
        grades.append(CampaignGrade(name, json.dumps(spec.as_dict(), sort_keys=True),
                                    front_end))
    _unique('errors', [grade.name for grade in grades])
    return grades


def _front_ends(where: str, value: Any, model: str, motions: Sequence[CampaignMotion]
                ) -> 'FrontEnds':
    """
    Return a grade's front ends, checked by the front end itself at every motion's tick.

    :param where: the entry, ``errors[1].front_end``.
    :param value: ``{gyro: {output:, analog:, bandwidth_hz:, ...}, accel: {...}}``.
    :param model: the grade's ``error_model``: a front end needs one (its output is what the
        errors act on), as the ``front_end.*`` rows do.
    :param motions: the campaign's motions.
    :raises CampaignError: naming ``<where>.<sensor>.<field>`` and the allowed range.
    """
    from ..imu.front_end_output import FrontEnds

    if not isinstance(value, Mapping) or not value:
        raise _entry(where, value, "a mapping with gyro: and/or accel:, each the sensor's "
                     'front-end fields (output:, analog:, bandwidth_hz:, ...)')
    if model == 'none':
        raise _entry(where, dict(value), 'unset with error_model none: the errors act on '
                     "the front end's output; give error_model custom (no terms: the exact "
                     'filtered values) or a preset')
    try:
        front_ends = FrontEnds.from_description(value)
    except ParameterError as error:
        raise _entry(f'{where}.{error.name}', error.value, error.allowed) from None
    for motion in motions:
        try:
            front_ends.check(motion.dt_ns)
        except ParameterError as error:
            raise _entry(f'{where}.{error.name}', error.value, error.allowed + (
                f' (motion {motion.name})' if len(motions) > 1 else '')) from None
    return front_ends


def parse_timings(entries: Any, motions: Sequence[CampaignMotion], seeds: Sequence[int]
                  ) -> List[CampaignTiming]:
    """
    Return the sensor timings: preset names, or ``{name:, preset:, <field>: value, ...}``.

    Each is checked at every motion's tick (a field's range may depend on it, ``jitter_ns``
    on dt), and with jitter at every seed (sample 0 must not be taken before model time 0).
    Its seed is each run's own, so ``seed`` is not a field here.

    :param entries: the ``timings`` list of the campaign file.
    :param motions: the campaign's motions.
    :param seeds: the campaign's seeds.
    :raises CampaignError: naming the entry (``timings[1].jitter_ns``) and the allowed range.
    """
    presets = ', '.join(TIMING_PRESETS)
    keys = ('name', 'preset', *TIMING_FIELDS)
    if not isinstance(entries, list) or not entries:
        raise _entry('timings', entries, 'a non-empty list of sensor timings: a preset '
                     f'({presets}) or a mapping with name:, preset: and timing fields such as '
                     'frequency_error_ppm:, jitter_ns:, drop_probability:')
    timings = []
    for index, raw in enumerate(entries):
        where = f'timings[{index}]'
        entry = {'preset': raw} if isinstance(raw, str) else dict(_mapping(where, raw))
        for key in entry:
            if key == 'seed':
                raise _entry(f'{where}.seed', entry[key], "no seed: each run's timing draws "
                             'take its seed (seeds:)')
            if key not in keys:
                raise _entry(f'{where}.{key}', entry[key], 'one of ' + ', '.join(keys))
        preset = entry.get('preset', 'ideal')
        if preset not in TIMING_PRESETS:
            raise _entry(f'{where}.preset', preset, 'one of ' + presets)
        timing = CampaignTiming(name=_name(f'{where}.name', entry.get('name', preset)),
                                preset=preset, fields=tuple(sorted(
                                    (key, value) for key, value in entry.items()
                                    if key in TIMING_FIELDS)))
        for motion in motions:
            try:
                checked = timing.at(motion.dt_ns, seeds[0], where)
            except ParameterError as error:
                raise _entry(error.name, error.value, error.allowed + (
                    f' (motion {motion.name})' if len(motions) > 1 else '')) from None
            if checked is not None and checked.stamps.time_offset_ns < 0:
                raise _entry(f'{where}.time_offset_ns', checked.stamps.time_offset_ns,
                             'an integer in [0, 2**60] in a campaign: each estimate is scored '
                             'against the truth at its stamp, and the truth starts at model '
                             'time 0')
            if checked is not None and checked.clock.jitter_ns > 0:
                _check_first_instants(where, checked.clock, seeds)
        timings.append(timing)
    _unique('timings', [timing.name for timing in timings])
    return timings


def _check_first_instants(where: str, clock: 'SensorClock', seeds: Sequence[int]) -> None:
    """
    Refuse a jittered clock that takes some seed's sample 0 before model time 0.

    :param where: the entry, ``timings[1]``.
    :param clock: its clock, at one seed.
    :param seeds: the campaign's seeds (about 55 us each).
    :raises CampaignError: naming ``offset_ns`` and the least offset that every seed allows.
    """
    earliest, seed = min((replace(clock, seed=seed).initial_state().last_instant_ns, seed)
                         for seed in seeds)
    if earliest < 0:
        raise _entry(f'{where}.offset_ns', clock.offset_ns,
                     f'at least {clock.offset_ns - earliest} ns: with jitter_ns '
                     f'{clock.jitter_ns:g} seed {seed} takes sample 0 {-earliest} ns before '
                     'model time 0, where a run starts')


def parse_seeds(value: Any) -> Sequence[int]:
    """
    Return the seeds: ``{first: A, count: N}`` (A .. A+N-1, a range), or a list of seeds.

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
        return range(first, first + count)
    else:
        raise _entry('seeds', value, allowed)
    for index, seed in enumerate(seeds):
        if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= MAX_SEED:
            raise _entry(f'seeds[{index}]', seed, allowed)
    if len(set(seeds)) != len(seeds):
        raise _entry('seeds', value, 'seeds that are all different')
    return tuple(seeds)


def parse_durations(value: Any) -> List[float]:
    """
    Return the durations, s: a number or a list of positive numbers, each listed once.

    :param value: the ``durations`` entry of the campaign file.
    :raises CampaignError: naming the entry.
    """
    values = value if isinstance(value, list) else [value]
    if not values:
        raise _entry('durations', value, 'a positive number of seconds, or a list of them')
    for index, duration in enumerate(values):
        if (isinstance(duration, bool) or not isinstance(duration, (int, float))
                or not math.isfinite(duration) or not 0.0 < duration <= MAX_DURATION_S):
            raise _entry(f'durations[{index}]', duration, 'a positive number of seconds, at '
                         f'most {MAX_DURATION_S:g}')
        if float(duration) in values[:index]:
            # Its runs would have the keys of the earlier one's: computed twice, reported once.
            raise _entry(f'durations[{index}]', duration, 'a duration listed once (it equals '
                         f'durations[{values.index(duration)}])')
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
        raise EstimatorError(f'cannot import {quoted(module_name)} of {quoted(entry_point)}: '
                             f'{type(error).__name__}: {error}') from None
    factory = getattr(module, function_name, None)
    if not callable(factory):
        raise EstimatorError(f'{quoted(module_name)} has no function {quoted(function_name)}')
    return factory


def library_estimator(where: str, name: str) -> EstimatorSpec:
    """
    Return a library's filter as the user's factory it is; its library must be installed.

    :param where: the entry, for the message.
    :param name: a key of :data:`~..estimators.library_adapters.ADAPTERS`.
    :raises CampaignError: if the library cannot be imported (the message says how to get it).
    """
    module = library_adapters.ADAPTERS[name][1]
    try:
        import_extra(module, library_adapters.EXTRA, f'the {name} estimator')
    except ExtraError as error:
        raise _entry(where, name, f'an installed library: {error}') from None
    return EstimatorSpec(name=name, entry_point=library_adapters.entry_point(name))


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
            if raw in LIBRARY_ESTIMATORS:
                estimators.append(library_estimator(where, raw))
            else:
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
                   motion_names: Sequence[str] = ()) -> Campaign:
    """
    Validate a whole campaign document; return its runs. Nothing runs on an error.

    :param document: the parsed YAML.
    :param base_dir: the campaign file's folder.
    :param read_params: reads a params file, see :func:`parse_motions`.
    :param check: validates a motion's values, see :func:`parse_motions`.
    :param motion_names: the parameters of the motion around the model, see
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
    motions = parse_motions(document['motions'], base_dir, read_params, check, motion_names)
    grades = parse_errors(document['errors'], motions)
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
    timings = (parse_timings(document['timings'], motions, seeds) if 'timings' in document
               else (None,))
    runs = RunGrid(motions, grades, durations, estimators, seeds, block_size, checkpoints,
                   timings)
    if len(runs) > MAX_RUNS:
        raise _entry('seeds', document['seeds'], f'a campaign of at most {MAX_RUNS} runs (this '
                     f'one has {len(runs)})')
    return Campaign(runs=runs)
