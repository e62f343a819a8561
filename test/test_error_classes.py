"""
Every exception class of the package derives from QuatRefError and is listed in core/errors.py.

Each module of the package is imported (the nodes' too: rclpy is installed) and every exception
class it defines is checked, so that a new error class cannot escape the root or the list.
"""

import importlib
import inspect
import pkgutil

import quat_ref_node
from quat_ref_node.core import errors
from quat_ref_node.core.errors import QuatRefError

#: Exceptions that are no errors: a signal's end of a command is a BaseException, as
#: KeyboardInterrupt is, so that ``except Exception`` (and the root) lets it through.
NOT_ERRORS = {'quat_ref_node.signals.Stopped'}


def package_modules() -> list:
    """Return the names of every module of quat_ref_node, the package first; no ``__main__``."""
    walked = pkgutil.walk_packages(quat_ref_node.__path__, quat_ref_node.__name__ + '.')
    return [quat_ref_node.__name__] + sorted(
        info.name for info in walked if not info.name.endswith('.__main__'))  # it runs a command


def exception_classes() -> dict:
    """Return every exception class the package's modules define: qualified name -> class."""
    found = {}
    for name in package_modules():
        module = importlib.import_module(name)
        for _, value in inspect.getmembers(module, inspect.isclass):
            if issubclass(value, BaseException) and value.__module__ == name:
                found[f'{name}.{value.__qualname__}'] = value
    return found


def test_the_walk_finds_the_error_classes_of_every_subsystem():
    """The root, the core's, the campaign's, the formats' and the command's are all found."""
    found = exception_classes()
    for name in ('core.errors.QuatRefError', 'core.errors.ParameterError',
                 'core.campaign.runs.CampaignError', 'core.campaign.runs.EstimatorError',
                 'formats.bag_storage.BagError', 'formats.files.OutputError', 'cli.CommandError',
                 'signals.Stopped'):
        assert f'quat_ref_node.{name}' in found, name


def test_every_exception_class_is_under_the_root_and_listed():
    """Under QuatRefError (a stop signal under neither it nor Exception); named in the list."""
    wrong = []
    for name, kind in exception_classes().items():
        if name in NOT_ERRORS:
            if issubclass(kind, Exception):
                wrong.append(f'{name} is an Exception: derive it from QuatRefError')
        elif not issubclass(kind, QuatRefError):
            wrong.append(f'{name} does not derive from QuatRefError')
        # The root is the docstring's subject, as :class:`QuatRefError`.
        if kind is not QuatRefError and f'``{name}``' not in errors.__doc__:
            wrong.append(f'core/errors.py does not list {name}')
    assert not wrong, '\n'.join(wrong)
