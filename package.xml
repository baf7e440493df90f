<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>dosoc_ros</name>
  <version>0.1.0</version>
  <description>DO-EKFRes state-of-charge estimation for lithium-ion cells: a data-optimised EKF with a BiLSTM residual correction, as ROS 2 nodes around a ROS-free core.</description>
  <maintainer email="maintainers@dosoc-ros.org">dosoc_ros maintainers</maintainer>
  <license file="LICENSE">Apache-2.0</license>

  <!-- ROS 2 packages the code imports (test/test_package_xml.py keeps this list complete). -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <!-- launch/*.launch.py (ros2 launch dosoc_ros pipeline.launch.py). -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>

  <!-- Python libraries with a rosdep key (rosdistro rosdep/python.yaml). -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-pil</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <!-- The project is tested with torch 2.13.0 (CPU), pinned in requirements.txt; a
       distribution's python3-torch may be older. -->
  <exec_depend>python3-torch</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <!-- Without a rosdep key this file can name with confidence, installed from
       requirements.txt (pip install -r requirements.txt): mcap (with its zstandard and
       lz4 dependencies), mcap-ros2-support, array-api-compat. -->

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-pytest-timeout</test_depend>
  <!-- Test tools without a rosdep key, from requirements-dev.txt: pytest-xdist, ruff,
       import-linter, colcon-common-extensions. -->

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
