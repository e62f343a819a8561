"""Shared by the subcommands: options, configuration, outputs, time span, progress, campaigns."""

import argparse
import os
import re
import sys
import time
from typing import Any, Dict, IO, List, Optional, Tuple, TYPE_CHECKING

from . import CommandError
from ..core.algebra.timebase import ns_to_seconds
from ..core.errors import quoted
from ..core.motion.models import model_parameter_names, MODELS
from ..parameters import (ERROR_PARAMETERS, FAULT_PARAMETERS, FRONT_END_PARAMETERS, GyroConfig,
                          ignored_parameters, NAVIGATION_PARAMETERS, read_params_file, read_yaml,
                          resolve, SPECS, TIMING_PARAMETERS, VIBRATION_PARAMETERS)

if TYPE_CHECKING:  # the campaign's modules are imported by the commands that read one
    from ..core.campaign.runs import Campaign

#: The sensor-error terms: every error row but the model's name and the seed.
#: The most ticks a command computes and holds at once (the curves of quat_ref plot, the errors
#: of quat_ref allan, about 60 bytes a tick): a few seconds of work; more are refused.
MAX_TICKS = 10_000_000
#: Largest campaign file read, bytes.
MAX_CAMPAIGN_BYTES = 1 << 20
ERROR_TERMS = tuple(spec for spec in ERROR_PARAMETERS
                    if spec.name not in ('error_model', 'error_seed'))


class NewOutput:
    """
    The argparse type of every output option: a path to create, refused when it exists.

    quat_ref never replaces a file or folder: an output option naming an existing path
    (``--out``, ``--report``, ``--plot`` ...) is a usage error (exit status 2) before anything
    runs, so nothing is written, and the message names the path and the way on. The one
    exception is ``quat_ref montecarlo --out``, a results folder it resumes by design.
    """

    def __init__(self, option: str) -> None:
        """
        Refuse existing paths given to ``option``.

        :param option: the option's name, e.g. ``--report``, for the message.
        """
        self.option = option
        #: argparse names the type in "invalid ... value" errors by this.
        self.__name__ = 'output path'

    def __call__(self, text: str) -> str:
        """
        Return ``text`` if nothing exists there.

        :param text: the path given.
        :raises argparse.ArgumentTypeError: if it exists (a file, a folder or a link).
        """
        if os.path.lexists(text):
            raise argparse.ArgumentTypeError(
                f'{quoted(text)} exists already; quat_ref never overwrites: choose another '
                f'{self.option} or delete it')
        return text


def add_output_option(parser: Any, option: str, **options: Any) -> argparse.Action:
    """
    Add an output option that follows :class:`NewOutput`'s rule; return its action.

    :param parser: the parser or argument group.
    :param option: the option, e.g. ``--plot``.
    :param options: passed to ``add_argument`` (metavar, help, required ...).
    """
    return parser.add_argument(option, type=NewOutput(option), **options)


def model_option_names() -> list:
    """Return every model parameter name, over all models, in table order."""
    names = {name for model in MODELS for name in model_parameter_names(model)}
    return [spec.name for spec in SPECS.values() if spec.name in names]


def add_params_file_options(group: Any) -> None:
    """
    Add ``--params`` and ``--node-name``: the params file and the node whose section to read.

    :param group: the parser or argument group.
    """
    group.add_argument('--params', metavar='FILE.yaml',
                       help='ROS 2 params file, as the node reads it (--params-file)')
    group.add_argument('--node-name', default='virtual_gyro', metavar='NAME',
                       help='node whose section of the params file to read (default: '
                            '%(default)s)')


def add_config_options(parser: argparse.ArgumentParser) -> None:
    """
    Add ``--params``, ``--node-name``, ``--model``, each model parameter and ``--dt``.

    Command-line values override the params file, which overrides the defaults.

    :param parser: the subcommand's parser.
    """
    group = parser.add_argument_group(
        'model', 'The rotation. Values override the params file, which overrides the defaults.')
    add_params_file_options(group)
    group.add_argument('--model', choices=sorted(MODELS),
                       help=f'reference model (default: {SPECS["model"].default})')
    for name in model_option_names():
        spec = SPECS[name]
        group.add_argument(f'--{name.replace("_", "-")}', dest=name, type=float, metavar='X',
                           help=f'{spec.description} (in [{spec.minimum!r}, {spec.maximum!r}]; '
                                f'default: {spec.default!r})')
    group.add_argument('--dt', type=float, metavar='S',
                       help='tick length, s, rounded to integer ns (default: '
                            f'{SPECS["dt"].default!r})')


def option_name(parameter: str) -> str:
    """
    Return the option of a parameter: ``gyro.noise_density`` is ``--gyro-noise-density``.

    :param parameter: the parameter's name.
    """
    return '--' + parameter.replace('.', '-').replace('_', '-')


