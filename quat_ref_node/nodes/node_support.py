"""
Plumbing shared by the package's rclpy nodes: parameter tables, ``--help``, stopping.

Each node declares its parameters from a table of :class:`~quat_ref_node.parameters.ParameterSpec`
rows; this module turns rows into descriptors and prints them in ``--help``. Ctrl-C and SIGTERM
are requests to stop (:class:`quat_ref_node.signals.StopSignals`), handled by the node itself
rather than by rclpy's handler, which would shut the context down under a tick being
published: the node ends at a tick boundary, delivers and reports; a second signal only
shortens the wait.
"""

import argparse
from collections import Counter
import contextlib
import textwrap
import threading
import time
from types import TracebackType
from typing import Any, Callable, Dict, Iterator, List, Optional, Sequence, Tuple, Type

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import (InvalidParameterTypeException, InvalidParameterValueException,
                              InvalidTopicNameException)
from rclpy.executors import Executor, ExternalShutdownException
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.task import Future
from rclpy.utilities import remove_ros_args
from rclpy.validate_topic_name import validate_topic_name

from .. import __version__
from ..core.diagnostics import PERIOD_S
from ..core.errors import ParameterError
from ..core.motion.description import ModelDescription
from ..formats.ros_conversion import message_class
from ..formats.topics import TOPICS
from ..parameters import ParameterSpec, read_params_file
from ..parameters.command_line import OneLineErrorParser

HELP_WIDTH = 90
#: The profile of ``quat_ref/model``: published once, kept for late subscribers.
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: The profile of /diagnostics: reliable and volatile, as diagnostic_updater offers it.
DIAGNOSTICS_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.VOLATILE)


def create_diagnostics(node: Node, publish: Callable[[], None]) -> Publisher:
    """
    Return the node's /diagnostics publisher; call ``publish`` every period from now on.

    The timer runs on the steady clock, in the executor's thread: once a second of real time
    whatever the speed of a simulated clock.

    :param node: the node.
    :param publish: reads the node's counters and publishes them.
    """
    name, type_name = TOPICS['diagnostics']
    publisher = node.create_publisher(message_class(type_name), name, DIAGNOSTICS_QOS)
    node.create_timer(PERIOD_S, publish, clock=Clock(clock_type=ClockType.STEADY_TIME))
    return publisher


def descriptor(spec: ParameterSpec) -> ParameterDescriptor:
    """
    Return the ROS parameter descriptor of one row of a node's parameter table.

    Float rows are dynamically typed so that ``k3: 0`` in YAML (an integer) is accepted; the
    table's own check then converts it.

    :param spec: the row.
    """
    result = ParameterDescriptor(description=spec.description, read_only=spec.read_only,
                                 additional_constraints=spec.allowed())
    if spec.default is None or isinstance(spec.default, list):
        # Unset unless given (a number, an array or a string), or a vector that YAML may give
        # as integers ([0, 0, 1]): the table's own check converts it.
        result.dynamic_typing = True
    elif isinstance(spec.default, float):
        result.dynamic_typing = True
        if spec.minimum is not None and spec.maximum is not None:
            result.floating_point_range = [FloatingPointRange(
                from_value=float(spec.minimum), to_value=float(spec.maximum), step=0.0)]
    elif isinstance(spec.default, int) and spec.minimum is not None and spec.maximum is not None:
        result.integer_range = [IntegerRange(from_value=int(spec.minimum),
                                             to_value=int(spec.maximum), step=1)]
    return result


def declare_table(node: Node, specs: Sequence[ParameterSpec]) -> Dict[str, Any]:
    """
    Declare every row of ``specs`` on ``node`` and return the given values, unchecked.

    A value rclpy itself refuses (wrong type, outside the descriptor's range) is taken as it
    is, so that the caller's check reports it with the parameter's allowed range.

    :param node: the node.
    :param specs: the parameter table.
    """
    for spec in specs:
        try:
            node.declare_parameter(spec.name, spec.default, descriptor(spec))
        except (InvalidParameterTypeException, InvalidParameterValueException):
            node.declare_parameter(spec.name, spec.default, ParameterDescriptor(
                description=spec.description, read_only=True, dynamic_typing=True))
    return {spec.name: node.get_parameter(spec.name).value for spec in specs}


def require_topic_name(name: str, value: str) -> str:
    """
    Return ``value`` if rclpy accepts it as a topic name, or raise :class:`ParameterError`.

    :param name: the parameter's name.
    :param value: the candidate topic name.
    """
    try:
        validate_topic_name(value)
    except InvalidTopicNameException as error:
        raise ParameterError(name, value, 'a valid ROS topic name ('
                             + str(error).splitlines()[0].rstrip(':') + ')') from None
    return value


class ThrottledWarnings:
    """Log the first warning of each kind, then at most one per period, saying how many."""

    def __init__(self, warn: Callable[[str], Any], period_s: float,
                 clock: Callable[[], float] = time.monotonic) -> None:
        """
        Start with nothing logged.

        :param warn: logs one warning, e.g. a node logger's ``warning``.
        :param period_s: the shortest time between two warnings of one kind, s.
        :param clock: the time, s (a steady clock).
        """
        self._warn = warn
        self.period_s = period_s
        self._clock = clock
        #: Per kind: when it was last logged and how many were held back since.
        self._kinds: Dict[str, Tuple[float, int]] = {}
        #: Per kind: how many warnings were logged.
        self.logged: Counter[str] = Counter()

    def warn(self, kind: str, text: str) -> None:
        """
        Log ``text`` unless a warning of ``kind`` was logged less than a period ago.

        :param kind: what went wrong, e.g. the name of a refused field.
        :param text: the warning.
        """
        now = self._clock()
        last, held = self._kinds.get(kind, (None, 0))
        if last is not None and now - last < self.period_s:
            self._kinds[kind] = (last, held + 1)
            return
        if held:
            text += f' ({held} more like it in the last {now - last:.0f} s)'
        self._warn(text)
        self._kinds[kind] = (now, 0)
        self.logged[kind] += 1


