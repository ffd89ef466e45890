<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ctr_control</name>
  <version>0.1.0</version>
  <description>Teleoperation, adaptive estimation, sensor ingest and simulated robot, sensors and haptic master of the CTR stack.</description>
  <maintainer email="maintainers@ctr-control.org">CTR control maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>ctr_models</exec_depend>
  <exec_depend>ctr_common</exec_depend>
  <exec_depend>ctr_interfaces</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-filterpy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <!-- ROS 2 bags (MCAP) of the stack experiments, without a ROS install: PyPI rosbags -->
  <exec_depend>python3-rosbags</exec_depend>

  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <test_depend>python3-scipy</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