def term_argument(text: str) -> object:
    """
    Return a term option's value: a number, numbers separated by commas, or a word.

    ``2e-5`` is a number, ``1e-5,2e-5,3e-5`` (brackets allowed) a list, ``delta`` a word; the
    error model then checks the value and its shape with the parameter's name.

    :param text: the option's text.
    """
    parts = [part.strip() for part in text.strip().strip('[]').split(',')]
    try:
        numbers = [float(part) for part in parts]
    except ValueError:
        if len(parts) == 1:
            return parts[0]
        raise argparse.ArgumentTypeError(f'{quoted(text)} is not a number or a list of numbers '
                                         'separated by commas') from None
    return numbers[0] if len(numbers) == 1 and '[' not in text else numbers


def add_error_options(parser: argparse.ArgumentParser) -> None:
    """
    Add ``--error-model``, ``--error-seed`` and an option per sensor-error term.

    They set the parameters of the same names (``--gyro-noise-density`` is
    ``gyro.noise_density``) and override the params file.

    :param parser: the subcommand's parser.
    """
    group = parser.add_argument_group(
        'sensor errors', "Errors on top of the exact truth, as the node's error_model, "
        'error_seed, gyro.*, accel.* and mag.* parameters (docs/sensor_errors.md). Values '
        'override the params file. A term is a number (every axis), X,Y,Z, 9 numbers row by '
        'row for a matrix, or a word for quantization.')
    for name in ('error_model', 'error_seed'):
        spec = SPECS[name]
        group.add_argument(option_name(name), dest=name, metavar='NAME' if spec.choices else 'N',
                           type=None if spec.choices else int, choices=spec.choices or None,
                           help=f'{spec.description} (default: {spec.default!r})')
    for spec in ERROR_TERMS:
        group.add_argument(option_name(spec.name), dest=spec.name, type=term_argument,
                           metavar='X[,Y,Z]', help=spec.description)
    # So that "--gyro-bias -1e-3,2e-3,0" reads the list as the value: argparse before Python
    # 3.13 takes only plain negative numbers (-3, -0.5) for values, anything else starting
    # with "-" for an option. This is the rule Python 3.13 adopted.
    parser._negative_number_matcher = re.compile(r'^-\.?\d')


def timing_argument(text: str) -> object:
    """
    Return a timing option's value: true or false, an integer, a number, or a word.

    The timing then checks the value and its range with the parameter's name.

    :param text: the option's text.
    """
    if text in ('true', 'false'):
        return text == 'true'
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def add_timing_options(parser: argparse.ArgumentParser) -> None:
    """
    Add an option per sensor-timing row, and ``--fault`` (repeatable) and ``--faults-seed``.

    ``--timing-jitter-ns`` sets ``timing.jitter_ns``; each ``--fault`` adds a string to
    ``faults.schedule``.

    :param parser: the subcommand's parser.
    """
    group = parser.add_argument_group(
        'sensor timing and faults', "The sensor's clock, the driver's stamps and delivery, "
        "and faults, as the node's timing.* and faults.* parameters (docs/timing.md). Values "
        'override the params file.')
    for spec in TIMING_PARAMETERS:
        group.add_argument(option_name(spec.name), dest=spec.name, type=timing_argument,
                           choices=spec.choices or None,
                           metavar='NAME' if spec.choices else 'X', help=spec.description)
    schedule, seed = FAULT_PARAMETERS
    group.add_argument('--fault', dest=schedule.name, action='append', metavar='TEXT',
                       help=f'one fault; repeat for more. {schedule.description}')
    group.add_argument(option_name(seed.name), dest=seed.name, type=int, metavar='N',
                       help=f'{seed.description} (default: {seed.default!r})')


def front_end_argument(text: str) -> object:
    """
    Return a front-end option's value: an integer, a number, a list of numbers, or a word.

    The front end then checks the value and its range with the parameter's name.

    :param text: the option's text.
    """
    if ',' in text or '[' in text:
        return term_argument(text)
    return timing_argument(text)


def add_front_end_options(parser: argparse.ArgumentParser) -> None:
    """
    Add an option per front-end row: ``--front-end-gyro-bandwidth-hz`` sets that row.

    :param parser: the subcommand's parser.
    """
    group = parser.add_argument_group(
        'sensor front end', "Each sensor's band-limited front end, as the node's front_end.* "
        'parameters (docs/front_end.md); it needs a sensor-error model (custom with no terms: '
        'the exact filtered values). Values override the params file.')
    for spec in FRONT_END_PARAMETERS:
        group.add_argument(option_name(spec.name), dest=spec.name, type=front_end_argument,
                           metavar='X', help=spec.description)


def load_config(args: argparse.Namespace,
                extra: Optional[Dict[str, Any]] = None) -> GyroConfig:
    """
    Merge defaults, the params file and command-line values, and validate them.

    :param args: parsed arguments with the options of :func:`add_config_options`.
    :param extra: further command-line values (e.g. gravity), None entries ignored.
    """
    return load_configured(args, extra)[0]


