"""Shared by the subcommands: model options, configuration, progress."""

import argparse
import sys
import time
from typing import Any, Dict, IO, List, Optional

from . import CommandError
from ..core.models import model_parameter_names, MODELS
from ..parameters import GyroConfig, ignored_parameters, read_params_file, resolve, SPECS


def model_option_names() -> list:
    """Return every model parameter name, over all models, in table order."""
    names = {name for model in MODELS for name in model_parameter_names(model)}
    return [spec.name for spec in SPECS.values() if spec.name in names]


def add_config_options(parser: argparse.ArgumentParser, dt_required: bool = False) -> None:
    """
    Add ``--params``, ``--node-name``, ``--model``, each model parameter and ``--dt``.

    Command-line values override the params file, which overrides the defaults.

    :param parser: the subcommand's parser.
    :param dt_required: True where ``--dt`` must be given unless the params file sets it.
    """
    group = parser.add_argument_group(
        'model', 'The rotation. Values override the params file, which overrides the defaults.')
    group.add_argument('--params', metavar='FILE.yaml',
                       help='ROS 2 params file, as the node reads it (--params-file)')
    group.add_argument('--node-name', default='virtual_gyro', metavar='NAME',
                       help='node whose section of the params file to read (default: '
                            '%(default)s)')
    group.add_argument('--model', choices=sorted(MODELS),
                       help=f'reference model (default: {SPECS["model"].default})')
    for name in model_option_names():
        spec = SPECS[name]
        group.add_argument(f'--{name.replace("_", "-")}', dest=name, type=float, metavar='X',
                           help=f'{spec.description} (in [{spec.minimum!r}, {spec.maximum!r}]; '
                                f'default: {spec.default!r})')
    hint = (' (required unless the params file sets dt)' if dt_required
            else f' (default: {SPECS["dt"].default!r})')
    group.add_argument('--dt', type=float, metavar='S',
                       help=f'tick length, s, rounded to integer ns{hint}')


def load_config(args: argparse.Namespace, extra: Optional[Dict[str, Any]] = None,
                dt_required: bool = False) -> GyroConfig:
    """
    Merge defaults, the params file and command-line values, and validate them.

    :param args: parsed arguments with the options of :func:`add_config_options`.
    :param extra: further command-line values (e.g. gravity), None entries ignored.
    :param dt_required: raise if neither the params file nor ``--dt`` sets dt.
    """
    values: Dict[str, Any] = {}
    notes: List[str] = []
    if args.params:
        # As the node does: names it does not declare are ignored, with a note that catches
        # typos; rclpy's own parameters (use_sim_time, qos_overrides...) change nothing here.
        section = read_params_file(args.params, args.node_name)
        notes += [note for note in [section.note()] if note]
        values.update(section.values)
    for name in ['model', 'dt'] + model_option_names():
        if getattr(args, name, None) is not None:
            values[name] = getattr(args, name)
    for name, value in (extra or {}).items():
        if value is not None:
            values[name] = value
    if dt_required and 'dt' not in values:
        raise CommandError('give the tick length with --dt S (or set dt in --params FILE)')
    config = resolve({name: value for name, value in values.items() if name in SPECS})
    ignored = ignored_parameters(values, config.model_name, SPECS)
    if ignored:
        notes.append('ignoring ' + '; '.join(ignored))
    for note in notes:
        print(f'quat_ref: note: {note}', file=sys.stderr)
    return config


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
