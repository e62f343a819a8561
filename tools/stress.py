"""
Run the test modules that start ROS nodes or processes together, several times; count failures.

A flake shows up only in some runs, and some only when another process takes a core: the runs
alternate between a quiet machine and one where a CPU burner (a busy loop) holds the last core.
Each run is one pytest over all the modules, as ``make test`` runs them; the table at the end
gives each test that failed at least once, with its failures in the quiet and the loaded runs.
The logs of every run stay in the output folder, to read why a test failed.

Run from the repository with its venv: ``.venv/bin/python tools/stress.py --runs 3`` (or
``make stress N=3``).
"""

import argparse
import collections
import os
import subprocess
import sys
import tempfile
import time
from typing import Dict, List, Sequence
from xml.etree import ElementTree

#: The repository (this file is in its tools/ folder).
REPOSITORY = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
#: The test modules that start ROS nodes or processes, in the order pytest runs them.
PROCESS_MODULES = (
    'test_bag_node.py', 'test_bag_signals.py', 'test_cli_robustness_signals.py',
    'test_estimator_node.py', 'test_front_end_node.py',
    'test_launch.py', 'test_montecarlo_engines.py', 'test_montecarlo_scheduler.py',
    'test_montecarlo_signals.py', 'test_montecarlo_stops.py', 'test_montecarlo_timings.py',
    'test_navigation_node.py', 'test_readme_echo_imu.py', 'test_sensor_errors_node.py',
    'test_stop_signals.py', 'test_truth_monitor.py', 'test_virtual_gyro.py',
    'test_virtual_gyro_clock.py',
    'test_virtual_gyro_delivery.py', 'test_virtual_gyro_diagnostics.py',
    'test_virtual_gyro_held.py', 'test_virtual_gyro_process.py', 'test_virtual_gyro_qos.py',
    'test_virtual_gyro_spinner.py', 'test_virtual_gyro_timing.py')
CONDITIONS = ('quiet', 'burner')


def parse_arguments(argv: Sequence[str]) -> argparse.Namespace:
    """
    Return the command line's options.

    :param argv: the arguments after the program name.
    """
    parser = argparse.ArgumentParser(
        prog='tools/stress.py', description=__doc__.strip().split('\n\n')[0],
        epilog='example: .venv/bin/python tools/stress.py --runs 3 -k readme_echo')
    parser.add_argument('--runs', type=int, default=10,
                        help='how many runs of all the modules (default 10); odd runs are '
                             'quiet, even ones under the CPU burner')
    parser.add_argument('--output', default=None,
                        help='folder for the logs of each run (default: a new temporary one)')
    parser.add_argument('-k', dest='keyword', default=None,
                        help="only the tests pytest's -k expression selects")
    parser.add_argument('modules', nargs='*', default=None,
                        help='test modules (default: every module that starts ROS nodes or '
                             'processes)')
    options = parser.parse_args(argv)
    if options.runs < 1:
        parser.error(f'argument --runs: {options.runs} is invalid; expected an integer >= 1')
    return options


def start_burner() -> subprocess.Popen:
    """Start a busy loop on the last core this process may run on; return its process."""
    core = max(os.sched_getaffinity(0))
    burner = subprocess.Popen([sys.executable, '-c', 'while True: pass'])
    os.sched_setaffinity(burner.pid, {core})
    return burner


def run_once(modules: Sequence[str], keyword: str, report: str, log: str) -> int:
    """
    Run pytest once over ``modules``; return its exit status.

    :param modules: the test modules' paths.
    :param keyword: pytest's -k expression, or None.
    :param report: where pytest writes its JUnit XML report.
    :param log: where its output goes.
    """
    command = [sys.executable, '-m', 'pytest', '-q', '-p', 'no:cacheprovider',
               f'--junitxml={report}', *modules]
    if keyword:
        command += ['-k', keyword]
    with open(log, 'w', encoding='utf-8') as stream:
        return subprocess.run(command, cwd=REPOSITORY, stdout=stream,
                              stderr=subprocess.STDOUT).returncode


def failed_tests(report: str) -> List[str]:
    """
    Return the tests a JUnit XML report lists as failed or in error, as ``module::name``.

    :param report: the report's path (missing if pytest never got to write it).
    """
    if not os.path.exists(report):
        return ['(no report: pytest did not finish)']
    failed = []
    for case in ElementTree.parse(report).iter('testcase'):
        if case.find('failure') is not None or case.find('error') is not None:
            module = case.get('classname', '').replace('.', '/') + '.py'
            failed.append(f"{module}::{case.get('name')}")
    return failed


def print_table(failures: Dict[str, Dict[str, int]], runs: Dict[str, int]) -> None:
    """
    Print each test that failed, with its failure count per condition.

    :param failures: failure counts by test, then by condition.
    :param runs: how many runs each condition had.
    """
    header = '  '.join(f'{condition} ({runs[condition]} runs)' for condition in CONDITIONS)
    print(f'\nfailures per test: {header}')
    if not failures:
        print('  none')
    for test in sorted(failures):
        counts = '  '.join(f'{failures[test][condition]:>{len(condition) + 9}d}'
                           for condition in CONDITIONS)
        print(f'  {counts}  {test}')


def main(argv: Sequence[str] = None) -> int:
    """
    Run the stress; return 1 if any test failed, else 0.

    :param argv: the arguments after the program name (default: the command line's).
    """
    options = parse_arguments(sys.argv[1:] if argv is None else argv)
    modules = [os.path.join('test', name) for name in (options.modules or PROCESS_MODULES)]
    output = options.output or tempfile.mkdtemp(prefix='quat_ref_stress_')
    os.makedirs(output, exist_ok=True)
    failures: Dict[str, Dict[str, int]] = collections.defaultdict(
        lambda: dict.fromkeys(CONDITIONS, 0))
    runs = dict.fromkeys(CONDITIONS, 0)
    for run in range(1, options.runs + 1):
        condition = CONDITIONS[(run - 1) % len(CONDITIONS)]
        burner = start_burner() if condition == 'burner' else None
        start = time.monotonic()
        try:
            report = os.path.join(output, f'run{run}.xml')
            status = run_once(modules, options.keyword, report,
                              os.path.join(output, f'run{run}.log'))
        finally:
            if burner is not None:
                burner.kill()
                burner.wait()
        runs[condition] += 1
        failed = failed_tests(report)
        for test in failed:
            failures[test][condition] += 1
        print(f'run {run}/{options.runs} ({condition}): pytest status {status}, '
              f'{len(failed)} failed, {time.monotonic() - start:.0f} s', flush=True)
    print_table(failures, runs)
    print(f'logs: {output}')
    return 1 if failures else 0


if __name__ == '__main__':
    sys.exit(main())