def parameter_help(specs: Sequence[ParameterSpec]) -> List[str]:
    """
    Return the ``--help`` lines of a node's parameter table: name, default, range, meaning.

    :param specs: the table.
    """
    lines = ['parameters (set with --ros-args -p NAME:=VALUE or --params-file FILE.yaml; all',
             'read-only unless marked "writable"):']
    for spec in specs:
        access = 'writable' if not spec.read_only else 'read-only'
        default = 'unset' if spec.default is None else repr(spec.default)
        lines.append(f'  {spec.name} = {default}  ({spec.allowed()}; {access})')
        lines += textwrap.wrap(spec.description, HELP_WIDTH, initial_indent=' ' * 6,
                               subsequent_indent=' ' * 6)
    return lines


def parse_node_arguments(argv: Sequence[str], prog: str, description: str,
                         epilog: str) -> argparse.Namespace:
    """
    Parse a node's non-ROS arguments (``--help``, ``--version``); exit on a bad one.

    :param argv: the full command line, program name first.
    :param prog: the executable's name.
    :param description: what the node does, one paragraph.
    :param epilog: parameters, topics and examples, preformatted.
    """
    parser = OneLineErrorParser(
        prog=prog, formatter_class=argparse.RawDescriptionHelpFormatter,
        description=textwrap.fill(description, HELP_WIDTH), epilog=epilog)
    parser.add_argument('--version', action='version', version=f'%(prog)s {__version__}')
    # Read the params files first with the package's bounded reader: rcl's own parser takes
    # minutes over a file nested 100000 levels deep, and gives no reason for bad bytes.
    for path in params_file_arguments(argv):
        try:
            read_params_file(path, prog)
        except ParameterError as error:
            parser.error(f'{error}; fix the --params-file')
    try:
        arguments = remove_ros_args(args=list(argv))[1:]
    except RuntimeError as error:  # rclpy's RCLInvalidROSArgsError: e.g. a bad --params-file
        parser.error(f'{error}; fix the --ros-args')
    return parser.parse_args(arguments)


def params_file_arguments(argv: Sequence[str]) -> List[str]:
    """
    Return the paths given with ``--params-file`` in the ROS arguments of ``argv``.

    :param argv: the full command line.
    """
    paths: List[str] = []
    in_ros_arguments = False
    words = list(argv)
    for index, word in enumerate(words):
        if word == '--ros-args':
            in_ros_arguments = True
        elif word == '--':
            in_ros_arguments = False
        elif in_ros_arguments and word == '--params-file' and index + 1 < len(words):
            paths.append(words[index + 1])
    return paths


@contextlib.contextmanager
def shutdown_ends_spinning() -> Iterator[None]:
    """
    Let Ctrl-C, SIGTERM or another shutdown of the context end the block inside quietly.

    Wrap everything from the node's creation to the end of spinning: a signal can arrive at
    any point in between.
    """
    try:
        yield
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RuntimeError:
        # A signal can shut the context down while the executor builds its wait set (an rclpy
        # race, see ros2/ros2cli#854): the RCLError then means the same as the two above.
        if rclpy.ok():
            raise


class BackgroundSpinner:
    """
    Spin an executor in a thread of its own, waiting for work without a timeout.

    The executor then wakes only to serve a request (a parameter service, say) and costs
    nothing in between, so it stays off the publishing thread's hot path; the main thread is
    free to wait where the signal handlers run at once. ``ended`` is set when the spinning
    ends by itself: an error of the executor, or a shutdown of the context.
    """

    def __init__(self, executor: Executor, ended: threading.Event) -> None:
        """
        Prepare the thread; the ``with`` block runs it.

        :param executor: the executor, its nodes added.
        :param ended: set when the spinning ends.
        """
        self._executor = executor
        self._ended = ended
        self._stop = Future()
        self._error: Optional[Exception] = None
        self._thread = threading.Thread(target=self._spin, name='executor', daemon=True)

    def __enter__(self) -> 'BackgroundSpinner':
        """Start spinning."""
        self._thread.start()
        return self

    def __exit__(self, kind: Optional[Type[BaseException]], value: Optional[BaseException],
                 traceback: Optional[TracebackType]) -> None:
        """
        Stop spinning; raise what the executor raised, unless the block raised first.

        :param kind: the exception's class, if one ended the block.
        :param value: the exception.
        :param traceback: its traceback.
        """
        self._stop.set_result(None)  # wakes the executor
        self._thread.join()
        if self._error is not None and kind is None:
            raise self._error

    def _spin(self) -> None:
        try:
            with shutdown_ends_spinning():
                self._executor.spin_until_future_complete(self._stop)
        except Exception as error:  # raised in the main thread at the end of the block
            self._error = error
        finally:
            self._ended.set()


def new_model_description(node: Any, text: str, topic: str) -> Optional[ModelDescription]:
    """
    Return the model description a model message carries, or None if there is none to take.

    A bad description is counted (``node.bad_models``) and warned of, throttled
    (``node.warnings``); one equal to the node's own (``node.description``) is none to take.

    :param node: the node that reads the model topic.
    :param text: the message's text (JSON).
    :param topic: the model topic's name, for the warning.
    """
    try:
        description = ModelDescription.from_json(text)
    except ParameterError as error:
        node.bad_models += 1
        node.warnings.warn(f'bad model ({error.name})', 'ignoring a bad model description on '
                           f'{topic}: {error}')
        return None
    return None if description == node.description else description
