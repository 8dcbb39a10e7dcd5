<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pt326_sim</name>
  <version>0.1.0</version>
  <description>The PT326 in plain Python, the base of the other packages: the paper's facts, the simulated trainer (its parameters, plant files and families of units) and the parameter declarations every node uses.</description>
  <maintainer email="pt326@example.org">PT326 maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
