"""
The package's exception root, the core's errors, and the checks that raise them.

Every error quat_ref_node raises on purpose derives from :class:`QuatRefError` (as evo's
``EvoException``), one class per subsystem. A caller catches the root, or names the kind:

- ``quat_ref_node.core.errors.ParameterError`` (parameters, also a ValueError): a value out of
  its range;
- ``quat_ref_node.core.errors.DescriptionError`` (model descriptions, a ParameterError): a
  malformed or too large description;
- ``quat_ref_node.core.errors.ParamsFileError`` (params files, a ParameterError): an unusable
  params file;
- ``quat_ref_node.core.campaign.runs.CampaignError`` (campaigns, a ParameterError): an invalid
  campaign file entry;
- ``quat_ref_node.core.campaign.runs.EstimatorError`` (campaign estimators): a user's estimator
  failed or returned arrays of the wrong shape;
- ``quat_ref_node.core.errors.ExtraError`` (the package's extras): what was asked needs an
  extra of setup.py (allan, campaigns, plots) that is not installed;
- ``quat_ref_node.runner.engine.EngineError`` (campaign engines): a Dask scheduler that is
  no address, cannot be reached or does not answer as one;
- ``quat_ref_node.formats.bag_storage.BagError`` (bags): a bag that cannot be written or read;
- ``quat_ref_node.formats.files.OutputError`` (output files): a file that cannot be written;
- ``quat_ref_node.cli.CommandError`` (the quat_ref command): a subcommand cannot do what was
  asked.

``quat_ref_node.signals.Stopped`` (signals) is no error: SIGINT or SIGTERM ended a command. It
is a BaseException, as KeyboardInterrupt is, so that neither the root nor ``except Exception``
catches it.
"""

import importlib
import math
from types import ModuleType
from typing import Optional

import numpy

INTEGER_TYPES = (int, numpy.integer)
REAL_TYPES = (int, float, numpy.integer, numpy.floating)
#: The longest value a message quotes in full, characters; a longer one is cut (:func:`cut`).
MAX_QUOTED_CHARS = 160


def cut(text: str) -> str:
    """
    Return ``text`` whole up to :data:`MAX_QUOTED_CHARS`, else its start, ``...`` and its length.

    :param text: a quoted value (``repr``), as a message shows it.
    """
    if len(text) <= MAX_QUOTED_CHARS:
        return text
    return f'{text[:MAX_QUOTED_CHARS]}... ({len(text)} characters)'


def quoted(value: object) -> str:
    """
    Return ``repr(value)`` for a message, cut by :func:`cut`.

    Every error message quotes a value through this, so that a 10,000-term list gives a
    readable line: ``parameter 'translation.terms' = [1.0, 1.0, ...... (350000 characters)``.
    A path is rarely that long.

    :param value: the value to quote.
    """
    return cut(repr(value))


class QuatRefError(Exception):
    """The root of every error quat_ref_node raises on purpose: its message says what to do."""


class ParameterError(QuatRefError, ValueError):
    """
    A model, timing or algorithm parameter is outside its allowed range.

    The message names the parameter, quotes the bad value and states the allowed range.
    """

    def __init__(self, name: str, value: object, allowed: str) -> None:
        """
        Build the error.

        :param name: the parameter's name, as the user spells it.
        :param value: the value that was rejected.
        :param allowed: a short phrase describing the allowed range.
        """
        self.name = name
        self.value = value
        self.allowed = allowed
        super().__init__(f'parameter {quoted(name)} = {quoted(value)} is invalid; expected '
                         f'{allowed}')


class ExtraError(QuatRefError):
    """What was asked needs an extra of the package (setup.py extras_require) not installed."""


def import_extra(module: str, extra: str, needed_by: str) -> ModuleType:
    """
    Return the imported ``module`` of the extra ``extra``, or say in one line how to install it.

    :param module: the module, e.g. ``allantools``.
    :param extra: its extra in setup.py: ``allan``, ``campaigns`` or ``plots``.
    :param needed_by: what needs it, e.g. ``--plot``.
    :raises ExtraError: if the module cannot be imported.
    """
    try:
        return importlib.import_module(module)
    except ImportError:
        raise ExtraError(f"{needed_by} needs the '{extra}' extra ({module} cannot be imported): "
                         f"pip install 'quat_ref_node[{extra}]', or in a checkout: "
                         'make extras') from None


class DescriptionError(ParameterError):
    """A model description (``quat_ref/model``, a bag's model) is malformed or too large."""


class ParamsFileError(ParameterError):
    """A ROS 2 params file cannot be read, or is not a params file."""


def _require_number(name: str, value: object, kind: str, types: tuple, convert: type,
                    minimum: Optional[float], maximum: Optional[float], unit: str):
    low = '-inf' if minimum is None else repr(minimum)
    high = 'inf' if maximum is None else repr(maximum)
    allowed = f'{kind} in [{low}, {high}]' + (f' {unit}' if unit else '')
    if isinstance(value, bool) or not isinstance(value, types):
        raise ParameterError(name, value, allowed)
    try:
        number = convert(value)
    except OverflowError:  # an int too large for a float
        raise ParameterError(name, value, allowed) from None
    if isinstance(number, float) and not math.isfinite(number):
        raise ParameterError(name, value, allowed)
    if (minimum is not None and number < minimum) or (maximum is not None and number > maximum):
        raise ParameterError(name, value, allowed)
    return number


def require_real(name: str, value: object, minimum: Optional[float] = None,
                 maximum: Optional[float] = None, unit: str = '') -> float:
    """
    Return ``value`` as a finite float, or raise :class:`ParameterError`.

    :param name: the parameter's name, used in the message.
    :param value: the candidate value (an int or float; bools are refused).
    :param minimum: the smallest allowed value, inclusive, or None.
    :param maximum: the largest allowed value, inclusive, or None.
    :param unit: the unit, quoted in the message.
    :returns: the value as a float.
    """
    return _require_number(name, value, 'a finite real number', REAL_TYPES, float, minimum,
                           maximum, unit)


def require_int(name: str, value: object, minimum: Optional[int] = None,
                maximum: Optional[int] = None, unit: str = '') -> int:
    """
    Return ``value`` as an int, or raise :class:`ParameterError`.

    :param name: the parameter's name, used in the message.
    :param value: the candidate value (an int; bools and floats are refused).
    :param minimum: the smallest allowed value, inclusive, or None.
    :param maximum: the largest allowed value, inclusive, or None.
    :param unit: the unit, quoted in the message.
    :returns: the value as an int.
    """
    return _require_number(name, value, 'an integer', INTEGER_TYPES, int, minimum, maximum,
                           unit)


def require_text(name: str, value: object, max_length: int) -> str:
    """
    Return ``value`` if it is a str of at most ``max_length`` characters, else raise.

    :param name: the parameter's name, used in the message.
    :param value: the candidate value.
    :param max_length: the longest allowed string.
    :returns: the string.
    """
    if isinstance(value, str) and len(value) <= max_length:
        return value
    shown = value[:80] + '...' if isinstance(value, str) and len(value) > 80 else value
    raise ParameterError(name, shown, f'a string of at most {max_length} characters')


#: The largest seed: seeds are unsigned 63-bit integers (a ROS integer parameter holds them).
MAX_SEED = 2**63 - 1


def require_seed(name: str, seed: object) -> int:
    """
    Return ``seed`` validated as an unsigned 63-bit integer.

    :param name: the parameter's name, for the message.
    :param seed: the candidate seed.
    :raises ParameterError: if it is not an integer in [0, 2**63 - 1].
    """
    return require_int(name, seed, 0, MAX_SEED)