def load_configured(args: argparse.Namespace, extra: Optional[Dict[str, Any]] = None
                    ) -> Tuple[GyroConfig, Dict[str, Any]]:
    """
    Return what :func:`load_config` returns, and the values the params file or options set.

    The values, by name, tell a value that was asked for from a default, e.g. gravity: a
    params file that sets it asks for the specific force as ``--gravity`` does; they are also
    what a campaign's motion is made of (``quat_ref bench --filters``).

    :param args: parsed arguments with the options of :func:`add_config_options`.
    :param extra: further command-line values (e.g. gravity), None entries ignored.
    """
    values: Dict[str, Any] = {}
    notes: List[str] = []
    if args.params:
        # As the node does: names it does not declare are ignored, with a note that catches
        # typos; rclpy's own parameters (use_sim_time, qos_overrides...) change nothing here.
        section = read_params_file(args.params, args.node_name)
        notes += [note for note in [section.note()] if note]
        values.update(section.values)
    options = ['model', 'dt'] + model_option_names() + [
        spec.name for spec in
        ERROR_PARAMETERS + TIMING_PARAMETERS + FAULT_PARAMETERS + FRONT_END_PARAMETERS]
    for name in options:
        if getattr(args, name, None) is not None:
            values[name] = getattr(args, name)
    for name, value in (extra or {}).items():
        if value is not None:
            values[name] = value
    declared = {name: value for name, value in values.items() if name in SPECS}
    config = resolve(declared)
    ignored = ignored_parameters(values, config.model_name, SPECS)
    if ignored:
        notes.append('ignoring ' + '; '.join(ignored))
    for note in notes:
        print(f'quat_ref: note: {note}', file=sys.stderr)
    return config, declared


def configured_ticks(config: GyroConfig, duration: Optional[float], command: str) -> int:
    """
    Return the number of ticks to cover: ``--duration`` if given, else the params file's.

    :param config: the configuration, whose duration came from ``--duration`` or the file.
    :param duration: the ``--duration`` value, or None.
    :param command: the subcommand and an example params file, for the message.
    :raises CommandError: when neither sets a positive duration.
    """
    if config.duration_ticks < 1:
        hint = '' if duration is None else f' (got {quoted(duration)})'
        raise CommandError(f'give the time span with --duration S > 0{hint}, or set duration in '
                           f'the params file, e.g. quat_ref {command}')
    return config.duration_ticks


def model_title(config: GyroConfig) -> str:
    """
    Return ``'model (p1 = v1, ...), dt = h s'`` for figure titles and reports.

    :param config: the configuration.
    """
    parameters = ', '.join(f'{name} = {value:g}' for name, value in
                           config.model_parameters.items())
    return f'{config.model_name} ({parameters}), dt = {ns_to_seconds(config.dt_ns):g} s'


class Progress:
    """A one-line progress report on stderr, shown only on a terminal and for long work."""

    def __init__(self, total: int, label: str, stream: Optional[IO[str]] = None,
                 min_seconds: float = 1.0) -> None:
        """
        Start counting.

        :param total: the amount of work, in any unit.
        :param label: what is being done.
        :param stream: where to write (default: the current ``sys.stderr``).
        :param min_seconds: show nothing for work that ends sooner.
        """
        self.total = max(total, 1)
        self.label = label
        # Looked up now, not at import: tests and callers may have replaced sys.stderr.
        self.stream = sys.stderr if stream is None else stream
        self.min_seconds = min_seconds
        self.enabled = self.stream.isatty()
        self.start = time.monotonic()
        self.last = 0.0
        self.shown = False

    def update(self, done: int) -> None:
        """
        Report ``done`` units finished.

        :param done: the units finished so far.
        """
        now = time.monotonic()
        if not self.enabled or now - self.start < self.min_seconds or now - self.last < 0.2:
            return
        self.last = now
        self.shown = True
        fraction = done / self.total
        eta = (now - self.start) * (1.0 - fraction) / max(fraction, 1e-9)
        self.stream.write(f'\r{self.label}: {100.0 * fraction:5.1f} % ({done}/{self.total}), '
                          f'{eta:.0f} s left ')
        self.stream.flush()

    def close(self) -> None:
        """End the line, if one was shown."""
        if self.shown:
            self.stream.write('\n')
            self.stream.flush()


# --- campaigns: quat_ref montecarlo runs them, quat_ref leaderboard ranks their results.

def load_campaign(path: str) -> 'Campaign':
    """
    Read and validate a campaign file; nothing runs when an entry is wrong.

    :param path: the YAML file.
    :raises CampaignError: naming the file (and the line of a YAML error or a key given
        twice) or the entry.
    """
    from ..core.campaign.campaign_file import parse_campaign
    from ..core.campaign.runs import CampaignError

    document = read_yaml(path, 'campaign file', CampaignError, MAX_CAMPAIGN_BYTES, rcl=False)
    return parse_campaign(document, os.path.dirname(os.path.abspath(path)),
                          lambda params, node: read_params_file(params, node).values, resolve,
                          [row.name for row in NAVIGATION_PARAMETERS + VIBRATION_PARAMETERS])


def default_results_folder(campaign: str) -> str:
    """
    Return the results folder of a campaign without ``--out``: its name, plus ``_results``.

    :param campaign: the campaign file.
    """
    return os.path.splitext(os.path.basename(campaign))[0] + '_results'
