"""The ``virtual_gyro`` command: its ``--help``, and the node's run until its end or a signal."""

import argparse
import os
import sys
import threading
from typing import Optional, Sequence

import rclpy
from rclpy.executors import SingleThreadedExecutor
import rclpy.logging
from rclpy.signals import SignalHandlerOptions

from .node_support import (BackgroundSpinner, parameter_help, params_file_arguments,
                           parse_node_arguments, shutdown_ends_spinning)
from .pacing import SWITCH_INTERVAL_S
from .virtual_gyro import NODE_NAME, VirtualGyro
from .writer_timing import use_writer_timing
from ..core.errors import ParameterError
from ..formats.topics import ERROR_ONLY_TOPICS, TOPICS
from ..parameters import PARAMETERS
from ..signals import StopSignals


def help_text() -> str:
    """Return the parameter list and examples shown by ``virtual_gyro --help``."""
    lines = parameter_help(PARAMETERS)
    lines += ['', 'topics (relative names: a namespace or -r OLD:=NEW remapping moves them;',
              '* only with sensor errors, error_model other than none; /clock only in sim mode;',
              '/tf only with publish_tf and tf2_msgs installed; /diagnostics once a second;',
              'imu/mag with magnetometer, truth/mag and truth/mag_bias with magnetometer and',
              'sensor errors, truth/odometry with publish_odometry, /tf_static with',
              'publish_tf and a lever_arm or mounting_rpy):']
    lines += [f'  {name:<20} {kind}' + (' *' if key in ERROR_ONLY_TOPICS else '')
              for key, (name, kind) in TOPICS.items()]
    lines += [
        '', 'examples:',
        '  virtual_gyro --ros-args --params-file config/quat_ref.yaml',
        '  virtual_gyro --ros-args -p dt:=0.001 -p duration:=10.0',
        '  virtual_gyro --ros-args --params-file config/paper_fig5_6.yaml \\',
        '      -p clock_mode:=sim -p rate_multiplier:=0.0',
        '  virtual_gyro --ros-args -r imu/data_raw:=/estimator/imu -r __ns:=/sim',
        '  virtual_gyro --ros-args -p error_model:=tactical -p error_seed:=7 \\',
        '      -p gyro.noise_density:=2.0e-5',
        '  virtual_gyro --ros-args -p publish_tf:=true    # then: rviz2 -f world, a TF display',
        '  virtual_gyro --ros-args --params-file config/navigation.yaml    # Earth rate, a '
        'circle',
        'On a ROS 2 install the same with "ros2 run quat_ref_node virtual_gyro --ros-args ..."; '
        'the',
        'config files are in $(ros2 pkg prefix quat_ref_node)/share/quat_ref_node/config.',
        'Stop with Ctrl-C (or SIGTERM): it prints one summary line (ticks, late ticks, '
        'lateness).']
    return '\n'.join(lines)


def parse_arguments(argv: Sequence[str]) -> argparse.Namespace:
    """
    Parse the non-ROS arguments (``--help``, ``--version``); exit on a bad one.

    :param argv: the full command line, program name first.
    """
    return parse_node_arguments(
        argv, NODE_NAME,
        'Publish an exact analytic virtual IMU at 1 / dt: per tick the exact mean body rate '
        'and specific force (sensor_msgs/Imu) and the true attitude of a continuous '
        'reference model of rotation.', help_text())


def main(argv: Optional[Sequence[str]] = None) -> int:
    """
    Run the node until its duration ends, Ctrl-C or SIGTERM; return the exit status.

    The first Ctrl-C (or SIGTERM) ends the run after the tick being published, then the node
    waits up to ``linger`` s for reliable subscribers and prints the summary; a second one
    skips that wait.

    :param argv: the command line, program name first (default: ``sys.argv``).
    """
    argv = list(sys.argv if argv is None else argv)
    parse_arguments(argv)
    logger = rclpy.logging.get_logger(NODE_NAME)
    node: Optional[VirtualGyro] = None
    status = 0
    use_writer_timing(os.environ, os.getcwd())
    with StopSignals(on_first=lambda: None) as signals:
        rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
        try:
            with shutdown_ends_spinning():
                node = VirtualGyro()
                signals.on_first, signals.on_again = node.request_stop, node.abandon_delivery
                if signals.number is not None:  # a signal during the node's creation
                    node.abandon_delivery()
                logger = rclpy.logging.get_logger(node.get_logger().name)
                logger.info(node.describe_start())
                for note in node.ignored_parameter_notes(params_file_arguments(argv)):
                    logger.warning(note)
                executor = SingleThreadedExecutor()
                executor.add_node(node)
                sys.setswitchinterval(SWITCH_INTERVAL_S)  # the pacing thread's GIL waits
                ended = threading.Event()
                node.finished.add_done_callback(lambda _: ended.set())
                with BackgroundSpinner(executor, ended):
                    node.start()
                    ended.wait()  # the signal handlers run during this wait
                if node.finished.exception() is not None:
                    raise node.finished.exception()
        except ParameterError as error:
            logger.error(f'{error}; nothing was published. See "virtual_gyro --help".')
            status = 2
        finally:
            if node is not None:
                node.stop()
                summary = node.summary()
                # Log after destroy_node: its logger would try /rosout, gone after a shutdown.
                node.destroy_node()
                logger.info(summary)
            rclpy.try_shutdown()
    return status
