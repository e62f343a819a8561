"""The core is pure numpy: importing it must not pull in rclpy or any message package."""

import subprocess
import sys


def test_core_does_not_import_ros():
    """A fresh interpreter that imports the whole core has no ROS module loaded."""
    code = (
        'import sys\n'
        'import quat_ref_node.core\n'
        'import quat_ref_node.core.models, quat_ref_node.core.ticks\n'
        'import quat_ref_node.core.rotation, quat_ref_node.core.description\n'
        'import quat_ref_node.parameters\n'
        'bad = sorted(m for m in sys.modules if m.split(".")[0] in {\n'
        '    "rclpy", "rosidl_parser", "sensor_msgs", "geometry_msgs", "std_msgs",\n'
        '    "builtin_interfaces", "rosgraph_msgs", "nav_msgs", "rosbags"})\n'
        'print(",".join(bad))\n'
    )
    result = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                            check=True)
    assert result.stdout.strip() == '', 'core imported ROS modules: ' + result.stdout


def test_quat_ref_parser_does_not_import_heavy_modules():
    """Building the quat_ref parser (every subcommand module) loads no ROS, bags or plots."""
    code = (
        'import sys\n'
        'from quat_ref_node.cli import build_parser\n'
        'build_parser()\n'
        'bad = sorted(m for m in sys.modules if m.split(".")[0] in {\n'
        '    "rclpy", "rosbags", "matplotlib", "scipy", "mcap", "sympy", "mpmath"})\n'
        'print(",".join(bad))\n'
    )
    result = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                            check=True)
    assert result.stdout.strip() == '', 'quat_ref imported heavy modules: ' + result.stdout
