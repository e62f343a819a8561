"""
The ``echo_imu.py`` of docs/nodes.md, run as written against the installed ``virtual_gyro``.

The snippet is taken from that page itself, so the test runs what a reader copies: it must
receive from the gyro's default reliable publisher and from a best-effort one, and end on
SIGINT (Ctrl-C) with exit status 0 and nothing on stderr. Each run has its own namespace, given
to both processes with ``--ros-args -r __ns:=...`` (``rclpy.init()`` reads ``sys.argv``).
"""

import os
import re
import signal
import subprocess
import sys

from child_process import child_report, LineReader
import numpy
import pytest
from quat_ref_node.core import make_model
from quat_ref_node.parameters import resolve
from ros_test_domain import domain_id
from virtual_gyro_listener import REPOSITORY, start_node, TIMEOUT_S

DOMAIN_ID = domain_id()
DT_NS = 10_000_000
#: The page whose "Looking at the output from Python" holds the snippet (the README links it).
NODES_DOC = os.path.join(REPOSITORY, 'docs', 'nodes.md')
#: Messages the snippet must print before it is stopped.
WANTED = 20


def echo_imu_snippet() -> str:
    """Return the first Python block of docs/nodes.md's "Looking at the output from Python"."""
    with open(NODES_DOC, encoding='utf-8') as stream:
        text = stream.read()
    section = text.split('\n## Looking at the output from Python\n', 1)[1].split('\n## ')[0]
    return re.search(r'```python\n(.*?)```', section, re.DOTALL).group(1)


@pytest.mark.parametrize('reliability', ['reliable', 'best_effort'])
def test_the_documented_echo_imu_receives_and_ends_cleanly_on_ctrl_c(tmp_path, reliability):
    """Exact rates of the ticks received from either publisher; SIGINT: status 0, no stderr."""
    script = tmp_path / 'echo_imu.py'
    script.write_text(echo_imu_snippet(), encoding='utf-8')
    namespace = f'/readme_echo_{reliability}'
    gyro = start_node(DOMAIN_ID, ['-r', f'__ns:={namespace}', '-p', 'clock_mode:=sim',
                                  '-p', 'duration:=600.0', '-p', 'linger:=0.0',
                                  '-p', f'qos_reliability:={reliability}'])
    environment = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN_ID), PYTHONUNBUFFERED='1')
    echo = subprocess.Popen([sys.executable, str(script), '--ros-args', '-r',
                             f'__ns:={namespace}'], env=environment, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    # Each pipe has its own reader: the echo never blocks on a full one, nothing else reads.
    reader, errors = LineReader(echo.stdout), LineReader(echo.stderr)
    try:
        received = reader.wait_until(lambda lines: len(lines) >= WANTED, 4 * TIMEOUT_S)
        echo.send_signal(signal.SIGINT if received else signal.SIGKILL)
        echo.wait(timeout=TIMEOUT_S)
    finally:
        echo.kill()
        echo.wait()
        gyro.kill()
        gyro.communicate(timeout=TIMEOUT_S)
    stderr = errors.text(TIMEOUT_S)
    assert received, f'{len(reader.lines)} lines; ' + child_report(echo, stderr)
    assert echo.returncode == 0 and stderr == '', child_report(echo, stderr)
    rows = [line.split() for line in reader.text(TIMEOUT_S).splitlines()]
    assert all(len(row) == 5 for row in rows)
    stamps = numpy.array([int(row[0]) * 10**9 + int(row[1]) for row in rows])
    # A best-effort subscription may miss messages under load (docs/nodes.md says so): the ticks
    # received need not be consecutive, but each must be on the grid and in order.
    assert numpy.all(stamps % DT_NS == 0) and numpy.all(numpy.diff(stamps) > 0)
    # Sim mode starts at 0: the message of stamp n dt carries tick n's exact mean rate.
    config = resolve({})
    model = make_model(config.model_name, config.model_parameters)
    ticks = stamps // DT_NS
    first = int(ticks[0])
    increments = model.increments(first, int(ticks[-1]) - first + 1, DT_NS)
    expected = increments[ticks - first] / (DT_NS * 1e-9)
    printed = numpy.array([[float(value) for value in row[2:]] for row in rows])
    numpy.testing.assert_allclose(printed, expected, rtol=1e-15, atol=0)


#: Runs the script named by its first argument with a Ctrl-C delivered while ``rclpy.spin``
#: builds its WAIT_SETS-th wait set: rclpy's signal handler shuts the context down from a
#: thread of its own, and the executor then meets a context no longer valid. SIGINT is ignored
#: by Python, as in a job a shell starts in the background, so rclpy's handler alone acts.
INTERRUPTING_WRAPPER = """
import os
import runpy
import signal
import sys
import time

import rclpy
from rclpy import executors

signal.signal(signal.SIGINT, signal.SIG_IGN)
build = executors._rclpy.WaitSet
built = []


def interrupted(*args):
    built.append(None)
    if len(built) == {wait_sets}:
        os.kill(os.getpid(), signal.SIGINT)
        deadline = time.monotonic() + 30.0
        while rclpy.ok() and time.monotonic() < deadline:
            time.sleep(0.001)
        print('interrupted', file=sys.stderr if rclpy.ok() else sys.stdout, flush=True)
    return build(*args)


executors._rclpy.WaitSet = interrupted
script, sys.argv = sys.argv[1], sys.argv[1:]
runpy.run_path(script, run_name='__main__')
"""


@pytest.mark.parametrize('wait_sets', [1, 40])
def test_the_documented_echo_imu_ends_cleanly_on_ctrl_c_while_spin_builds_a_wait_set(
        tmp_path, wait_sets):
    """The first wait set (before any message), or one between messages: status 0, no stderr."""
    script = tmp_path / 'echo_imu.py'
    script.write_text(echo_imu_snippet(), encoding='utf-8')
    wrapper = tmp_path / 'interrupting.py'
    wrapper.write_text(INTERRUPTING_WRAPPER.format(wait_sets=wait_sets), encoding='utf-8')
    namespace = f'/readme_echo_interrupted_{wait_sets}'
    gyro = start_node(DOMAIN_ID, ['-r', f'__ns:={namespace}', '-p', 'clock_mode:=sim',
                                  '-p', 'duration:=600.0', '-p', 'linger:=0.0'])
    environment = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN_ID), PYTHONUNBUFFERED='1')
    echo = subprocess.Popen([sys.executable, str(wrapper), str(script), '--ros-args', '-r',
                             f'__ns:={namespace}'], env=environment, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        stdout, stderr = echo.communicate(timeout=4 * TIMEOUT_S)
    finally:
        for process in (echo, gyro):
            process.kill()
            process.communicate(timeout=TIMEOUT_S)
    assert echo.returncode == 0 and stderr == '', child_report(echo, stderr)
    assert stdout.splitlines()[-1] == 'interrupted'
