"""The ``quat_ref`` command: one entry point, one module per subcommand."""

import argparse
import importlib
import pkgutil
import sys
import traceback
from typing import List, Optional, Sequence, Tuple

from .. import __version__
from ..core.errors import QuatRefError
from ..parameters.command_line import OneLineErrorParser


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


class CommandError(QuatRefError):
    """A subcommand cannot do what was asked; the message says why and what to do."""


#: The exit statuses every subcommand shares, for the ends of the --help texts.
EXIT_STATUS = ('2 for a usage or input error (the message says what to change), 3 for an '
               'internal error (a bug in quat_ref_node: please report it with the traceback), '
               '130 or 143 when stopped by SIGINT (Ctrl-C) or SIGTERM (files not finished are '
               'removed)')


class SubcommandParser(OneLineErrorParser):
    """
    A subcommand's parser: it refuses the options it does not know with its own name.

    argparse hands a subcommand's unknown options up to the top-level parser, whose error then
    names ``quat_ref`` instead of the subcommand whose options the user was typing.
    """

    def parse_known_args(self, args: Optional[Sequence[str]] = None,
                         namespace: Optional[argparse.Namespace] = None
                         ) -> Tuple[argparse.Namespace, List[str]]:
        """
        Parse the subcommand's arguments; exit 2 naming any it does not know.

        :param args: the arguments after the subcommand's name.
        :param namespace: the namespace to fill (default: a new one).
        """
        namespace, unknown = super().parse_known_args(args, namespace)
        if unknown:
            self.error(f'unrecognized arguments: {" ".join(unknown)}')
        return namespace, unknown


def build_parser() -> argparse.ArgumentParser:
    """Return the parser of ``quat_ref`` and all its subcommands."""
    parser = OneLineErrorParser(
        prog='quat_ref',
        description='Exact analytic reference models of rigid-body rotation: increments, '
                    'bags, evaluation and algorithm benchmarks.',
        epilog='Run "quat_ref COMMAND --help" for the options of one command. Exit status: 0 '
               f'on success, {EXIT_STATUS}; quat_ref evaluate exits 1 only when the error '
               'exceeds its threshold.')
    parser.add_argument('--version', action='version', version=f'%(prog)s {__version__}')
    subparsers = parser.add_subparsers(title='commands', dest='command', metavar='COMMAND',
                                       parser_class=SubcommandParser)
    subparsers.required = True
    for module in subcommand_modules():
        module.register(subparsers)
    return parser


def main(argv: Optional[List[str]] = None) -> int:
    """
    Run ``quat_ref``; return the exit status (see :data:`EXIT_STATUS`).

    :param argv: the arguments after the program name (default: ``sys.argv[1:]``).
    """
    from ..signals import Stopped, StopSignals

    name = 'quat_ref'
    try:
        args = build_parser().parse_args(argv)  # a usage error exits 2 from here
        name = f'quat_ref {args.command}'
        with StopSignals():
            return int(args.handler(args) or 0)
    except QuatRefError as error:  # ParameterError, CommandError, BagError, OutputError...
        print(f'{name}: error: {error}', file=sys.stderr)
        return 2
    except BrokenPipeError:
        # e.g. "quat_ref increments ... | head": the reader left, which is not an error.
        sys.stderr.close()
        return 0
    except Stopped as stop:
        print(f'{name}: {stop}; files not finished were removed', file=sys.stderr)
        return stop.exit_status
    except KeyboardInterrupt:  # Ctrl-C before the handlers were installed
        print(f'{name}: interrupted', file=sys.stderr)
        return 130
    except Exception:
        # Not 1, Python's status for an uncaught exception: that means "threshold exceeded"
        # to a CI gate running quat_ref evaluate.
        traceback.print_exc()
        print(f'{name}: internal error: this is a bug in quat_ref_node {__version__}, please '
              'report it with the command line and the traceback above', file=sys.stderr)
        return 3
