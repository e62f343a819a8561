"""The command lines' parser: an error is one line and a pointer to ``--help``, not the usage."""

import argparse
import re
from typing import NoReturn

from ..core.errors import cut

#: A value in argparse's messages: quoted (``invalid float value: 'x'``) or a bare word
#: (``unrecognized arguments: x``).
VALUE = re.compile(r"'(?:[^'\\]|\\.)*'|[^\s']+")


class OneLineErrorParser(argparse.ArgumentParser):
    """
    An argparse parser whose errors are ``PROG: error: WHAT`` and where to read the options.

    argparse prints the whole usage first: 54 lines for quat_ref increments, above the one
    that says what is wrong. Long values in the message are cut as every message cuts them.
    """

    def error(self, message: str) -> NoReturn:
        """
        Print the error, cut, and the ``--help`` pointer; exit with status 2.

        :param message: what argparse found wrong.
        """
        message = VALUE.sub(lambda match: cut(match.group()), message)
        self.exit(2, f'{self.prog}: error: {message}\n'
                     f'{self.prog}: run "{self.prog} --help" for the options\n')
