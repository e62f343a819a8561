<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>quat_ref_node</name>
  <version>0.1.0</version>
  <description>
    Exact analytic virtual gyro: publishes sensor_msgs/Imu whose angular rate is the exact
    integrated increment over each tick, plus ground-truth orientation, from continuous
    reference models of rigid-body rotation (three-frequency quaternion model and others).
  </description>
  <!-- the address every commit of the project carries; there is no public repository or
       issue tracker yet, so no <url> element names one -->
  <maintainer email="maintainers@users.noreply.quatrefnode.example">quat_ref_node maintainers</maintainer>
  <license file="LICENSE">Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <!-- virtual_gyro: /diagnostics; /tf with publish_tf (tf2_msgs has no wheel on PyPI: the venv
       runs without it and says so when publish_tf is set) -->
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- the 'plots' extra of setup.py: quat_ref plot and the plot options draw figures (a Jazzy
       install has matplotlib through rosdep; the venv of make run has not: make extras) -->
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- quat_ref bag and evaluate write and read bags: rosdep installs rosbags with pip -->
  <exec_depend>python3-rosbags-pip</exec_depend>
  <!-- the 'allan' extra: quat_ref allan computes Allan deviations with allantools, which has
       no rosdep key: install it with pip (pip install allantools; requirements-extras.txt
       pins the version) -->
  <!-- the 'campaigns' extra: quat_ref montecarlo runs campaigns on Dask and writes Parquet:
       dask, distributed and pyarrow have no rosdep key, install them with pip (pip install
       "dask[distributed]" bokeh pyarrow; requirements-extras.txt pins the versions); without
       Dask it uses a process pool, without pyarrow give it format csv -->
  <!-- the 'estimators' extra: the library filters of campaigns, quat_ref estimate and the
       estimator node (docs/estimators.md); rosdep installs ahrs with pip; vqf, imufusion and
       gtsam's Python wheel have no rosdep key (Jazzy's gtsam is the C++ library): install them with pip
       (pip install vqf imufusion gtsam; requirements-extras.txt pins the versions) -->
  <exec_depend>python3-ahrs-pip</exec_depend>
  <!-- ros2 launch quat_ref_node virtual_gyro.launch.xml (or used_by.launch.xml) -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>launch_xml</exec_depend>
  <exec_depend>ros2launch</exec_depend>

  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-pytest</test_depend>
  <!-- sympy brings mpmath (the 30-digit references) with it: python3-sympy depends on
       python3-mpmath, which has no rosdep key of its own -->
  <test_depend>python3-sympy</test_depend>
  <!-- the third-party MCAP reader of the bag tests; rosdep installs it with pip -->
  <test_depend>mcap-ros2-support</test_depend>
  <!-- evo has no rosdep key: requirements-test.txt installs it with pip, together with
       everything above, for a venv without ROS -->

  <export>
    <build_type>ament_python</build_type>
    <!-- how rosdoc2, the tool of docs.ros.org's package pages, builds the documentation -->
    <rosdoc2>rosdoc2.yaml</rosdoc2>
  </export>
</package>
