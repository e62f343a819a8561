"""ament_python setup for quat_ref_node."""

from glob import glob
import os

from setuptools import find_packages, setup

package_name = 'quat_ref_node'


def read_version() -> str:
    """Return __version__ from the package without importing it."""
    path = os.path.join(os.path.dirname(os.path.abspath(__file__)), package_name, '__init__.py')
    with open(path, encoding='utf-8') as stream:
        for line in stream:
            if line.startswith('__version__'):
                return line.split('=', 1)[1].strip().strip("'")
    raise RuntimeError('no __version__ in ' + path)


setup(
    name=package_name,
    version=read_version(),
    packages=find_packages(exclude=['test']),
    package_data={package_name: ['nodes/fastdds_writer_timing.xml']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', sorted(glob('config/*.yaml'))),
        ('share/' + package_name + '/launch', sorted(glob('launch/*.launch.xml'))),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='quat_ref_node maintainers',
    maintainer_email='maintainers@users.noreply.quatrefnode.example',
    description='Exact analytic virtual gyro: sensor_msgs/Imu increments and ground-truth '
                'orientation from continuous reference models of rigid-body rotation.',
    license='Apache-2.0',
    # The optional parts, named by the commands that need them when missing
    # (requirements-extras.txt pins them for a venv: make extras); the test tools
    # (requirements-test.txt pins them; colcon test reads 'test' for pytest).
    extras_require={'allan': ['allantools'],
                    'campaigns': ['dask[distributed]', 'distributed', 'bokeh', 'pyarrow'],
                    'plots': ['matplotlib'],
                    'estimators': ['vqf', 'imufusion', 'AHRS', 'gtsam'],
                    'test': ['pytest', 'mpmath', 'sympy', 'mcap',
                             'mcap-ros2-support', 'evo', 'rosdep']},
    entry_points={
        'console_scripts': [
            'quat_ref = quat_ref_node.cli:main',
            'virtual_gyro = quat_ref_node.nodes.virtual_gyro_main:main',
            'truth_monitor = quat_ref_node.nodes.truth_monitor:main',
            'estimator = quat_ref_node.nodes.estimator:main',
        ],
    },
)
