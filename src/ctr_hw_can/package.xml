<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ctr_hw_can</name>
  <version>0.1.0</version>
  <description>CAN-bus motor driver (python-can, CANopen CiA 402 profile velocity) and simulated amplifiers for the CTR stack.</description>
  <maintainer email="maintainers@ctr-control.org">CTR control maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>ctr_common</exec_depend>
  <exec_depend>ctr_models</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>python3-can</exec_depend>
  <exec_depend>python3-canopen</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <test_depend>ctr_interfaces</test_depend>
  <test_depend>lifecycle_msgs</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
