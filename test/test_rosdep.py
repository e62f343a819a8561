"""
Every dependency key of package.xml resolves with rosdep for ROS 2 Jazzy on Ubuntu noble.

rosdep resolves offline against a checkout of the ros/rosdistro repository (its
``rosdep/base.yaml``, ``rosdep/python.yaml`` and ``jazzy/distribution.yaml``), as
``rosdep install --from-paths src --ignore-src`` does on a Jazzy machine. The checkout is
``$QUAT_REF_ROSDISTRO`` if set, else the ``rosdistro`` folder that CI lays beside the clone.
Only package.xml is copied into the folder rosdep crawls: the venv holds the package.xml of
every ROS wheel, which ``--ignore-src`` would take for sources and so never resolve.
"""

import os
import re
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ElementTree

REPOSITORY = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ROSDEP = os.path.join(os.path.dirname(sys.executable), 'rosdep')
DEPENDENCY_TAGS = ('depend', 'build_depend', 'buildtool_depend', 'exec_depend', 'test_depend',
                   'build_export_depend', 'doc_depend')


def rosdistro_checkout() -> str:
    """Return the rosdistro checkout to resolve against; fail saying how to provide one."""
    path = os.environ.get('QUAT_REF_ROSDISTRO') or os.path.join(
        os.path.dirname(REPOSITORY), 'shared', 'rosdistro')
    wanted = [os.path.join('rosdep', 'base.yaml'), os.path.join('rosdep', 'python.yaml'),
              os.path.join('jazzy', 'distribution.yaml')]
    missing = [name for name in wanted if not os.path.isfile(os.path.join(path, name))]
    assert not missing, (
        f'no rosdistro checkout at {path} (missing {", ".join(missing)}): set '
        'QUAT_REF_ROSDISTRO to a clone of the ros/rosdistro repository to resolve the keys')
    return path


def resolve(package_xml: str, tmp_path) -> subprocess.CompletedProcess:
    """Return rosdep's simulated install of the keys of ``package_xml``, offline."""
    checkout = rosdistro_checkout()
    sources = tmp_path / 'sources.list.d'
    sources.mkdir()
    (sources / '20-default.list').write_text(''.join(
        f'yaml file://{os.path.join(checkout, "rosdep", name)}\n'
        for name in ('base.yaml', 'python.yaml')))
    index = tmp_path / 'index-v4.yaml'
    index.write_text(
        '%YAML 1.1\n---\ntype: index\nversion: 4\ndistributions:\n  jazzy:\n'
        f'    distribution: [file://{os.path.join(checkout, "jazzy", "distribution.yaml")}]\n'
        '    distribution_status: active\n    distribution_type: ros2\n'
        '    python_version: 3\n')
    crawled = tmp_path / 'src' / 'quat_ref_node'
    crawled.mkdir(parents=True)
    shutil.copy(package_xml, crawled / 'package.xml')
    environment = dict(os.environ, ROSDEP_SOURCE_PATH=str(sources),
                       ROSDISTRO_INDEX_URL=f'file://{index}', ROS_HOME=str(tmp_path / 'home'),
                       ROS_DISTRO='jazzy', ROS_PYTHON_VERSION='3')
    subprocess.run([ROSDEP, 'update', '--rosdistro=jazzy'], env=environment, check=True,
                   capture_output=True, text=True, timeout=300)
    return subprocess.run(
        [ROSDEP, 'install', '--simulate', '--reinstall', '--default-yes', '--from-paths',
         str(tmp_path / 'src'), '--ignore-src', '--rosdistro=jazzy', '--os=ubuntu:noble'],
        env=environment, capture_output=True, text=True, timeout=300)


def keys(package_xml: str):
    """Return the dependency keys of ``package_xml`` in order."""
    root = ElementTree.parse(package_xml).getroot()
    return [element.text.strip() for element in root if element.tag in DEPENDENCY_TAGS]


def test_every_key_of_package_xml_resolves_on_jazzy_noble(tmp_path):
    """Each key installs: ROS packages and python3-* keys from apt, the -pip keys with pip."""
    package_xml = os.path.join(REPOSITORY, 'package.xml')
    result = resolve(package_xml, tmp_path)
    assert result.returncode == 0, result.stdout + result.stderr
    commands = set(re.findall(r'^\s*(apt-get install -y \S+|pip3 install -U -I \S+)$',
                              result.stdout, re.MULTILINE))
    assert len(commands) == len(keys(package_xml)), result.stdout
    for key in keys(package_xml):
        if key.startswith('python3-') and not key.endswith('-pip'):
            expected = f'apt-get install -y {key}'
        elif key.startswith('python3-') and key.endswith('-pip'):  # rosbags, ahrs
            expected = 'pip3 install -U -I ' + key[len('python3-'):-len('-pip')]
        elif key == 'mcap-ros2-support':
            expected = 'pip3 install -U -I mcap-ros2-support'
        else:
            expected = 'apt-get install -y ros-jazzy-' + key.replace('_', '-')
        assert expected in commands, (key, result.stdout)


def test_a_key_without_a_rosdep_rule_fails(tmp_path):
    """The check can fail: python3-mpmath (no rule in rosdistro) is named as unresolvable."""
    with open(os.path.join(REPOSITORY, 'package.xml'), encoding='utf-8') as stream:
        text = stream.read()
    broken = tmp_path / 'package.xml'
    broken.write_text(text.replace('<test_depend>python3-pytest</test_depend>',
                                   '<test_depend>python3-mpmath</test_depend>'))
    (tmp_path / 'run').mkdir()
    result = resolve(str(broken), tmp_path / 'run')
    assert result.returncode != 0
    assert 'Cannot locate rosdep definition for [python3-mpmath]' in result.stderr
