"""The ``quat_ref`` command: one entry point, one module per subcommand."""

import argparse
import importlib
import pkgutil
import sys
from typing import List, Optional

from .. import __version__
from ..core.errors import ParameterError


def subcommand_modules() -> list:
    """
    Return the subcommand modules of this package, by name.

    A subcommand is a module here with ``register(subparsers)``, which adds its parser and sets
    a ``handler(args) -> int`` default; a new subcommand needs only its own module.
    """
    modules = []
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda info: info.name):
        if info.name.startswith('_'):
            continue  # __main__ runs the command when imported
        module = importlib.import_module(f'{__name__}.{info.name}')
        if hasattr(module, 'register'):
            modules.append(module)
    return modules


class CommandError(Exception):
    """A subcommand cannot do what was asked; the message says why and what to do."""


def build_parser() -> argparse.ArgumentParser:
    """Return the parser of ``quat_ref`` and all its subcommands."""
    parser = argparse.ArgumentParser(
        prog='quat_ref',
        description='Exact analytic reference models of rigid-body rotation: increments, '
                    'bags, evaluation and algorithm benchmarks.',
        epilog='Run "quat_ref COMMAND --help" for the options of one command.')
    parser.add_argument('--version', action='version', version=f'%(prog)s {__version__}')
    subparsers = parser.add_subparsers(title='commands', dest='command', metavar='COMMAND')
    subparsers.required = True
    for module in subcommand_modules():
        module.register(subparsers)
    return parser


def main(argv: Optional[List[str]] = None) -> int:
    """
    Run ``quat_ref``; return the exit status.

    :param argv: the arguments after the program name (default: ``sys.argv[1:]``).
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.handler(args) or 0)
    except (ParameterError, CommandError) as error:
        print(f'quat_ref {args.command}: error: {error}', file=sys.stderr)
        return 2
    except BrokenPipeError:
        # e.g. "quat_ref increments ... | head": the reader left, which is not an error.
        sys.stderr.close()
        return 0
    except KeyboardInterrupt:
        print(f'quat_ref {args.command}: interrupted', file=sys.stderr)
        return 130
