"""
``colcon build`` and ``colcon test`` of the package, as on a ROS 2 install.

The installed executables run, and the installed launch files name only what the install
holds (its nodes' executables, its params file, the launch file the used-by loop includes).
"""

import glob
import os
import subprocess
import sys

import launch_file
from ros_test_domain import domain_id

DOMAIN_ID = domain_id()
REPOSITORY = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BIN = os.path.dirname(sys.executable)
TIMEOUT_S = 300


def test_colcon_build_installs_a_runnable_virtual_gyro(tmp_path):
    """Build into a temporary base (the source tree stays clean), then run the installed node."""
    environment = dict(os.environ, PATH=BIN + os.pathsep + os.environ.get('PATH', ''),
                       ROS_DOMAIN_ID=str(DOMAIN_ID))
    outputs = ('build', 'install', 'log')
    before = {name for name in outputs if os.path.exists(os.path.join(REPOSITORY, name))}
    build = subprocess.run(
        [os.path.join(BIN, 'colcon'), '--log-base', str(tmp_path / 'log'), 'build',
         '--base-paths', REPOSITORY, '--build-base', str(tmp_path / 'build'),
         '--install-base', str(tmp_path / 'install')],
        cwd=tmp_path, env=environment, capture_output=True, text=True, timeout=TIMEOUT_S)
    assert build.returncode == 0, build.stdout + build.stderr
    assert 'Finished <<< quat_ref_node' in build.stdout
    after = {name for name in outputs if os.path.exists(os.path.join(REPOSITORY, name))}
    assert after == before, 'colcon wrote into the source tree'

    prefix = tmp_path / 'install' / 'quat_ref_node'
    executable = prefix / 'lib' / 'quat_ref_node' / 'virtual_gyro'
    assert os.access(executable, os.X_OK)
    for other in ('truth_monitor', 'estimator', 'quat_ref'):  # ros2 run finds them there too
        assert os.access(prefix / 'lib' / 'quat_ref_node' / other, os.X_OK), other
    assert (prefix / 'share' / 'ament_index' / 'resource_index' / 'packages'
            / 'quat_ref_node').is_file()
    shipped = sorted(os.path.basename(p) for p in glob.glob(os.path.join(REPOSITORY, 'config',
                                                                         '*.yaml')))
    installed_config = prefix / 'share' / 'quat_ref_node' / 'config'
    assert sorted(p.name for p in installed_config.glob('*.yaml')) == shipped
    share = prefix / 'share' / 'quat_ref_node'
    installed_launch = share / 'launch' / 'virtual_gyro.launch.xml'
    with open(os.path.join(REPOSITORY, 'launch', 'virtual_gyro.launch.xml'), 'rb') as source:
        assert installed_launch.read_bytes() == source.read()
    root = launch_file.parse(str(installed_launch))
    every_node = {name: 'true' for name, arg in launch_file.arguments(root).items()
                  if [c.get('value') for c in arg.iter('choice')] == ['true', 'false']}
    commands = launch_file.node_commands(root, every_node, str(share), str(tmp_path))
    assert {name for _, name, _ in commands} == {'virtual_gyro', 'truth_monitor'}
    for package, name, arguments in commands:
        assert package == 'quat_ref_node'
        assert os.access(prefix / 'lib' / package / name, os.X_OK), name
        for index, word in enumerate(arguments):
            if word == '--params-file':
                assert os.path.isfile(arguments[index + 1]), arguments[index + 1]
    assert str(installed_config / 'quat_ref.yaml') in commands[0][2]
    # The used-by loop includes the installed virtual_gyro.launch.xml (find-pkg-share).
    installed_loop = share / 'launch' / 'used_by.launch.xml'
    with open(os.path.join(REPOSITORY, 'launch', 'used_by.launch.xml'), 'rb') as source:
        assert installed_loop.read_bytes() == source.read()
    loop = launch_file.node_commands(launch_file.parse(str(installed_loop)), {}, str(share),
                                     str(tmp_path))
    assert [name for _, name, _ in loop] == ['virtual_gyro', 'truth_monitor', 'estimator']
    assert all(os.access(prefix / 'lib' / package / name, os.X_OK) for package, name, _ in loop)

    # As "source install/setup.sh" would: the installed package comes first on the path.
    site_packages = glob.glob(str(prefix / 'lib' / 'python3*' / 'site-packages'))
    assert len(site_packages) == 1
    environment['PYTHONPATH'] = site_packages[0]
    imported = subprocess.run([sys.executable, '-c',
                               'import quat_ref_node; print(quat_ref_node.__file__)'],
                              cwd=tmp_path, env=environment, capture_output=True, text=True,
                              check=True)
    assert imported.stdout.startswith(str(prefix))
    profile = os.path.join(os.path.dirname(imported.stdout.strip()), 'nodes',
                           'fastdds_writer_timing.xml')  # the node names it to Fast DDS
    with open(os.path.join(REPOSITORY, 'quat_ref_node', 'nodes', 'fastdds_writer_timing.xml'),
              'rb') as source, open(profile, 'rb') as installed:
        assert installed.read() == source.read()
    shown = subprocess.run([str(executable), '--help'], cwd=tmp_path, env=environment,
                           capture_output=True, text=True, timeout=TIMEOUT_S)
    assert shown.returncode == 0 and 'wait_for_subscribers' in shown.stdout
    shown = subprocess.run([str(prefix / 'lib' / 'quat_ref_node' / 'estimator'), '--help'],
                           cwd=tmp_path, env=environment, capture_output=True, text=True,
                           timeout=TIMEOUT_S)
    assert shown.returncode == 0 and 'output_topic' in shown.stdout, shown.stderr
    run = subprocess.run([str(executable), '--ros-args', '--params-file',
                          str(installed_config / 'quat_ref.yaml'), '-p', 'clock_mode:=sim',
                          '-p', 'rate_multiplier:=0.0', '-p', 'duration:=0.5'],
                         cwd=tmp_path, env=environment, capture_output=True, text=True,
                         timeout=TIMEOUT_S)
    assert run.returncode == 0, run.stderr
    assert 'published 50 ticks' in run.stderr

    # colcon test runs the package's pytest suite from the built package and collects its
    # results; two files here (the whole suite is what make test runs).
    selected = ['test/test_core_rotation.py', 'test/test_package_metadata.py']
    tested = subprocess.run(
        [os.path.join(BIN, 'colcon'), '--log-base', str(tmp_path / 'log'), 'test',
         '--base-paths', REPOSITORY, '--build-base', str(tmp_path / 'build'),
         '--install-base', str(tmp_path / 'install'), '--packages-select', 'quat_ref_node',
         '--pytest-args', *selected],
        cwd=tmp_path, env=environment, capture_output=True, text=True, timeout=TIMEOUT_S)
    assert tested.returncode == 0, tested.stdout + tested.stderr
    results = subprocess.run(
        [os.path.join(BIN, 'colcon'), 'test-result', '--test-result-base',
         str(tmp_path / 'build'), '--all'],
        cwd=tmp_path, env=environment, capture_output=True, text=True, timeout=TIMEOUT_S)
    assert results.returncode == 0, results.stdout + results.stderr
    summary = results.stdout.strip().splitlines()[-1]
    assert summary.endswith('0 errors, 0 failures, 0 skipped'), results.stdout
    assert int(summary.split()[1]) >= 20, summary
    after = {name for name in outputs if os.path.exists(os.path.join(REPOSITORY, name))}
    assert after == before, 'colcon test wrote into the source tree'
