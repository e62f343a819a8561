"""``colcon build`` of the package, as on a ROS 2 install, and the installed executable runs."""

import glob
import os
import subprocess
import sys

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
    for other in ('truth_monitor', 'quat_ref'):  # ros2 run finds them there too
        assert os.access(prefix / 'lib' / 'quat_ref_node' / other, os.X_OK), other
    assert (prefix / 'share' / 'ament_index' / 'resource_index' / 'packages'
            / 'quat_ref_node').is_file()
    shipped = sorted(os.path.basename(p) for p in glob.glob(os.path.join(REPOSITORY, 'config',
                                                                         '*.yaml')))
    installed_config = prefix / 'share' / 'quat_ref_node' / 'config'
    assert sorted(p.name for p in installed_config.glob('*.yaml')) == shipped

    # As "source install/setup.sh" would: the installed package comes first on the path.
    site_packages = glob.glob(str(prefix / 'lib' / 'python3*' / 'site-packages'))
    assert len(site_packages) == 1
    environment['PYTHONPATH'] = site_packages[0]
    imported = subprocess.run([sys.executable, '-c',
                               'import quat_ref_node; print(quat_ref_node.__file__)'],
                              cwd=tmp_path, env=environment, capture_output=True, text=True,
                              check=True)
    assert imported.stdout.startswith(str(prefix))
    shown = subprocess.run([str(executable), '--help'], cwd=tmp_path, env=environment,
                           capture_output=True, text=True, timeout=TIMEOUT_S)
    assert shown.returncode == 0 and 'wait_for_subscribers' in shown.stdout
    run = subprocess.run([str(executable), '--ros-args', '--params-file',
                          str(installed_config / 'quat_ref.yaml'), '-p', 'clock_mode:=sim',
                          '-p', 'rate_multiplier:=0.0', '-p', 'duration:=0.5'],
                         cwd=tmp_path, env=environment, capture_output=True, text=True,
                         timeout=TIMEOUT_S)
    assert run.returncode == 0, run.stderr
    assert 'published 50 ticks' in run.stderr
