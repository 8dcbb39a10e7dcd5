<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pt326_driver</name>
  <version>0.1.0</version>
  <description>The bench on ROS 2 and what every node shares: the driver and calibration nodes with their DAQ backends and interlocks, the ROS plumbing (topics, parameters, executors, the discovery server) and rosbag2 bags (record, play, repair).</description>
  <maintainer email="pt326@example.org">PT326 maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>pt326_sim</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <!-- Also needed, from PyPI (no rosdep key; pinned in requirements.txt): rosbags, mcap, hidapi -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
