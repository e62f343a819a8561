"""The core is pure numpy, and the quat_ref command loads its heavy dependencies lazily."""

import subprocess
import sys


def modules_loaded_by(statements: str, packages: set) -> list:
    """
    Return the modules of ``packages`` that a fresh interpreter has loaded after ``statements``.

    :param statements: Python code to run first.
    :param packages: top-level package names to look for.
    """
    code = (f'import sys\n{statements}\n'
            f'print(",".join(sorted(m for m in sys.modules if m.split(".")[0] in {packages!r})))')
    result = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                            check=True)
    return [name for name in result.stdout.strip().split(',') if name]


def test_core_does_not_import_ros():
    """A fresh interpreter that imports the whole core has no ROS module loaded."""
    loaded = modules_loaded_by(
        'import quat_ref_node.core\n'
        'import quat_ref_node.core.models, quat_ref_node.core.ticks\n'
        'import quat_ref_node.core.rotation, quat_ref_node.core.description\n'
        'import quat_ref_node.core.algorithms, quat_ref_node.core.metrics\n'
        'import quat_ref_node.parameters',
        {'rclpy', 'rosidl_parser', 'sensor_msgs', 'geometry_msgs', 'std_msgs',
         'builtin_interfaces', 'rosgraph_msgs', 'nav_msgs', 'rosbags'})
    assert loaded == [], f'core imported ROS modules: {loaded}'


def test_quat_ref_parser_does_not_import_heavy_modules():
    """Building the quat_ref parser (every subcommand module) loads no ROS, bags or plots."""
    loaded = modules_loaded_by(
        'from quat_ref_node.cli import build_parser\nbuild_parser()',
        {'rclpy', 'rosbags', 'matplotlib', 'scipy', 'mcap', 'sympy', 'mpmath'})
    assert loaded == [], f'quat_ref imported heavy modules: {loaded}'
