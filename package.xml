<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>skirt_ros</name>
  <version>0.1.0</version>
  <description>Piston-skirt mixed-lubrication solver beside an engine test bench: subscribes to crank angle and cylinder pressure, publishes friction, power loss and film fields, logs MCAP and shows live Rerun views.</description>
  <maintainer email="maintainers@skirt-ros.org">skirt_ros maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>skirt_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- Also needed at run time, installed with pip from requirements.txt (not all have
       rosdep keys): numba, threadpoolctl, mcap, mcap-ros2-support, zstandard, rerun-sdk,
       scikit-fem, dask, distributed; for the tests: rosbags. -->

  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>ament_copyright</test_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
