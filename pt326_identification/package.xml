<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pt326_identification</name>
  <version>0.1.0</version>
  <description>From a bench's data to its controller: the calibration fit, identification (the experiment, the models and their fit), tuning, and commissioning a bench in one command.</description>
  <maintainer email="pt326@example.org">PT326 maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>pt326_driver</exec_depend>
  <exec_depend>pt326_control</exec_depend>
  <exec_depend>pt326_sim</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- Also needed, from PyPI (no rosdep key; pinned in requirements.txt): control -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
